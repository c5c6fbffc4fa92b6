//! The CLI's integration tests, one module per file, in one test binary: a
//! binary per file linked the whole workspace again for each (CI's build
//! time). `cargo test --test integration cli::` runs one module.

// Test code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod cli;
mod determinism;
mod diffuse_reference;
mod durability;
mod errors;
mod modes;
mod peer;
mod render;
mod scenes;
mod screen;
mod stability;
mod sweep;
mod textures;
mod trace;

/// With `autotests = false` a file in `tests/` that no `mod` line of its
/// `tests/main.rs` names is never compiled, so its tests would silently not
/// run. Checked here for every package of the workspace that turns them off
/// (this one and five of the crates), found from the manifests.
#[test]
fn every_test_file_is_a_module_of_its_package_s_binary() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut packages = vec![root.to_path_buf()];
    for entry in std::fs::read_dir(root.join("crates")).unwrap() {
        packages.push(entry.unwrap().path());
    }
    let mut checked = 0;
    for package in packages {
        let manifest = std::fs::read_to_string(package.join("Cargo.toml")).unwrap_or_default();
        if !manifest.lines().any(|l| l.trim() == "autotests = false") {
            continue;
        }
        let tests = package.join("tests");
        let main = std::fs::read_to_string(tests.join("main.rs")).unwrap();
        for entry in std::fs::read_dir(&tests).unwrap() {
            let path = entry.unwrap().path();
            let stem = path.file_stem().unwrap().to_str().unwrap().to_owned();
            if path.extension().is_some_and(|e| e == "rs") && stem != "main" {
                assert!(
                    main.contains(&format!("\nmod {stem};\n")),
                    "{} is not declared in its tests/main.rs",
                    path.display()
                );
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 6, "packages with autotests = false");
}
