//! The program library (`programs/lib_*.sasm`), each with its scene
//! (`programs/scenes/<name>.scene.json`), rendered on the simulated core and
//! checked pixel by pixel against the f64 lighting reference
//! `shadercore_reference::lighting`, which implements the lecture's formulas
//! directly (not through the ISA).
//!
//! How: `prepare` + `render` in functional mode with W = 16; the reference
//! shades every non-helper fragment of every draw (in draw order, so the
//! last write of a pixel wins, as in `render`) from the same f32 varyings,
//! the material's constants and the scene's lights; textured models take
//! their LOD from the fragment's quad and filter with the f64 mip chain;
//! the shadow model reads the very depth map the scene rendered
//! (`Prepared::shadow_maps`).
//!
//! Tolerance, per pixel the largest error over r, g, b, a after clamping
//! both sides to [0, 1] (what a PNG keeps): at most 1/255 on at least 99.9%
//! of the covered pixels and never more than 2/255. Where the reference
//! gives an interval (a shadow-map tap within `SHADOW_DOUBT` of the
//! reference depth, a reflection vector within `CUBE_TIE` of a cube-face
//! edge) the error is the distance to the interval. The error budget of a
//! pixel is far below 1/255 in f32 (a few dozen roundings of values of order
//! 1, `pow` amplified by |specularPower · log2 x|, under 1e-4 in total), so
//! the bound mostly catches wrong formulas, bindings or conventions.
//!
//! Each scene also has to exercise what it claims (divergent branches, lit
//! and shadowed pixels, the three zones of a spot light, minification, ...).

use shadercore_core::cycle::{CycleConfig, NoObserver};
use shadercore_core::RunConfig;
use shadercore_reference::glam::DVec3;
use shadercore_reference::lighting::Shaded;
use shadercore_reference::scenes::{pixel_error, reference_image, show, show_ref};
use shadercore_scene::raster::RasterOptions;
use shadercore_scene::render::{self, Prepared, RenderOptions, Rendered};
use shadercore_scene::scene::{self, Scene};
use std::path::{Path, PathBuf};

const ONE: f64 = 1.0 / 255.0;

fn d3(v: shadercore_reference::glam::Vec3) -> DVec3 {
    DVec3::new(v.x as f64, v.y as f64, v.z as f64)
}
const TWO: f64 = 2.0 / 255.0;

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("programs/scenes").join(format!("{name}.scene.json"))
}

fn load(name: &str) -> Scene {
    scene::load_scene(&scene_path(name)).unwrap_or_else(|e| panic!("{name}: the scene does not load: {e}"))
}

fn options(lanes: usize, cycle: bool) -> RenderOptions {
    RenderOptions {
        run: RunConfig::new(lanes).expect("lanes"),
        cycle: cycle.then(CycleConfig::default),
        raster: RasterOptions { affine: false, cull_back_faces: false },
    }
}

/// The reference reads every interpolated value, so it refuses a scene
/// prepared as for shading, whose fragments keep only what is bound.
#[test]
fn the_reference_refuses_fragments_that_keep_only_the_bound_values() {
    let scene = load("lambert");
    let prepared = render::prepare(&scene, &options(16, false)).unwrap();
    let err = reference_image(&scene, &prepared).err().unwrap_or_default();
    assert!(err.contains("prepare_keeping_all"), "{err}");
    assert!(reference_image(&scene, &keeping_all(&scene)).is_ok());
}

/// The scene prepared for the reference, its fragments keeping every value.
fn keeping_all(scene: &Scene) -> Prepared {
    render::prepare_keeping_all(scene, &options(16, false)).unwrap_or_else(|e| panic!("{}: prepare: {e}", scene.file))
}

fn render_with(scene: &Scene, opts: &RenderOptions) -> (Prepared, Rendered) {
    let prepared = render::prepare(scene, opts).unwrap_or_else(|e| panic!("{}: prepare: {e}", scene.file));
    let rendered = render::render(scene, &prepared, opts, &mut NoObserver)
        .unwrap_or_else(|e| panic!("{}: render: {e}", scene.file));
    (prepared, rendered)
}

// ---------------------------------------------------------------------------
// From the scene to the reference's plain f64 structs.

/// What the comparison found.
struct Comparison {
    covered: usize,
    over_one: usize,
    over_two: usize,
    max: f64,
}

/// Compares the rendered image with the reference; `Err` lists the worst pixels.
fn compare(
    name: &str,
    width: u32,
    rendered: &Rendered,
    reference: &[Option<Shaded>],
    allowed_over_one: f64,
) -> Result<Comparison, String> {
    let w = width as usize;
    let mut errors: Vec<(f64, usize)> = Vec::new();
    let mut coverage = Vec::new();
    for (p, r) in reference.iter().enumerate() {
        match (rendered.covered[p], r) {
            (true, Some(r)) => errors.push((pixel_error(rendered.image[p], r), p)),
            (false, None) => {}
            (sim, _) => coverage.push((p % w, p / w, sim)),
        }
    }
    let covered = errors.len();
    let over_one = errors.iter().filter(|e| e.0 > ONE).count();
    let over_two = errors.iter().filter(|e| e.0 > TWO).count();
    let max = errors.iter().map(|e| e.0).fold(0.0, f64::max);
    let ok_one = over_one as f64 <= allowed_over_one * covered as f64;
    if coverage.is_empty() && ok_one && over_two == 0 && covered > 0 {
        return Ok(Comparison { covered, over_one, over_two, max });
    }
    errors.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut msg = format!(
        "{name}: {covered} covered pixels, {over_one} off by more than 1/255 (at most {:.1}% allowed), {over_two} by more \
         than 2/255 (none allowed); max error {max:.6} ({:.2}/255)\n",
        allowed_over_one * 100.0,
        max * 255.0
    );
    if !coverage.is_empty() {
        msg += &format!("{} pixels covered by only one side (x, y, covered by the simulator):", coverage.len());
        for c in coverage.iter().take(10) {
            msg += &format!(" {c:?}");
        }
        msg += "\n";
    }
    msg += "worst pixels (x, y): simulator vs reference, difference:\n";
    for &(e, p) in errors.iter().take(12) {
        let r = reference[p].as_ref().unwrap();
        msg += &format!(
            "  ({}, {}): {} vs {}, {:.6} ({:.2}/255)\n",
            p % w,
            p / w,
            show(rendered.image[p]),
            show_ref(r),
            e,
            e * 255.0
        );
    }
    Err(msg)
}

/// Renders `name` at W = 16 (functional), compares with the reference, and
/// hands everything to the scene's own checks.
struct Run {
    scene: Scene,
    prepared: Prepared,
    rendered: Rendered,
    reference: Vec<Option<Shaded>>,
}

impl Run {
    /// The reference of every covered pixel.
    fn shaded(&self) -> impl Iterator<Item = (usize, &Shaded)> {
        self.reference.iter().enumerate().filter_map(|(p, r)| r.as_ref().map(|r| (p, r)))
    }
}

fn run(name: &str) -> Run {
    let scene = load(name);
    let (prepared, rendered) = render_with(&scene, &options(16, false));
    let reference = reference_image(&scene, &keeping_all(&scene)).unwrap();
    match compare(name, prepared.width, &rendered, &reference, 0.001) {
        Ok(c) => println!(
            "{name}: {} covered pixels, max error {:.6} ({:.3}/255), {} over 1/255, {} over 2/255",
            c.covered,
            c.max,
            c.max * 255.0,
            c.over_one,
            c.over_two
        ),
        Err(msg) => panic!("{msg}"),
    }
    Run { scene, prepared, rendered, reference }
}

fn count(run: &Run, f: impl Fn(&Shaded) -> bool) -> usize {
    run.shaded().filter(|(_, r)| f(r)).count()
}

fn assert_no_textures(run: &Run) {
    assert_eq!(run.rendered.stats.texture_requests, 0, "{}: the program needs no texture unit", run.scene.file);
}

// ---------------------------------------------------------------------------
// One test per scene.

#[test]
fn ambient_only() {
    let r = run("ambient");
    assert_no_textures(&r);
    assert_eq!(r.prepared.draws.len(), 2);
    // Exactly ka * La on every pixel of each material: two colours in the image.
    let mut colours: Vec<[u32; 4]> = r.shaded().map(|(p, _)| r.rendered.image[p].map(f32::to_bits)).collect::<Vec<_>>();
    colours.sort_unstable();
    colours.dedup();
    assert_eq!(colours.len(), 2, "an ambient-only image has one colour per material");
}

#[test]
fn lambert_directional() {
    let r = run("lambert");
    assert_no_textures(&r);
    let lit = count(&r, |s| s.detail.lights[0].cos > 0.1);
    let unlit = count(&r, |s| s.detail.lights[0].cos == 0.0);
    assert!(lit > 500 && unlit > 200, "the cylinder has lit ({lit}) and unlit ({unlit}) sides");
}

#[test]
fn phong_point() {
    let r = run("phong");
    assert_no_textures(&r);
    let highlight = count(&r, |s| s.detail.lights[0].spec > 0.5);
    assert!(highlight >= 10, "a Phong highlight: {highlight} pixels with (cos+ phi)^n > 0.5");
    let unlit = count(&r, |s| s.detail.lights[0].cos == 0.0);
    assert!(unlit > 100, "the sphere's far side from the point light is unlit ({unlit} pixels)");
}

#[test]
fn blinn_phong_point() {
    let r = run("blinn_phong");
    assert_no_textures(&r);
    let highlight = count(&r, |s| s.detail.lights[0].spec > 0.5);
    assert!(highlight >= 10, "a Blinn-Phong highlight: {highlight} pixels with (cos+ delta)^n > 0.5");
}

#[test]
fn spot_light_cone() {
    let r = run("spot");
    assert_no_textures(&r);
    let inside = count(&r, |s| s.detail.lights[0].spot == 1.0);
    let penumbra = count(&r, |s| s.detail.lights[0].spot > 0.0 && s.detail.lights[0].spot < 1.0);
    let outside = count(&r, |s| s.detail.lights[0].spot == 0.0);
    assert!(
        inside > 200 && penumbra > 200 && outside > 200,
        "the spot scene has pixels inside the inner cone ({inside}), in the penumbra ({penumbra}) and outside the cone ({outside})"
    );
}

#[test]
fn spot_light_with_a_hard_edge() {
    // cosInnerCone == cosOuterCone: smoothstep degenerates to a step; the
    // guard in lib_spot.sasm must keep every pixel finite.
    let mut scene = load("spot");
    scene.lights[0].cos_inner_cone = scene.lights[0].cos_outer_cone;
    let (prepared, rendered) = render_with(&scene, &options(16, false));
    let bad: Vec<usize> = (0..rendered.image.len())
        .filter(|&p| rendered.covered[p] && rendered.image[p].iter().any(|c| !c.is_finite()))
        .collect();
    assert!(bad.is_empty(), "a hard-edged cone gives non-finite pixels, e.g. {:?}", &bad[..bad.len().min(5)]);
    let reference = reference_image(&scene, &keeping_all(&scene)).unwrap();
    // A step is discontinuous: a pixel exactly at the edge may go either way.
    if let Err(msg) = compare("spot (hard edge)", prepared.width, &rendered, &reference, 0.001) {
        panic!("{msg}");
    }
    let inside = reference.iter().flatten().filter(|s| s.detail.lights[0].spot == 1.0).count();
    let penumbra =
        reference.iter().flatten().filter(|s| s.detail.lights[0].spot > 0.0 && s.detail.lights[0].spot < 1.0).count();
    assert!(
        inside > 200 && penumbra == 0,
        "a hard edge has no penumbra ({penumbra}), only inside ({inside}) and outside"
    );
}

#[test]
fn several_lights_summed() {
    let r = run("multi_light");
    assert_no_textures(&r);
    assert_eq!(r.scene.lights.len(), 3);
    let lit_by = |k: usize| count(&r, |s| s.detail.lights[k].cos > 0.05);
    let (a, b, c) = (lit_by(0), lit_by(1), lit_by(2));
    assert!(a > 300 && b > 300 && c > 300, "each light lights pixels: {a}, {b}, {c}");
    let all_three = count(&r, |s| s.detail.lights.iter().all(|l| l.cos > 0.05));
    assert!(all_three > 100, "pixels lit by all three lights at once: {all_three}");
}

#[test]
fn textured_diffuse_minifies() {
    let r = run("textured_diffuse");
    let stats = &r.rendered.stats;
    assert!(stats.samples.contains_key("trilinear"), "the sphere is sampled trilinearly: {:?}", stats.samples);
    let minified: u64 = stats.lod_histogram.iter().filter(|(k, _)| k.as_str() != "magnified").map(|(_, n)| n).sum();
    assert!(minified > 1000, "the textured sphere minifies its texture: lod_histogram {:?}", stats.lod_histogram);
    let deep = stats.lod_histogram.keys().filter_map(|k| k.parse::<u32>().ok()).max().unwrap_or(0);
    assert!(deep >= 1, "some quads read level 1 or beyond: lod_histogram {:?}", stats.lod_histogram);
    let reference_minified = count(&r, |s| s.detail.lambda.unwrap() > 0.0);
    assert!(reference_minified > 1000, "the reference's LOD minifies too ({reference_minified} pixels)");
}

#[test]
fn procedural_checker() {
    let r = run("procedural");
    assert_no_textures(&r);
    let even = count(&r, |s| s.detail.parity == Some(0.0));
    let odd = count(&r, |s| s.detail.parity == Some(1.0));
    assert!(even > 500 && odd > 500, "both checker colours appear ({even} and {odd} pixels)");
}

#[test]
fn normal_mapping() {
    let r = run("normal_map");
    let stats = &r.rendered.stats;
    assert!(stats.samples.contains_key("trilinear"), "the normal map is sampled: {:?}", stats.samples);
    let tilted = count(&r, |s| s.detail.normal_tilt.unwrap() > 10f64.to_radians());
    let total = r.shaded().count();
    assert!(
        tilted * 4 > total,
        "the normal map tilts the normal by more than 10 degrees on {tilted} of {total} pixels"
    );
    let highlight = count(&r, |s| s.detail.lights[0].spec > 0.5);
    assert!(highlight > 20, "the bumps catch highlights ({highlight} pixels)");
}

#[test]
fn environment_mapping() {
    let r = run("env_map");
    let stats = &r.rendered.stats;
    assert!(stats.samples.contains_key("cube_bilinear"), "the cube map is sampled: {:?}", stats.samples);
    let mut faces = [0usize; 6];
    for (_, s) in r.shaded() {
        if let [f] = s.detail.cube_faces[..] {
            faces[f] += 1;
        }
    }
    let seen = faces.iter().filter(|&&n| n > 50).count();
    assert!(seen >= 5, "the mirror sphere reflects at least five cube faces: pixels per face {faces:?}");
    let ties = count(&r, |s| s.detail.cube_faces.len() > 1);
    assert!(ties < 20, "{ties} pixels near a face edge");
}

/// The ray from `p` towards the light (direction `to_light`) passes the
/// sphere (centre `c`, radius `radius`) at this distance from its centre
/// (infinite if the sphere is behind).
fn ray_miss_distance(p: DVec3, to_light: DVec3, c: DVec3) -> f64 {
    let t = (c - p).dot(to_light);
    if t <= 0.0 {
        return f64::INFINITY;
    }
    (p + to_light * t - c).length()
}

#[test]
fn shadow_mapping() {
    let r = run("shadow");
    let stats = &r.rendered.stats;
    assert!(
        stats.samples.contains_key("compare_bilinear"),
        "the shadow map is sampled with comparison: {:?}",
        stats.samples
    );
    assert!(r.prepared.shadow_maps[0].is_some(), "the depth pass of light 0 was rendered");
    let lit = count(&r, |s| s.detail.lit.unwrap().0 > 1.0 - 1e-9);
    let shadowed = count(&r, |s| s.detail.lit.unwrap().1 < 1e-9);
    assert!(lit > 1000 && shadowed > 100, "the shadow scene has lit ({lit}) and shadowed ({shadowed}) pixels");
    // The shadow falls where the sphere blocks the light: for ground pixels,
    // the ray towards the light hits the sphere exactly when the shadow map
    // says so, away from the outline (the sphere is tessellated and the map
    // has texels of 8/256 world units).
    let sphere = &r.scene.meshes[1];
    let centre = DVec3::new(0.0, 0.2, 0.0);
    let radius = 0.8;
    assert!(sphere.mesh.vertices.iter().all(|v| (d3(v.position) - centre).length() <= radius + 1e-4));
    let to_light = -d3(r.scene.lights[0].direction);
    let (w, _) = (r.prepared.width as usize, r.prepared.height);
    let mut wrong = Vec::new();
    let mut ground = (0, 0);
    for draw in r.prepared.draws.iter().filter(|d| d.mesh == 0) {
        for f in draw.fragments.iter().filter(|f| !f.helper) {
            let p = f.y as usize * w + f.x as usize;
            let Some(s) = &r.reference[p] else { continue };
            let (lo, hi) = s.detail.lit.unwrap();
            let miss = ray_miss_distance(d3(f.world_pos), to_light, centre);
            if miss < radius - 0.1 {
                ground.0 += 1;
                if hi > 1e-9 {
                    wrong.push((f.x, f.y, miss, lo, hi));
                }
            } else if miss > radius + 0.1 {
                ground.1 += 1;
                if lo < 1.0 - 1e-9 {
                    wrong.push((f.x, f.y, miss, lo, hi));
                }
            }
        }
    }
    assert!(
        ground.0 > 100 && ground.1 > 1000,
        "ground pixels in the shadow's core ({}) and well away from it ({})",
        ground.0,
        ground.1
    );
    assert!(
        wrong.is_empty(),
        "{} ground pixels where the shadow map disagrees with the ray towards the light (x, y, miss distance, lit): {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(10)]
    );
}

#[test]
fn branch_diverges_at_the_terminator() {
    let r = run("branchy");
    assert_no_textures(&r);
    let b = &r.rendered.stats.branches;
    assert!(b.divergent > 10, "the terminator splits groups: {} divergent branches", b.divergent);
    assert!(b.uniform > 10, "groups away from the terminator agree: {} uniform branches", b.uniform);
    assert!(r.rendered.stats.simd_efficiency < 1.0);
    let taken = count(&r, |s| s.detail.branch_taken == Some(true));
    let not_taken = count(&r, |s| s.detail.branch_taken == Some(false));
    assert!(taken > 500 && not_taken > 500, "both sides run: x > 0 on {taken} pixels, x <= 0 on {not_taken}");
}

// ---------------------------------------------------------------------------
// Modes and lane counts do not change the image.

fn bits(r: &Rendered) -> Vec<[u32; 4]> {
    r.image.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn cycle_mode_renders_the_same_image() {
    let scene = load("shadow");
    let (_, functional) = render_with(&scene, &options(16, false));
    let (_, cycle) = render_with(&scene, &options(16, true));
    assert!(cycle.cycle.is_some(), "cycle mode reports cycles");
    assert_eq!(functional.covered, cycle.covered);
    assert!(bits(&functional) == bits(&cycle), "cycle mode changes the shadow scene's image");
    assert_eq!(functional.stats.issued, cycle.stats.issued);
    assert_eq!(functional.stats.lane_ops, cycle.stats.lane_ops);
}

#[test]
fn eight_lanes_render_the_same_image() {
    let scene = load("textured_diffuse");
    let (_, sixteen) = render_with(&scene, &options(16, false));
    // W = 8 as asked; 13 leaves a lane of every group empty (3 quads), 64 holds 16 quads.
    for lanes in [8, 13, 64] {
        let (_, other) = render_with(&scene, &options(lanes, false));
        assert_eq!(sixteen.covered, other.covered);
        assert!(bits(&sixteen) == bits(&other), "W = {lanes} and W = 16 give different images of the textured sphere");
        assert_eq!(sixteen.stats.texels, other.stats.texels, "W = {lanes}: the texture unit reads other texels");
    }
}

// ---------------------------------------------------------------------------
// Binding errors.

#[test]
fn a_missing_material_constant_is_named() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("programs/scenes");
    let text = r#"{
      "camera": { "position": [0, 0, 3], "width": 16, "height": 16 },
      "lights": [ { "type": "directional", "direction": [0, 0, -1] } ],
      "materials": [
        { "name": "complete", "program": "../lib_ambient.sasm", "constants": { "ambientColor": [1, 1, 1] } },
        { "name": "forgetful", "program": "../lib_lambert.sasm", "constants": { "ambientColor": [0.2, 0.2, 0.2] } }
      ],
      "meshes": [
        { "shape": "sphere", "material": "complete", "transform": { "translate": [-1, 0, 0] } },
        { "shape": "sphere", "material": "forgetful", "transform": { "translate": [1, 0, 0] } }
      ]
    }"#;
    let scene = scene::parse_scene("forgetful.scene.json", text, &dir).expect("the scene itself is valid");
    let err = match render::prepare(&scene, &options(16, false)) {
        Ok(_) => panic!("a material without 'diffuseColor' for lib_lambert.sasm was accepted"),
        Err(e) => e,
    };
    assert!(err.contains("diffuseColor"), "the message names the constant: {err}");
    assert!(err.contains("cb0[3]"), "the message names the binding's register: {err}");
    assert!(err.contains("lib_lambert.sasm"), "the message names the program: {err}");
    assert!(
        err.contains("materials[1]") || err.contains("forgetful"),
        "the message names the material (by its path or name): {err}"
    );
}
