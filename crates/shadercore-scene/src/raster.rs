//! The rasterizer.
//!
//! Conventions: pixel (x, y) has its centre at (x + 0.5, y + 0.5), y points
//! down. Clip space is glam's right-handed one with depth in [0, 1]
//! ([`Mat4::perspective_rh`], [`Mat4::orthographic_rh`]): a point is inside
//! the view volume when `-w ≤ x, y ≤ w` and `0 ≤ z ≤ w`; screen
//! `x = (ndc.x + 1)/2 · W`, `y = (1 - ndc.y)/2 · H`.
//!
//! Per triangle:
//!
//! 1. The vertices are transformed by `view_proj` (glam, f32) and then
//!    handled in f64.
//! 2. A triangle with all three vertices outside one plane of the view
//!    volume (or with a non-finite or out-of-range vertex) is discarded
//!    ([`RasterStats::outside`]).
//! 3. It is clipped against the near plane `z ≥ 0` (counted in
//!    [`RasterStats::clipped`] when that cuts it), against `w ≥ 1e-30`, and
//!    against a guard band 16384 pixels beyond each image edge (this keeps
//!    the fixed-point coordinates bounded; its cuts lie far outside the image
//!    and are not counted). The clipped polygon is split into a fan of
//!    sub-triangles that keep the original triangle's number.
//! 4. Screen positions are snapped to 1/4096 pixel ([`SUBPIXEL_BITS`]) and
//!    the edge functions are evaluated exactly in i64. The polygon's signed
//!    area decides its facing: counter-clockwise on screen (y up) is front.
//!    Zero-area triangles, and back faces when
//!    [`RasterOptions::cull_back_faces`], are counted in
//!    [`RasterStats::culled`]; back faces that are not culled are rasterized
//!    with their vertices reordered (their normals are not flipped).
//! 5. Coverage uses the top-left fill rule: a pixel centre exactly on an
//!    edge belongs to the triangle only if the edge is a top edge
//!    (horizontal, interior below) or a left edge. Because the edge function
//!    of a shared edge is the exact negation in the neighbour, every pixel
//!    centre belongs to exactly one of two triangles sharing an edge.
//! 6. Depth is `z/w` interpolated linearly in screen space, clamped to
//!    `≥ 0`; samples with depth > 1 (beyond the far plane) are not covered.
//! 7. Varyings (world position, normal — not renormalized —, uv, tangent)
//!    are interpolated perspective-correctly by the lecture's 1/w method:
//!    `a = (Σ bᵢ aᵢ/wᵢ) / (Σ bᵢ/wᵢ)` with the screen-space barycentrics
//!    `bᵢ`, or with `bᵢ` directly when [`RasterOptions::affine`]. The
//!    barycentrics (for depth too) come from the unsnapped f64 screen
//!    positions, so snapping only decides coverage; for slivers whose area
//!    snapping changes by more than a quarter the snapped ones are used.
//!    Helper lanes extrapolate; where that would reach beyond the horizon
//!    (`Σ bᵢ/wᵢ` below half the triangle's smallest `1/w`) the denominator
//!    is clamped so their values stay finite.
//!
//! Two passes implement the early depth test: [`depth_prepass`] builds the
//! final depth buffer of all draws and remembers which `(draw, triangle)`
//! owns each pixel; [`rasterize`] then emits, for one draw, only the
//! fragments that own their pixel (plus helper lanes), so a hidden surface
//! is never shaded.

use crate::mesh::Mesh;
use glam::{DVec4, Mat4, Vec2, Vec3};
use wide::f64x4;

/// Largest image width and height.
pub const MAX_DIMENSION: u32 = 16384;
// A fragment's position is 16 bits a coordinate ([`Pos`]).
const _: () = assert!(MAX_DIMENSION < u16::MAX as u32);
/// Sub-pixel precision of the snapped screen positions (bits).
pub const SUBPIXEL_BITS: u32 = 12;
/// Guard band in pixels beyond each image edge; geometry beyond it is clipped.
pub const GUARD_BAND: f64 = 16384.0;
/// Owner of a pixel no triangle covers.
pub const NO_OWNER: (u32, u32) = (u32::MAX, u32::MAX);
/// Tile size (pixels) of the emission order.
pub const TILE_SIZE: u32 = 8;

const ONE: i64 = 1 << SUBPIXEL_BITS;
const HALF: i64 = ONE / 2;
const W_EPSILON: f64 = 1e-30;
/// 3 vertices + one per clipping plane (6).
const MAX_POLY: usize = 9;
/// world_pos (3), normal (3), uv (2), tangent (3).
const NATTR: usize = 11;

/// The camera: world → clip space, and the image size in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub view_proj: Mat4,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    pub fn new(view_proj: Mat4, width: u32, height: u32) -> Self {
        Camera { view_proj, width, height }
    }

    /// A perspective camera at `eye` looking at `target`:
    /// `perspective_rh(fov_y, width/height, near, far) * look_at_rh(eye, target, up)`.
    #[allow(clippy::too_many_arguments)]
    pub fn look_at(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fov_y: f32,
        near: f32,
        far: f32,
        width: u32,
        height: u32,
    ) -> Self {
        let aspect = width.max(1) as f32 / height.max(1) as f32;
        let view_proj = Mat4::perspective_rh(fov_y, aspect, near, far) * Mat4::look_at_rh(eye, target, up);
        Camera { view_proj, width, height }
    }

    /// Check the image size (at most [`MAX_DIMENSION`] each way) and that
    /// the matrix is finite. The rasterizer draws nothing for an invalid camera.
    pub fn validate(&self) -> Result<(), String> {
        if self.width > MAX_DIMENSION || self.height > MAX_DIMENSION {
            return Err(format!(
                "camera: the image is {}×{}, larger than the maximum {MAX_DIMENSION}×{MAX_DIMENSION}",
                self.width, self.height
            ));
        }
        if !self.view_proj.is_finite() {
            return Err("camera: the view-projection matrix has non-finite entries".to_string());
        }
        Ok(())
    }

    /// Screen position (x, y in pixels, z = depth) of a world point, or
    /// `None` when it is not in front of the camera (w ≤ 0).
    pub fn project(&self, p: Vec3) -> Option<Vec3> {
        let c = self.view_proj * p.extend(1.0);
        if c.w.is_nan() || c.w <= 0.0 {
            return None;
        }
        let n = c.truncate() / c.w;
        Some(Vec3::new((n.x + 1.0) * 0.5 * self.width as f32, (1.0 - n.y) * 0.5 * self.height as f32, n.z))
    }
}

/// Rasterizer switches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RasterOptions {
    /// Interpolate varyings linearly in screen space (the lecture's "Affine"
    /// artifact) instead of perspective-correct.
    pub affine: bool,
    pub cull_back_faces: bool,
}

/// One fragment (lane) of a 2×2 quad, with every value the rasterizer can
/// interpolate: what [`Fragments::iter`] gives (values the draw did not keep,
/// [`Kept`], read as 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
    pub x: u32,
    pub y: u32,
    /// Depth in [0, 1] for visible fragments; extrapolated (any value) for helpers.
    pub depth: f32,
    /// A helper lane: outside the triangle or the image, or hidden.
    pub helper: bool,
    pub world_pos: Vec3,
    /// Interpolated, not renormalized.
    pub normal: Vec3,
    pub uv: Vec2,
    pub tangent: Vec3,
    pub draw: u32,
    pub triangle: u32,
}

/// Where each varying's components start among the rasterizer's
/// interpolated values ([`Kept`]'s numbering): the attributes, then depth.
pub mod attr {
    pub const WORLD_POS: usize = 0;
    pub const NORMAL: usize = 3;
    pub const UV: usize = 6;
    pub const TANGENT: usize = 8;
    pub const DEPTH: usize = super::NATTR;
}

/// Which interpolated values a draw's fragments keep: bit k for component k
/// (the attributes at [`attr`]'s offsets, then depth). A draw keeps what its program reads, so
/// the rasterizer computes and stores only that (a fragment's record was 68
/// bytes with everything, and their fresh pages were a third of a large
/// render's time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kept(u16);

impl Kept {
    pub const NONE: Kept = Kept(0);
    pub const WORLD_POS: Kept = Kept(0b111 << attr::WORLD_POS);
    pub const NORMAL: Kept = Kept(0b111 << attr::NORMAL);
    pub const UV: Kept = Kept(0b11 << attr::UV);
    pub const TANGENT: Kept = Kept(0b111 << attr::TANGENT);
    pub const DEPTH: Kept = Kept(1 << attr::DEPTH);
    pub const ALL: Kept = Kept((1 << (NATTR + 1)) - 1);

    pub const fn union(self, other: Kept) -> Kept {
        Kept(self.0 | other.0)
    }

    pub const fn contains(self, other: Kept) -> bool {
        self.0 & other.0 == other.0
    }

    /// Values a fragment stores.
    fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// The kept attribute components (not depth), in order.
    fn attributes(self) -> impl Iterator<Item = usize> {
        (0..NATTR).filter(move |&k| self.0 & (1 << k) != 0)
    }

    /// Where component `c` (of [`NATTR`], or [`NATTR`] for depth) lies among
    /// a fragment's stored values, if it is kept.
    fn slot(self, c: usize) -> Option<usize> {
        (c <= NATTR && self.0 & (1 << c) != 0).then(|| (self.0 & ((1 << c) - 1)).count_ones() as usize)
    }

    /// Component `c` alone ([`Kept`]'s numbering), or nothing past depth.
    pub const fn component(c: usize) -> Kept {
        if c <= NATTR {
            Kept(1 << c)
        } else {
            Kept::NONE
        }
    }
}

/// Everything, as [`rasterize_on`] keeps.
impl Default for Kept {
    fn default() -> Self {
        Kept::ALL
    }
}

/// Where a fragment is: its pixel, and whether it is a helper lane (outside
/// the triangle or the image, or hidden). Pixels are at most
/// [`MAX_DIMENSION`] (a helper lane one past the last column or row), so
/// they fit 16 bits.
// Zeroable: a draw's positions are one zeroed allocation that the bands fill
// in parallel, each its own runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Zeroable)]
pub struct Pos {
    pub x: u16,
    pub y: u16,
    pub helper: bool,
}

/// The final depth of every pixel and the `(draw, triangle)` that owns it.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthBuffer {
    pub width: u32,
    pub height: u32,
    /// Row-major from the top-left pixel; 1.0 where nothing was drawn.
    pub depth: Vec<f32>,
    /// (draw, triangle) that is nearest, [`NO_OWNER`] (`u32::MAX`s) if none.
    pub owner: Vec<(u32, u32)>,
}

impl DepthBuffer {
    /// A cleared buffer: depth 1.0, no owners.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        DepthBuffer { width, height, depth: vec![1.0; n], owner: vec![NO_OWNER; n] }
    }

    fn index(&self, x: u32, y: u32) -> Option<usize> {
        (x < self.width && y < self.height).then(|| y as usize * self.width as usize + x as usize)
    }

    pub fn depth_at(&self, x: u32, y: u32) -> Option<f32> {
        self.index(x, y).and_then(|i| self.depth.get(i).copied())
    }

    /// The owner of pixel (x, y); `None` outside the image or where nothing was drawn.
    pub fn owner_at(&self, x: u32, y: u32) -> Option<(u32, u32)> {
        self.index(x, y).and_then(|i| self.owner.get(i).copied()).filter(|&o| o != NO_OWNER)
    }

    fn matches(&self, camera: &Camera) -> bool {
        let n = camera.width as usize * camera.height as usize;
        self.width == camera.width && self.height == camera.height && self.depth.len() == n && self.owner.len() == n
    }
}

/// Exact counts of what the rasterizer did (accumulated by [`rasterize`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RasterStats {
    /// Complete index triples seen.
    pub triangles: u64,
    /// Back faces (when culling) and triangles of zero area after snapping.
    pub culled: u64,
    /// Triangles cut by the near plane (not discarded as outside); they are
    /// also counted in `culled` if they are culled afterwards.
    pub clipped: u64,
    /// Triangles entirely outside one plane of the view volume, or with an
    /// out-of-range index or a non-finite vertex value.
    pub outside: u64,
    /// Samples (pixel centres in the image) inside triangles and not beyond the far plane.
    pub pixels_covered: u64,
    /// Covered samples hidden by a nearer surface (or an earlier one at equal
    /// depth): never shaded. `pixels_covered = depth_rejected + fragments`.
    pub depth_rejected: u64,
    /// Shaded fragments (visible).
    pub fragments: u64,
    /// Helper lanes of the emitted quads. `fragments + helper_lanes = 4 quads`.
    pub helper_lanes: u64,
    /// Emitted 2×2 quads.
    pub quads: u64,
}

impl std::ops::AddAssign for RasterStats {
    fn add_assign(&mut self, o: Self) {
        self.triangles += o.triangles;
        self.culled += o.culled;
        self.clipped += o.clipped;
        self.outside += o.outside;
        self.pixels_covered += o.pixels_covered;
        self.depth_rejected += o.depth_rejected;
        self.fragments += o.fragments;
        self.helper_lanes += o.helper_lanes;
        self.quads += o.quads;
    }
}

// ---------------------------------------------------------------------------
// Triangle setup: clipping, projection, snapping, edge functions.

#[derive(Clone, Copy)]
struct ClipVert {
    c: DVec4,
    a: [f64; NATTR],
}

impl ClipVert {
    const ZERO: ClipVert = ClipVert { c: DVec4::ZERO, a: [0.0; NATTR] };

    fn lerp(inside: &ClipVert, outside: &ClipVert, t: f64) -> ClipVert {
        let mut a = [0.0; NATTR];
        for (k, a) in a.iter_mut().enumerate() {
            *a = inside.a[k] + t * (outside.a[k] - inside.a[k]);
        }
        ClipVert { c: inside.c + t * (outside.c - inside.c), a }
    }
}

/// A clipping plane: inside where `dot(n, c) + k ≥ 0`.
#[derive(Clone, Copy)]
struct Plane {
    n: DVec4,
    k: f64,
}

impl Plane {
    fn dist(&self, c: DVec4) -> f64 {
        self.n.dot(c) + self.k
    }
}

/// A projected polygon vertex.
#[derive(Clone, Copy)]
struct PVert {
    /// Snapped screen position (fixed point, [`SUBPIXEL_BITS`]).
    x: i64,
    y: i64,
    /// Unsnapped screen position (pixels).
    sx: f64,
    sy: f64,
    z: f64,
    inv_w: f64,
    a: [f64; NATTR],
    aw: [f64; NATTR],
}

impl PVert {
    const ZERO: PVert = PVert { x: 0, y: 0, sx: 0.0, sy: 0.0, z: 0.0, inv_w: 0.0, a: [0.0; NATTR], aw: [0.0; NATTR] };
}

/// `E(p) = a·px + b·py + c`, positive inside; `bias` is 0 for a top or
/// left edge and -1 otherwise, a sample is inside when `E + bias ≥ 0`.
#[derive(Clone, Copy, Default)]
struct Edge {
    a: i64,
    b: i64,
    c: i64,
    bias: i64,
}

impl Edge {
    /// The edge from `p` to `q` of a triangle with positive area.
    fn new(p: &PVert, q: &PVert) -> Edge {
        let a = q.y - p.y;
        let b = -(q.x - p.x);
        let top_left = a > 0 || (a == 0 && q.x < p.x);
        Edge { a, b, c: -(a * p.x + b * p.y), bias: if top_left { 0 } else { -1 } }
    }

    fn eval(&self, px: i64, py: i64) -> i64 {
        self.a * px + self.b * py + self.c
    }
}

/// The unsnapped f64 edge `p → q` for interpolation: `E(X, Y) = dy (X - px) - dx (Y - py)`.
#[derive(Clone, Copy, Default)]
struct EdgeF {
    px: f64,
    py: f64,
    dx: f64,
    dy: f64,
}

impl EdgeF {
    fn new(p: &PVert, q: &PVert) -> EdgeF {
        EdgeF { px: p.sx, py: p.sy, dx: q.sx - p.sx, dy: q.sy - p.sy }
    }

    fn eval(&self, x: f64, y: f64) -> f64 {
        self.dy * (x - self.px) - self.dx * (y - self.py)
    }
}

#[derive(Clone, Copy, Default)]
struct SubTri {
    v: [usize; 3],
    /// Edge k is opposite vertex k, so `E_k / area` is the barycentric of vertex k.
    e: [Edge; 3],
    area: i64,
    /// The same edges from the unsnapped positions: the barycentrics for
    /// depth and varyings, unless snapping changed the triangle's area by
    /// more than a quarter (a sliver), where the snapped ones are used.
    ef: [EdgeF; 3],
    area_f: f64,
    use_f: bool,
    /// Pixel range (inclusive) that may hold covered centres, clamped to the image.
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
}

impl SubTri {
    /// The definition [`SubTri::span`] implements row by row (the tests' oracle).
    #[cfg(test)]
    fn inside(&self, x: i64, y: i64) -> Option<[i64; 3]> {
        if x < self.x0 || x > self.x1 || y < self.y0 || y > self.y1 {
            return None;
        }
        let (px, py) = (x * ONE + HALF, y * ONE + HALF);
        let e = [self.e[0].eval(px, py), self.e[1].eval(px, py), self.e[2].eval(px, py)];
        (0..3).all(|k| e[k] + self.e[k].bias >= 0).then_some(e)
    }

    /// The pixels x of row y whose centres are inside, [x0, x1] (empty when
    /// x0 > x1): each edge bounds x exactly, as `inside` tests it.
    fn span(&self, y: i64) -> (i64, i64) {
        if y < self.y0 || y > self.y1 {
            return (1, 0);
        }
        let (mut lo, mut hi) = (i128::from(self.x0), i128::from(self.x1));
        let py = i128::from(y * ONE + HALF);
        for e in &self.e {
            let rest = i128::from(e.b) * py + i128::from(e.c) + i128::from(e.bias);
            if !narrow_to_edge(i128::from(e.a), rest, i128::from(ONE), &mut lo, &mut hi) {
                return (1, 0);
            }
        }
        if lo > hi {
            (1, 0)
        } else {
            (lo as i64, hi as i64)
        }
    }

    fn edge_values(&self, x: i64, y: i64) -> [i64; 3] {
        let (px, py) = (x * ONE + HALF, y * ONE + HALF);
        [self.e[0].eval(px, py), self.e[1].eval(px, py), self.e[2].eval(px, py)]
    }

    /// Screen-space barycentrics at the centre of pixel (x, y), whose snapped
    /// edge values are `e`.
    fn barycentrics(&self, x: i64, y: i64, e: [i64; 3]) -> [f64; 3] {
        if self.use_f {
            let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
            self.ef.map(|edge| edge.eval(cx, cy) / self.area_f)
        } else {
            let area = self.area as f64;
            e.map(|e| e as f64 / area)
        }
    }
}

/// Narrows the pixel columns [lo, hi] to those x whose centres satisfy one
/// edge, a·(scale·x + scale/2) + rest ≥ 0 (`rest`: the row's and constant
/// terms; `scale` sub-pixels a pixel), exactly; false when no x can.
#[inline]
pub(crate) fn narrow_to_edge(a: i128, rest: i128, scale: i128, lo: &mut i128, hi: &mut i128) -> bool {
    // d·x ≥ r with d = a·scale, r = −(a·scale/2 + rest).
    let (d, r) = (a * scale, -(a * (scale / 2) + rest));
    match d.signum() {
        1 => *lo = (*lo).max(-div_euclid_positive(-r, d)),
        -1 => *hi = (*hi).min(div_euclid_positive(-r, -d)),
        _ => return r <= 0,
    }
    true
}

/// `n.div_euclid(d)` for d > 0, by the machine's 64-bit division where both
/// fit in an i64 (the same quotient: Euclidean division is the same in any
/// width) instead of the library's 128-bit one, which every row's span of
/// every edge took: 2% of a render's host instructions.
#[inline]
pub(crate) fn div_euclid_positive(n: i128, d: i128) -> i128 {
    debug_assert!(d > 0);
    match (i64::try_from(n), i64::try_from(d)) {
        (Ok(n), Ok(d)) => i128::from(n.div_euclid(d)),
        _ => n.div_euclid(d),
    }
}

enum Fate {
    Outside,
    Culled,
    Raster,
}

/// A triangle ready for sampling (reused between triangles, no allocation).
struct Setup {
    verts: [PVert; MAX_POLY],
    subs: [SubTri; MAX_POLY - 2],
    nsubs: usize,
    /// The sub-triangle helper lanes outside the polygon extrapolate from.
    reference: usize,
    min_inv_w: f64,
    /// Pixel range (inclusive) of all sub-triangles; empty when x0 > x1.
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
    clipped: bool,
}

/// A covered sample: sub-triangle, barycentrics, depth.
#[derive(Clone, Copy)]
struct Sample {
    sub: usize,
    /// [`SubTri::barycentrics`] at the pixel, which the depth came from and
    /// the varyings reuse.
    b: [f64; 3],
    depth: f32,
}

impl Setup {
    fn new() -> Self {
        Setup {
            verts: [PVert::ZERO; MAX_POLY],
            subs: [SubTri::default(); MAX_POLY - 2],
            nsubs: 0,
            reference: 0,
            min_inv_w: 0.0,
            x0: 0,
            y0: 0,
            x1: -1,
            y1: -1,
            clipped: false,
        }
    }

    fn prepare(&mut self, tri: &[ClipVert; 3], width: u32, height: u32, options: &RasterOptions) -> Fate {
        self.nsubs = 0;
        self.clipped = false;
        let c = [tri[0].c, tri[1].c, tri[2].c];
        let outside = |f: &dyn Fn(DVec4) -> f64| c.iter().all(|&v| f(v) < 0.0);
        if outside(&|v| v.x + v.w)
            || outside(&|v| v.w - v.x)
            || outside(&|v| v.y + v.w)
            || outside(&|v| v.w - v.y)
            || outside(&|v| v.z)
            || outside(&|v| v.w - v.z)
        {
            return Fate::Outside;
        }
        self.clipped = c.iter().any(|v| v.z < 0.0);

        // Clip (Sutherland–Hodgman, one plane at a time).
        let kx = 1.0 + 2.0 * GUARD_BAND / f64::from(width);
        let ky = 1.0 + 2.0 * GUARD_BAND / f64::from(height);
        let planes = [
            Plane { n: DVec4::new(0.0, 0.0, 1.0, 0.0), k: 0.0 },
            Plane { n: DVec4::new(0.0, 0.0, 0.0, 1.0), k: -W_EPSILON },
            Plane { n: DVec4::new(1.0, 0.0, 0.0, kx), k: 0.0 },
            Plane { n: DVec4::new(-1.0, 0.0, 0.0, kx), k: 0.0 },
            Plane { n: DVec4::new(0.0, 1.0, 0.0, ky), k: 0.0 },
            Plane { n: DVec4::new(0.0, -1.0, 0.0, ky), k: 0.0 },
        ];
        let mut poly = [ClipVert::ZERO; MAX_POLY];
        let mut scratch = [ClipVert::ZERO; MAX_POLY];
        poly[..3].copy_from_slice(tri);
        let mut n = 3;
        for plane in &planes {
            if poly[..n].iter().all(|v| plane.dist(v.c) >= 0.0) {
                continue;
            }
            let mut m = 0;
            for i in 0..n {
                let (cur, next) = (&poly[i], &poly[(i + 1) % n]);
                let (dc, dn) = (plane.dist(cur.c), plane.dist(next.c));
                if dc >= 0.0 && m < MAX_POLY {
                    scratch[m] = *cur;
                    m += 1;
                }
                if (dc >= 0.0) != (dn >= 0.0) && m < MAX_POLY {
                    // Always interpolate from the inside vertex to the outside
                    // one, so both triangles of a shared edge get the same point.
                    let (inside, outside, di, dout) = if dc >= 0.0 { (cur, next, dc, dn) } else { (next, cur, dn, dc) };
                    let t = (di / (di - dout)).clamp(0.0, 1.0);
                    scratch[m] = ClipVert::lerp(inside, outside, t);
                    m += 1;
                }
            }
            n = m;
            poly[..n].copy_from_slice(&scratch[..n]);
            if n < 3 {
                return Fate::Outside;
            }
        }

        // Project and snap.
        let (wf, hf) = (f64::from(width), f64::from(height));
        self.min_inv_w = f64::INFINITY;
        for (v, p) in self.verts.iter_mut().zip(&poly[..n]) {
            let inv_w = 1.0 / p.c.w;
            let sx = (p.c.x * inv_w + 1.0) * 0.5 * wf;
            let sy = (1.0 - p.c.y * inv_w) * 0.5 * hf;
            v.x = (sx * ONE as f64).round() as i64;
            v.y = (sy * ONE as f64).round() as i64;
            (v.sx, v.sy) = (sx, sy);
            v.z = p.c.z * inv_w;
            v.inv_w = inv_w;
            v.a = p.a;
            for k in 0..NATTR {
                v.aw[k] = p.a[k] * inv_w;
            }
            self.min_inv_w = self.min_inv_w.min(inv_w);
        }

        // Facing from the signed area of the whole (snapped) polygon.
        let area2 = |a: &PVert, b: &PVert, c: &PVert| (b.y - a.y) * (c.x - a.x) - (b.x - a.x) * (c.y - a.y);
        let total: i64 = (1..n - 1).map(|i| area2(&self.verts[0], &self.verts[i], &self.verts[i + 1])).sum();
        if total == 0 || (total < 0 && options.cull_back_faces) {
            return Fate::Culled;
        }

        let (xmax, ymax) = (i64::from(width) - 1, i64::from(height) - 1);
        let (mut bx0, mut by0, mut bx1, mut by1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
        let mut best = 0;
        for i in 1..n - 1 {
            let v = if total > 0 { [0, i, i + 1] } else { [0, i + 1, i] };
            let [p0, p1, p2] = v.map(|k| &self.verts[k]);
            let area = area2(p0, p1, p2);
            if area <= 0 {
                continue; // a sliver flipped or flattened by snapping
            }
            let min_x = p0.x.min(p1.x).min(p2.x);
            let max_x = p0.x.max(p1.x).max(p2.x);
            let min_y = p0.y.min(p1.y).min(p2.y);
            let max_y = p0.y.max(p1.y).max(p2.y);
            let ef = [EdgeF::new(p1, p2), EdgeF::new(p2, p0), EdgeF::new(p0, p1)];
            let area_f = ef[2].eval(p2.sx, p2.sy);
            let area_snapped = area as f64 / (ONE * ONE) as f64;
            let sub = SubTri {
                v,
                e: [Edge::new(p1, p2), Edge::new(p2, p0), Edge::new(p0, p1)],
                area,
                ef,
                area_f,
                use_f: area_f > 0.0 && (area_f - area_snapped).abs() <= 0.25 * area_snapped,
                x0: (min_x - HALF + ONE - 1).div_euclid(ONE).max(0),
                x1: (max_x - HALF).div_euclid(ONE).min(xmax),
                y0: (min_y - HALF + ONE - 1).div_euclid(ONE).max(0),
                y1: (max_y - HALF).div_euclid(ONE).min(ymax),
            };
            if sub.area > best {
                best = sub.area;
                self.reference = self.nsubs;
            }
            bx0 = bx0.min(sub.x0);
            by0 = by0.min(sub.y0);
            bx1 = bx1.max(sub.x1);
            by1 = by1.max(sub.y1);
            self.subs[self.nsubs] = sub;
            self.nsubs += 1;
        }
        if self.nsubs == 0 {
            return Fate::Culled;
        }
        (self.x0, self.y0, self.x1, self.y1) = (bx0, by0, bx1, by1);
        Fate::Raster
    }

    /// Calls `f(index, sample)` for every covered pixel of the rows of `band`,
    /// `index` counting row-major from the band's first row (`width` pixels a row).
    fn for_each_sample_in(&self, band: Band, width: usize, mut f: impl FnMut(usize, Sample)) {
        let base = band.y0 as usize * width;
        for y in self.y0.max(band.y0)..=self.y1.min(band.y1) {
            // Only the columns some sub-triangle covers in this row, each
            // pixel from the first sub-triangle whose span holds it: what
            // `sample` finds by testing every sub-triangle's edges at every
            // pixel of the bounding box.
            let spans = self.spans(y);
            let (lo, hi) = self.union(std::slice::from_ref(&spans));
            for x in lo.max(self.x0)..=hi.min(self.x1) {
                if let Some(sample) = self.sample_in(&spans, x, y) {
                    f(y as usize * width + x as usize - base, sample);
                }
            }
        }
    }

    /// Each sub-triangle's span of row y ([`SubTri::span`]).
    fn spans(&self, y: i64) -> [(i64, i64); MAX_POLY - 2] {
        let mut spans = [(1i64, 0i64); MAX_POLY - 2];
        for (span, sub) in spans.iter_mut().zip(&self.subs[..self.nsubs]) {
            *span = sub.span(y);
        }
        spans
    }

    /// The covered sample at pixel (x, y), if any (fill rule, far plane),
    /// pixel by pixel: the definition the spans give row by row (the tests' oracle).
    #[cfg(test)]
    fn sample(&self, x: i64, y: i64) -> Option<Sample> {
        for (s, sub) in self.subs[..self.nsubs].iter().enumerate() {
            if let Some(e) = sub.inside(x, y) {
                return self.sample_of(s, sub, x, y, e);
            }
        }
        None
    }

    /// The columns some sub-triangle's span of any of `rows` holds, [lo, hi]
    /// (empty when lo > hi).
    fn union(&self, rows: &[[(i64, i64); MAX_POLY - 2]]) -> (i64, i64) {
        let spans = rows.iter().flat_map(|spans| &spans[..self.nsubs]).filter(|(a, b)| a <= b);
        spans.fold((i64::MAX, i64::MIN), |(lo, hi), &(a, b)| (lo.min(a), hi.max(b)))
    }

    /// Pixel (x, y)'s sample from its row's `spans`: the first sub-triangle
    /// whose span holds x, as [`Setup::sample`] finds it edge by edge.
    // Called per pixel: out of line it cost 7% more of a render.
    #[inline(always)]
    fn sample_in(&self, spans: &[(i64, i64); MAX_POLY - 2], x: i64, y: i64) -> Option<Sample> {
        let k = spans[..self.nsubs].iter().position(|&(a, b)| a <= x && x <= b)?;
        let sub = &self.subs[k];
        self.sample_of(k, sub, x, y, sub.edge_values(x, y))
    }

    /// Pixel (x, y)'s sample in sub-triangle `s`, whose centre is inside it
    /// with edge values `e`, unless its depth is beyond the far plane.
    #[inline]
    fn sample_of(&self, s: usize, sub: &SubTri, x: i64, y: i64, e: [i64; 3]) -> Option<Sample> {
        let b = sub.barycentrics(x, y, e);
        let depth = (self.depth_at(sub, b) as f32).max(0.0);
        (depth <= 1.0).then_some(Sample { sub: s, b, depth })
    }

    /// The depth at barycentrics `b` of `sub`.
    #[inline]
    fn depth_at(&self, sub: &SubTri, b: [f64; 3]) -> f64 {
        b[0] * self.verts[sub.v[0]].z + b[1] * self.verts[sub.v[1]].z + b[2] * self.verts[sub.v[2]].z
    }

    /// The `packed` attributes at barycentrics `b` of `sub`, in order and
    /// rounded to f32, to the front of `out` (barycentrics outside [0, 1]
    /// extrapolate, for helper lanes).
    fn varyings(&self, sub: &SubTri, b: [f64; 3], affine: bool, packed: &Packed, out: &mut [f32; PACK + 1]) {
        let v = sub.v.map(|k| &self.verts[k]);
        let den = if affine {
            None
        } else {
            // Inside the triangle Σ bᵢ/wᵢ ≥ min 1/wᵢ; a helper lane beyond the
            // horizon would extrapolate it to ≤ 0, so it is clamped.
            Some((b[0] * v[0].inv_w + b[1] * v[1].inv_w + b[2] * v[2].inv_w).max(0.5 * self.min_inv_w))
        };
        // As few whole vectors of four as the kept attributes fill.
        match packed.n {
            0 => {}
            1..=4 => packed.interpolate::<1>(sub.v, b, den, out),
            5..=8 => packed.interpolate::<2>(sub.v, b, den, out),
            _ => packed.interpolate::<VECTORS>(sub.v, b, den, out),
        }
    }
}

/// Room for every attribute, in whole vectors of four f64.
const PACK: usize = 12;
const VECTORS: usize = PACK / 4;

/// A triangle's vertex attributes that a draw keeps, packed to the front
/// (zeros after) in vectors of four: interpolating them is then a few
/// vector operations a fragment, each lane the same IEEE operations in the
/// same order as one attribute on its own (no fused multiply-add), so the
/// same bits.
struct Packed {
    /// Each polygon vertex's attributes, and the same over w.
    a: [[f64x4; VECTORS]; MAX_POLY],
    aw: [[f64x4; VECTORS]; MAX_POLY],
    n: usize,
}

impl Packed {
    fn new(setup: &Setup, kept: Kept) -> Packed {
        let mut a = [[0.0; PACK]; MAX_POLY];
        let mut aw = [[0.0; PACK]; MAX_POLY];
        let mut n = 0;
        for k in kept.attributes() {
            for (i, v) in setup.verts.iter().enumerate() {
                (a[i][n], aw[i][n]) = (v.a[k], v.aw[k]);
            }
            n += 1;
        }
        let vectors = |x: [f64; PACK]| -> [f64x4; VECTORS] { bytemuck::cast(x) };
        Packed { a: a.map(vectors), aw: aw.map(vectors), n }
    }

    /// The first `V` vectors of packed attributes at barycentrics `b` of
    /// vertices `v`, over `den` when perspective-correct, as [`to_f32`]
    /// rounds them.
    #[inline(always)]
    fn interpolate<const V: usize>(&self, v: [usize; 3], b: [f64; 3], den: Option<f64>, out: &mut [f32; PACK + 1]) {
        let b = b.map(f64x4::splat);
        let (p, den) = match den {
            None => (&self.a, None),
            Some(d) => (&self.aw, Some(f64x4::splat(d))),
        };
        let [p0, p1, p2] = v.map(|k| &p[k]);
        let (lo, hi) = (f64x4::splat(-f64::from(f32::MAX)), f64x4::splat(f64::from(f32::MAX)));
        for j in 0..V {
            let mut x = b[0] * p0[j] + b[1] * p1[j] + b[2] * p2[j];
            if let Some(d) = den {
                x /= d;
            }
            // to_f32: NaN to 0, the rest clamped to f32's range, then rounded.
            let x = x.is_nan().select(f64x4::splat(0.0), x.max(lo).min(hi)).to_array();
            for (o, x) in out[4 * j..4 * j + 4].iter_mut().zip(x) {
                *o = x as f32;
            }
        }
    }
}

fn to_f32(x: f64) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-f64::from(f32::MAX), f64::from(f32::MAX)) as f32
    }
}

/// A mesh's vertices in clip space (`None` where a value is not finite) and
/// the screen row of each one in front of the eye (NaN otherwise): computed
/// once a draw and pass, and shared by its bands, which each walked the
/// mesh's triangles with a projection of their own.
struct Projected {
    clip: Vec<Option<ClipVert>>,
    /// Each triangle's lowest and highest screen row, NaN where a vertex is
    /// behind the eye, missing or not finite (never skipped).
    rows: Vec<(f64, f64)>,
}

impl Projected {
    fn new(mesh: &Mesh, camera: &Camera) -> Projected {
        let clip: Vec<Option<ClipVert>> = mesh
            .vertices
            .iter()
            .map(|v| {
                let c = camera.view_proj * v.position.extend(1.0);
                let finite = c.is_finite() && v.normal.is_finite() && v.uv.is_finite() && v.tangent.is_finite();
                finite.then(|| {
                    let (p, n, t) = (v.position, v.normal, v.tangent);
                    let a = [p.x, p.y, p.z, n.x, n.y, n.z, v.uv.x, v.uv.y, t.x, t.y, t.z].map(f64::from);
                    ClipVert { c: c.as_dvec4(), a }
                })
            })
            .collect();
        // Screen y of the vertices in front of the eye (as `Setup::prepare`
        // projects them), for the skip; a projected triangle with every w > 0
        // contains its clipped polygon, so its rows are within theirs.
        let hf = f64::from(camera.height);
        let screen_y: Vec<f64> = clip
            .iter()
            .map(|v| match v {
                Some(v) if v.c.w > 0.0 => (1.0 - v.c.y / v.c.w) * 0.5 * hf,
                _ => f64::NAN,
            })
            .collect();
        let rows = mesh
            .indices
            .chunks_exact(3)
            .map(|idx| {
                let ys = [0, 1, 2].map(|k| screen_y.get(idx[k] as usize).copied().unwrap_or(f64::NAN));
                if ys.iter().any(|y| y.is_nan()) {
                    (f64::NAN, f64::NAN)
                } else {
                    (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]))
                }
            })
            .collect();
        Projected { clip, rows }
    }
}

/// Walk the mesh's triangles (`projected`: its vertices, [`Projected::new`]
/// of the mesh and camera), calling `f(triangle, setup)` for each one to
/// rasterize whose rows meet `band`.
/// With `stats`, every triangle is set up and its fate counted there;
/// without, a triangle whose projected vertices lie all in front of the eye
/// and well above or below the band is skipped before its setup (a band is
/// then a slice of the work, not a walk through every setup).
fn for_each_triangle(
    mesh: &Mesh,
    projected: &Projected,
    camera: &Camera,
    options: &RasterOptions,
    stats: Option<&mut RasterStats>,
    band: Band,
    mut f: impl FnMut(u32, &Setup),
) {
    if camera.width == 0 || camera.height == 0 {
        return;
    }
    let Projected { clip, rows } = projected;
    // Two rows of margin: snapping moves a vertex by far less than a row.
    let (lo, hi) = (band.y0 as f64 - 2.0, band.y1 as f64 + 3.0);
    // Without counts to keep, they go to a scratch copy and triangles may be skipped.
    let mut scratch = RasterStats::default();
    let may_skip = stats.is_none();
    let stats = stats.unwrap_or(&mut scratch);
    let mut setup = Setup::new();
    let count = (mesh.indices.len() / 3).min(u32::MAX as usize - 1);
    for (t, &(ymin, ymax)) in rows.iter().enumerate().take(count) {
        let idx = &mesh.indices[3 * t..3 * t + 3];
        // NaN (behind the eye, missing or non-finite) never skips: both compares are false.
        if may_skip && (ymax < lo || ymin > hi) {
            continue;
        }
        stats.triangles += 1;
        let vert = |i: u32| clip.get(i as usize).copied().flatten();
        let (Some(a), Some(b), Some(c)) = (vert(idx[0]), vert(idx[1]), vert(idx[2])) else {
            stats.outside += 1;
            continue;
        };
        match setup.prepare(&[a, b, c], camera.width, camera.height, options) {
            Fate::Outside => stats.outside += 1,
            Fate::Culled => {
                stats.clipped += u64::from(setup.clipped);
                stats.culled += 1;
            }
            Fate::Raster => {
                stats.clipped += u64::from(setup.clipped);
                if setup.y1 >= band.y0 && setup.y0 <= band.y1 {
                    f(t as u32, &setup);
                }
            }
        }
    }
}

/// Pass 1: the final depth buffer (and which triangle owns each pixel) of
/// all draws, in order (draw `d` is `draws[d]`). Meshes are already in world
/// space. Ties: the earlier (draw, triangle) keeps the pixel. An invalid
/// camera ([`Camera::validate`]) gives a 0×0 buffer.
pub fn depth_prepass(draws: &[&Mesh], camera: &Camera, options: &RasterOptions) -> DepthBuffer {
    depth_prepass_on(draws, camera, options, None)
}

/// [`depth_prepass`], each band of [`bands`] (its own rows of the buffer) on
/// one of `pool`'s threads. The buffer is the same whatever the pool: every
/// pixel sees the same triangles in the same order.
pub fn depth_prepass_on(
    draws: &[&Mesh],
    camera: &Camera,
    options: &RasterOptions,
    pool: Option<&rayon::ThreadPool>,
) -> DepthBuffer {
    if camera.validate().is_err() {
        return DepthBuffer::new(0, 0);
    }
    // Zeroed (untouched) pages, cleared by each band on its thread: a serial
    // clear would touch every page on one thread.
    let n = camera.width as usize * camera.height as usize;
    let mut buffer =
        DepthBuffer { width: camera.width, height: camera.height, depth: vec![0.0; n], owner: vec![(0, 0); n] };
    let width = camera.width as usize;
    let bands = bands(camera.height, pool);
    let DepthBuffer { depth, owner, .. } = &mut buffer;
    let parts: Vec<_> = split_rows(depth, width, &bands).into_iter().zip(split_rows(owner, width, &bands)).collect();
    let parts = map_bands(pool, parts, |(depth, owner)| {
        depth.fill(1.0);
        owner.fill(NO_OWNER);
        (depth, owner)
    });
    for_each_sample_by_band(draws, camera, options, pool, &bands, parts, |(depth, owner), draw, t, i, s| {
        if owner[i] == NO_OWNER || s.depth < depth[i] {
            depth[i] = s.depth;
            owner[i] = (draw, t);
        }
    });
    buffer
}

/// How many triangles of all draws cover each pixel centre (row-major; the
/// overdraw before the depth test). Empty for an invalid camera.
pub fn coverage_counts(draws: &[&Mesh], camera: &Camera, options: &RasterOptions) -> Vec<u32> {
    coverage_counts_on(draws, camera, options, None)
}

/// [`coverage_counts`], by bands on `pool` as [`depth_prepass_on`].
pub fn coverage_counts_on(
    draws: &[&Mesh],
    camera: &Camera,
    options: &RasterOptions,
    pool: Option<&rayon::ThreadPool>,
) -> Vec<u32> {
    if camera.validate().is_err() {
        return Vec::new();
    }
    let width = camera.width as usize;
    let mut counts = vec![0u32; width * camera.height as usize];
    let bands = bands(camera.height, pool);
    let parts = split_rows(&mut counts, width, &bands);
    for_each_sample_by_band(draws, camera, options, pool, &bands, parts, |counts, _, _, i, _| {
        counts[i] = counts[i].saturating_add(1);
    });
    counts
}

/// `f(part, draw, triangle, pixel, sample)` for every sample of every
/// triangle of the draws, in draw and triangle order within each band, each
/// band (with its `part` of the caller's buffers, indexed by the pixel's
/// offset in the band) on one of `pool`'s threads.
fn for_each_sample_by_band<P: Send>(
    draws: &[&Mesh],
    camera: &Camera,
    options: &RasterOptions,
    pool: Option<&rayon::ThreadPool>,
    bands: &[Band],
    parts: Vec<P>,
    f: impl Fn(&mut P, u32, u32, usize, Sample) + Sync + Send,
) {
    let width = camera.width as usize;
    let projected: Vec<Projected> = draws.iter().map(|mesh| Projected::new(mesh, camera)).collect();
    let work: Vec<(Band, P)> = bands.iter().copied().zip(parts).collect();
    map_bands(pool, work, |(band, mut part)| {
        for (d, (mesh, projected)) in draws.iter().zip(&projected).enumerate() {
            let draw = d.min(u32::MAX as usize - 1) as u32;
            for_each_triangle(mesh, projected, camera, options, None, band, |t, setup| {
                setup.for_each_sample_in(band, width, |i, s| f(&mut part, draw, t, i, s));
            });
        }
    });
}

/// A band of image rows `y0..=y1` (inclusive), whole rows of tiles but for
/// the last; the rasterizer's unit of parallel work (sort-middle: a band
/// walks every triangle, in draw order, and samples only its own rows).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Band {
    pub y0: i64,
    pub y1: i64,
}

/// Bands per thread of the pool (more bands than threads balance the load
/// when the geometry covers some rows more than others).
pub const BANDS_PER_THREAD: usize = 16;

/// The bands an image `height` rows high is split into for `pool`: one band
/// of all rows without a pool (the serial case), else up to
/// [`BANDS_PER_THREAD`] per thread, of whole rows of [`TILE_SIZE`] tiles,
/// top to bottom.
pub fn bands(height: u32, pool: Option<&rayon::ThreadPool>) -> Vec<Band> {
    let h = i64::from(height);
    let tile_rows = (h + i64::from(TILE_SIZE) - 1) / i64::from(TILE_SIZE);
    let wanted = pool.map_or(1, |p| p.current_num_threads().max(1) * BANDS_PER_THREAD) as i64;
    let n = wanted.min(tile_rows).max(1);
    (0..n)
        .map(|k| {
            let (a, b) = (tile_rows * k / n, tile_rows * (k + 1) / n);
            Band { y0: a * i64::from(TILE_SIZE), y1: (b * i64::from(TILE_SIZE)).min(h) - 1 }
        })
        .collect()
}

/// `data` (rows of `width`) cut into the rows of each band, in order.
pub(crate) fn split_rows<'a, T>(mut data: &'a mut [T], width: usize, bands: &[Band]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bands.len());
    for b in bands {
        let rows = (b.y1 - b.y0 + 1).max(0) as usize;
        let n = (rows * width).min(data.len());
        let (head, tail) = std::mem::take(&mut data).split_at_mut(n);
        out.push(head);
        data = tail;
    }
    out
}

/// `f` of each item, in order, on `pool`'s threads when there is a pool and
/// more than one item (the scene crate's one switch between serial and pool).
pub(crate) fn map_bands<T: Send, R: Send>(
    pool: Option<&rayon::ThreadPool>,
    items: Vec<T>,
    f: impl Fn(T) -> R + Sync + Send,
) -> Vec<R> {
    match pool {
        Some(pool) if items.len() > 1 => {
            use rayon::prelude::*;
            // Every item a task a thread can steal: rayon's adaptive split
            // otherwise stops after a few halvings, and a thread whose half
            // was empty rows idled while the other ran the busy half's bands
            // one after another (a draw of a ball: 1.0x on two threads).
            pool.install(|| items.into_par_iter().with_max_len(1).map(f).collect())
        }
        _ => items.into_iter().map(f).collect(),
    }
}

/// Pass 2: the fragments of one draw that own their pixel in `depth`,
/// grouped into 2×2 quads: 4 consecutive fragments top-left, top-right,
/// bottom-left, bottom-right. Pixels of a quad outside the triangle, not
/// owned by it or outside the image are helper lanes, with the varyings
/// interpolated (extrapolated) at their pixel centre. A quad without a
/// visible pixel is dropped. Quads are emitted triangle by triangle, and
/// within a triangle in tile order (8×8-pixel tiles row-major; within a
/// tile, quads row-major). Nothing is emitted (and nothing counted) when
/// the camera is invalid or `depth` does not have the camera's size.
pub fn rasterize(
    mesh: &Mesh,
    draw: u32,
    camera: &Camera,
    depth: &DepthBuffer,
    options: &RasterOptions,
    stats: &mut RasterStats,
) -> Vec<Fragment> {
    rasterize_on(mesh, draw, camera, depth, options, stats, None).into_vec()
}

/// [`rasterize_kept`] keeping every value.
pub fn rasterize_on(
    mesh: &Mesh,
    draw: u32,
    camera: &Camera,
    depth: &DepthBuffer,
    options: &RasterOptions,
    stats: &mut RasterStats,
    pool: Option<&rayon::ThreadPool>,
) -> Fragments {
    rasterize_kept(mesh, draw, camera, depth, options, Kept::ALL, stats, pool)
}

/// [`rasterize`], interpolating only the values `kept` names, each band of
/// [`bands`] on one of `pool`'s threads. A band emits, triangle by
/// triangle, the quads of its rows of tiles, each run (one triangle's quads
/// in one band) straight into its place in the draw's order: triangle order
/// and, within a triangle, band order (top to bottom), which is the serial
/// tile order, so [`Fragments::iter`] and the counts are the same whatever
/// the pool.
#[allow(clippy::too_many_arguments)]
pub fn rasterize_kept(
    mesh: &Mesh,
    draw: u32,
    camera: &Camera,
    depth: &DepthBuffer,
    options: &RasterOptions,
    kept: Kept,
    stats: &mut RasterStats,
    pool: Option<&rayon::ThreadPool>,
) -> Fragments {
    // Every (triangle, band) run at its final size and place, from the depth
    // buffer's owners: the bands write straight into the draw's order, one
    // column a value, which the binding can then take as they are.
    let pass = DrawPass { mesh, draw, camera, depth, options, kept };
    rasterize_sized(&pass, stats, pool, |band| run_sizes(depth, band, draw))
}

/// One draw's rasterization, as each of its bands reads it.
struct DrawPass<'a> {
    mesh: &'a Mesh,
    draw: u32,
    camera: &'a Camera,
    depth: &'a DepthBuffer,
    options: &'a RasterOptions,
    kept: Kept,
}

/// [`rasterize_kept`] with each band's runs `size(band)`: (triangle,
/// fragments), by triangle. Should a band emit other runs than those (the
/// exact sizes never let it), the draw is rasterized again on one band,
/// whose fragments come in the draw's order as they are emitted.
fn rasterize_sized(
    pass: &DrawPass,
    stats: &mut RasterStats,
    pool: Option<&rayon::ThreadPool>,
    size: impl Fn(Band) -> Vec<(u32, usize)> + Sync + Send,
) -> Fragments {
    let (camera, kept, draw) = (pass.camera, pass.kept, pass.draw);
    if camera.validate().is_err() || !pass.depth.matches(camera) {
        return Fragments { kept, draw, ..Fragments::default() };
    }
    let bands = bands(camera.height, pool);
    let sizes = map_bands(pool, bands.clone(), size);
    // The draw's order: triangle by triangle, each band's run of it in band order.
    let mut order: Vec<Run> = Vec::new();
    for (b, runs) in sizes.iter().enumerate() {
        order.extend(runs.iter().map(|&(t, n)| Run { band: b, start: 0, end: n, triangle: t }));
    }
    order.sort_by_key(|r| (r.triangle, r.band));
    let mut len = 0;
    for r in &mut order {
        (r.start, r.end) = (len, len + r.end);
        len = r.end;
    }
    let mut pos: Vec<Pos> = bytemuck::allocation::zeroed_vec(len);
    let mut columns: Vec<Vec<f32>> = (0..kept.len()).map(|_| vec![0.0; len]).collect();
    // Each band's runs, by triangle: its pieces of the position and value columns.
    let mut pieces: Vec<Vec<Piece>> = bands.iter().map(|_| Vec::new()).collect();
    {
        let mut rest = &mut pos[..];
        let mut rest_columns: Vec<&mut [f32]> = columns.iter_mut().map(|c| &mut c[..]).collect();
        for r in &order {
            let n = r.end - r.start;
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(n);
            rest = tail;
            let values = rest_columns
                .iter_mut()
                .map(|c| {
                    let (head, tail) = std::mem::take(c).split_at_mut(n);
                    *c = tail;
                    head
                })
                .collect();
            pieces[r.band].push(Piece { triangle: r.triangle, pos: head, values });
        }
    }
    let outs = pieces.into_iter().map(BandOut::into_pieces).collect();
    let parts = emit_bands(pass, pool, &bands, outs);
    if parts.iter().any(|(out, _)| !out.exact()) {
        // Emitted runs other than the sizes said: once more, on one band.
        let band = Band { y0: 0, y1: i64::from(camera.height) - 1 };
        let grown = BandOut::Grown { pos: Vec::new(), values: vec![Vec::new(); kept.len()], runs: Vec::new() };
        // One band in, one out, as it went in.
        if let Some((BandOut::Grown { pos, values, runs }, [tri, quads])) =
            emit_bands(pass, None, &[band], vec![grown]).pop()
        {
            *stats += tri;
            *stats += quads;
            let mut at = 0;
            let runs = runs
                .iter()
                .map(|&(triangle, end)| Run { band: 0, start: std::mem::replace(&mut at, end), end, triangle })
                .collect();
            return Fragments { pos, columns: values, kept, draw, bands: vec![band], runs };
        }
    }
    // Counts: the first band's per-triangle ones, then every band's quad counts, in band order.
    let mut quad_stats = RasterStats::default();
    for (_, [tri, quads]) in &parts {
        *stats += *tri;
        quad_stats += *quads;
    }
    *stats += quad_stats;
    drop(parts);
    Fragments { pos, columns, kept, draw, bands, runs: order }
}

/// Rasterizes the draw by `bands`, band k into `outs[k]`: each band's
/// output, and its per-triangle counts (the first band's only) and quad
/// counts.
fn emit_bands<'a>(
    pass: &DrawPass,
    pool: Option<&rayon::ThreadPool>,
    bands: &[Band],
    outs: Vec<BandOut<'a>>,
) -> Vec<(BandOut<'a>, [RasterStats; 2])> {
    let tile = i64::from(TILE_SIZE);
    let first = bands[0];
    let projected = Projected::new(pass.mesh, pass.camera);
    let items: Vec<(Band, BandOut)> = bands.iter().copied().zip(outs).collect();
    map_bands(pool, items, |(band, mut out)| {
        // Per-triangle counts once, by the first band; quad counts by every band.
        let mut tri_stats = RasterStats::default();
        let mut quad_stats = RasterStats::default();
        let (bt0, bt1) = (band.y0.div_euclid(tile), band.y1.div_euclid(tile));
        let counted = (band == first).then_some(&mut tri_stats);
        // Each row's sub-triangle spans, for the triangle at hand (one buffer a band).
        let mut row_spans: Vec<[(i64, i64); MAX_POLY - 2]> = Vec::new();
        for_each_triangle(pass.mesh, &projected, pass.camera, pass.options, counted, band, |t, setup| {
            let packed = Packed::new(setup, pass.kept);
            out.start_triangle(t);
            let (qx0, qy0) = (setup.x0 & !1, setup.y0 & !1);
            let (ty0, ty1) = (setup.y0.div_euclid(tile).max(bt0), setup.y1.div_euclid(tile).min(bt1));
            let row0 = (ty0 * tile).max(qy0);
            row_spans.clear();
            row_spans.extend((row0..=(ty1 * tile + tile - 1).min(setup.y1 + 1)).map(|y| setup.spans(y)));
            let sample = |x: i64, y: i64| setup.sample_in(row_spans.get(usize::try_from(y - row0).ok()?)?, x, y);
            let triangle = Triangle { t, setup, packed: &packed };
            for ty in ty0..=ty1 {
                // Only the tiles some row of this tile row's spans reaches.
                let rows = ((ty * tile).max(row0) - row0) as usize..((ty * tile + tile) - row0).max(0) as usize;
                let (lo, hi) = setup.union(&row_spans[rows.start.min(row_spans.len())..rows.end.min(row_spans.len())]);
                if lo > hi {
                    continue;
                }
                for tx in setup.x0.max(lo).div_euclid(tile)..=setup.x1.min(hi).div_euclid(tile) {
                    let mut qy = (ty * tile).max(qy0);
                    while qy <= (ty * tile + tile - 1).min(setup.y1) {
                        let mut qx = (tx * tile).max(qx0);
                        while qx <= (tx * tile + tile - 1).min(setup.x1) {
                            emit_quad(pass, &triangle, &sample, (qx, qy), &mut quad_stats, &mut out);
                            qx += 2;
                        }
                        qy += 2;
                    }
                }
            }
            out.end_triangle(t);
        });
        (out, [tri_stats, quad_stats])
    })
}

/// The triangle a band emits quads of: its index, setup and packed attributes.
struct Triangle<'a> {
    t: u32,
    setup: &'a Setup,
    packed: &'a Packed,
}

/// One (triangle, band) run's place in the draw's order: its positions and
/// each kept value's column.
struct Piece<'a> {
    triangle: u32,
    pos: &'a mut [Pos],
    values: Vec<&'a mut [f32]>,
}

/// Where a band writes its fragments.
enum BandOut<'a> {
    /// Into its runs' places in the draw's order, triangle by triangle, each
    /// sized exactly: a fragment that does not fit, or a run left short,
    /// makes the band inexact. `at` is the piece of the triangle at hand,
    /// `n` how many of it are written, `next` the piece after it.
    Pieces { pieces: Vec<Piece<'a>>, at: Option<usize>, n: usize, next: usize, exact: bool },
    /// Onto the end of vectors of its own, with the (triangle, end) of each
    /// run: the one-band rerun, whose emission order is the draw's order.
    Grown { pos: Vec<Pos>, values: Vec<Vec<f32>>, runs: Vec<(u32, usize)> },
}

impl<'a> BandOut<'a> {
    fn into_pieces(pieces: Vec<Piece<'a>>) -> Self {
        BandOut::Pieces { pieces, at: None, n: 0, next: 0, exact: true }
    }

    /// Triangle `t`'s fragments come next (triangles come in order).
    fn start_triangle(&mut self, t: u32) {
        if let BandOut::Pieces { pieces, at, n, next, .. } = self {
            *n = 0;
            *at = (pieces.get(*next).map(|p| p.triangle) == Some(t)).then(|| {
                *next += 1;
                *next - 1
            });
        }
    }

    fn end_triangle(&mut self, t: u32) {
        match self {
            BandOut::Pieces { pieces, at, n, exact, .. } => *exact &= *n == at.map_or(0, |k| pieces[k].pos.len()),
            BandOut::Grown { pos, runs, .. } => {
                if runs.last().map_or(0, |r| r.1) < pos.len() {
                    runs.push((t, pos.len()));
                }
            }
        }
    }

    /// A fragment at `p` with its kept values.
    fn push(&mut self, p: Pos, kept_values: &[f32]) {
        match self {
            BandOut::Pieces { pieces, at, n, exact, .. } => {
                let slot = at.and_then(|k| {
                    let piece = &mut pieces[k];
                    *piece.pos.get_mut(*n)? = p;
                    for (column, &v) in piece.values.iter_mut().zip(kept_values) {
                        column[*n] = v;
                    }
                    Some(())
                });
                *exact &= slot.is_some();
                *n += 1;
            }
            BandOut::Grown { pos, values, .. } => {
                pos.push(p);
                for (column, &v) in values.iter_mut().zip(kept_values) {
                    column.push(v);
                }
            }
        }
    }

    /// Whether every piece was filled exactly (a grown band always is).
    fn exact(&self) -> bool {
        match self {
            BandOut::Pieces { pieces, next, exact, .. } => *exact && *next == pieces.len(),
            BandOut::Grown { .. } => true,
        }
    }
}

/// How many fragments [`emit_quad`] emits for each triangle of `draw` in the
/// rows of `band`, by triangle: four for each aligned 2×2 quad and triangle
/// of the draw that owns one of its pixels in the depth buffer (only those
/// quads have a visible lane).
fn run_sizes(depth: &DepthBuffer, band: Band, draw: u32) -> Vec<(u32, usize)> {
    let (w, h) = (depth.width as usize, depth.height as usize);
    let (y0, y1) = (band.y0.max(0) as usize, (band.y1 + 1).clamp(0, h as i64) as usize);
    // (triangle, fragments), one entry a change of triangle along the rows,
    // merged by triangle at the end.
    let mut runs: Vec<(u32, usize)> = Vec::new();
    // Bands start on even rows (whole tiles), so their quads are their own.
    for qy in (y0..y1).step_by(2) {
        let top = &depth.owner[qy * w..qy * w + w];
        let bottom = if qy + 1 < h { &depth.owner[(qy + 1) * w..(qy + 2) * w] } else { &[][..] };
        for qx in (0..w).step_by(2) {
            let owners = [top.get(qx), top.get(qx + 1), bottom.get(qx), bottom.get(qx + 1)];
            let mut seen: [Option<u32>; 4] = [None; 4];
            for (k, o) in owners.iter().enumerate() {
                if let Some(&(d, t)) = o {
                    if d == draw && !seen[..k].contains(&Some(t)) {
                        seen[k] = Some(t);
                        match runs.last_mut() {
                            Some((last, n)) if *last == t => *n += 4,
                            _ => runs.push((t, 4)),
                        }
                    }
                }
            }
        }
    }
    runs.sort_by_key(|r| r.0);
    runs.dedup_by(|later, kept| {
        later.0 == kept.0 && {
            kept.1 += later.1;
            true
        }
    });
    runs
}

/// One draw's fragments in the draw's order (triangle by triangle, each
/// band's run of a triangle in band order), as [`rasterize_kept`]'s bands
/// wrote them: a fragment is its [`Pos`] and its [`Kept`] values, one
/// column a value.
#[derive(Clone, Debug, Default)]
pub struct Fragments {
    pos: Vec<Pos>,
    /// One column a kept value, in [`Kept`]'s order.
    columns: Vec<Vec<f32>>,
    kept: Kept,
    draw: u32,
    /// Each band's rows.
    bands: Vec<Band>,
    /// In the draw's order.
    runs: Vec<Run>,
}

/// Fragments `start..end` of the draw's order: band `band`'s quads of
/// triangle `triangle`.
#[derive(Clone, Copy, Debug)]
struct Run {
    band: usize,
    start: usize,
    end: usize,
    triangle: u32,
}

/// Consecutive fragments of one run, in the draw's order.
#[derive(Clone, Copy, Debug)]
pub struct FragmentSlice<'a> {
    pub pos: &'a [Pos],
    fragments: &'a Fragments,
    /// Where `pos` starts in the draw's order.
    start: usize,
    triangle: u32,
}

impl<'a> FragmentSlice<'a> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Component `c` of every fragment ([`Kept`]'s numbering: 0..11 the
    /// attributes, 11 depth), or `None` if the draw did not keep it.
    pub fn component(&self, c: usize) -> Option<&'a [f32]> {
        let column = self.fragments.columns.get(self.fragments.kept.slot(c)?)?;
        column.get(self.start..self.start + self.len())
    }

    /// Every fragment with every value (0 for those not kept), each value's
    /// column found once.
    pub fn iter(&self) -> impl Iterator<Item = Fragment> + 'a {
        let (this, components) = (*self, self.components());
        (0..self.len()).map(move |i| this.fragment(&components, i))
    }

    /// Each component's values ([`FragmentSlice::component`]).
    fn components(&self) -> [Option<&'a [f32]>; NATTR + 1] {
        std::array::from_fn(|c| self.component(c))
    }

    /// Fragment `i`, its values from `components`.
    fn fragment(&self, components: &[Option<&[f32]>; NATTR + 1], i: usize) -> Fragment {
        let p = self.pos[i];
        let value = |c: usize| components[c].map_or(0.0, |column| column[i]);
        let v3 = |c: usize| Vec3::new(value(c), value(c + 1), value(c + 2));
        Fragment {
            x: u32::from(p.x),
            y: u32::from(p.y),
            depth: value(attr::DEPTH),
            helper: p.helper,
            world_pos: v3(attr::WORLD_POS),
            normal: v3(attr::NORMAL),
            uv: Vec2::new(value(attr::UV), value(attr::UV + 1)),
            tangent: v3(attr::TANGENT),
            draw: self.fragments.draw,
            triangle: self.triangle,
        }
    }
}

impl Fragments {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The values each fragment keeps.
    pub fn kept(&self) -> Kept {
        self.kept
    }

    /// Every fragment's position, in the draw's order.
    pub fn positions(&self) -> &[Pos] {
        &self.pos
    }

    /// Component `c`'s column ([`Kept`]'s numbering), in the draw's order,
    /// taken out of the fragments (which then read it as 0s): for a binding
    /// that hands it to the batch as it is.
    pub fn take_component(&mut self, c: usize) -> Option<Vec<f32>> {
        let slot = self.kept.slot(c)?;
        let column = std::mem::take(self.columns.get_mut(slot)?);
        (column.len() == self.len()).then_some(column)
    }

    /// Frees the values, keeping the positions (all that compositing
    /// reads): for a caller done with them once they are bound, so that
    /// later allocations can take their memory. The fragments keep nothing
    /// after it ([`Kept::NONE`]).
    pub fn drop_values(&mut self) {
        self.columns = Vec::new();
        self.kept = Kept::NONE;
    }

    fn slice(&self, r: &Run, range: std::ops::Range<usize>) -> FragmentSlice<'_> {
        FragmentSlice { pos: &self.pos[range.clone()], fragments: self, start: range.start, triangle: r.triangle }
    }

    /// Every fragment, in the draw's order.
    pub fn iter(&self) -> impl Iterator<Item = Fragment> + '_ {
        self.runs.iter().flat_map(|r| self.slice(r, r.start..r.end).iter())
    }

    /// The fragments in the draw's order, in one vector.
    pub fn into_vec(self) -> Vec<Fragment> {
        self.iter().collect()
    }

    /// The fragments `range` of the draw's order, as slices in that order.
    pub fn slices(&self, range: std::ops::Range<usize>) -> impl Iterator<Item = FragmentSlice<'_>> + '_ {
        let k = self.runs.partition_point(|r| r.end <= range.start);
        self.runs[k..].iter().map_while(move |r| {
            let (a, b) = (range.start.max(r.start), range.end.min(r.end));
            (a < b).then(|| self.slice(r, a..b))
        })
    }

    /// Each band's rows, with its runs in the draw's order: (the index of
    /// the run's first fragment in that order, its fragments).
    pub fn by_band(&self) -> impl Iterator<Item = (Band, impl Iterator<Item = (usize, FragmentSlice<'_>)> + '_)> + '_ {
        self.bands.iter().enumerate().map(move |(b, band)| {
            (
                *band,
                self.runs.iter().filter(move |r| r.band == b).map(move |r| (r.start, self.slice(r, r.start..r.end))),
            )
        })
    }

    /// The runs of the bands that meet rows `rows` (a band's helper lanes
    /// may lie below its rows): the index of each run's first fragment in
    /// the draw's order, and the run's positions.
    pub fn runs_in_rows(&self, rows: Band) -> impl Iterator<Item = (usize, &[Pos])> + '_ {
        self.by_band()
            .filter(move |(band, _)| band.y1 >= rows.y0 && band.y0 <= rows.y1)
            .flat_map(|(_, runs)| runs.map(|(first, run)| (first, run.pos)))
    }
}

impl PartialEq for Fragments {
    /// The same fragments in the same order, however they are banded.
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

/// Emits the 2×2 quad at (qx, qy) of `triangle` into `out` if one of its
/// pixels is the triangle's in the depth buffer: the covered lanes'
/// samples, the others as helper lanes extrapolated from the reference
/// sub-triangle, with the kept values of each.
fn emit_quad(
    pass: &DrawPass,
    triangle: &Triangle,
    sample: &impl Fn(i64, i64) -> Option<Sample>,
    (qx, qy): (i64, i64),
    stats: &mut RasterStats,
    out: &mut BandOut,
) {
    let (w, h) = (i64::from(pass.camera.width), i64::from(pass.camera.height));
    let Triangle { t, setup, packed } = *triangle;
    let pixels = [(qx, qy), (qx + 1, qy), (qx, qy + 1), (qx + 1, qy + 1)];
    let mut lanes: [(Option<Sample>, bool); 4] = [(None, false); 4];
    for (lane, &(x, y)) in lanes.iter_mut().zip(&pixels) {
        if x >= w || y >= h || x < setup.x0 || x > setup.x1 || y < setup.y0 || y > setup.y1 {
            continue;
        }
        if let Some(s) = sample(x, y) {
            stats.pixels_covered += 1;
            let visible = pass.depth.owner[y as usize * w as usize + x as usize] == (pass.draw, t);
            if !visible {
                stats.depth_rejected += 1;
            }
            *lane = (Some(s), visible);
        }
    }
    let visible = lanes.iter().filter(|l| l.1).count() as u64;
    if visible == 0 {
        return;
    }
    stats.quads += 1;
    stats.fragments += visible;
    stats.helper_lanes += 4 - visible;
    let (kept, affine) = (pass.kept, pass.options.affine);
    let n = kept.len();
    // The kept attributes, then depth if kept (its bit is the highest).
    let mut values = [0.0f32; PACK + 1];
    for (&(sample, visible), &(x, y)) in lanes.iter().zip(&pixels) {
        let (sub, b, depth) = match sample {
            Some(s) => (&setup.subs[s.sub], s.b, Some(s.depth)),
            None => {
                let sub = &setup.subs[setup.reference];
                (sub, sub.barycentrics(x, y, sub.edge_values(x, y)), None)
            }
        };
        setup.varyings(sub, b, affine, packed, &mut values);
        if kept.contains(Kept::DEPTH) {
            // A helper lane's depth is extrapolated, unclamped.
            values[n - 1] = depth.unwrap_or_else(|| to_f32(setup.depth_at(sub, b)));
        }
        // Pixels are in [0, MAX_DIMENSION]: quads start inside the image.
        out.push(Pos { x: x as u16, y: y as u16, helper: !visible }, &values[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::strategy::Strategy;

    /// The draw as emitted on one band with no sizes given (the rerun's
    /// path), so without `run_sizes`: the oracle of the sized path.
    fn emitted(pass: &DrawPass) -> Fragments {
        rasterize_sized(pass, &mut RasterStats::default(), None, |_| Vec::new())
    }

    /// Each (triangle, run) the emission makes, as `run_sizes` counts it for
    /// the whole image.
    fn emitted_runs(f: &Fragments) -> Vec<(u32, usize)> {
        f.runs.iter().map(|r| (r.triangle, r.end - r.start)).collect()
    }

    /// `run_sizes` counts what the emission makes, triangle by triangle, and
    /// sizes each (triangle, band) run exactly, so no banded draw falls back
    /// to one band and its fragments are the emission's: on scenes with
    /// overlapping draws (several triangles of a draw meeting in one quad),
    /// at sizes with odd rows and columns, in one band and in many.
    #[test]
    fn each_run_is_allocated_at_its_size() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().ok();
        let mut bands_checked = 0;
        for scene in ["programs/scenes/shadow.scene.json", "tests/data/scenes/two_programs.scene.json"] {
            let Ok(s) = crate::scene::load_scene(&root.join(scene)) else { panic!("{scene} loads") };
            let meshes: Vec<&Mesh> = s.meshes.iter().map(|m| &m.mesh).collect();
            for (width, height) in [(s.camera.width, s.camera.height), (37, 53), (131, 97)] {
                let camera = Camera { view_proj: s.camera.view_proj(), width, height };
                let options = RasterOptions { affine: false, cull_back_faces: false };
                let depth = depth_prepass_on(&meshes, &camera, &options, None);
                let whole = Band { y0: 0, y1: i64::from(height) - 1 };
                for (d, m) in meshes.iter().enumerate() {
                    let draw = d as u32;
                    let pass =
                        DrawPass { mesh: m, draw, camera: &camera, depth: &depth, options: &options, kept: Kept::ALL };
                    let want = emitted(&pass);
                    let what = format!("{scene} {width}x{height} draw {d}");
                    assert_eq!(emitted_runs(&want), run_sizes(&depth, whole, draw), "{what}");
                    for pool in [None, pool.as_ref()] {
                        let f = rasterize_on(m, draw, &camera, &depth, &options, &mut RasterStats::default(), pool);
                        assert_eq!(f.bands.len(), bands(height, pool).len(), "{what}: fell back");
                        assert!(f == want, "{what}: the sized bands' fragments");
                        bands_checked +=
                            f.by_band().map(|(_, mut runs)| usize::from(runs.next().is_some())).sum::<usize>();
                    }
                }
            }
        }
        assert!(bands_checked > 20, "{bands_checked} bands with fragments");
    }

    /// The scalar definition the packed interpolation must match bit for
    /// bit: attribute k on its own, in f64, rounded by `to_f32`.
    fn scalar_varyings(setup: &Setup, sub: &SubTri, b: [f64; 3], affine: bool, kept: Kept) -> Vec<f32> {
        let v = sub.v.map(|k| &setup.verts[k]);
        let den = (b[0] * v[0].inv_w + b[1] * v[1].inv_w + b[2] * v[2].inv_w).max(0.5 * setup.min_inv_w);
        (0..NATTR)
            .filter(|&k| kept.0 & (1 << k) != 0)
            .map(|k| {
                to_f32(if affine {
                    b[0] * v[0].a[k] + b[1] * v[1].a[k] + b[2] * v[2].a[k]
                } else {
                    (b[0] * v[0].aw[k] + b[1] * v[1].aw[k] + b[2] * v[2].aw[k]) / den
                })
            })
            .collect()
    }

    proptest::proptest! {
        /// Packed interpolation gives, for every kept subset, each
        /// attribute's bits as the scalar definition does, on attributes and
        /// barycentrics that overflow f32, are infinite, NaN, zero or tiny.
        #[test]
        fn packed_interpolation_is_the_scalar_definition(
            attributes in proptest::collection::vec(
                proptest::prop_oneof![
                    -1e3f64..1e3,
                    proptest::num::f64::ANY,
                    proptest::sample::select(vec![0.0, -0.0, 1e300, -1e300, f64::MIN_POSITIVE, 3.4028235e38]),
                ],
                3 * NATTR,
            ),
            inv_w in proptest::array::uniform3(1e-3f64..10.0),
            b in proptest::array::uniform3(proptest::prop_oneof![-2.0f64..2.0, proptest::num::f64::ANY]),
            kept_bits in 0u16..(1 << NATTR),
            affine: bool,
        ) {
            let mut setup = Setup::new();
            for (i, v) in setup.verts.iter_mut().take(3).enumerate() {
                v.inv_w = inv_w[i];
                for k in 0..NATTR {
                    v.a[k] = attributes[i * NATTR + k];
                    v.aw[k] = v.a[k] * inv_w[i];
                }
            }
            setup.min_inv_w = inv_w.iter().copied().fold(f64::INFINITY, f64::min);
            let sub = SubTri { v: [0, 1, 2], ..SubTri::default() };
            let kept = Kept(kept_bits);
            let packed = Packed::new(&setup, kept);
            let mut out = [0.0f32; PACK + 1];
            setup.varyings(&sub, b, affine, &packed, &mut out);
            let want = scalar_varyings(&setup, &sub, b, affine, kept);
            let got = &out[..want.len()];
            proptest::prop_assert!(
                got.iter().map(|x| x.to_bits()).eq(want.iter().map(|x| x.to_bits())),
                "{got:?} != {want:?}"
            );
        }

        /// The row spans find, for every pixel around each triangle's
        /// bounding box, the sample the per-pixel definition finds (the same
        /// sub-triangle, edge values and depth), for triangles anywhere
        /// around the camera, clipped by the near plane into several.
        #[test]
        fn row_spans_give_every_pixel_its_sample(
            corners in proptest::collection::vec(proptest::array::uniform3(-4.0f32..4.0), 3..9),
            size in 5u32..40,
        ) {
            let vertices = corners
                .iter()
                .map(|&[x, y, z]| crate::mesh::Vertex {
                    position: Vec3::new(x, y, z),
                    normal: Vec3::Y,
                    uv: glam::Vec2::ZERO,
                    tangent: Vec3::X,
                })
                .collect();
            let n = corners.len() as u32;
            let indices = (1..n - 1).flat_map(|k| [0, k, k + 1]).collect();
            let mesh = Mesh { vertices, indices };
            let view_proj = glam::Mat4::perspective_rh(1.0, 1.0, 0.1, 20.0)
                * glam::Mat4::look_at_rh(Vec3::new(0.5, 0.7, 2.0), Vec3::ZERO, Vec3::Y);
            let camera = Camera { view_proj, width: size, height: size + 3 };
            let options = RasterOptions { affine: false, cull_back_faces: false };
            let band = Band { y0: 0, y1: i64::from(size + 3) - 1 };
            let projected = Projected::new(&mesh, &camera);
            for_each_triangle(&mesh, &projected, &camera, &options, None, band, |_, setup| {
                for y in setup.y0 - 2..=setup.y1 + 2 {
                    let spans = setup.spans(y);
                    for x in setup.x0 - 2..=setup.x1 + 2 {
                        let k = spans[..setup.nsubs].iter().position(|&(a, b)| a <= x && x <= b);
                        let by_span = k.and_then(|k| {
                            let sub = &setup.subs[k];
                            setup.sample_of(k, sub, x, y, sub.edge_values(x, y))
                        });
                        let by_pixel = setup.sample(x, y);
                        let key = |s: Option<Sample>| s.map(|s| (s.sub, s.b.map(f64::to_bits), s.depth.to_bits()));
                        assert_eq!(key(by_span), key(by_pixel), "pixel ({x}, {y})");
                    }
                }
            });
        }
    }

    proptest::proptest! {
        /// The 64-bit path of `div_euclid_positive` gives the 128-bit
        /// quotient: numerators and divisors at, around and beyond the i64
        /// bounds, of both signs (divisors positive, as the caller's are).
        #[test]
        fn div_euclid_positive_is_the_128_bit_quotient(
            n in proptest::prop_oneof![
                proptest::prelude::any::<i64>().prop_map(i128::from),
                proptest::prelude::any::<i128>(),
                (-3i128..=3).prop_map(|k| i128::from(i64::MIN) + k),
                (-3i128..=3).prop_map(|k| i128::from(i64::MAX) + k),
            ],
            d in proptest::prop_oneof![
                (1i128..=1 << 20),
                (1i64..=i64::MAX).prop_map(i128::from),
                (1i128..=i128::MAX),
                (-2i128..=2).prop_map(|k| i128::from(i64::MAX) + k).prop_filter("positive", |d| *d > 0),
            ],
        ) {
            proptest::prop_assert_eq!(div_euclid_positive(n, d), n.div_euclid(d));
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// On random meshes of overlapping triangles (two draws, triangles
        /// clipped by the near plane, slivers, some off screen), the run
        /// sizes from the depth buffer are what the emission makes, the
        /// sized path does not fall back to one band, and its fragments are
        /// the emission's, serially and on a pool of 3 (with the same
        /// counts), with any kept subset.
        #[test]
        fn run_sizes_are_exact_on_random_meshes(
            corners in proptest::collection::vec(proptest::array::uniform3(-3.0f32..3.0), 6..30),
            width in 3u32..70,
            height in 3u32..70,
            kept_bits in 0u16..(1 << (NATTR + 1)),
        ) {
            let mesh = |part: &[[f32; 3]]| {
                let vertices = part
                    .iter()
                    .enumerate()
                    .map(|(i, &[x, y, z])| crate::mesh::Vertex {
                        position: Vec3::new(x, y, z),
                        normal: Vec3::new(x, 1.0, z),
                        uv: glam::Vec2::new(x, i as f32),
                        tangent: Vec3::new(1.0, y, 0.0),
                    })
                    .collect();
                let n = part.len() as u32 / 3 * 3;
                Mesh { vertices, indices: (0..n).collect() }
            };
            let (a, b) = corners.split_at(corners.len() / 2);
            let meshes = [mesh(a), mesh(b)];
            let refs: Vec<&Mesh> = meshes.iter().collect();
            let view_proj = glam::Mat4::perspective_rh(1.0, width as f32 / height as f32, 0.1, 20.0)
                * glam::Mat4::look_at_rh(Vec3::new(0.5, 0.7, 2.0), Vec3::ZERO, Vec3::Y);
            let camera = Camera { view_proj, width, height };
            let options = RasterOptions { affine: false, cull_back_faces: false };
            let depth = depth_prepass_on(&refs, &camera, &options, None);
            let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().ok();
            let kept = Kept(kept_bits);
            let whole = Band { y0: 0, y1: i64::from(height) - 1 };
            for (d, m) in meshes.iter().enumerate() {
                let draw = d as u32;
                let pass = DrawPass { mesh: m, draw, camera: &camera, depth: &depth, options: &options, kept };
                let want = emitted(&pass);
                proptest::prop_assert_eq!(emitted_runs(&want), run_sizes(&depth, whole, draw));
                let mut serial_stats = RasterStats::default();
                let serial = rasterize_kept(m, draw, &camera, &depth, &options, kept, &mut serial_stats, None);
                let mut stats = RasterStats::default();
                let banded = rasterize_kept(m, draw, &camera, &depth, &options, kept, &mut stats, pool.as_ref());
                proptest::prop_assert_eq!(banded.bands.len(), bands(height, pool.as_ref()).len());
                proptest::prop_assert!(banded == want && serial == want);
                proptest::prop_assert_eq!(stats, serial_stats);
            }
        }
    }

    /// Runs sized wrong change nothing: whether too short, too long,
    /// missing or for a triangle that emits nothing there, the draw is
    /// rasterized again on one band, with the same fragments and counts.
    #[test]
    fn wrongly_sized_runs_give_the_same_fragments() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let Ok(s) = crate::scene::load_scene(&root.join("programs/scenes/shadow.scene.json")) else { panic!("loads") };
        let meshes: Vec<&Mesh> = s.meshes.iter().map(|m| &m.mesh).collect();
        let camera = Camera { view_proj: s.camera.view_proj(), width: 61, height: 45 };
        let options = RasterOptions { affine: false, cull_back_faces: false };
        let depth = depth_prepass_on(&meshes, &camera, &options, None);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().ok();
        for pool in [None, pool.as_ref()] {
            // The one-band rerun carries the values a fragment keeps, however many.
            for (d, m) in meshes.iter().enumerate() {
                for kept in [Kept::ALL, Kept::UV.union(Kept::DEPTH), Kept::NONE] {
                    let mut want_stats = RasterStats::default();
                    let want = rasterize_kept(m, d as u32, &camera, &depth, &options, kept, &mut want_stats, pool);
                    let exact = |band| run_sizes(&depth, band, d as u32);
                    for k in 0..5 {
                        let size = |b| {
                            let mut runs = exact(b);
                            match (k, runs.len()) {
                                (0, _) => runs.clear(),
                                (1, _) => runs.iter_mut().for_each(|r| r.1 /= 2),
                                (2, _) => runs.iter_mut().for_each(|r| r.1 += 4),
                                (3, n) if n > 1 => drop(runs.remove(n / 2)),
                                _ => runs.push((u32::MAX - 1, 4)),
                            }
                            runs
                        };
                        let mut got_stats = RasterStats::default();
                        let pass = DrawPass {
                            mesh: m,
                            draw: d as u32,
                            camera: &camera,
                            depth: &depth,
                            options: &options,
                            kept,
                        };
                        let got = rasterize_sized(&pass, &mut got_stats, pool, size);
                        assert!(got == want, "draw {d}, sizing {k}, {kept:?}");
                        assert_eq!(got_stats, want_stats);
                    }
                    assert!(!want.is_empty() || d > 0);
                }
            }
        }
    }
}
