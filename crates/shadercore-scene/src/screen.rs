//! Screen-space triangles shaded as a stream: a tiled rasterizer that writes
//! each group's interpolated inputs straight into a context's registers, runs
//! the program, and writes the group's pixels into the framebuffer. Memory is
//! the framebuffer plus one context per thread, whatever the fragment count.
//!
//! This is how the peer rasterizers (Mesa's softpipe and llvmpipe) work, and
//! what `shadercore screen` measures against them: generate the fragments,
//! shade them, write the framebuffer.
//!
//! - Positions are normalized device coordinates (x right, y up, as GL); the
//!   image is stored top row first, so image row r is GL row height−1−r.
//! - Coverage: fixed point with 8 sub-pixel bits, sampled at pixel centres,
//!   with the top-left rule, so two triangles sharing an edge never both
//!   cover a pixel and never both miss it.
//! - Inputs are interpolated linearly in screen space (GL's `noperspective`;
//!   the same as perspective-correct for the peer's w = 1 quad) at pixel
//!   centres. Each pixel's value depends on its coordinates only, never on
//!   the group it falls in, so outputs are the same at every lane count.
//! - A group is a block of aligned 2×2 quads (8×8 pixels at 64 lanes); the
//!   uncovered pixels of a partly covered quad are helper lanes, as on a GPU.
//! - Triangles are drawn in order with no depth test; later ones overwrite.
//! - Bands of blocks run in parallel; every band's work and counts are the
//!   same whatever the thread count, and counts are integer sums.

use crate::raster::narrow_to_edge;
use shadercore_batch::image::to_u8_x8;
use shadercore_batch::json::{self, At, JsonError};
use shadercore_core::cycle::{GroupStream, Observer};
use shadercore_core::exec::CHUNK;
use shadercore_core::{Batch, Context, Counts, CycleConfig, CycleStats, Kernel, RunConfig, RunError, Stats};
use shadercore_isa::INPUT_REGISTERS;
use shadercore_texture::Texture;
use std::path::Path;
use wide::{f32x8, i32x8};

/// The largest framebuffer side accepted.
pub const MAX_SIDE: u64 = 16_384;
/// The most vertices and triangles a screen file may hold.
pub const MAX_VERTICES: usize = 1 << 20;

/// A screen file: triangles with per-vertex inputs, and the uniforms.
#[derive(Clone, Debug)]
pub struct Screen {
    pub width: u32,
    pub height: u32,
    /// Normalized device coordinates per vertex.
    pub positions: Vec<[f32; 2]>,
    pub triangles: Vec<[u32; 3]>,
    /// `(register, one value per vertex)`.
    pub inputs: Vec<(u8, Vec<f32>)>,
    /// Constants, textures and samplers (no fragments).
    pub uniforms: Batch,
}

/// Reads a screen file; texture files are found relative to it.
pub fn load_screen(path: &Path) -> Result<Screen, JsonError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| JsonError {
        file: file.clone(),
        path: String::new(),
        message: format!("cannot read the screen file: {e}"),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_screen(&file, &text, &base)
}

/// Parses a screen file's JSON; `base` is the folder texture files are relative to.
pub fn parse_screen(file: &str, text: &str, base: &Path) -> Result<Screen, JsonError> {
    let root = json::parse(file, text)?;
    let at = At::root(file);
    let top = at
        .object(&root, &["width", "height", "positions", "triangles", "inputs", "constants", "textures", "samplers"])?;
    let need = |k: &str| top.get(k).ok_or_else(|| at.err(format!("missing \"{k}\"")));
    let width = at.field("width").uint(need("width")?, 1..=MAX_SIDE)? as u32;
    let height = at.field("height").uint(need("height")?, 1..=MAX_SIDE)? as u32;

    let at_p = at.field("positions");
    let list = at_p.array(need("positions")?)?;
    if list.len() > MAX_VERTICES {
        return Err(at_p.err(format!("{} vertices, more than the limit of {MAX_VERTICES}", list.len())));
    }
    let mut positions = Vec::with_capacity(list.len());
    for (i, p) in list.iter().enumerate() {
        let at = at_p.index(i);
        let xy = at.f32_array(p, Some(2))?;
        if !xy.iter().all(|x| x.is_finite()) {
            return Err(at.err("a position must be finite"));
        }
        positions.push([xy[0], xy[1]]);
    }

    let at_t = at.field("triangles");
    let list = at_t.array(need("triangles")?)?;
    if list.len() > MAX_VERTICES {
        return Err(at_t.err(format!("{} triangles, more than the limit of {MAX_VERTICES}", list.len())));
    }
    let mut triangles = Vec::with_capacity(list.len());
    for (i, t) in list.iter().enumerate() {
        let at = at_t.index(i);
        let idx = at.array(t)?;
        if idx.len() != 3 {
            return Err(at.err(format!("a triangle has 3 vertex indices, found {}", idx.len())));
        }
        let mut tri = [0u32; 3];
        for (k, v) in idx.iter().enumerate() {
            let n = positions.len() as u64;
            if n == 0 {
                return Err(at.index(k).err("a vertex index, but \"positions\" is empty"));
            }
            tri[k] = at.index(k).uint(v, 0..=n - 1)? as u32;
        }
        triangles.push(tri);
    }

    let mut inputs = Vec::new();
    if let Some(v) = top.get("inputs") {
        let at = at.field("inputs");
        let serde_json::Value::Object(map) = v else {
            return Err(at.expected("an object of input registers", v));
        };
        for (key, column) in map {
            let Some(i) = register_index(key) else {
                return Err(at.field(key).err(format!("unknown register: inputs are v0..v{}", INPUT_REGISTERS - 1)));
            };
            inputs.push((i as u8, at.field(key).f32_array(column, Some(positions.len()))?));
        }
    }
    inputs.sort_by_key(|(r, _)| *r);
    let mut uniforms = Batch::new(0);
    shadercore_batch::parse_uniforms(&at, top, base, &mut uniforms)?;
    Ok(Screen { width, height, positions, triangles, inputs, uniforms })
}

fn register_index(key: &str) -> Option<usize> {
    let digits = key.strip_prefix('v')?;
    if digits.is_empty() || digits.len() > 2 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    if digits.len() == 2 && digits.starts_with('0') {
        return None;
    }
    let i: usize = digits.parse().ok()?;
    (i < INPUT_REGISTERS as usize).then_some(i)
}

/// Sub-pixel bits of the fixed-point coverage test.
const SUBPIXEL: i64 = 256;

/// One input's plane over the image: value = v0 + dx·(x − x0) + dy·(y − y0).
#[derive(Clone, Copy, Debug, Default)]
struct Plane {
    v0: f32,
    dx: f32,
    dy: f32,
}

/// A triangle ready to rasterize, in image pixel coordinates (y down).
#[derive(Clone, Copy)]
struct Setup {
    /// Edge functions in fixed point: e(x, y) = a·x + b·y + c, ≥ 0 inside
    /// (after the top-left bias), for x, y in sub-pixel units. Vertices are
    /// clamped to ±2^40 sub-pixels, so a and b take 42 bits, c and the sums
    /// up to 84: they are evaluated in i128 (one 64×64→128 multiply each).
    edges: [(i64, i64, i128); 3],
    /// The same edges in i64, when every value on the image fits (any
    /// triangle within a few thousand images' widths of the screen): one
    /// multiply-add each instead of a 128-bit one.
    narrow: Option<[(i64, i64, i64); 3]>,
    /// Pixel bounds, clipped to the image: [x0, x1) × [y0, y1).
    bounds: (u32, u32, u32, u32),
    origin: (f32, f32),
    planes: [Plane; INPUT_REGISTERS as usize],
}

fn setup(screen: &Screen, tri: [u32; 3]) -> Option<Setup> {
    let (w, h) = (screen.width as f64, screen.height as f64);
    let pix = |i: u32| -> (f64, f64) {
        let [x, y] = screen.positions[i as usize];
        ((x as f64 + 1.0) * 0.5 * w, (1.0 - y as f64) * 0.5 * h)
    };
    let mut idx = tri;
    let mut p = idx.map(pix);
    let fixed = |q: (f64, f64)| -> (i64, i64) {
        let c = |v: f64| (v * SUBPIXEL as f64).round().clamp(-(1i64 << 40) as f64, (1i64 << 40) as f64) as i64;
        (c(q.0), c(q.1))
    };
    let mut f = p.map(fixed);
    let wide = |v: i64| v as i128;
    let area = wide(f[1].0 - f[0].0) * wide(f[2].1 - f[0].1) - wide(f[1].1 - f[0].1) * wide(f[2].0 - f[0].0);
    if area == 0 {
        return None;
    }
    if area < 0 {
        idx.swap(1, 2);
        p.swap(1, 2);
        f.swap(1, 2);
    }
    let mut edges = [(0, 0, 0); 3];
    for k in 0..3 {
        let (a, b) = (f[k], f[(k + 1) % 3]);
        let d = (b.0 - a.0, b.1 - a.1);
        // e(q) = d.x·(q.y − a.y) − d.y·(q.x − a.x) is positive inside
        // (image coordinates, y down, the vertices ordered to make it so).
        let top_left = d.1 < 0 || (d.1 == 0 && d.0 > 0);
        let bias = if top_left { 0 } else { -1 };
        edges[k] = (-d.1, d.0, wide(d.1) * wide(a.0) - wide(d.0) * wide(a.1) + bias);
    }
    let xs = p.map(|q| q.0);
    let ys = p.map(|q| q.1);
    let lo = |v: [f64; 3]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = |v: [f64; 3]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let clip = |v: f64, n: u32| v.clamp(0.0, n as f64) as u32;
    let bounds = (
        clip(lo(xs).floor(), screen.width),
        clip(hi(xs).ceil() + 1.0, screen.width),
        clip(lo(ys).floor(), screen.height),
        clip(hi(ys).ceil() + 1.0, screen.height),
    );
    // Planes through the three vertices, in f64, for pixel centres.
    let (x0, y0) = p[0];
    let (e1, e2) = ((p[1].0 - x0, p[1].1 - y0), (p[2].0 - x0, p[2].1 - y0));
    let det = e1.0 * e2.1 - e1.1 * e2.0;
    let mut planes = [Plane::default(); INPUT_REGISTERS as usize];
    for (reg, values) in &screen.inputs {
        let v = idx.map(|i| values[i as usize] as f64);
        let (d1, d2) = (v[1] - v[0], v[2] - v[0]);
        let dx = (d1 * e2.1 - d2 * e1.1) / det;
        let dy = (d2 * e1.0 - d1 * e2.0) / det;
        planes[*reg as usize] = Plane { v0: v[0] as f32, dx: dx as f32, dy: dy as f32 };
    }
    // |a|·q + |b|·q + |c| < 2^63 for every pixel centre q on the image.
    let q = (screen.width.max(screen.height) as i128 + 1) * SUBPIXEL as i128;
    let fits = edges.iter().all(|&(a, b, c)| (a as i128).abs() * q + (b as i128).abs() * q + c.abs() < 1i128 << 63);
    let narrow = fits.then(|| edges.map(|(a, b, c)| (a, b, c as i64)));
    Some(Setup { edges, narrow, bounds, origin: (x0 as f32, y0 as f32), planes })
}

impl Setup {
    /// The edge functions at the centre of pixel (x, y), by their signs:
    /// bit k set where edge k is negative (outside).
    #[inline]
    fn outside_edges(&self, x: u32, y: u32) -> u8 {
        let (qx, qy) = (x as i64 * SUBPIXEL + SUBPIXEL / 2, y as i64 * SUBPIXEL + SUBPIXEL / 2);
        let mut bits = 0;
        match &self.narrow {
            Some(edges) => {
                for (k, &(a, b, c)) in edges.iter().enumerate() {
                    bits |= ((a * qx + b * qy + c < 0) as u8) << k;
                }
            }
            None => {
                for (k, &(a, b, c)) in self.edges.iter().enumerate() {
                    bits |= ((a as i128 * qx as i128 + b as i128 * qy as i128 + c < 0) as u8) << k;
                }
            }
        }
        bits
    }

    /// Pixel columns [x0, x1) outside which no pixel centre of rows [y0, y1)
    /// is inside (each edge bounds x where its row term is largest), or,
    /// with `every_row`, inside which every one is (where it is smallest);
    /// `None` when there is no such column. Without the narrow edges, every
    /// column may hold one, and none is known to be full.
    fn columns(&self, y0: u32, y1: u32, every_row: bool) -> Option<(u32, u32)> {
        let Some(edges) = &self.narrow else { return (!every_row).then_some((0, u32::MAX)) };
        let (mut lo, mut hi) = (i128::MIN, i128::MAX);
        let row = |y: u32| i128::from(y) * i128::from(SUBPIXEL) + i128::from(SUBPIXEL / 2);
        for &(a, b, c) in edges {
            let (first, last) = (i128::from(b) * row(y0), i128::from(b) * row(y1 - 1));
            let row_term = if every_row { first.min(last) } else { first.max(last) };
            if !narrow_to_edge(i128::from(a), row_term + i128::from(c), i128::from(SUBPIXEL), &mut lo, &mut hi) {
                return None;
            }
        }
        let clamp = |v: i128| v.clamp(0, i128::from(u32::MAX)) as u32;
        (lo <= hi).then(|| (clamp(lo), clamp(hi.saturating_add(1))))
    }

    #[inline]
    fn inside(&self, x: u32, y: u32) -> bool {
        self.outside_edges(x, y) == 0
    }

    /// Whether no pixel centre of the rectangle [x0, x1) × [y0, y1) is inside
    /// (some edge is negative at all four corners), and whether every one is
    /// (no edge negative at any corner): the edge functions are linear, so the
    /// corners decide.
    #[inline]
    fn classify(&self, x0: u32, y0: u32, x1: u32, y1: u32) -> (bool, bool) {
        let corners = [(x0, y0), (x1 - 1, y0), (x0, y1 - 1), (x1 - 1, y1 - 1)];
        let (mut all, mut any) = (0b111u8, 0u8);
        for (x, y) in corners {
            let out = self.outside_edges(x, y);
            all &= out;
            any |= out;
        }
        (all != 0, any == 0)
    }
}

/// The shape of a group on screen: `quads_x × quads_y` aligned 2×2 quads,
/// lanes quad by quad (top-left, top-right, bottom-left, bottom-right).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Block {
    pub quads_x: u32,
    pub quads_y: u32,
}

impl Block {
    /// The squarest block of `lanes / 4` quads (wider than tall).
    pub fn for_lanes(lanes: usize) -> Block {
        let q = (lanes / 4).max(1) as u32;
        let mut qy = 1;
        for d in 1..=q {
            if q.is_multiple_of(d) && d * d <= q {
                qy = d;
            }
        }
        Block { quads_x: q / qy, quads_y: qy }
    }

    pub fn width(&self) -> u32 {
        2 * self.quads_x
    }

    pub fn height(&self) -> u32 {
        2 * self.quads_y
    }

    fn lanes(&self) -> usize {
        (4 * self.quads_x * self.quads_y) as usize
    }

    /// The pixel offset of lane `l` inside the block.
    fn offset(&self, l: usize) -> (u32, u32) {
        let (q, corner) = ((l / 4) as u32, (l % 4) as u32);
        (2 * (q % self.quads_x) + (corner & 1), 2 * (q / self.quads_x) + (corner >> 1))
    }
}

/// The lanes of `block` in each `sub`-block inside it, when `sub` is
/// smaller and tiles it (the smaller block grid is aligned with the larger
/// one's, as both start at the image origin); `None` otherwise.
fn sub_blocks(block: Block, sub: Block) -> Option<Vec<u64>> {
    let (w, h, sw, sh) = (block.width(), block.height(), sub.width(), sub.height());
    if block == sub || w % sw != 0 || h % sh != 0 {
        return None;
    }
    let mut masks = vec![0u64; ((w / sw) * (h / sh)) as usize];
    for l in 0..block.lanes() {
        let (dx, dy) = block.offset(l);
        masks[((dy / sh) * (w / sw) + dx / sw) as usize] |= 1 << l;
    }
    Some(masks)
}

/// What a streamed render produced.
#[derive(Clone, Debug)]
pub struct ScreenRun {
    /// One RGBA8 pixel a u32 (R in the low byte), top row first; pixels no
    /// triangle covers (or killed) are 0. [`ScreenRun::rgba`] gives the bytes.
    pub pixels: Vec<u32>,
    pub stats: Stats,
}

impl ScreenRun {
    /// The framebuffer as RGBA8 bytes, top row first.
    pub fn rgba(&self) -> Vec<u8> {
        rgba_bytes(&self.pixels)
    }
}

/// RGBA8 bytes of little-endian packed pixels.
pub fn rgba_bytes(pixels: &[u32]) -> Vec<u8> {
    pixels.iter().flat_map(|p| p.to_le_bytes()).collect()
}

/// What a streamed render on the cycle-level core produced.
#[derive(Clone, Debug)]
pub struct ScreenCycleRun {
    /// As [`ScreenRun::pixels`].
    pub pixels: Vec<u32>,
    pub stats: Stats,
    pub cycle: CycleStats,
}

/// Per-lane pixel offsets of a block, as vectors of pixel centres.
struct LaneGrid {
    x: Vec<f32x8>,
    y: Vec<f32x8>,
    offsets: Vec<(u32, u32)>,
    /// Every chunk is two side-by-side quads (an even number of quads a row).
    row_pairs: bool,
}

impl LaneGrid {
    fn new(block: Block, chunks: usize) -> LaneGrid {
        let mut xs = vec![0.0f32; chunks * CHUNK];
        let mut ys = vec![0.0f32; chunks * CHUNK];
        let offsets: Vec<(u32, u32)> = (0..block.lanes()).map(|l| block.offset(l)).collect();
        for (l, &(dx, dy)) in offsets.iter().enumerate() {
            xs[l] = dx as f32 + 0.5;
            ys[l] = dy as f32 + 0.5;
        }
        let pack = |v: &[f32]| v.chunks_exact(CHUNK).map(|c| f32x8::new(c.try_into().unwrap_or([0.0; 8]))).collect();
        let row_pairs = offsets.chunks(CHUNK).all(|c| {
            c.len() == CHUNK
                && (0..CHUNK)
                    .all(|l| c[l] == (c[0].0 + 2 * (l as u32 / 4) + (l as u32 & 1), c[0].1 + (l as u32 & 3) / 2))
        });
        LaneGrid { x: pack(&xs), y: pack(&ys), offsets, row_pairs }
    }
}

/// The rasterizer's fixed state for one render: triangle setups and the
/// block shape.
struct Raster<'a> {
    screen: &'a Screen,
    setups: Vec<Setup>,
    block: Block,
    grid: LaneGrid,
    lanes: usize,
    blocks_per_row: usize,
}

/// One group to shade: the block at (x0, y0) of triangle `setup`.
#[derive(Clone, Copy, Debug)]
struct Job {
    setup: usize,
    group: usize,
    x0: u32,
    y0: u32,
    covered: u64,
    active: u64,
    helpers: u64,
}

/// Walks the blocks of bands `band..end`, triangle by triangle in draw order
/// within each band, so every band's work is the same however bands are
/// split between threads.
struct Cursor {
    band: usize,
    end: usize,
    setup: usize,
    bx: u32,
    /// The block column past the last that may hold a covered pixel.
    bx_end: u32,
    /// The pixel columns whose every centre in the band's rows is inside.
    inside: (u32, u32),
}

impl<'a> Raster<'a> {
    fn new(screen: &'a Screen, lanes: usize) -> Raster<'a> {
        let block = Block::for_lanes(lanes);
        Raster {
            screen,
            setups: screen.triangles.iter().filter_map(|&t| setup(screen, t)).collect(),
            block,
            grid: LaneGrid::new(block, lanes.div_ceil(CHUNK)),
            lanes,
            blocks_per_row: (screen.width as usize).div_ceil(block.width() as usize),
        }
    }

    fn bands(&self) -> usize {
        (self.screen.height as usize).div_ceil(self.block.height() as usize)
    }

    fn cursor(&self, bands: std::ops::Range<usize>) -> Cursor {
        Cursor { band: bands.start, end: bands.end, setup: 0, bx: u32::MAX, bx_end: 0, inside: (0, 0) }
    }

    /// The next block with a covered pixel, or `None` at the end of the bands.
    // Inlined into the callers' job loops, which hoist its setup (66
    // instructions a call out of line, spilling the block shape and masks).
    #[inline(always)]
    fn next(&self, c: &mut Cursor) -> Option<Job> {
        let (bw, bh) = (self.block.width(), self.block.height());
        while c.band < c.end {
            let y0 = c.band as u32 * bh;
            let y1 = (y0 + bh).min(self.screen.height);
            while let Some(s) = self.setups.get(c.setup) {
                let (bx0, bx1, by0, by1) = s.bounds;
                if c.bx == u32::MAX {
                    // Only the columns the edges leave open in these rows.
                    let (x0, x1) = s.columns(y0, y1, false).unwrap_or((0, 0));
                    (c.bx, c.bx_end) = (x0.max(bx0) / bw, x1.min(bx1).div_ceil(bw));
                    c.inside = s.columns(y0, y1, true).unwrap_or((0, 0));
                }
                if by1 <= y0 || by0 >= y1 || c.bx >= c.bx_end {
                    c.setup += 1;
                    c.bx = u32::MAX;
                    continue;
                }
                let bx = c.bx;
                c.bx += 1;
                let x0 = bx * bw;
                let x1 = (x0 + bw).min(self.screen.width);
                let (misses, covers) =
                    if x0 >= c.inside.0 && x1 <= c.inside.1 { (false, true) } else { s.classify(x0, y0, x1, y1) };
                if misses {
                    continue;
                }
                let (covered, active) = self.coverage(s, covers, x0, y0, x1, y1);
                if covered == 0 {
                    continue;
                }
                let group = c.band * self.blocks_per_row + bx as usize;
                return Some(Job { setup: c.setup, group, x0, y0, covered, active, helpers: active & !covered });
            }
            c.band += 1;
            c.setup = 0;
            c.bx = u32::MAX;
        }
        None
    }

    /// The covered lanes of a block and the lanes that run: whole quads run
    /// when any of their pixels is covered.
    /// `covers`: every pixel centre of [x0, x1) × [y0, y1) is inside.
    fn coverage(&self, s: &Setup, covers: bool, x0: u32, y0: u32, x1: u32, y1: u32) -> (u64, u64) {
        let (bw, bh) = (self.block.width(), self.block.height());
        if x1 - x0 == bw && y1 - y0 == bh && covers {
            let all = if self.lanes == 64 { u64::MAX } else { (1u64 << self.block.lanes()) - 1 };
            return (all, all);
        }
        let mut covered = 0u64;
        for (l, &(dx, dy)) in self.grid.offsets.iter().enumerate() {
            let (x, y) = (x0 + dx, y0 + dy);
            if x < self.screen.width && y < self.screen.height && s.inside(x, y) {
                covered |= 1 << l;
            }
        }
        let mut active = 0u64;
        for q in 0..self.block.lanes() / 4 {
            if (covered >> (4 * q)) & 0xf != 0 {
                active |= 0xf << (4 * q);
            }
        }
        (covered, active)
    }

    /// Loads `job`'s interpolated inputs into `ctx`, as group `group`.
    fn load(&self, ctx: &mut Context, kernel: &Kernel, job: &Job, group: usize) {
        let s = &self.setups[job.setup];
        let first = job.y0 as usize * self.screen.width as usize + job.x0 as usize;
        // Pixel centres first (exact: integers plus ½ below 2^23), then their
        // offset from the triangle's origin, so a pixel's inputs depend on its
        // coordinates only, never on the block it falls in. The offsets are
        // the same for every input, so they are computed once per group.
        let (bx, by) = (f32x8::splat(job.x0 as f32), f32x8::splat(job.y0 as f32));
        let (ox, oy) = (f32x8::splat(s.origin.0), f32x8::splat(s.origin.1));
        let (mut rx, mut ry) = ([f32x8::splat(0.0); 8], [f32x8::splat(0.0); 8]);
        for (c, (&gx, &gy)) in self.grid.x.iter().zip(&self.grid.y).enumerate() {
            rx[c] = (gx + bx) - ox;
            ry[c] = (gy + by) - oy;
        }
        ctx.load_direct(kernel, group, first, job.active, job.helpers, true, |reg, dst| {
            let p = s.planes[reg as usize];
            let (v0, dx, dy) = (f32x8::splat(p.v0), f32x8::splat(p.dx), f32x8::splat(p.dy));
            let plane = |x: f32x8, y: f32x8| v0 + dx * x + dy * y;
            match <&mut [f32x8; 8]>::try_from(&mut *dst) {
                // 64 lanes: a loop of known length, without a test a chunk.
                Ok(dst) => *dst = std::array::from_fn(|c| plane(rx[c], ry[c])),
                Err(_) => {
                    for ((out, &x), &y) in dst.iter_mut().zip(&rx).zip(&ry) {
                        *out = plane(x, y);
                    }
                }
            }
        });
    }
}

/// Renders `screen` with `kernel` (compiled against `screen.uniforms`), one
/// band of blocks per task on `pool`'s threads (the current thread without one).
pub fn render_screen(
    kernel: &Kernel,
    screen: &Screen,
    prepared: &[Option<Texture>],
    config: &RunConfig,
    pool: Option<&rayon::ThreadPool>,
) -> Result<ScreenRun, RunError> {
    let mut pixels = Vec::new();
    let stats = render_screen_into(kernel, screen, prepared, config, pool, &mut pixels)?;
    Ok(ScreenRun { pixels, stats })
}

/// [`render_screen`] into a framebuffer kept from frame to frame, as a GPU's
/// (and the Mesa peer's) is: `pixels` is cleared band by band, or allocated
/// (as zeroed pages) when it is not the screen's size. A new framebuffer a
/// frame faulted in its 4 MB again at 1024x1024, about a quarter of a
/// frame's time on the project's VM while glibc still returned it.
pub fn render_screen_into(
    kernel: &Kernel,
    screen: &Screen,
    prepared: &[Option<Texture>],
    config: &RunConfig,
    pool: Option<&rayon::ThreadPool>,
    pixels: &mut Vec<u32>,
) -> Result<Stats, RunError> {
    let lanes = config.lanes;
    // The blocks run: the modelled ones, or 8×8 blocks that bundle the
    // modelled blocks inside them (`run::execution_lanes`), each counted as
    // a group of its own.
    let bundled = shadercore_core::run::execution_lanes(kernel, config);
    let group_masks = sub_blocks(Block::for_lanes(bundled), Block::for_lanes(lanes));
    let exec_lanes = if group_masks.is_some() { bundled } else { lanes };
    let raster = Raster::new(screen, exec_lanes);
    let w = screen.width as usize;
    let env = shadercore_core::run::environment(&screen.uniforms, prepared);
    let band_rows = raster.block.height() as usize;
    let n = w * screen.height as usize;
    let fresh = pixels.len() != n;
    if fresh {
        *pixels = vec![0u32; n];
    }
    let band = |(b, rows): (usize, &mut [u32])| -> Result<BandCounts, RunError> {
        if !fresh {
            rows.fill(0);
        }
        let mut ctx = match &group_masks {
            Some(masks) => Context::bundling(kernel, exec_lanes, masks, config.max_issues, config.precision),
            None => Context::with_precision(kernel, lanes, config.max_issues, config.precision),
        };
        let mut counts = BandCounts::new(lanes);
        let mut cursor = raster.cursor(b..b + 1);
        while let Some(job) = raster.next(&mut cursor) {
            raster.load(&mut ctx, kernel, &job, job.group);
            ctx.run_group(kernel, &env, &mut counts.counts).map_err(RunError::Exec)?;
            let write = job.covered & ctx.alive_mask();
            write_pixels(kernel, &ctx, &raster.grid, write, rows, w, job.x0, job.y0 - (b * band_rows) as u32);
            counts.count(&job, group_masks.as_deref());
        }
        Ok(counts)
    };
    let bands: Vec<Result<BandCounts, RunError>> = match pool {
        Some(pool) => pool.install(|| {
            use rayon::prelude::*;
            // Each band a task of its own (see `raster::map_bands`).
            pixels.par_chunks_mut(band_rows * w).enumerate().with_max_len(1).map(band).collect()
        }),
        None => pixels.chunks_mut(band_rows * w).enumerate().map(band).collect(),
    };
    let mut total = BandCounts::new(lanes);
    for b in bands {
        total.add(&b?);
    }
    Ok(Stats::from_counts(&total.counts, total.fragments as usize, lanes, total.groups, total.helpers))
}

/// Renders `screen` on one cycle-level core: the rasterizer hands the core
/// a block whenever a context slot frees up, in the functional render's
/// order, so outputs and the functional counts are the same as
/// [`render_screen`]'s.
pub fn render_screen_cycle(
    kernel: &Kernel,
    screen: &Screen,
    prepared: &[Option<Texture>],
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
) -> Result<ScreenCycleRun, RunError> {
    let mut target = CycleTarget::default();
    let (stats, cycle) = render_screen_cycle_into(kernel, screen, prepared, run, config, observer, &mut target)?;
    Ok(ScreenCycleRun { pixels: target.pixels, stats, cycle })
}

/// What [`render_screen_cycle_into`] keeps from frame to frame: the
/// framebuffer and the per-pixel draw-order stamps.
#[derive(Clone, Debug, Default)]
pub struct CycleTarget {
    /// As [`ScreenRun::pixels`].
    pub pixels: Vec<u32>,
    stamps: Vec<u64>,
}

/// [`render_screen_cycle`] into buffers kept from frame to frame (see
/// [`render_screen_into`]): cleared, or allocated when not the screen's size.
pub fn render_screen_cycle_into(
    kernel: &Kernel,
    screen: &Screen,
    prepared: &[Option<Texture>],
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
    target: &mut CycleTarget,
) -> Result<(Stats, CycleStats), RunError> {
    let n = screen.width as usize * screen.height as usize;
    if target.pixels.len() == n && target.stamps.len() == n {
        target.pixels.fill(0);
        target.stamps.fill(0);
    } else {
        *target = CycleTarget { pixels: vec![0; n], stamps: vec![0; n] };
    }
    let raster = Raster::new(screen, run.lanes);
    let mut env = shadercore_core::run::environment(&screen.uniforms, prepared);
    if let Some(c) = &config.cache {
        env.collect_lines = true;
        env.tile = c.tile;
    }
    let mut stream = ScreenStream {
        cursor: raster.cursor(0..raster.bands()),
        raster: &raster,
        pending: Vec::new(),
        next_group: 0,
        written_by: &mut target.stamps,
        pixels: &mut target.pixels,
        counts: BandCounts::new(run.lanes),
    };
    let (counts, cycle) = shadercore_core::cycle::simulate(kernel, &env, run, config, observer, &mut stream)?;
    let t = &stream.counts;
    Ok((Stats::from_counts(&counts, t.fragments as usize, run.lanes, t.groups, t.helpers), cycle))
}

/// The rasterizer as the cycle-level core's group source.
struct ScreenStream<'a, 'b> {
    raster: &'a Raster<'a>,
    cursor: Cursor,
    /// The jobs resident in a context, by the group number they were given.
    pending: Vec<(usize, Job)>,
    next_group: usize,
    /// Per pixel, 1 + the group that wrote it (0: none yet). Pixels keep
    /// draw order, as a GPU's raster output keeps primitive order: where two
    /// triangles cover a pixel the later one wins, in whatever order the
    /// contexts finish (a greedy scheduler may leave the first groups it
    /// loaded until the very end).
    written_by: &'b mut [u64],
    pixels: &'b mut [u32],
    counts: BandCounts,
}

impl GroupStream for ScreenStream<'_, '_> {
    fn load_next(&mut self, ctx: &mut Context, kernel: &Kernel) -> Option<usize> {
        let job = self.raster.next(&mut self.cursor)?;
        // Groups are numbered in issue order: a block two triangles share is two groups.
        let group = self.next_group;
        self.next_group += 1;
        self.raster.load(ctx, kernel, &job, group);
        self.counts.count(&job, None);
        self.pending.push((group, job));
        Some(group)
    }

    fn finish(&mut self, ctx: &Context, kernel: &Kernel, group: usize) {
        let Some(at) = self.pending.iter().position(|&(g, _)| g == group) else { return };
        let (_, job) = self.pending.swap_remove(at);
        let write = job.covered & ctx.alive_mask();
        let w = self.raster.screen.width as usize;
        let px = lane_pixels(kernel, ctx, self.raster.grid.offsets.len());
        let stamp = group as u64 + 1;
        let mut bits = write;
        while bits != 0 {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (dx, dy) = self.raster.grid.offsets[l];
            let at = (job.y0 + dy) as usize * w + (job.x0 + dx) as usize;
            if self.written_by[at] < stamp {
                self.written_by[at] = stamp;
                self.pixels[at] = px[l];
            }
        }
    }
}

struct BandCounts {
    counts: Counts,
    fragments: u64,
    groups: usize,
    helpers: u64,
}

impl BandCounts {
    fn new(lanes: usize) -> BandCounts {
        BandCounts { counts: Counts::new(lanes), fragments: 0, groups: 0, helpers: 0 }
    }

    /// Counts `job`'s block, or the blocks in it (`groups`: their lanes)
    /// that cover a pixel, each a group as the narrower core would run it.
    fn count(&mut self, job: &Job, groups: Option<&[u64]>) {
        self.fragments += job.covered.count_ones() as u64;
        self.helpers += job.helpers.count_ones() as u64;
        self.groups += groups.map_or(1, |g| Counts::groups_in(job.covered, g) as usize);
    }

    fn add(&mut self, other: &BandCounts) {
        self.counts.add(&other.counts);
        self.fragments += other.fragments;
        self.groups += other.groups;
        self.helpers += other.helpers;
    }
}

/// The output registers that feed R, G, B and A (A is 1 when none does).
fn output_channels<'c>(kernel: &Kernel, ctx: &'c Context) -> [Option<&'c [f32x8]>; 4] {
    std::array::from_fn(|c| kernel.outputs.iter().position(|&o| o as usize == c).map(|k| ctx.output_chunks(kernel, k)))
}

/// RGBA8 of one chunk's eight lanes, R in the low byte.
#[inline]
fn pack_chunk(channel: &[Option<&[f32x8]>; 4], chunk: usize) -> [u32; 8] {
    let mut packed = i32x8::splat(0);
    for (c, values) in channel.iter().enumerate() {
        let byte = match values {
            Some(v) => to_u8_x8(v[chunk]),
            None => i32x8::splat(if c == 3 { 255 } else { 0 }),
        };
        packed |= byte << (8 * c as i32);
    }
    packed.to_array().map(|p| p as u32)
}

/// Every lane's RGBA8 pixel, for a group whose writes must wait their turn.
fn lane_pixels(kernel: &Kernel, ctx: &Context, lanes: usize) -> [u32; 64] {
    let channel = output_channels(kernel, ctx);
    let mut px = [0u32; 64];
    for chunk in 0..lanes.div_ceil(CHUNK) {
        px[chunk * CHUNK..(chunk + 1) * CHUNK].copy_from_slice(&pack_chunk(&channel, chunk));
    }
    px
}

/// Writes the lanes `write` of the group at (x0, y0) of a band as RGBA8,
/// rounding as [`shadercore_batch::image::to_u8`] does (`width` pixels a row).
#[allow(clippy::too_many_arguments)]
fn write_pixels(
    kernel: &Kernel,
    ctx: &Context,
    grid: &LaneGrid,
    write: u64,
    rows: &mut [u32],
    width: usize,
    x0: u32,
    y0: u32,
) {
    let lanes = grid.offsets.len();
    let channel = output_channels(kernel, ctx);
    let chunks = lanes.div_ceil(CHUNK);
    if let ([Some(r), Some(g), Some(b), Some(a)], true) = (channel, grid.row_pairs) {
        // The common case, all four channels written and every chunk two
        // side-by-side quads: the chunk loop without the per-channel tests.
        let (r, g, b, a) = (&r[..chunks], &g[..chunks], &b[..chunks], &a[..chunks]);
        for (chunk, (((&r, &g), &b), &a)) in r.iter().zip(g).zip(b).zip(a).enumerate() {
            let m = (write >> (chunk * CHUNK)) & 0xff;
            if m == 0 {
                continue;
            }
            let px: i32x8 = to_u8_x8(r) | to_u8_x8(g) << 8 | to_u8_x8(b) << 16 | to_u8_x8(a) << 24;
            let (cx, cy) = grid.offsets[chunk * CHUNK];
            let at = (y0 + cy) as usize * width + (x0 + cx) as usize;
            if m == 0xff {
                // Lanes 0 1 4 5 are the top row, 2 3 6 7 the bottom: as pairs
                // of lanes, pairs 0 and 2 on top and 1 and 3 below.
                let pairs: [u64; 4] = wide::bytemuck::cast(px);
                let upper: [u32; 4] = wide::bytemuck::cast([pairs[0], pairs[2]]);
                let lower: [u32; 4] = wide::bytemuck::cast([pairs[1], pairs[3]]);
                rows[at..at + 4].copy_from_slice(&upper);
                rows[at + width..at + width + 4].copy_from_slice(&lower);
            } else {
                let px: [i32; 8] = px.to_array();
                let mut bits = m;
                while bits != 0 {
                    let l = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    // Within a row pair: lane l is 2·(l / 4) + l % 2 across, (l % 4) / 2 down.
                    let (dx, dy) = (2 * (l / 4) + (l & 1), (l & 3) / 2);
                    rows[at + dy * width + dx] = px[l] as u32;
                }
            }
        }
        return;
    }
    for chunk in 0..chunks {
        let m = (write >> (chunk * CHUNK)) & 0xff;
        if m == 0 {
            continue;
        }
        let px = pack_chunk(&channel, chunk);
        let (cx, cy) = grid.offsets[chunk * CHUNK];
        let at = |dx: u32, dy: u32| (y0 + cy + dy) as usize * width + (x0 + cx + dx) as usize;
        if m == 0xff && grid.row_pairs {
            // Two side-by-side quads: lanes 0 1 4 5 are the top row, 2 3 6 7 the bottom.
            let (upper, lower) = shadercore_core::batch::split_row_pair(px);
            let top = at(0, 0);
            rows[top..top + 4].copy_from_slice(&upper);
            let bottom = at(0, 1);
            rows[bottom..bottom + 4].copy_from_slice(&lower);
        } else {
            let mut bits = m;
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                // Lane offsets are relative to the block (a chunk may span two quad rows).
                let (dx, dy) = grid.offsets[chunk * CHUNK + l];
                rows[(y0 + dy) as usize * width + (x0 + dx) as usize] = px[l];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn screen(width: u32, height: u32, positions: Vec<[f32; 2]>) -> Screen {
        let triangles = vec![[0, 1, 2]];
        Screen { width, height, positions, triangles, inputs: Vec::new(), uniforms: Batch::new(0) }
    }

    /// A framebuffer kept from frame to frame ([`render_screen_into`]) ends
    /// as a fresh one does, whatever it held: the pixels no triangle covers
    /// and the killed ones are 0 again, at every lane count, on one thread
    /// and on a pool.
    #[test]
    fn a_reused_framebuffer_ends_as_a_fresh_one() {
        let source = "<kill_some>:\n.in v0..v1 xy\n.out o0..o3 color\nslt r0, v0, l(-0.25)\nif r0\nkill\nendif\n\
                      madd o0, v0, l(0.5), l(0.5)\nmadd o1, v1, l(0.5), l(0.5)\nmov o2, l(0.25)\nmov o3, l(1.0)\n";
        let program = shadercore_isa::assemble("kill_some.sasm", source).expect("assembles").program;
        // Two triangles leave the top-right corner uncovered.
        let positions = vec![[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [0.5, 0.5]];
        let xs: Vec<f32> = positions.iter().map(|p| p[0]).collect();
        let ys: Vec<f32> = positions.iter().map(|p| p[1]).collect();
        let s = Screen {
            triangles: vec![[0, 1, 2], [1, 3, 2]],
            inputs: vec![(0, xs), (1, ys)],
            ..screen(37, 29, positions)
        };
        let kernel = Kernel::compile(&program, &s.uniforms).expect("compiles");
        let prepared = shadercore_core::run::prepare_textures(&kernel, &s.uniforms).expect("no textures");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
        for lanes in [8, 16, 24, 64] {
            let config = RunConfig::new(lanes).expect("a lane count");
            let fresh = render_screen(&kernel, &s, &prepared, &config, None).expect("renders");
            assert!(fresh.pixels.contains(&0), "some pixels are uncovered or killed");
            assert!(fresh.pixels.iter().any(|&p| p != 0), "some are shaded");
            for pool in [None, Some(&pool)] {
                let mut reused = vec![0xdead_beef_u32; fresh.pixels.len()];
                let stats = render_screen_into(&kernel, &s, &prepared, &config, pool, &mut reused).expect("renders");
                assert!(reused == fresh.pixels, "{lanes} lanes, pool {}: pixels differ", pool.is_some());
                assert_eq!(format!("{stats:?}"), format!("{:?}", fresh.stats), "{lanes} lanes");
            }
            // Cycle mode: stale stamps would keep every pixel from being written.
            let n = fresh.pixels.len();
            let mut target = CycleTarget { pixels: vec![0xdead_beef; n], stamps: vec![u64::MAX; n] };
            let cycle = CycleConfig::default();
            let mut observer = shadercore_core::cycle::NoObserver;
            let (stats, _) =
                render_screen_cycle_into(&kernel, &s, &prepared, &config, &cycle, &mut observer, &mut target)
                    .expect("renders");
            assert!(target.pixels == fresh.pixels, "{lanes} lanes, cycle mode: pixels differ");
            assert_eq!(stats.fragments, fresh.stats.fragments, "{lanes} lanes, cycle mode");
        }
    }

    proptest::proptest! {
        /// `Setup::columns` against every pixel centre: no column outside its
        /// open range has a centre inside in the rows, and every centre of a
        /// column in its full range is inside, for triangles from slivers to
        /// ones far larger than the image, on any band of rows.
        #[test]
        fn column_ranges_bound_the_pixels_inside(
            v in proptest::array::uniform3(proptest::array::uniform2(-3.0f32..3.0)),
            scale in proptest::sample::select(vec![0.05f32, 1.0, 1.0, 40.0, 1e4]),
            y0 in 0u32..29,
            rows in 1u32..12,
        ) {
            let s = screen(37, 29, v.iter().map(|p| [p[0] * scale, p[1] * scale]).collect());
            let Some(setup) = setup(&s, s.triangles[0]) else { return Ok(()) };
            let y1 = (y0 + rows).min(29);
            let open = setup.columns(y0, y1, false);
            let full = setup.columns(y0, y1, true);
            for x in 0..37u32 {
                let inside: Vec<bool> = (y0..y1).map(|y| setup.inside(x, y)).collect();
                let in_open = open.is_some_and(|(a, b)| (a..b).contains(&x));
                let in_full = full.is_some_and(|(a, b)| (a..b).contains(&x));
                proptest::prop_assert!(in_open || !inside.contains(&true), "column {x} has a pixel inside outside {open:?}");
                proptest::prop_assert!(!in_full || !inside.contains(&false), "column {x} in {full:?} has a pixel outside");
            }
        }
    }

    /// A triangle far larger than the image (vertices a million image sizes
    /// away, up to f32::MAX) covers every pixel, with no overflow in the
    /// fixed-point edge functions (found by the pipeline fuzz target).
    #[test]
    fn huge_triangles_cover_the_image() {
        for r in [1e3f32, 1e6, 1e9, 1e20, f32::MAX] {
            let s = screen(24, 20, vec![[-r, -r], [r, -r], [0.0, r]]);
            let t = setup(&s, s.triangles[0]).expect("a triangle of positive area");
            assert_eq!(t.bounds, (0, 24, 0, 20), "radius {r}");
            for y in 0..20 {
                for x in 0..24 {
                    assert!(t.inside(x, y), "radius {r}: pixel ({x}, {y})");
                }
            }
            assert_eq!(t.classify(0, 0, 24, 20), (false, true), "covers the image, misses none of it");
        }
    }

    /// The i64 edge functions, where they are used, give every pixel and
    /// every block corner the signs of the i128 ones.
    #[test]
    fn narrow_edges_agree_with_wide_ones() {
        let mut narrow_seen = 0;
        for (k, r) in [0.5f32, 1.0, 3.0, 1e2, 1e4, 1e5].iter().enumerate() {
            for t in 0..24u32 {
                // Vertices spread around the screen, some far outside it.
                let at = |i: u32| {
                    let a = (t * 7 + i * 13 + k as u32) as f32 * 0.61;
                    [r * a.cos() * (1.0 + (i as f32) * 0.3), r * (a * 1.7).sin()]
                };
                let s = screen(37, 29, vec![at(0), at(1), at(2)]);
                let Some(fast) = setup(&s, s.triangles[0]) else { continue };
                let Some(_) = fast.narrow else { continue };
                narrow_seen += 1;
                let wide = Setup { narrow: None, ..fast };
                for y in 0..29 {
                    for x in 0..37 {
                        assert_eq!(fast.outside_edges(x, y), wide.outside_edges(x, y), "r {r}, t {t}: ({x}, {y})");
                    }
                }
                for (x0, y0) in [(0, 0), (4, 2), (32, 26)] {
                    assert_eq!(fast.classify(x0, y0, x0 + 4, y0 + 2), wide.classify(x0, y0, x0 + 4, y0 + 2));
                }
            }
        }
        assert!(narrow_seen > 100, "the i64 path was taken {narrow_seen} times");
    }
}
