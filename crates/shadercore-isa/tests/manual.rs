//! The manual, `isa/README.md`, documents exactly the opcodes of the opcode
//! table (`for_each_op!` in `src/op.rs`): one "### `mnemonic`" section per
//! opcode, each naming the opcode's aliases, no section for an opcode that
//! does not exist, and one row per opcode in the manual's opcode table.

use shadercore_isa::Opcode;

const MANUAL_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../isa/README.md");
/// How messages name the manual.
const PATH: &str = "isa/README.md";

fn manual() -> String {
    std::fs::read_to_string(MANUAL_PATH).unwrap_or_else(|e| panic!("cannot read the manual {MANUAL_PATH}: {e}"))
}

/// An opcode section: a heading line "### `name`" and the text up to the next
/// heading of level 1 to 3.
struct Section {
    name: String,
    heading: String,
    line: usize,
    body: String,
}

/// The level of a Markdown heading line (`### x` is 3), if it is one.
fn heading_level(line: &str) -> Option<usize> {
    let hashes = line.bytes().take_while(|&b| b == b'#').count();
    (hashes > 0 && line[hashes..].starts_with(' ')).then_some(hashes)
}

/// Every "### `...`" section of the manual, ignoring fenced code blocks.
fn opcode_sections(text: &str) -> Vec<Section> {
    let mut sections: Vec<Section> = Vec::new();
    let mut in_section = false;
    let mut in_fence = false;
    for (k, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        }
        let level = if in_fence { None } else { heading_level(line) };
        if level.is_some_and(|l| l <= 3) {
            in_section = false;
            if let Some(rest) = line.strip_prefix("### `") {
                let name = rest.split('`').next().unwrap_or("").to_string();
                sections.push(Section { name, heading: line.trim_end().to_string(), line: k + 1, body: String::new() });
                in_section = true;
            }
            continue;
        }
        if in_section {
            let s = sections.last_mut().expect("in a section");
            s.body.push_str(line);
            s.body.push('\n');
        }
    }
    sections
}

fn check(text: &str) -> Vec<String> {
    let sections = opcode_sections(text);
    let mut problems = Vec::new();

    for &op in Opcode::ALL {
        let m = op.mnemonic();
        let found: Vec<&Section> = sections.iter().filter(|s| s.name == m).collect();
        match found.as_slice() {
            [] => problems.push(format!("opcode `{m}` has no \"### `{m}`\" section in {PATH}")),
            [s] => {
                let want = format!("### `{m}`");
                if s.heading != want {
                    problems.push(format!(
                        "opcode `{m}`: the heading at {PATH}:{} is \"{}\", expected exactly \"{want}\"",
                        s.line, s.heading
                    ));
                }
                for alias in op.aliases() {
                    if !s.body.contains(&format!("`{alias}`")) {
                        problems.push(format!(
                            "opcode `{m}`: its section ({PATH}:{}) does not mention its alias `{alias}`",
                            s.line
                        ));
                    }
                }
                if s.body.trim().is_empty() {
                    problems.push(format!("opcode `{m}`: its section ({PATH}:{}) is empty", s.line));
                }
            }
            many => problems.push(format!(
                "opcode `{m}` has {} \"### `{m}`\" sections in {PATH} (lines {})",
                many.len(),
                many.iter().map(|s| s.line.to_string()).collect::<Vec<_>>().join(", ")
            )),
        }
        let row = format!("| `{m}` |");
        if !text.lines().any(|l| l.starts_with(&row)) {
            problems.push(format!("opcode `{m}` has no row \"{row} ...\" in the opcode table of {PATH}"));
        }
    }

    for s in &sections {
        if !Opcode::ALL.iter().any(|op| op.mnemonic() == s.name) {
            let hint = match Opcode::from_mnemonic(&s.name) {
                Some(op) => format!(": `{}` is an alias of `{}`, document it in that section", s.name, op.mnemonic()),
                None => String::new(),
            };
            problems.push(format!(
                "{PATH}:{} has a section \"{}\" for `{}`, which is not an opcode of the table{hint}",
                s.line, s.heading, s.name
            ));
        }
    }
    problems
}

#[test]
fn every_opcode_has_a_section_and_every_section_an_opcode() {
    let problems = check(&manual());
    assert!(problems.is_empty(), "{PATH} does not match the opcode table:\n  {}", problems.join("\n  "));
}

#[test]
fn the_check_names_what_is_wrong() {
    // A manual without `kill`, whose `madd` section forgets `mad`, with a
    // section for an opcode that does not exist, and a heading in a code block.
    let mut text = String::from("# Manual\n\n## Opcode table\n\n");
    for &op in Opcode::ALL {
        text.push_str(&format!("| `{}` | | | |\n", op.mnemonic()));
    }
    for &op in Opcode::ALL {
        if op == Opcode::Kill {
            continue;
        }
        text.push_str(&format!("\n### `{}`\n\nSemantics.", op.mnemonic()));
        if op != Opcode::Madd {
            for alias in op.aliases() {
                text.push_str(&format!(" Alias `{alias}`."));
            }
        }
        text.push('\n');
    }
    text.push_str("\n### `frobnicate`\n\nNot an opcode.\n\n```\n### `nope`\n```\n");
    let problems = check(&text);
    let all = problems.join("\n");
    assert!(all.contains("opcode `kill` has no"), "{all}");
    assert!(all.contains("opcode `madd`") && all.contains("`mad`"), "{all}");
    assert!(all.contains("`frobnicate`"), "{all}");
    assert!(!all.contains("nope"), "{all}");
    assert_eq!(problems.len(), 3, "{all}");
}
