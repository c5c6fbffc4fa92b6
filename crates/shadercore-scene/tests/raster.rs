//! The rasterizer against analytic values: near-plane clipping,
//! perspective-correct and affine interpolation, the top-left fill rule, the
//! early depth test, quads and helper lanes, exact statistics, and
//! degenerate input.

use glam::{DVec3, DVec4, Mat4, Vec2, Vec3};
use proptest::prelude::*;
use shadercore_scene::mesh::{self, Mesh, Vertex};
use shadercore_scene::raster::{
    coverage_counts, depth_prepass, rasterize, Camera, DepthBuffer, Fragment, RasterOptions, RasterStats, NO_OWNER,
};
use std::collections::BTreeSet;

const PERSPECTIVE: RasterOptions = RasterOptions { affine: false, cull_back_faces: false };
const AFFINE: RasterOptions = RasterOptions { affine: true, cull_back_faces: false };
const CULL: RasterOptions = RasterOptions { affine: false, cull_back_faces: true };

struct Frame {
    depth: DepthBuffer,
    fragments: Vec<Vec<Fragment>>,
    stats: Vec<RasterStats>,
}

fn render(draws: &[&Mesh], camera: &Camera, options: &RasterOptions) -> Frame {
    let depth = depth_prepass(draws, camera, options);
    let mut fragments = Vec::new();
    let mut stats = Vec::new();
    for (d, m) in draws.iter().enumerate() {
        let mut s = RasterStats::default();
        fragments.push(rasterize(m, d as u32, camera, &depth, options, &mut s));
        stats.push(s);
    }
    Frame { depth, fragments, stats }
}

fn visible(fragments: &[Fragment]) -> impl Iterator<Item = &Fragment> {
    fragments.iter().filter(|f| !f.helper)
}

/// An orthographic camera whose world (x, y) is screen (x, H - y): screen
/// position (sx, sy) is world `at(sx, sy, z)`; world z in (-10, 0) maps
/// to depth -z/10. Not mirrored: counter-clockwise seen from +z is front.
fn pixel_camera(width: u32, height: u32) -> Camera {
    Camera::new(Mat4::orthographic_rh(0.0, width as f32, 0.0, height as f32, 0.0, 10.0), width, height)
}

fn at(camera: &Camera, sx: f32, sy: f32, z: f32) -> Vec3 {
    Vec3::new(sx, camera.height as f32 - sy, z)
}

fn vertex(p: Vec3, uv: Vec2) -> Vertex {
    Vertex::new(p, Vec3::Z, uv, Vec3::X)
}

/// A triangle mesh from positions (uv = screen-ish coordinates for checks).
fn triangle(p: [Vec3; 3]) -> Mesh {
    Mesh { vertices: p.iter().map(|&p| vertex(p, Vec2::new(p.x, p.y))).collect(), indices: vec![0, 1, 2] }
}

/// A plane facing +z (rotated from mesh::plane's xz plane), centred at `centre`.
fn facing_plane(size: f32, subdivisions: u32, centre: Vec3) -> Mesh {
    mesh::plane(size, size, subdivisions)
        .transformed(Mat4::from_translation(centre) * Mat4::from_rotation_x(std::f32::consts::FRAC_PI_2))
}

/// The ray through screen point (x, y): the points on the near (t = 0) and
/// far (t = 1) planes, in f64 from the inverse of the camera matrix.
fn pixel_ray(camera: &Camera, x: f64, y: f64) -> (DVec3, DVec3) {
    let inv = camera.view_proj.as_dmat4().inverse();
    let nx = 2.0 * x / f64::from(camera.width) - 1.0;
    let ny = 1.0 - 2.0 * y / f64::from(camera.height);
    let a = inv * DVec4::new(nx, ny, 0.0, 1.0);
    let b = inv * DVec4::new(nx, ny, 1.0, 1.0);
    let (a, b) = (a.truncate() / a.w, b.truncate() / b.w);
    (a, b - a)
}

/// Where the ray through (x, y) meets the plane y = `height` between the near
/// and far planes.
fn hit_y_plane(camera: &Camera, x: f64, y: f64, height: f64) -> Option<DVec3> {
    let (o, d) = pixel_ray(camera, x, y);
    let t = (height - o.y) / d.y;
    (d.y != 0.0 && (0.0..=1.0).contains(&t)).then(|| o + t * d)
}

fn analytic_depth(camera: &Camera, p: DVec3) -> f64 {
    let c = camera.view_proj.as_dmat4() * p.extend(1.0);
    c.z / c.w
}

fn assert_finite(f: &Fragment) {
    assert!(
        f.depth.is_finite()
            && f.world_pos.is_finite()
            && f.normal.is_finite()
            && f.uv.is_finite()
            && f.tangent.is_finite(),
        "non-finite fragment {f:?}"
    );
}

/// Quads are 4 consecutive lanes TL, TR, BL, BR of an even-aligned 2×2
/// block, emitted triangle by triangle in tile order; the lanes outside the
/// image are helpers; the stats add up.
fn check_structure(fragments: &[Fragment], camera: &Camera, stats: &RasterStats) {
    assert_eq!(fragments.len() % 4, 0);
    assert_eq!(fragments.len() as u64, 4 * stats.quads);
    assert_eq!(visible(fragments).count() as u64, stats.fragments);
    assert_eq!(fragments.iter().filter(|f| f.helper).count() as u64, stats.helper_lanes);
    assert_eq!(stats.pixels_covered, stats.fragments + stats.depth_rejected);
    let mut last: Option<(u32, (u32, u32, u32, u32))> = None;
    for q in fragments.chunks(4) {
        let (x, y) = (q[0].x, q[0].y);
        assert!(x % 2 == 0 && y % 2 == 0, "quad at ({x}, {y}) not aligned");
        let expect = [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)];
        for (f, &(ex, ey)) in q.iter().zip(&expect) {
            assert_eq!((f.x, f.y), (ex, ey));
            assert_eq!((f.draw, f.triangle), (q[0].draw, q[0].triangle));
            if f.x >= camera.width || f.y >= camera.height {
                assert!(f.helper, "a lane outside the image must be a helper");
            }
            assert_finite(f);
        }
        assert!(q.iter().any(|f| !f.helper), "a quad without a visible pixel must be dropped");
        let key = (q[0].triangle, (y / 8, x / 8, y, x));
        if let Some(prev) = last {
            assert!(key > prev, "quad order: {key:?} after {prev:?}");
        }
        last = Some(key);
    }
}

// ---------------------------------------------------------------------------

#[test]
fn ground_plane_through_the_near_plane_is_perspective_correct() {
    // A 200 × 200 ground plane of two triangles; the camera stands 1 above
    // its centre, so part of every triangle is behind the camera.
    let ground = mesh::plane(200.0, 200.0, 1);
    let camera = Camera::look_at(
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.5, -4.0),
        Vec3::Y,
        60f32.to_radians(),
        0.1,
        500.0,
        64,
        48,
    );
    let frame = render(&[&ground], &camera, &PERSPECTIVE);
    let stats = frame.stats[0];
    assert_eq!((stats.triangles, stats.clipped, stats.outside, stats.culled), (2, 2, 0, 0));
    check_structure(&frame.fragments[0], &camera, &stats);

    let inside = |p: Option<DVec3>| p.is_some_and(|p| p.x.abs() < 100.0 && p.z.abs() < 100.0);
    let mut covered = vec![false; 64 * 48];
    let (mut max_uv, mut checked) = (0.0f64, 0);
    for f in visible(&frame.fragments[0]) {
        covered[(f.y * 64 + f.x) as usize] = true;
        let (cx, cy) = (f64::from(f.x) + 0.5, f64::from(f.y) + 0.5);
        let Some(p) = hit_y_plane(&camera, cx, cy, 0.0) else { continue };
        let uv = DVec3::new((p.x + 100.0) / 200.0, (p.z + 100.0) / 200.0, 0.0);
        max_uv = max_uv.max((f64::from(f.uv.x) - uv.x).abs()).max((f64::from(f.uv.y) - uv.y).abs());
        let wp = f.world_pos.as_dvec3();
        assert!((wp - p).length() < 1e-4 * (1.0 + p.length()), "pixel ({}, {}): world {wp} vs {p}", f.x, f.y);
        assert!((f64::from(f.depth) - analytic_depth(&camera, p)).abs() < 1e-5);
        assert_eq!(f.normal, Vec3::Y);
        let s = camera.project(f.world_pos).unwrap();
        assert!((s.x - (f.x as f32 + 0.5)).abs() < 1e-2 && (s.y - (f.y as f32 + 0.5)).abs() < 1e-2, "project: {s}");
        checked += 1;
    }
    assert!(max_uv < 1e-4, "perspective-correct uv off by {max_uv}");
    assert!(checked > 64 * 20, "the visible part of the ground is drawn ({checked} fragments)");
    // Coverage: every pixel centre whose ray clearly hits the ground (also
    // ±0.01 pixel around it) is drawn, every one that clearly misses is not.
    let (mut hits, mut misses) = (0, 0);
    for y in 0..48 {
        for x in 0..64 {
            let probes: Vec<bool> = [(-0.01, -0.01), (0.01, -0.01), (-0.01, 0.01), (0.01, 0.01)]
                .iter()
                .map(|&(dx, dy)| inside(hit_y_plane(&camera, f64::from(x) + 0.5 + dx, f64::from(y) + 0.5 + dy, 0.0)))
                .collect();
            let c = covered[(y * 64 + x) as usize];
            if probes.iter().all(|&p| p) {
                assert!(c, "pixel ({x}, {y}) sees the ground but is not drawn");
                hits += 1;
            } else if probes.iter().all(|&p| !p) {
                assert!(!c, "pixel ({x}, {y}) sees the sky but is drawn");
                misses += 1;
            }
        }
    }
    assert!(hits > 1000 && misses > 300, "{hits} ground pixels, {misses} sky pixels");
}

/// A 2 × 20 plane at y = -1 from z = -1 to -21, two triangles, seen from
/// the origin: the lecture's "Plane / Affine / Correct" slide.
fn receding_plane() -> (Mesh, Camera) {
    let m = mesh::plane(2.0, 20.0, 1).transformed(Mat4::from_translation(Vec3::new(0.0, -1.0, -11.0)));
    let camera = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 90f32.to_radians(), 0.1, 100.0, 64, 64);
    (m, camera)
}

fn uv_error(camera: &Camera, f: &Fragment) -> Option<f64> {
    let p = hit_y_plane(camera, f64::from(f.x) + 0.5, f64::from(f.y) + 0.5, -1.0)?;
    let (u, v) = ((p.x + 1.0) / 2.0, (p.z + 21.0) / 20.0);
    Some((f64::from(f.uv.x) - u).abs().max((f64::from(f.uv.y) - v).abs()))
}

#[test]
fn affine_interpolation_is_visibly_wrong_on_a_receding_plane() {
    let (m, camera) = receding_plane();
    let correct = render(&[&m], &camera, &PERSPECTIVE);
    let affine = render(&[&m], &camera, &AFFINE);
    let max = |frame: &Frame| visible(&frame.fragments[0]).filter_map(|f| uv_error(&camera, f)).fold(0.0, f64::max);
    let (e_correct, e_affine) = (max(&correct), max(&affine));
    assert!(e_correct < 1e-4, "perspective-correct uv error {e_correct}");
    assert!(e_affine > 0.05, "affine uv error only {e_affine}");
    // Same coverage and depth: only the varyings differ.
    assert_eq!(correct.depth, affine.depth);
    assert_eq!(correct.stats, affine.stats);
    assert!(correct.stats[0].fragments > 500);
    // Affine still gets the vertices right: uv in [0, 1] and exact where b = 1.
    for f in visible(&affine.fragments[0]) {
        assert!(f.uv.cmpge(Vec2::splat(-1e-3)).all() && f.uv.cmple(Vec2::splat(1.0 + 1e-3)).all());
    }
}

#[test]
fn helper_lanes_extrapolate_the_plane() {
    let (m, camera) = receding_plane();
    let frame = render(&[&m], &camera, &PERSPECTIVE);
    check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
    let mut helpers = 0;
    for f in frame.fragments[0].iter().filter(|f| f.helper) {
        // The ray of a helper lane may miss the plane's rectangle but still
        // hits its (infinite) plane; compare where not too far beyond.
        let Some(p) = hit_y_plane(&camera, f64::from(f.x) + 0.5, f64::from(f.y) + 0.5, -1.0) else { continue };
        if p.z < -35.0 {
            continue;
        }
        let e = uv_error(&camera, f).unwrap();
        assert!(e < 1e-4, "helper ({}, {}) uv {} off by {e}", f.x, f.y, f.uv);
        helpers += 1;
    }
    assert!(helpers > 20, "{helpers} helper lanes checked");
}

/// A subdivided square with its interior vertices moved pseudo-randomly.
fn jittered_square(size: f32, n: u32, jitter: f32, seed: u64, centre: Vec3) -> Mesh {
    let mut m = mesh::plane(size, size, n);
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) as f32 * 2.0 - 1.0
    };
    let cell = size / n as f32;
    for j in 1..n {
        for i in 1..n {
            let v = &mut m.vertices[(j * (n + 1) + i) as usize];
            v.position.x += jitter * cell * next();
            v.position.z += jitter * cell * next();
        }
    }
    for t in 0..m.triangle_count() {
        let [a, b, c] = m.triangle(t).unwrap().map(|v| v.position);
        assert!((b - a).cross(c - a).y > 0.0, "jitter flipped triangle {t}");
    }
    m.transformed(Mat4::from_translation(centre) * Mat4::from_rotation_x(std::f32::consts::FRAC_PI_2))
}

#[test]
fn fill_rule_covers_a_tiled_square_exactly_once() {
    let camera = pixel_camera(64, 64);
    // Square [8, 56]² on screen (its border between pixel centres), 512 triangles.
    for seed in 0..4 {
        let m = jittered_square(48.0, 16, 0.2, seed, Vec3::new(32.0, 32.0, -5.0));
        let counts = coverage_counts(&[&m], &camera, &PERSPECTIVE);
        for y in 0..64u32 {
            for x in 0..64u32 {
                let inside = (8..56).contains(&x) && (8..56).contains(&y);
                assert_eq!(counts[(y * 64 + x) as usize], u32::from(inside), "seed {seed}: pixel ({x}, {y})");
            }
        }
        let frame = render(&[&m], &camera, &PERSPECTIVE);
        let s = frame.stats[0];
        assert_eq!((s.pixels_covered, s.fragments, s.depth_rejected), (48 * 48, 48 * 48, 0));
        check_structure(&frame.fragments[0], &camera, &s);
    }
}

#[test]
fn fill_rule_with_edges_through_pixel_centres() {
    // Grid vertices exactly on pixel centres: every horizontal, vertical and
    // diagonal edge passes through pixel centres. Front and back side.
    let camera = pixel_camera(64, 64);
    let front = facing_plane(48.0, 16, Vec3::new(32.5, 31.5, -5.0));
    let back = front
        .transformed(Mat4::from_translation(Vec3::new(64.0, 0.0, 0.0)) * Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
    let back =
        Mesh { vertices: back.vertices, indices: back.indices.chunks(3).flat_map(|t| [t[0], t[2], t[1]]).collect() };
    for (name, m) in [("front", &front), ("back", &back)] {
        let counts = coverage_counts(&[m], &camera, &PERSPECTIVE);
        let mut covered = 0;
        for y in 0..64u32 {
            for x in 0..64u32 {
                let c = counts[(y * 64 + x) as usize];
                assert!(c <= 1, "{name}: pixel ({x}, {y}) covered {c} times");
                covered += c;
            }
        }
        // The square's own border passes through pixel centres too: the
        // top-left rule keeps its left column and top row, not the others.
        assert_eq!(covered, 48 * 48, "{name}");
    }
    // Screen x and y of the front square's border: 8.5 and 56.5.
    let counts = coverage_counts(&[&front], &camera, &PERSPECTIVE);
    for y in 0..64u32 {
        for x in 0..64u32 {
            let inside = (8..56).contains(&x) && (8..56).contains(&y);
            assert_eq!(counts[(y * 64 + x) as usize], u32::from(inside), "pixel ({x}, {y})");
        }
    }
    // With culling the mirrored copy is all back faces.
    let frame = render(&[&back], &camera, &CULL);
    assert_eq!(frame.stats[0].culled, 512);
    assert!(frame.fragments[0].is_empty());
}

/// Pixel centres strictly inside the projection of the square plane, or
/// clearly outside it (≥ 0.01 px away); `None` on the border.
fn square_side(camera: &Camera, plane_y: f64, half: f64, x: f64, y: f64) -> Option<bool> {
    let probes: Vec<bool> = [(-0.01, -0.01), (0.01, -0.01), (-0.01, 0.01), (0.01, 0.01)]
        .iter()
        .map(|&(dx, dy)| {
            hit_y_plane(camera, x + dx, y + dy, plane_y).is_some_and(|p| p.x.abs() < half && p.z.abs() < half)
        })
        .collect();
    if probes.iter().all(|&p| p) {
        Some(true)
    } else if probes.iter().all(|&p| !p) {
        Some(false)
    } else {
        None
    }
}

fn check_perspective_tiling(seed: u64, yaw: f32, pitch: f32) {
    let m = jittered_square(4.0, 12, 0.2, seed, Vec3::ZERO)
        .transformed(Mat4::from_rotation_x(-std::f32::consts::FRAC_PI_2)); // back into the xz plane
    let eye = Vec3::new(3.0 * yaw.sin(), 1.0 + 2.0 * pitch, 3.0 * yaw.cos());
    let camera = Camera::look_at(eye, Vec3::ZERO, Vec3::Y, 70f32.to_radians(), 0.05, 50.0, 48, 40);
    let counts = coverage_counts(&[&m], &camera, &PERSPECTIVE);
    let mut inside = 0;
    for y in 0..40u32 {
        for x in 0..48u32 {
            let c = counts[(y * 48 + x) as usize];
            assert!(c <= 1, "pixel ({x}, {y}) covered {c} times");
            match square_side(&camera, 0.0, 2.0, f64::from(x) + 0.5, f64::from(y) + 0.5) {
                Some(true) => {
                    assert_eq!(c, 1, "pixel ({x}, {y}) inside the square not covered");
                    inside += 1;
                }
                Some(false) => assert_eq!(c, 0, "pixel ({x}, {y}) outside the square covered"),
                None => {}
            }
        }
    }
    assert!(inside > 100);
}

#[test]
fn fill_rule_under_perspective() {
    for (seed, yaw, pitch) in [(1, 0.3, 0.2), (2, 2.0, 0.7), (3, -1.1, 0.05)] {
        check_perspective_tiling(seed, yaw, pitch);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn fill_rule_under_random_views(seed in 0u64..1000, yaw in -3.1f32..3.1, pitch in 0.0f32..1.0) {
        check_perspective_tiling(seed, yaw, pitch);
    }
}

fn two_squares() -> (Mesh, Mesh, Camera) {
    let camera = pixel_camera(64, 64);
    // A: screen [8, 40)², depth 0.5; B: screen [24, 56)², depth 0.3 (nearer).
    let a = facing_plane(32.0, 1, at(&camera, 24.0, 24.0, -5.0));
    let b = facing_plane(32.0, 1, at(&camera, 40.0, 40.0, -3.0));
    (a, b, camera)
}

#[test]
fn early_depth_test_shades_only_the_nearest() {
    let (a, b, camera) = two_squares();
    for order in [[&a, &b], [&b, &a]] {
        let frame = render(&order, &camera, &PERSPECTIVE);
        let (ia, ib) = if std::ptr::eq(order[0], &a) { (0, 1) } else { (1, 0) };
        let (sa, sb) = (frame.stats[ia], frame.stats[ib]);
        assert_eq!((sa.pixels_covered, sa.depth_rejected, sa.fragments), (1024, 256, 768));
        assert_eq!((sb.pixels_covered, sb.depth_rejected, sb.fragments), (1024, 0, 1024));
        for (d, fragments) in frame.fragments.iter().enumerate() {
            check_structure(fragments, &camera, &frame.stats[d]);
        }
        for f in visible(&frame.fragments[ia]) {
            let overlap = (24..40).contains(&f.x) && (24..40).contains(&f.y);
            assert!(!overlap, "hidden fragment ({}, {}) of A was shaded", f.x, f.y);
            assert!((f.depth - 0.5).abs() < 1e-6);
        }
        for y in 24..40 {
            for x in 24..40 {
                assert_eq!(frame.depth.owner_at(x, y).map(|o| o.0), Some(ib as u32));
                assert!((frame.depth.depth_at(x, y).unwrap() - 0.3).abs() < 1e-6);
            }
        }
        let drawn: usize = frame.fragments.iter().map(|f| visible(f).count()).sum();
        assert_eq!(drawn, 1024 + 768, "each covered pixel is shaded once");
    }
}

#[test]
fn equal_depth_keeps_the_earlier_draw() {
    let (a, _, camera) = two_squares();
    let frame = render(&[&a, &a], &camera, &PERSPECTIVE);
    assert_eq!(frame.stats[0].fragments, 1024);
    assert_eq!((frame.stats[1].fragments, frame.stats[1].depth_rejected, frame.stats[1].quads), (0, 1024, 0));
    assert!(frame.fragments[1].is_empty());
}

#[test]
fn exact_stats_of_one_triangle() {
    // Odd image width so the right-hand quads stick out of the image.
    let camera = pixel_camera(15, 12);
    let screen = [(1.3f64, 0.7f64), (3.1, 11.4), (18.6, 5.2)];
    let m = triangle(screen.map(|(x, y)| at(&camera, x as f32, y as f32, -2.0)));
    // Brute force: which pixel centres are inside (none lies on an edge).
    let edge = |(ax, ay): (f64, f64), (bx, by): (f64, f64), (px, py): (f64, f64)| {
        ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / (bx - ax).hypot(by - ay)
    };
    let mut covered = BTreeSet::new();
    for y in 0..12u32 {
        for x in 0..15u32 {
            let p = (f64::from(x) + 0.5, f64::from(y) + 0.5);
            let e = [edge(screen[0], screen[1], p), edge(screen[1], screen[2], p), edge(screen[2], screen[0], p)];
            assert!(e.iter().all(|e| e.abs() > 1e-3), "test triangle has a centre on an edge");
            if e.iter().all(|&e| e > 0.0) || e.iter().all(|&e| e < 0.0) {
                covered.insert((x, y));
            }
        }
    }
    let quads: BTreeSet<(u32, u32)> = covered.iter().map(|&(x, y)| (x / 2, y / 2)).collect();
    for options in [PERSPECTIVE, AFFINE] {
        let frame = render(&[&m], &camera, &options);
        let expect = RasterStats {
            triangles: 1,
            pixels_covered: covered.len() as u64,
            fragments: covered.len() as u64,
            quads: quads.len() as u64,
            helper_lanes: 4 * quads.len() as u64 - covered.len() as u64,
            ..RasterStats::default()
        };
        assert_eq!(frame.stats[0], expect);
        check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
        let drawn: BTreeSet<(u32, u32)> = visible(&frame.fragments[0]).map(|f| (f.x, f.y)).collect();
        assert_eq!(drawn, covered);
        assert!(frame.fragments[0].iter().any(|f| f.x == 15), "quads stick out of the odd-width image");
        for f in &frame.fragments[0] {
            // uv was set to the world xy, so it extrapolates exactly (orthographic).
            assert!((f.uv - f.world_pos.truncate()).length() < 1e-3);
            assert!((f.world_pos.x - (f.x as f32 + 0.5)).abs() < 1e-3);
            assert!((f.world_pos.y - (12.0 - f.y as f32 - 0.5)).abs() < 1e-3);
            assert!((f.depth - 0.2).abs() < 1e-6);
        }
    }
}

#[test]
fn tile_order_of_a_big_triangle() {
    let camera = pixel_camera(40, 24);
    let m = triangle([at(&camera, -50.0, 30.0, -1.0), at(&camera, 120.0, 30.0, -1.0), at(&camera, 20.0, -80.0, -1.0)]);
    let frame = render(&[&m], &camera, &PERSPECTIVE);
    check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
    assert_eq!(frame.stats[0].fragments, 40 * 24);
    assert_eq!(frame.stats[0].helper_lanes, 0);
    // The first 16 quads are the first 8×8 tile, row by row.
    let first: Vec<(u32, u32)> = frame.fragments[0].chunks(4).take(17).map(|q| (q[0].x, q[0].y)).collect();
    let mut expect: Vec<(u32, u32)> = (0..4).flat_map(|qy| (0..4).map(move |qx| (2 * qx, 2 * qy))).collect();
    expect.push((8, 0));
    assert_eq!(first, expect);
}

#[test]
fn triangle_by_triangle() {
    let camera = pixel_camera(32, 32);
    let m = facing_plane(24.0, 3, at(&camera, 16.0, 16.0, -1.0));
    let frame = render(&[&m], &camera, &PERSPECTIVE);
    check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
    let triangles: Vec<u32> = frame.fragments[0].chunks(4).map(|q| q[0].triangle).collect();
    assert!(triangles.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(triangles.iter().collect::<BTreeSet<_>>().len(), 18);
    // Quads straddling a diagonal appear once per triangle, with helpers.
    assert!(frame.stats[0].helper_lanes > 0);
    assert_eq!(frame.stats[0].fragments, 24 * 24);
}

#[test]
fn culling_counts_back_faces() {
    let cube = mesh::cube(1.0);
    let camera = Camera::look_at(Vec3::new(2.5, 1.7, 3.1), Vec3::ZERO, Vec3::Y, 50f32.to_radians(), 0.1, 20.0, 48, 48);
    let culled = render(&[&cube], &camera, &CULL);
    let all = render(&[&cube], &camera, &PERSPECTIVE);
    assert_eq!((culled.stats[0].triangles, culled.stats[0].culled), (12, 6));
    assert_eq!((all.stats[0].triangles, all.stats[0].culled), (12, 0));
    // The back faces are hidden anyway: the same pixels are shaded.
    assert_eq!(culled.stats[0].fragments, all.stats[0].fragments);
    assert!(all.stats[0].depth_rejected > 0 && culled.stats[0].depth_rejected == 0);
    let shaded = |f: &Frame| visible(&f.fragments[0]).map(|f| (f.x, f.y, f.triangle)).collect::<Vec<_>>();
    assert_eq!(shaded(&culled), shaded(&all));
    // Every shaded normal faces the camera.
    for f in visible(&all.fragments[0]) {
        assert!(f.normal.dot(Vec3::new(2.5, 1.7, 3.1) - f.world_pos) > 0.0);
    }
}

#[test]
fn triangles_outside_the_view_are_discarded() {
    let camera = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 90f32.to_radians(), 0.1, 10.0, 32, 32);
    let outside = [
        [Vec3::new(-1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 2.0)], // behind
        [Vec3::new(-9.0, 0.0, -2.0), Vec3::new(-8.0, 0.0, -2.0), Vec3::new(-8.0, 1.0, -2.0)], // left
        [Vec3::new(-1.0, 0.0, -20.0), Vec3::new(1.0, 0.0, -20.0), Vec3::new(0.0, 1.0, -20.0)], // beyond far
        [Vec3::new(-1.0, 5.0, -2.0), Vec3::new(1.0, 5.0, -2.0), Vec3::new(0.0, 6.0, -2.0)], // above
    ];
    for p in outside {
        let frame = render(&[&triangle(p)], &camera, &PERSPECTIVE);
        let expect = RasterStats { triangles: 1, outside: 1, ..RasterStats::default() };
        assert_eq!(frame.stats[0], expect, "{p:?}");
    }
    // Crossing the far plane: only the part in front of it is covered.
    let far = triangle([Vec3::new(-1.0, -1.0, -5.0), Vec3::new(1.0, -1.0, -5.0), Vec3::new(0.0, -1.0, -30.0)]);
    let frame = render(&[&far], &camera, &PERSPECTIVE);
    assert_eq!((frame.stats[0].outside, frame.stats[0].clipped), (0, 0));
    for f in visible(&frame.fragments[0]) {
        assert!(f.depth <= 1.0 && f.world_pos.z >= -10.0 - 1e-3, "{f:?}");
    }
    assert!(frame.stats[0].fragments > 0);
}

#[test]
fn edge_on_triangles_do_not_produce_nan() {
    let camera = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 90f32.to_radians(), 0.1, 100.0, 32, 32);
    // Exactly edge-on: the plane x = 0 contains the eye.
    let edge_on = triangle([Vec3::new(0.0, -1.0, -2.0), Vec3::new(0.0, 1.0, -2.0), Vec3::new(0.0, 0.0, -5.0)]);
    let frame = render(&[&edge_on], &camera, &PERSPECTIVE);
    assert_eq!(frame.stats[0].culled, 1);
    assert!(frame.fragments[0].is_empty());
    // Nearly edge-on slivers, both options.
    for (k, eps) in [1e-3f32, 1e-5, 1e-7, 3e-2].into_iter().enumerate() {
        let sliver = triangle([
            Vec3::new(0.0, -1.0, -2.0),
            Vec3::new(eps, 1.0, -2.0),
            Vec3::new(0.5 * eps + 0.01 * k as f32, 0.3, -60.0),
        ]);
        for options in [PERSPECTIVE, AFFINE, CULL] {
            let frame = render(&[&sliver], &camera, &options);
            check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
        }
    }
}

#[test]
fn vertices_near_the_eye_do_not_explode() {
    // Near plane at 1e-6: w → 0+ at the near plane.
    let camera = Camera::new(Mat4::perspective_rh(90f32.to_radians(), 1.0, 1e-6, 100.0), 32, 32);
    let tris = [
        [Vec3::new(-1.0, -1.0, -2.0), Vec3::new(1.0, -1.0, -2.0), Vec3::new(0.0, 0.5, -1.000001e-6)],
        [Vec3::new(-1.0, -1.0, -2.0), Vec3::new(1.0, -1.0, -2.0), Vec3::new(0.3, 0.2, -1e-6)],
        [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 1.0, -1.0)],
        [Vec3::new(0.0, 0.0, 1e-7), Vec3::new(1.0, -1.0, -1.0), Vec3::new(-1.0, 1.0, -1.0)],
        [Vec3::new(1e-6, 2e-6, -1.5e-6), Vec3::new(-3.0, -1.0, -1.0), Vec3::new(2.0, -2.0, -3.0)],
        [Vec3::new(-1e3, -1.0, 1e3), Vec3::new(1e3, -1.0, 1e3), Vec3::new(0.0, -1.0, -1e3)],
    ];
    for p in tris {
        for options in [PERSPECTIVE, AFFINE, CULL] {
            let m = triangle(p);
            let frame = render(&[&m], &camera, &options);
            check_structure(&frame.fragments[0], &camera, &frame.stats[0]);
            for f in visible(&frame.fragments[0]) {
                assert!((0.0..=1.0).contains(&f.depth));
            }
        }
    }
    // A projection whose w can approach 0 while z stays ≥ 0 (depth 0.5 everywhere).
    let mut m = Mat4::IDENTITY;
    m.z_axis = glam::Vec4::new(0.0, 0.0, -0.5, -1.0);
    m.w_axis = glam::Vec4::ZERO;
    let odd = Camera::new(m, 16, 16);
    let p = [Vec3::new(1.0, 0.5, -1e-20), Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, -1.0, -2.0)];
    let frame = render(&[&triangle(p)], &odd, &PERSPECTIVE);
    check_structure(&frame.fragments[0], &odd, &frame.stats[0]);
}

#[test]
fn bad_input_is_counted_not_fatal() {
    let camera = pixel_camera(16, 16);
    let mut m = facing_plane(8.0, 1, at(&camera, 8.0, 8.0, -1.0));
    m.indices.extend_from_slice(&[0, 1, 99]); // out of range
    m.vertices.push(vertex(Vec3::new(f32::NAN, 0.0, -1.0), Vec2::ZERO));
    let nan = (m.vertices.len() - 1) as u32;
    m.indices.extend_from_slice(&[0, 1, nan]);
    m.indices.push(2); // dangling
    let frame = render(&[&m], &camera, &PERSPECTIVE);
    assert_eq!((frame.stats[0].triangles, frame.stats[0].outside), (4, 2));
    assert_eq!(frame.stats[0].fragments, 64);
    // An oversized camera, a non-finite matrix, a mismatched depth buffer: nothing.
    let huge = Camera::new(Mat4::IDENTITY, 100_000, 4);
    assert!(huge.validate().is_err());
    assert_eq!(depth_prepass(&[&m], &huge, &PERSPECTIVE).depth.len(), 0);
    let mut stats = RasterStats::default();
    assert!(rasterize(&m, 0, &huge, &DepthBuffer::new(0, 0), &PERSPECTIVE, &mut stats).is_empty());
    let nan_camera = Camera::new(Mat4::from_scale(Vec3::splat(f32::NAN)), 8, 8);
    assert!(nan_camera.validate().is_err());
    assert_eq!(depth_prepass(&[&m], &nan_camera, &PERSPECTIVE), DepthBuffer::new(0, 0));
    assert!(rasterize(&m, 0, &camera, &DepthBuffer::new(8, 8), &PERSPECTIVE, &mut stats).is_empty());
    assert_eq!(stats, RasterStats::default());
    let empty = Camera::new(camera.view_proj, 0, 0);
    let frame = render(&[&m], &empty, &PERSPECTIVE);
    assert!(frame.fragments[0].is_empty());
}

#[test]
fn rendering_is_deterministic() {
    let sphere = mesh::uv_sphere(1.0, 24, 12).unwrap();
    let torus = mesh::torus(1.2, 0.3, 32, 12).unwrap().transformed(Mat4::from_rotation_x(0.6));
    let camera = Camera::look_at(Vec3::new(0.5, 1.0, 3.5), Vec3::ZERO, Vec3::Y, 60f32.to_radians(), 0.1, 20.0, 40, 30);
    let a = render(&[&sphere, &torus], &camera, &CULL);
    let b = render(&[&sphere, &torus], &camera, &CULL);
    assert_eq!(a.fragments, b.fragments);
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.depth, b.depth);
    check_owners(&a, &camera);
}

/// The visible fragments of all draws are exactly the depth buffer's owners.
fn check_owners(frame: &Frame, camera: &Camera) {
    let mut seen = BTreeSet::new();
    for (d, fragments) in frame.fragments.iter().enumerate() {
        check_structure(fragments, camera, &frame.stats[d]);
        for f in visible(fragments) {
            assert!(seen.insert((f.x, f.y)), "pixel ({}, {}) shaded twice", f.x, f.y);
            assert_eq!(frame.depth.owner_at(f.x, f.y), Some((f.draw, f.triangle)));
            assert_eq!(frame.depth.depth_at(f.x, f.y), Some(f.depth));
            assert_eq!(f.draw, d as u32);
        }
    }
    let owned = frame.depth.owner.iter().filter(|&&o| o != NO_OWNER).count();
    assert_eq!(seen.len(), owned);
}

fn random_mesh(points: &[(f32, f32, f32)]) -> Mesh {
    let vertices = points
        .iter()
        .enumerate()
        .map(|(k, &(x, y, z))| {
            Vertex::new(Vec3::new(x, y, z), Vec3::new(0.0, 1.0, k as f32), Vec2::new(x, z), Vec3::new(1.0, 0.0, -y))
        })
        .collect();
    Mesh { vertices, indices: (0..points.len() as u32 / 3 * 3).collect() }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    #[test]
    fn random_triangles_keep_the_invariants(
        a in prop::collection::vec((-3.0f32..3.0, -3.0f32..3.0, -4.0f32..2.0), 3..12),
        b in prop::collection::vec((-3.0f32..3.0, -3.0f32..3.0, -4.0f32..2.0), 3..12),
        affine in any::<bool>(),
        cull in any::<bool>(),
        near in prop::sample::select(vec![1e-6f32, 0.01, 0.5]),
    ) {
        let camera = Camera::new(Mat4::perspective_rh(1.2, 1.25, near, 8.0), 25, 20);
        let options = RasterOptions { affine, cull_back_faces: cull };
        let (ma, mb) = (random_mesh(&a), random_mesh(&b));
        let frame = render(&[&ma, &mb], &camera, &options);
        check_owners(&frame, &camera);
        for (d, m) in [&ma, &mb].iter().enumerate() {
            let s = frame.stats[d];
            prop_assert_eq!(s.triangles, m.triangle_count() as u64);
            prop_assert!(s.culled + s.outside <= s.triangles);
            prop_assert!(s.clipped <= s.triangles);
        }
        // Overdraw: the covered samples of all draws, per pixel.
        let counts = coverage_counts(&[&ma, &mb], &camera, &options);
        let covered: u64 = counts.iter().map(|&c| u64::from(c)).sum();
        prop_assert_eq!(covered, frame.stats[0].pixels_covered + frame.stats[1].pixels_covered);
    }
}
