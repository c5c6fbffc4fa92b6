//! The rasterizer by bands of rows on a thread pool: the depth buffer, the
//! coverage counts, every draw's fragments (in order) and the counts are the
//! same as the serial (one-band) run's, whatever the thread count, on the
//! shipped scenes at their own sizes and at sizes that are no multiple of the
//! tile size.

use glam::{Vec2, Vec3};
use shadercore_scene::raster::{
    bands, coverage_counts_on, depth_prepass_on, rasterize_kept, rasterize_on, Camera, Fragment, Fragments, Kept,
    RasterOptions, RasterStats, TILE_SIZE,
};
use shadercore_scene::scene::load_scene;
use std::path::Path;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap()
}

#[test]
fn bands_cover_every_row_once_in_whole_tile_rows() {
    for threads in 1..=4 {
        let p = pool(threads);
        for height in [0u32, 1, 7, 8, 9, 63, 64, 65, 128, 1000] {
            for pool in [None, Some(&p)] {
                let b = bands(height, pool);
                assert!(!b.is_empty());
                assert_eq!(b[0].y0, 0);
                assert_eq!(b.last().unwrap().y1, i64::from(height) - 1);
                for w in b.windows(2) {
                    assert_eq!(w[1].y0, w[0].y1 + 1);
                    assert_eq!(w[1].y0 % i64::from(TILE_SIZE), 0);
                }
                if pool.is_none() {
                    assert_eq!(b.len(), 1, "the serial case is one band");
                }
            }
        }
    }
}

#[test]
fn banded_rasterization_matches_the_serial_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scenes = [
        "tests/data/scenes/two_programs.scene.json",
        "programs/scenes/textured_diffuse.scene.json",
        "programs/scenes/shadow.scene.json",
        "programs/scenes/multi_light.scene.json",
        "programs/scenes/ambient.scene.json",
    ];
    let pools: Vec<rayon::ThreadPool> = (1..=3).map(pool).collect();
    for scene in scenes {
        let s = load_scene(&root.join(scene)).unwrap();
        let meshes: Vec<&shadercore_scene::mesh::Mesh> = s.meshes.iter().map(|m| &m.mesh).collect();
        for (width, height) in [(s.camera.width, s.camera.height), (37, 53), (130, 97), (5, 3)] {
            let camera = Camera { view_proj: s.camera.view_proj(), width, height };
            for options in [
                RasterOptions { affine: false, cull_back_faces: false },
                RasterOptions { affine: true, cull_back_faces: true },
            ] {
                let depth = depth_prepass_on(&meshes, &camera, &options, None);
                let counts = coverage_counts_on(&meshes, &camera, &options, None);
                let mut stats = RasterStats::default();
                let fragments: Vec<_> = meshes
                    .iter()
                    .enumerate()
                    .map(|(d, m)| rasterize_on(m, d as u32, &camera, &depth, &options, &mut stats, None))
                    .collect();
                assert!(fragments.iter().any(|f| !f.is_empty()) || width < 8, "{scene} {width}x{height}");
                for p in &pools {
                    let what = format!("{scene} {width}x{height} {options:?} {} threads", p.current_num_threads());
                    assert!(depth_prepass_on(&meshes, &camera, &options, Some(p)) == depth, "{what}: depth");
                    assert!(coverage_counts_on(&meshes, &camera, &options, Some(p)) == counts, "{what}: coverage");
                    let mut s2 = RasterStats::default();
                    for (d, m) in meshes.iter().enumerate() {
                        let f = rasterize_on(m, d as u32, &camera, &depth, &options, &mut s2, Some(p));
                        assert!(f == fragments[d], "{what}: the fragments of draw {d}");
                        check_views(&f, &fragments[d].iter().collect::<Vec<_>>(), &what);
                    }
                    assert_eq!(s2, stats, "{what}: counts");
                    // Keeping some values: the same fragments with the same
                    // bits in those, 0 in the others, and the same counts.
                    let mut s3 = RasterStats::default();
                    for (kept, (d, m)) in [Kept::NORMAL.union(Kept::DEPTH), Kept::UV, Kept::NONE]
                        .iter()
                        .cycle()
                        .zip(meshes.iter().enumerate())
                    {
                        let f = rasterize_kept(m, d as u32, &camera, &depth, &options, *kept, &mut s3, Some(p));
                        assert_eq!(f.kept(), *kept);
                        let want = fragments[d].iter().map(|w| Fragment {
                            depth: if kept.contains(Kept::DEPTH) { w.depth } else { 0.0 },
                            world_pos: if kept.contains(Kept::WORLD_POS) { w.world_pos } else { Vec3::ZERO },
                            normal: if kept.contains(Kept::NORMAL) { w.normal } else { Vec3::ZERO },
                            uv: if kept.contains(Kept::UV) { w.uv } else { Vec2::ZERO },
                            tangent: if kept.contains(Kept::TANGENT) { w.tangent } else { Vec3::ZERO },
                            ..w
                        });
                        let same = f.iter().zip(want).all(|(g, w)| bits(&g) == bits(&w));
                        assert!(same && f.len() == fragments[d].len(), "{what}: draw {d} keeping {kept:?}");
                    }
                    assert_eq!(s3, stats, "{what}: counts keeping some values");
                }
            }
        }
    }
}

/// A fragment's place and its values' bits (so that -0 and NaN compare as themselves).
fn bits(f: &Fragment) -> ((u32, u32, bool, u32, u32), Vec<u32>) {
    let values =
        [&[f.depth][..], &f.world_pos.to_array(), &f.normal.to_array(), &f.uv.to_array(), &f.tangent.to_array()];
    ((f.x, f.y, f.helper, f.draw, f.triangle), values.concat().into_iter().map(f32::to_bits).collect())
}

/// `f`'s banded views against the serial order `want`: any range as slices,
/// and each band's runs (its visible fragments in its rows) at their places in the order.
fn check_views(f: &Fragments, want: &[Fragment], what: &str) {
    let n = want.len();
    for a in (0..=n).step_by((n / 7).max(1)) {
        let b = (a + n / 5 + 1).min(n);
        let got: Vec<Fragment> = f.slices(a..b).flat_map(|s| s.iter()).collect();
        assert!(got == want[a..b], "{what}: fragments {a}..{b}");
    }
    let mut placed: Vec<Option<Fragment>> = vec![None; n];
    for (rows, runs) in f.by_band() {
        for (first, run) in runs {
            for (i, fr) in (first..).zip(run.iter()) {
                // (A helper lane of the last quad row may lie below the image.)
                let inside = (rows.y0..=rows.y1).contains(&i64::from(fr.y));
                assert!(inside || fr.helper, "{what}: fragment {i} outside its band");
                assert!(placed[i].replace(fr).is_none(), "{what}: fragment {i} in two runs");
            }
        }
    }
    assert!(placed.iter().zip(want).all(|(p, w)| p.as_ref() == Some(w)), "{what}: the bands' runs");
}

/// Functional mode at 8 lanes, perspective-correct, no culling.
fn functional() -> shadercore_scene::render::RenderOptions {
    shadercore_scene::render::RenderOptions {
        run: shadercore_core::RunConfig::new(8).unwrap(),
        cycle: None,
        raster: RasterOptions { affine: false, cull_back_faces: false },
    }
}

/// `scene` prepared and shaded in functional mode ([`functional`]) on `pool`.
fn prepare_and_shade(
    scene: &shadercore_scene::scene::Scene,
    pool: Option<&rayon::ThreadPool>,
) -> (shadercore_scene::render::Prepared, shadercore_scene::render::Shading) {
    use shadercore_scene::render::{prepare_on, shade_on};
    let options = functional();
    let prepared = prepare_on(scene, &options, pool).unwrap();
    let shaded = shade_on(scene, &prepared, &options, &mut shadercore_core::cycle::NoObserver, pool).unwrap();
    (prepared, shaded)
}

/// The render composed straight to RGBA8 is the float image converted by
/// `rgba8_into`, byte for byte, with and without a pool, on scenes with
/// several materials, textures and shadow maps, and with backgrounds that
/// clamp, round on a tie and are NaN.
#[test]
fn rgba8_compose_is_the_float_image_converted() {
    use shadercore_scene::render::{compose_on, compose_rgba8_on};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let pools = [None, Some(pool(3))];
    for scene in ["tests/data/scenes/two_programs.scene.json", "programs/scenes/shadow.scene.json"] {
        let mut s = load_scene(&root.join(scene)).unwrap();
        for background in [s.background, [-0.5, 0.5 / 255.0, 2.0, f32::NAN], [254.5 / 255.0, 1.0, 0.0, -0.0]] {
            s.background = background;
            for p in &pools {
                let (prepared, shaded) = prepare_and_shade(&s, p.as_ref());
                let (image, _) = compose_on(&s, &prepared, &shaded.outputs, p.as_ref());
                let mut want = vec![0u8; image.len() * 4];
                shadercore_batch::image::rgba8_into(&image, &mut want);
                let got = compose_rgba8_on(&s, &prepared, &shaded.outputs, p.as_ref());
                assert!(got == want, "{scene}, background {background:?}, pool {}", p.is_some());
                // Compositing reads only the positions, which dropping the values keeps.
                let mut prepared = prepared;
                for d in &mut prepared.draws {
                    let n = d.fragments.len();
                    d.fragments.drop_values();
                    assert_eq!((d.fragments.len(), d.fragments.kept()), (n, Kept::NONE));
                }
                assert!(
                    compose_rgba8_on(&s, &prepared, &shaded.outputs, p.as_ref()) == want,
                    "{scene}: values dropped"
                );
            }
        }
    }
}

/// Compositing puts each draw's visible fragments (not helpers, not killed)
/// over the background, later draws over earlier ones, and nothing else:
/// against that definition written over every fragment in the draw's order
/// (`Fragments::iter`), not by bands. On a scene whose first program kills
/// the upper half of a sphere and writes only red and green (blue composes
/// as 0, alpha as 1), and on the shadow and two-program scenes; with and
/// without a pool; the float image, its coverage and the RGBA8 bytes.
#[test]
fn composing_puts_each_visible_fragment_over_the_background() {
    use shadercore_scene::render::{compose_on, compose_rgba8_on};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let pools = [None, Some(pool(2)), Some(pool(3))];
    for scene in [
        "tests/data/scenes/kill_two_channels.scene.json",
        "tests/data/scenes/two_programs.scene.json",
        "programs/scenes/shadow.scene.json",
    ] {
        let s = load_scene(&root.join(scene)).unwrap();
        for p in &pools {
            let (prepared, shaded) = prepare_and_shade(&s, p.as_ref());
            let w = prepared.width as usize;
            let mut want = vec![s.background; w * prepared.height as usize];
            let mut covered = vec![false; want.len()];
            let (mut killed, mut defaulted) = (0, 0);
            for (d, o) in prepared.draws.iter().zip(&shaded.outputs) {
                let Some(o) = o else { continue };
                let two_channels = o.register(2).is_none() && o.register(3).is_none();
                for (i, f) in d.fragments.iter().enumerate() {
                    if f.helper {
                        continue;
                    }
                    if o.killed[i] {
                        killed += 1;
                        continue;
                    }
                    let at = f.y as usize * w + f.x as usize;
                    want[at] = [0u8, 1, 2, 3].map(|c| o.register(c).map_or(if c == 3 { 1.0 } else { 0.0 }, |v| v[i]));
                    covered[at] = true;
                    defaulted += usize::from(two_channels);
                }
            }
            if scene.contains("kill") {
                assert!(killed > 100 && defaulted > 100, "{scene}: kills {killed}, two channels on {defaulted} pixels");
            }
            let bits = |img: &[[f32; 4]]| img.iter().flatten().map(|x| x.to_bits()).collect::<Vec<u32>>();
            let (image, got_covered) = compose_on(&s, &prepared, &shaded.outputs, p.as_ref());
            let pool = p.as_ref().map_or(1, |p| p.current_num_threads());
            assert!(bits(&image) == bits(&want), "{scene}, {pool} thread(s): the float image");
            assert!(got_covered == covered, "{scene}, {pool} thread(s): the coverage");
            let mut bytes = vec![0u8; want.len() * 4];
            shadercore_batch::image::rgba8_into(&want, &mut bytes);
            assert!(
                compose_rgba8_on(&s, &prepared, &shaded.outputs, p.as_ref()) == bytes,
                "{scene}, {pool} thread(s): RGBA8"
            );
        }
    }
}

/// The three ways to prepare a scene bind the same batches: taking the
/// fragments' value columns as the inputs (`prepare_to_shade_on`), copying
/// them (`prepare_on`) and keeping every value (`prepare_keeping_all`), with
/// the same fragment positions, bit for bit, with and without a pool.
#[test]
fn taken_copied_and_kept_columns_bind_the_same_batches() {
    use shadercore_scene::render::{prepare_keeping_all, prepare_on, prepare_to_shade_on, Prepared};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let options = functional();
    let bits = |c: &Option<Vec<f32>>| c.as_ref().map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>());
    let batches = |p: &Prepared| -> Vec<_> {
        p.draws
            .iter()
            .map(|d| (d.batch.inputs.iter().map(bits).collect::<Vec<_>>(), d.batch.quad_helpers.clone()))
            .collect()
    };
    let positions = |p: &Prepared| -> Vec<Vec<shadercore_scene::raster::Pos>> {
        p.draws.iter().map(|d| d.fragments.positions().to_vec()).collect()
    };
    let pool = pool(3);
    for scene in [
        "programs/scenes/normal_map.scene.json",
        "programs/scenes/shadow.scene.json",
        "tests/data/scenes/two_programs.scene.json",
    ] {
        let s = load_scene(&root.join(scene)).unwrap();
        let kept_all = prepare_keeping_all(&s, &options).unwrap();
        for p in [None, Some(&pool)] {
            let copied = prepare_on(&s, &options, p).unwrap();
            let taken = prepare_to_shade_on(&s, &options, p).unwrap();
            assert!(
                batches(&copied) == batches(&kept_all) && batches(&taken) == batches(&kept_all),
                "{scene}: batches"
            );
            assert!(positions(&copied) == positions(&kept_all) && positions(&taken) == positions(&kept_all), "{scene}");
            assert!(taken.draws.iter().all(|d| d.fragments.kept() == Kept::NONE), "{scene}: values left behind");
            assert!(kept_all.draws.iter().all(|d| d.fragments.kept() == Kept::ALL), "{scene}");
            assert!(copied.draws.iter().any(|d| d.fragments.kept() != Kept::ALL), "{scene}: kept what nothing binds");
        }
    }
}

/// The varyings no shipped scene binds: depth (kept after the attributes),
/// the screen position (from the fragments' positions) and the tangent and
/// texcoord, each bound column equal to the fragments' own values, whether
/// the batch takes the columns, copies them or the fragments keep everything.
#[test]
fn depth_screen_and_tangent_varyings_bind_the_fragments_values() {
    use shadercore_scene::render::{prepare_keeping_all, prepare_on, prepare_to_shade_on};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("shadercore-varyings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let program = dir.join("varyings.sasm");
    std::fs::write(
        &program,
        "<varyings>:\n.in v0 depth\n.in v1..v2 screen\n.in v3..v5 tangent\n.in v6..v7 texcoord\n.out o0..o3 color\n\
         mov o0, v0\nadd o1, v1, v2\nadd o2, v3, v6\nadd o3, v4, v7\n",
    )
    .unwrap();
    let mut scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("tests/data/scenes/two_programs.scene.json")).unwrap())
            .unwrap();
    scene["camera"]["width"] = 37.into();
    scene["camera"]["height"] = 29.into();
    scene["materials"][0]["program"] = root.join("programs/lib_ambient.sasm").display().to_string().into();
    scene["materials"][1]["program"] = program.display().to_string().into();
    let path = dir.join("varyings.scene.json");
    std::fs::write(&path, scene.to_string()).unwrap();
    let s = load_scene(&path).unwrap();
    let options = functional();
    let all = prepare_keeping_all(&s, &options).unwrap();
    let draw = &all.draws[1];
    let want: Vec<[f32; 8]> = draw
        .fragments
        .iter()
        .map(|f| [f.depth, f.x as f32 + 0.5, f.y as f32 + 0.5, f.tangent.x, f.tangent.y, f.tangent.z, f.uv.x, f.uv.y])
        .collect();
    assert!(!want.is_empty());
    let pool = pool(2);
    for p in [None, Some(&pool)] {
        for prepared in [
            prepare_on(&s, &options, p).unwrap(),
            prepare_to_shade_on(&s, &options, p).unwrap(),
            prepare_keeping_all(&s, &options).unwrap(),
        ] {
            let batch = &prepared.draws[1].batch;
            for (v, column) in batch.inputs.iter().take(8).enumerate() {
                let got: Vec<u32> = column.as_ref().unwrap().iter().map(|x| x.to_bits()).collect();
                let wanted: Vec<u32> = want.iter().map(|w| w[v].to_bits()).collect();
                assert!(got == wanted, "v{v}, pool {}", p.is_some());
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
