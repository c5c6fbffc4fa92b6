//! One execution context: a group of W fragments with its own registers,
//! program counter and mask stacks, stepped one instruction at a time.
//!
//! The masks follow Mesa's `tgsi_exec.c`: a condition mask for `if`/`else`,
//! a loop mask for `loop`/`break`, a kill mask, each as a u64 of lanes, and
//! the execution mask is their intersection. Registers are structure of
//! arrays: slot `s` of the register file is `chunks` vectors of 8 lanes.

use std::cell::Cell;

use crate::batch::{interleave_rows, split_row_pair, Batch, ChunkSource, LaneSource, Layout, Span};
use crate::kernel::{Kernel, MicroOp, Normalize3, PackPlan, SrcRef, ABS, NEG};
use crate::math::vector as m;
use crate::math::{f16, fast};
use crate::pack;
use crate::run::Precision;
use crate::stats::{Bundle, Counts};
use shadercore_isa::Opcode;
use shadercore_texture::cache::Line;
use shadercore_texture::{Footprint, Footprints8, Sampler, Texture, TextureKind};
use wide::f32x8;

/// Lanes per vector chunk.
pub const CHUNK: usize = 8;

/// [`Precision`] as a const generic parameter of [`Context::step_as`], so
/// that each precision gets its own copy of the instruction dispatch and the
/// f32 copy is the code from before precisions existed, without a test.
const P_F32: u8 = 0;
const P_F16: u8 = 1;
const P_FAST: u8 = 2;

/// The rounding every written value gets: to f16 and back under `P_F16`.
#[inline(always)]
fn finish<const P: u8>(v: f32x8) -> f32x8 {
    if P == P_F16 {
        f16::vector::round(v)
    } else {
        v
    }
}

/// Each source's modifiers as bit masks, `(x & and) ^ xor`: |x| clears the
/// sign, −x flips it (all ones and zeros when `MODS` is false).
#[inline(always)]
fn modifier_masks<const MODS: bool, const K: usize>(srcs: &[SrcRef; K]) -> ([f32x8; K], [f32x8; K]) {
    let mut and = [f32x8::splat(0.0); K];
    let mut xor = [f32x8::splat(0.0); K];
    for k in 0..K {
        if MODS {
            let m = srcs[k].mods;
            and[k] = f32x8::splat(f32::from_bits(if m & ABS != 0 { 0x7fff_ffff } else { u32::MAX }));
            xor[k] = f32x8::splat(f32::from_bits(if m & NEG != 0 { 0x8000_0000 } else { 0 }));
        }
    }
    (and, xor)
}

/// Register `slot`'s `N` chunks, from the register file seen as one
/// `N`-chunk array a slot (`as_chunks`: one compare an operand, where a
/// range of chunks took an overflow check and two compares). Slots come from
/// a compiled [`Kernel`] whose register file the context was sized for, so
/// this never fails on a valid kernel; the one check per operand is what
/// lets the chunk loops unroll.
#[inline(always)]
fn chunks<const N: usize>(regs: &[[Cell<f32x8>; N]], slot: u16) -> &[Cell<f32x8>; N] {
    match regs.get(slot as usize) {
        Some(c) => c,
        None => outside_the_register_file(slot),
    }
}

/// `dp3`'s sum, in its order: what the instruction and the fused normalize compute.
#[inline(always)]
fn dot3([x0, x1, x2]: [f32x8; 3], [y0, y1, y2]: [f32x8; 3]) -> f32x8 {
    (x0 * y0 + x1 * y1) + x2 * y2
}

/// `rsq` in precision `P`: the fast approximation under `P_FAST`.
#[inline(always)]
fn rsq<const P: u8>(x: f32x8) -> f32x8 {
    if P == P_FAST {
        fast::vector::rsq(x)
    } else {
        m::rsq(x)
    }
}

/// Chunk `c` of a fused normalize ([`Context::normalize3`]): `slots` are
/// t, a.x, a.y, a.z and the three destinations; `whole` each instruction's
/// whole write. Each step reads and writes the cells, as the instructions
/// one after the other would.
#[inline(always)]
fn normalize3_chunk<const P: u8, const F: bool>(
    slots: [&Cell<f32x8>; 7],
    whole: [bool; 5],
    exec: u64,
    c: usize,
    lane_masks: &[f32x8; 8],
) {
    // A chunk with no running lane keeps its values.
    if !F && (exec >> (c * CHUNK)) & 0xff == 0 {
        return;
    }
    let write = |to: &Cell<f32x8>, v: f32x8, whole: bool| {
        to.set(if F || whole { v } else { lane_masks[c].select(v, to.get()) });
    };
    let [t, x, y, z, o0, o1, o2] = slots;
    let a = [x.get(), y.get(), z.get()];
    write(t, finish::<P>(dot3(a, a)), whole[0]);
    write(t, finish::<P>(rsq::<P>(t.get())), whole[1]);
    write(o0, finish::<P>(x.get() * t.get()), whole[2]);
    write(o1, finish::<P>(y.get() * t.get()), whole[3]);
    write(o2, finish::<P>(z.get() * t.get()), whole[4]);
}

/// Out of line and taking the slot by value: a panic message formatted in
/// place would make every ALU instruction store its operand slots to the
/// stack first, for this path that a valid kernel never takes.
#[cold]
#[inline(never)]
fn outside_the_register_file(slot: u16) -> ! {
    unreachable!("slot {slot} is outside the register file")
}

/// An output value as stored: any NaN as the canonical quiet NaN. Inside the
/// core a NaN's payload may depend on the machine code (the compiler may
/// commute a multiply's operands), and the executor runs an instruction from
/// different copies of its code (a whole ALU run or one step); outputs must
/// not depend on which.
#[inline(always)]
pub fn canonical(x: f32) -> f32 {
    if x.is_nan() {
        CANONICAL_NAN
    } else {
        x
    }
}

/// The quiet NaN every stored NaN becomes.
const CANONICAL_NAN: f32 = f32::from_bits(0x7fc0_0000);

/// [`canonical`] on a chunk of eight lanes.
#[inline(always)]
fn canonical8(x: f32x8) -> [f32; 8] {
    x.simd_ne(x).select(f32x8::splat(CANONICAL_NAN), x).to_array()
}

/// For each byte of lanes, `on` for the lanes whose bit is set, `off` for the rest.
const fn bit_table<T: Copy>(on: T, off: T) -> [[T; 8]; 256] {
    let mut t = [[off; 8]; 256];
    let mut b = 0;
    while b < 256 {
        let mut l = 0;
        while l < 8 {
            if b & (1 << l) != 0 {
                t[b][l] = on;
            }
            l += 1;
        }
        b += 1;
    }
    t
}

/// For each byte of dead lanes, the kill flags of its eight lanes.
const KILLED: [[bool; 8]; 256] = bit_table(true, false);

/// The two rows of a span in `column`: `len` values from `top` and from
/// `bottom`, which lie at least `len` apart (a whole group's two pixel rows).
fn split_rows<T>(column: &mut [T], top: usize, bottom: usize, len: usize) -> (&mut [T], &mut [T]) {
    let (upper, lower) = column.split_at_mut(bottom);
    (&mut upper[top..top + len], &mut lower[..len])
}

/// For each byte of lanes, the select mask of its eight lanes.
static LANE_MASKS: [[u32; 8]; 256] = bit_table(u32::MAX, 0);

/// The LODs of eight quads (coarse derivatives: each quad's top-left lane
/// against its right and lower neighbours) for a `w` × `h` texture, each
/// filled into its quad's four lanes. On fixed-size arrays, so that the loops
/// unroll with no bounds checks: a third of the core's own work in `sample`
/// when they ran on slices.
#[inline(always)]
fn quad_lods(u: &[f32; 32], v: &[f32; 32], lambda: &mut [f32; 32], w: u32, h: u32) {
    let mut f = Footprints8::default();
    for q in 0..8 {
        let b = 4 * q;
        f.dudx[q] = u[b + 1] - u[b];
        f.dvdx[q] = v[b + 1] - v[b];
        f.dudy[q] = u[b + 2] - u[b];
        f.dvdy[q] = v[b + 2] - v[b];
    }
    let lod = shadercore_texture::lod_from_derivatives8(&f, w, h);
    for q in 0..8 {
        lambda[4 * q..4 * q + 4].copy_from_slice(&[lod[q]; 4]);
    }
}

#[inline(always)]
fn chunk_mask(bits: u64, chunk: usize) -> f32x8 {
    let byte = ((bits >> (chunk * CHUNK)) & 0xff) as usize;
    wide::bytemuck::cast(LANE_MASKS[byte])
}

/// Textures and samplers a run binds, checked against the program before it starts.
#[derive(Clone, Copy)]
pub struct Env<'a> {
    pub textures: [Option<&'a Texture>; 8],
    pub samplers: [Sampler; 8],
    /// Record the cache lines every `sample` touches (for the cache model).
    pub collect_lines: bool,
    /// The side of a cache tile in texels (a power of two).
    pub tile: u32,
}

/// What one issue did, for timing models and traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Issue {
    pub pc: u32,
    /// The lanes the issue counts as active (see the ISA manual's counting rules).
    pub mask: u64,
    /// Texels the texture unit reads for this issue (0 unless `sample`).
    pub texels: u64,
}

/// A run-time failure of one group.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ExecError {
    /// The group issued more instructions than the budget allows (a runaway loop?).
    Budget { group: usize, first_fragment: usize, pc: usize, budget: u64 },
}

impl std::fmt::Display for ExecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExecError::Budget { group, first_fragment, pc, budget } => write!(
                f,
                "group {group} (from fragment {first_fragment}) issued more than {budget} instructions \
                 and was stopped at pc {pc}: a loop that never ends? (the budget is --max-issues)"
            ),
        }
    }
}

/// `$ctx.$method::<P, N>(args)` for the context's precision `P` and, for the
/// common widths, its chunk count `N` (0: read at run time): one
/// well-predicted branch into a copy of the code made for them.
macro_rules! specialized {
    ($ctx:ident, $method:ident ( $($arg:expr),* )) => {
        match ($ctx.precision, $ctx.chunks) {
            (Precision::F32, 1) => $ctx.$method::<P_F32, 1>($($arg),*),
            (Precision::F32, 2) => $ctx.$method::<P_F32, 2>($($arg),*),
            (Precision::F32, 4) => $ctx.$method::<P_F32, 4>($($arg),*),
            (Precision::F32, 8) => $ctx.$method::<P_F32, 8>($($arg),*),
            (Precision::F32, _) => $ctx.$method::<P_F32, 0>($($arg),*),
            (Precision::F16, _) => $ctx.$method::<P_F16, 0>($($arg),*),
            (Precision::Fast, 1) => $ctx.$method::<P_FAST, 1>($($arg),*),
            (Precision::Fast, 2) => $ctx.$method::<P_FAST, 2>($($arg),*),
            (Precision::Fast, 4) => $ctx.$method::<P_FAST, 4>($($arg),*),
            (Precision::Fast, 8) => $ctx.$method::<P_FAST, 8>($($arg),*),
            (Precision::Fast, _) => $ctx.$method::<P_FAST, 0>($($arg),*),
        }
    };
}

/// One resident context.
pub struct Context {
    chunks: usize,
    lanes: usize,
    regs: Vec<f32x8>,
    pc: usize,
    n_ops: usize,
    group_mask: u64,
    cond: u64,
    loop_mask: u64,
    alive: u64,
    exec: u64,
    full: bool,
    lane_masks: [f32x8; 8],
    /// Under a partial mask (not `full`; unused otherwise): the chunks with
    /// a running lane. Where that is every chunk (a branch mixed in every
    /// chunk) the ALU tests no chunk; only work depends on it: a chunk with
    /// no running lane may be computed too, since a whole write there is
    /// dead and a blend keeps its old values.
    running_chunks: usize,
    /// The register file a packed run ([`crate::pack`]) computes in, as
    /// many chunks a slot as the running lanes fill, and one chunk spare at
    /// the end for the unpacking's whole-vector reads; allocated at the first
    /// packed run (cycle mode never packs).
    packed_regs: Vec<f32x8>,
    /// The chunk count the uniform slots of `packed_regs` were filled for (0: not yet).
    packed_uniforms: usize,
    cond_stack: Vec<u64>,
    /// (the enclosing loop mask, the lanes that entered this loop)
    loop_stack: Vec<(u64, u64)>,
    issued_in_group: u64,
    budget: u64,
    group: usize,
    first: usize,
    /// Whether lanes hold 2×2 quads (derivatives and implicit LODs exist).
    quads: bool,
    helper_mask: u64,
    /// Each lane's source, for a group loaded lane by lane; empty for a
    /// whole group (its span tells) and a direct load.
    sources: Vec<LaneSource>,
    /// Per chunk, where its lanes come from, for a group loaded lane by lane.
    chunk_sources: [ChunkSource; 8],
    /// How a whole group lies in the batch ([`Layout::whole_group_span`]).
    span: Option<Span>,
    /// Cache lines the last `sample` touched, when the environment asks.
    lines: Vec<Line>,
    precision: Precision,
    /// Empty, or the groups when this context runs a bundle of narrower
    /// groups side by side ([`Context::bundling`]).
    bundle: Bundle,
    /// Bundled: the lanes of the groups that, alone, would have jumped ahead
    /// (all their lanes off) and are not yet at the `else` or `endif` they
    /// jumped to. They issue nothing until the bundle gets there.
    absent: u64,
    /// Bundled: for each group, the pc it jumped to while it is absent.
    waiting_for: [u32; 8],
}

impl Context {
    /// A context for `kernel` on `lanes` ALUs; `budget` caps the issues of one group.
    pub fn new(kernel: &Kernel, lanes: usize, budget: u64) -> Context {
        Context::with_precision(kernel, lanes, budget, Precision::F32)
    }

    /// A context whose ALUs compute in `precision`. Under [`Precision::F16`]
    /// the uniform slots (constants and immediates) are rounded to f16 here,
    /// once, and the inputs as each group is loaded.
    pub fn with_precision(kernel: &Kernel, lanes: usize, budget: u64, precision: Precision) -> Context {
        let chunks = lanes.div_ceil(CHUNK);
        let mut regs = vec![f32x8::splat(0.0); kernel.slots() * chunks];
        let base = kernel.uniform_base() as usize;
        for (i, &u) in kernel.uniforms.iter().enumerate() {
            let u = if precision == Precision::F16 { f16::scalar::round(u) } else { u };
            for c in 0..chunks {
                regs[(base + i) * chunks + c] = f32x8::splat(u);
            }
        }
        Context {
            chunks,
            lanes,
            regs,
            pc: kernel.ops.len(),
            n_ops: kernel.ops.len(),
            group_mask: 0,
            cond: 0,
            loop_mask: 0,
            alive: 0,
            exec: 0,
            full: false,
            lane_masks: [f32x8::splat(0.0); 8],
            running_chunks: 0,
            packed_uniforms: 0,
            packed_regs: Vec::new(),
            cond_stack: Vec::with_capacity(kernel.max_depth + 1),
            loop_stack: Vec::with_capacity(kernel.max_depth + 1),
            issued_in_group: 0,
            budget,
            group: 0,
            first: 0,
            quads: false,
            helper_mask: 0,
            sources: Vec::with_capacity(lanes),
            chunk_sources: [ChunkSource::Lanes; 8],
            span: None,
            lines: Vec::new(),
            precision,
            bundle: Bundle::default(),
            absent: 0,
            waiting_for: [u32::MAX; 8],
        }
    }

    /// A context of `lanes` lanes that runs several narrower groups side by
    /// side, `group_masks` holding each one's lanes, and counts each group's
    /// issues as that group alone would make them. Only for a kernel that
    /// [`Kernel::bundles`] (no loops). Masks are kept lane by lane, so each
    /// lane computes as it would in any group, and the lane-by-lane counts
    /// (texels, samples, kills) are the same sums. Where a group alone would
    /// jump ahead because none of its lanes runs a block, the bundle marks it
    /// absent until it reaches the jump's target: a group issues exactly the
    /// instructions it would alone, even the `else` or `endif` it reaches with
    /// every lane off.
    pub fn bundling(kernel: &Kernel, lanes: usize, group_masks: &[u64], budget: u64, precision: Precision) -> Context {
        debug_assert!(kernel.bundles(budget) && group_masks.len() <= 8);
        // The counts sum lanes over the groups' union (`Counts::issue_grouped`).
        debug_assert!(
            group_masks.iter().enumerate().all(|(i, &g)| group_masks[..i].iter().all(|&h| g & h == 0)),
            "a bundle's groups share no lane"
        );
        Context { bundle: Bundle::new(group_masks), ..Context::with_precision(kernel, lanes, budget, precision) }
    }

    /// How the ALUs round.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    pub fn finished(&self) -> bool {
        self.pc >= self.n_ops
    }

    pub fn pc(&self) -> usize {
        self.pc
    }

    pub fn group(&self) -> usize {
        self.group
    }

    /// The current execution mask.
    pub fn exec_mask(&self) -> u64 {
        self.exec
    }

    /// The cache lines the last `sample` touched (filled only when the environment collects them).
    pub fn lines(&mut self) -> &mut Vec<Line> {
        &mut self.lines
    }

    /// Loads group `group` of `layout`.
    pub fn load(&mut self, kernel: &Kernel, batch: &Batch, layout: &Layout, group: usize) {
        self.group = group;
        self.pc = 0;
        self.issued_in_group = 0;
        self.quads = layout.has_quads();
        self.helper_mask = 0;
        self.span = layout.whole_group_span(group, batch.quad_helpers.as_deref());
        if let Some(span) = self.span {
            self.group_mask = self.all_lanes();
            self.sources.clear();
            self.first = match span {
                Span::Run(first) | Span::Rows(first, _) => first,
            };
        } else {
            let mut mask = 0u64;
            layout.sources_into(group, batch.quad_helpers.as_deref(), &mut self.sources);
            for (lane, src) in self.sources.iter().enumerate() {
                match src {
                    LaneSource::Fragment(_) => mask |= 1 << lane,
                    LaneSource::Helper(_) | LaneSource::HelperFragment(_) => {
                        mask |= 1 << lane;
                        self.helper_mask |= 1 << lane;
                    }
                    LaneSource::Empty => {}
                }
            }
            for (c, kind) in self.chunk_sources.iter_mut().enumerate().take(self.chunks) {
                *kind = ChunkSource::of(self.sources.get(c * CHUNK..(c + 1) * CHUNK).unwrap_or(&[]));
            }
            self.group_mask = mask;
            self.first = match self.sources.first() {
                Some(LaneSource::Fragment(i)) => *i,
                _ => 0,
            };
        }
        self.start_group(kernel);
        let stride = self.chunks * CHUNK;
        let regs: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut self.regs);
        for &v in &kernel.inputs {
            let dst = &mut regs[v as usize * stride..(v as usize + 1) * stride];
            let Some(column) = &batch.inputs[v as usize] else {
                dst.fill(0.0);
                continue;
            };
            // A whole group in one or two runs: one bounds check a run, none a chunk.
            match self.span {
                Some(Span::Run(first)) => {
                    dst.copy_from_slice(&column[first..first + stride]);
                    continue;
                }
                Some(Span::Rows(top, bottom)) => {
                    let half = stride / 2;
                    let rows =
                        column[top..top + half].chunks_exact(4).zip(column[bottom..bottom + half].chunks_exact(4));
                    for (d, (t, b)) in dst.chunks_exact_mut(CHUNK).zip(rows) {
                        d.copy_from_slice(&interleave_rows(t, b));
                    }
                    continue;
                }
                None => {}
            }
            for (c, (d, kind)) in dst.chunks_exact_mut(CHUNK).zip(&self.chunk_sources).enumerate() {
                match *kind {
                    ChunkSource::Run(i) => d.copy_from_slice(&column[i..i + CHUNK]),
                    ChunkSource::RowPair(t, b) => {
                        let (t, b) = (&column[t..t + 4], &column[b..b + 4]);
                        d.copy_from_slice(&interleave_rows(t, b));
                    }
                    ChunkSource::Lanes => {
                        let lanes = self.sources.get(c * CHUNK..).unwrap_or(&[]);
                        for (x, src) in d.iter_mut().zip(lanes.iter().chain(std::iter::repeat(&LaneSource::Empty))) {
                            *x = match *src {
                                LaneSource::Fragment(i) | LaneSource::HelperFragment(i) => column[i],
                                LaneSource::Helper(terms) => {
                                    let mut x = 0.0f32;
                                    for (i, w) in terms {
                                        if w != 0.0 {
                                            x += w * column[i];
                                        }
                                    }
                                    x
                                }
                                LaneSource::Empty => 0.0,
                            };
                        }
                    }
                }
            }
        }
        if self.precision == Precision::F16 {
            for &v in &kernel.inputs {
                let at = v as usize * self.chunks;
                for x in &mut self.regs[at..at + self.chunks] {
                    *x = f16::vector::round(*x);
                }
            }
        }
    }

    /// The state every group starts from, once its lanes (`group_mask`) are
    /// set: all lanes running, no open blocks, and the registers a path may
    /// read before writing at 0, so results never depend on which fragments
    /// shared a context before.
    fn start_group(&mut self, kernel: &Kernel) {
        self.cond = u64::MAX;
        self.loop_mask = u64::MAX;
        self.alive = self.group_mask;
        self.cond_stack.clear();
        self.loop_stack.clear();
        self.update_exec();
        // A bundle's group without lanes never issues.
        self.absent = 0;
        for &g in &self.bundle.masks {
            if self.exec & g == 0 {
                self.absent |= g;
            }
        }
        self.waiting_for = [u32::MAX; 8];
        let stride = self.chunks * CHUNK;
        let regs: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut self.regs);
        for &slot in &kernel.cleared {
            regs[slot as usize * stride..(slot as usize + 1) * stride].fill(0.0);
        }
    }

    /// Loads group `group` with inputs the caller computes: a rasterizer that
    /// streams fragments writes each input register's lanes straight into the
    /// register file, with no batch in between. `active` are the lanes that
    /// run (fragments and helpers), `helpers` the helper lanes among them;
    /// `fill(register, lanes)` gets `chunks` vectors of 8 lanes to write
    /// (lanes past `active` are padding), once per input the kernel reads.
    // The arguments are the group's identity and its lanes, each a plain number or mask; a struct would only rename them.
    #[allow(clippy::too_many_arguments)]
    pub fn load_direct(
        &mut self,
        kernel: &Kernel,
        group: usize,
        first_fragment: usize,
        active: u64,
        helpers: u64,
        quads: bool,
        mut fill: impl FnMut(u8, &mut [f32x8]),
    ) {
        self.group = group;
        self.first = first_fragment;
        self.pc = 0;
        self.issued_in_group = 0;
        self.quads = quads;
        self.sources.clear();
        self.chunk_sources = [ChunkSource::Lanes; 8];
        self.span = None;
        self.group_mask = active & self.all_lanes();
        self.helper_mask = helpers & self.group_mask;
        self.start_group(kernel);
        let n = self.chunks;
        for &v in &kernel.inputs {
            fill(v, &mut self.regs[v as usize * n..(v as usize + 1) * n]);
        }
        if self.precision == Precision::F16 {
            for &v in &kernel.inputs {
                let at = v as usize * self.chunks;
                for x in &mut self.regs[at..at + self.chunks] {
                    *x = f16::vector::round(*x);
                }
            }
        }
    }

    /// [`Context::output_lanes`] as `chunks` vectors of 8 lanes.
    #[inline]
    pub fn output_chunks(&self, kernel: &Kernel, k: usize) -> &[f32x8] {
        let n = self.chunks;
        let slot = (kernel.output_base() + kernel.outputs[k] as u16) as usize;
        &self.regs[slot * n..(slot + 1) * n]
    }

    /// The lanes of output `kernel.outputs[k]` after the group has run
    /// (`chunks × 8` values; read the lanes of [`Context::alive_mask`]).
    pub fn output_lanes(&self, kernel: &Kernel, k: usize) -> &[f32] {
        let stride = self.chunks * CHUNK;
        let regs: &[f32] = wide::bytemuck::cast_slice(&self.regs);
        let slot = (kernel.output_base() + kernel.outputs[k] as u16) as usize;
        &regs[slot * stride..(slot + 1) * stride]
    }

    /// Every lane of the context.
    fn all_lanes(&self) -> u64 {
        if self.lanes == 64 {
            u64::MAX
        } else {
            (1u64 << self.lanes) - 1
        }
    }

    /// The lanes not killed (helper lanes included).
    pub fn alive_mask(&self) -> u64 {
        self.alive
    }

    /// Writes the outputs of the group's fragments: `values[k]` is output
    /// `kernel.outputs[k]`. Helper lanes write nothing.
    pub fn store(&self, kernel: &Kernel, values: &mut [Vec<f32>], killed: &mut [bool]) {
        self.store_from(kernel, values, killed, 0);
    }

    /// [`Context::store`] into columns that start at fragment `offset` (a
    /// thread's share of the outputs): fragment i goes to index i − offset.
    pub fn store_from<V: AsMut<[f32]>>(&self, kernel: &Kernel, values: &mut [V], killed: &mut [bool], offset: usize) {
        let stride = self.chunks * CHUNK;
        let regs: &[f32] = wide::bytemuck::cast_slice(&self.regs);
        let base = kernel.output_base() as usize;
        let outputs = |k: usize| {
            let at = (base + kernel.outputs[k] as usize) * self.chunks;
            &self.regs[at..at + self.chunks]
        };
        // Each chunk's kill flags, from its byte of the dead lanes.
        let dead = |c: usize| &KILLED[((!self.alive >> (c * CHUNK)) & 0xff) as usize];
        // A whole group (fragments only) in one or two runs: one bounds check a run, none a chunk.
        match self.span {
            Some(Span::Run(first)) => {
                let at = first - offset;
                for (k, column) in values.iter_mut().enumerate().take(kernel.outputs.len()) {
                    for (d, &x) in column.as_mut()[at..at + stride].chunks_exact_mut(CHUNK).zip(outputs(k)) {
                        d.copy_from_slice(&canonical8(x));
                    }
                }
                for (c, d) in killed[at..at + stride].chunks_exact_mut(CHUNK).enumerate() {
                    d.copy_from_slice(dead(c));
                }
                return;
            }
            Some(Span::Rows(top, bottom)) => {
                let (top, bottom, half) = (top - offset, bottom - offset, stride / 2);
                for (k, column) in values.iter_mut().enumerate().take(kernel.outputs.len()) {
                    let (upper, lower) = split_rows(column.as_mut(), top, bottom, half);
                    for ((t, b), &x) in upper.chunks_exact_mut(4).zip(lower.chunks_exact_mut(4)).zip(outputs(k)) {
                        let (top, bottom) = split_row_pair(canonical8(x));
                        t.copy_from_slice(&top);
                        b.copy_from_slice(&bottom);
                    }
                }
                let (upper, lower) = split_rows(killed, top, bottom, half);
                for (c, (t, b)) in upper.chunks_exact_mut(4).zip(lower.chunks_exact_mut(4)).enumerate() {
                    let (top, bottom) = split_row_pair(*dead(c));
                    t.copy_from_slice(&top);
                    b.copy_from_slice(&bottom);
                }
                return;
            }
            None => {}
        }
        // Helper lanes write nothing: only chunks of fragments alone go whole.
        let mut kinds = self.chunk_sources;
        for (c, kind) in kinds.iter_mut().enumerate().take(self.chunks) {
            if (self.helper_mask >> (c * CHUNK)) & 0xff != 0 {
                *kind = ChunkSource::Lanes;
            }
        }
        let kinds = &kinds[..self.chunks];
        // The whole chunks output by output, so that each output's registers
        // and column are found once.
        for (k, column) in values.iter_mut().enumerate().take(kernel.outputs.len()) {
            let column = column.as_mut();
            for (&x, kind) in outputs(k).iter().zip(kinds) {
                match *kind {
                    ChunkSource::Run(i) => column[i - offset..][..CHUNK].copy_from_slice(&canonical8(x)),
                    ChunkSource::RowPair(t, b) => {
                        let (top, bottom) = split_row_pair(canonical8(x));
                        column[t - offset..][..4].copy_from_slice(&top);
                        column[b - offset..][..4].copy_from_slice(&bottom);
                    }
                    ChunkSource::Lanes => {}
                }
            }
        }
        for (c, kind) in kinds.iter().enumerate() {
            match *kind {
                ChunkSource::Run(i) => killed[i - offset..][..CHUNK].copy_from_slice(dead(c)),
                ChunkSource::RowPair(t, b) => {
                    let (top, bottom) = split_row_pair(*dead(c));
                    killed[t - offset..][..4].copy_from_slice(&top);
                    killed[b - offset..][..4].copy_from_slice(&bottom);
                }
                ChunkSource::Lanes => {
                    let lanes = self.sources.iter().enumerate().skip(c * CHUNK).take(CHUNK);
                    for (lane, src) in lanes {
                        if let LaneSource::Fragment(i) = *src {
                            let i = i - offset;
                            for (k, &o) in kernel.outputs.iter().enumerate() {
                                values[k].as_mut()[i] = canonical(regs[(base + o as usize) * stride + lane]);
                            }
                            killed[i] = self.alive & (1 << lane) == 0;
                        }
                    }
                }
            }
        }
    }

    /// [`Context::store`] into lists: each fragment's index, its outputs in
    /// order, and whether it was killed (for runs split between threads).
    pub fn store_list(&self, kernel: &Kernel, indices: &mut Vec<usize>, values: &mut Vec<f32>, killed: &mut Vec<bool>) {
        let stride = self.chunks * CHUNK;
        let regs: &[f32] = wide::bytemuck::cast_slice(&self.regs);
        let base = kernel.output_base() as usize;
        let mut push = |lane: usize, i: usize| {
            indices.push(i);
            values.extend(kernel.outputs.iter().map(|&o| canonical(regs[(base + o as usize) * stride + lane])));
            killed.push(self.alive & (1 << lane) == 0);
        };
        // A whole group keeps no lane sources: its span gives them.
        if let Some(span) = self.span {
            for c in 0..self.chunks {
                for (l, i) in span.chunk(c).fragments().into_iter().flatten().enumerate() {
                    push(c * CHUNK + l, i);
                }
            }
            return;
        }
        for (lane, src) in self.sources.iter().enumerate() {
            if let LaneSource::Fragment(i) = *src {
                push(lane, i);
            }
        }
    }

    /// Helper lanes of the loaded group.
    pub fn helper_mask(&self) -> u64 {
        self.helper_mask
    }

    #[inline(always)]
    fn update_exec(&mut self) {
        self.exec = self.cond & self.loop_mask & self.alive;
        self.full = self.exec == self.group_mask;
        if !self.full {
            let mut running = 0;
            for c in 0..self.chunks {
                self.lane_masks[c] = chunk_mask(self.exec, c);
                running += usize::from((self.exec >> (c * CHUNK)) & 0xff != 0);
            }
            self.running_chunks = running;
        }
    }

    #[inline(always)]
    fn fetch(&self, s: SrcRef, c: usize) -> f32x8 {
        let v = self.regs[s.slot as usize * self.chunks + c];
        match s.mods {
            0 => v,
            NEG => m::neg(v),
            ABS => m::abs(v),
            _ => m::neg(m::abs(v)),
        }
    }

    #[inline(always)]
    fn component(s: SrcRef, k: u16) -> SrcRef {
        SrcRef { slot: s.slot + k, mods: s.mods }
    }

    /// Computes `f` of the `K` sources for every chunk and writes it to `dst`
    /// on the active lanes (rounded to f16 first under `P_F16`, so masked-off
    /// lanes keep their values), or, when `whole` ([`MicroOp::writes_whole`]:
    /// no lane that is off reads the old values), to every lane of each chunk
    /// with an active lane, without the blend. `F`: every lane of the group
    /// runs (`self.full`), tested once per ALU run by the caller. `N` is the
    /// chunk count when known at compile time (0: read it from the context),
    /// so the common widths get straight-line code.
    #[inline(always)]
    fn alu<const P: u8, const N: usize, const K: usize, const F: bool>(
        &mut self,
        op: &MicroOp,
        srcs: [SrcRef; K],
        f: impl Fn([f32x8; K]) -> f32x8,
    ) {
        // `op.plain`: none of its sources has a modifier, so none of `srcs`.
        let (dst, whole) = (op.dst, op.writes_whole);
        if op.plain {
            self.alu_with::<P, N, K, false, F>(dst, whole, srcs, f)
        } else {
            self.alu_with::<P, N, K, true, F>(dst, whole, srcs, f)
        }
    }

    #[inline(always)]
    fn alu_with<const P: u8, const N: usize, const K: usize, const MODS: bool, const F: bool>(
        &mut self,
        dst: u16,
        whole: bool,
        srcs: [SrcRef; K],
        f: impl Fn([f32x8; K]) -> f32x8,
    ) {
        // One chunk (8 lanes) measured faster on the plain path below.
        if N > 1 {
            return self.alu_fixed::<P, N, K, MODS, F>(dst, whole, srcs, f);
        }
        let n = if N == 0 { self.chunks } else { N };
        // Plain loops, not array maps: those are not always inlined.
        let d = dst as usize * n;
        let mut at = [0usize; K];
        let mut highest = d;
        let (and, xor) = modifier_masks::<MODS, K>(&srcs);
        for k in 0..K {
            at[k] = srcs[k].slot as usize * n;
            highest = highest.max(at[k]);
        }
        let regs = &mut self.regs[..];
        // One check here lets the compiler drop the per-chunk bounds checks.
        assert!(highest + n <= regs.len());
        let compute = |regs: &[f32x8], c: usize| {
            let mut x = [f32x8::splat(0.0); K];
            for k in 0..K {
                let v = regs[at[k] + c];
                x[k] = if MODS { (v & and[k]) ^ xor[k] } else { v };
            }
            finish::<P>(f(x))
        };
        if F {
            for c in 0..n {
                regs[d + c] = compute(regs, c);
            }
        } else if whole {
            for c in 0..n {
                // A chunk with no running lane keeps its values: skip its work
                // (a branch coherent over 8 lanes costs only the side it takes).
                if (self.exec >> (c * CHUNK)) & 0xff != 0 {
                    regs[d + c] = compute(regs, c);
                }
            }
        } else {
            for c in 0..n {
                if (self.exec >> (c * CHUNK)) & 0xff != 0 {
                    let v = compute(regs, c);
                    regs[d + c] = self.lane_masks[c].select(v, regs[d + c]);
                }
            }
        }
    }

    /// [`Context::alu_with`] for a chunk count known at compile time: each
    /// source and the destination are borrowed as `[Cell<f32x8>; N]` (one
    /// bounds check each, none per chunk, however many sources; cells because
    /// the destination may be a source), so every chunk loop unrolls.
    #[inline(always)]
    fn alu_fixed<const P: u8, const N: usize, const K: usize, const MODS: bool, const F: bool>(
        &mut self,
        dst: u16,
        whole: bool,
        srcs: [SrcRef; K],
        f: impl Fn([f32x8; K]) -> f32x8,
    ) {
        let (regs, _) = Cell::from_mut(&mut self.regs[..]).as_slice_of_cells().as_chunks::<N>();
        let d = chunks::<N>(regs, dst);
        let mut src = [d; K];
        let (and, xor) = modifier_masks::<MODS, K>(&srcs);
        for k in 0..K {
            src[k] = chunks::<N>(regs, srcs[k].slot);
        }
        let compute = |c: usize| {
            let mut x = [f32x8::splat(0.0); K];
            for k in 0..K {
                let v = src[k][c].get();
                x[k] = if MODS { (v & and[k]) ^ xor[k] } else { v };
            }
            finish::<P>(f(x))
        };
        let every_chunk_runs = self.running_chunks == N;
        if F || (whole && every_chunk_runs) {
            // Every lane's value may be written, and no chunk is skipped.
            for (c, out) in d.iter().enumerate() {
                out.set(compute(c));
            }
        } else if every_chunk_runs {
            for (c, out) in d.iter().enumerate() {
                out.set(self.lane_masks[c].select(compute(c), out.get()));
            }
        } else if whole {
            for (c, out) in d.iter().enumerate() {
                // A chunk with no running lane keeps its values: skip its work
                // (a branch coherent over 8 lanes costs only the side it takes).
                if (self.exec >> (c * CHUNK)) & 0xff != 0 {
                    out.set(compute(c));
                }
            }
        } else {
            for (c, out) in d.iter().enumerate() {
                if (self.exec >> (c * CHUNK)) & 0xff != 0 {
                    out.set(self.lane_masks[c].select(compute(c), out.get()));
                }
            }
        }
    }

    #[inline(always)]
    fn unary<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp, f: impl Fn(f32x8) -> f32x8) {
        self.alu::<P, N, 1, F>(op, [op.src[0]], |[a]| f(a));
    }

    #[inline(always)]
    fn binary<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp, f: impl Fn(f32x8, f32x8) -> f32x8) {
        self.alu::<P, N, 2, F>(op, [op.src[0], op.src[1]], |[a, b]| f(a, b));
    }

    /// [`Context::unary`] as a call, for the long polynomials (`exp2`, `log2`,
    /// `sin`, `cos`, `pow`), so that the ALU's copies do not each carry them
    /// (build time, see [`Context::execute_run`]). One call per instruction
    /// and group costs nothing beside the polynomial on every chunk; a call
    /// per chunk measured 4.5% more instructions a fragment on
    /// branchy_heavy_pixel.
    #[inline(never)]
    fn unary_outlined<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp, f: impl Fn(f32x8) -> f32x8) {
        self.unary::<P, N, F>(op, f);
    }

    /// [`Context::binary`] as a call: see [`Context::unary_outlined`].
    #[inline(never)]
    fn binary_outlined<const P: u8, const N: usize, const F: bool>(
        &mut self,
        op: &MicroOp,
        f: impl Fn(f32x8, f32x8) -> f32x8,
    ) {
        self.binary::<P, N, F>(op, f);
    }

    /// The lanes where source `a` is not zero (NaN counts as not zero).
    #[inline(always)]
    fn nonzero_lanes(&self, a: SrcRef) -> u64 {
        let mut bits = 0u64;
        for c in 0..self.chunks {
            let lanes = self.fetch(a, c).simd_ne(f32x8::splat(0.0)).to_bitmask() as u64;
            bits |= lanes << (c * CHUNK);
        }
        bits & self.group_mask
    }

    /// One lane's value of a source, with its modifiers.
    #[inline(always)]
    fn lane_value(regs: &[f32], stride: usize, s: SrcRef, lane: usize) -> f32 {
        let x = regs[s.slot as usize * stride + lane];
        let x = if s.mods & ABS != 0 { x.abs() } else { x };
        if s.mods & NEG != 0 {
            -x
        } else {
            x
        }
    }

    /// `sample`, `sample_l`, `sample_b`: the LOD per lane, then one filtered
    /// lookup per active lane (inactive lanes fetch nothing); `round` rounds
    /// the results to f16.
    fn sample(&mut self, op: &MicroOp, env: &Env, counts: &mut Counts, round: bool) -> u64 {
        let Some(tex) = env.textures[op.tex as usize] else {
            unreachable!("textures are checked before the run starts")
        };
        let sampler = env.samplers[op.sampler as usize];
        let stride = self.chunks * CHUNK;
        let quads = self.quads;
        let (exec, full) = (self.exec, self.full);
        let lanes = self.lanes;
        let collect = env.collect_lines;
        let tile_shift = env.tile.trailing_zeros();
        let texture_id = op.tex;
        self.lines.clear();
        let lines = &mut self.lines;
        let regs: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut self.regs);
        let c_at = op.src[0].slot as usize * stride;
        let d_at = op.dst as usize * stride;
        let kind = tex.kind();
        let three = kind == TextureKind::Cube || sampler.compare.is_some();
        let coords = |regs: &[f32], l: usize| -> [f32; 3] {
            [regs[c_at + l], regs[c_at + stride + l], if three { regs[c_at + 2 * stride + l] } else { 0.0 }]
        };
        // The LOD before the sampler's bias: explicit, from the quad's
        // derivatives, or 0 for a list of fragments.
        let mut lambda = [0.0f32; 64];
        let lod_matters = sampler.mag != sampler.min || sampler.uses_mips();
        match op.opcode {
            Opcode::SampleL => {
                for (l, x) in lambda.iter_mut().enumerate().take(lanes) {
                    *x = Self::lane_value(regs, stride, op.src[1], l);
                }
            }
            _ if quads && lod_matters && kind != TextureKind::Cube => {
                // Coarse derivatives, one per quad, like most GPUs; eight
                // quads' LODs at a time.
                let (u, v) = (&regs[c_at..c_at + lanes], &regs[c_at + stride..c_at + stride + lanes]);
                let (w, h) = (tex.width(), tex.height());
                let (u, v, lambda) = (u.chunks(32), v.chunks(32), lambda[..lanes].chunks_mut(32));
                for ((u, v), lambda) in u.zip(v).zip(lambda) {
                    match (
                        <&[f32; 32]>::try_from(u),
                        <&[f32; 32]>::try_from(v),
                        <&mut [f32; 32]>::try_from(&mut *lambda),
                    ) {
                        (Ok(u), Ok(v), Ok(lambda)) => quad_lods(u, v, lambda, w, h),
                        // Fewer than eight quads (under 32 lanes): padded.
                        _ => {
                            let pad = |x: &[f32]| std::array::from_fn(|l| x.get(l).copied().unwrap_or(0.0));
                            let mut whole = [0.0; 32];
                            quad_lods(&pad(u), &pad(v), &mut whole, w, h);
                            lambda.copy_from_slice(&whole[..lambda.len()]);
                        }
                    }
                }
            }
            _ if quads && lod_matters => {
                let (w, h) = (tex.width(), tex.height());
                for q in 0..lanes / 4 {
                    let b = 4 * q;
                    if (exec >> b) & 0xf == 0 {
                        continue;
                    }
                    // Coarse derivatives, one per quad, like most GPUs.
                    // Cube maps: every lane projected onto the top-left lane's face.
                    let face = if kind == TextureKind::Cube {
                        let c0 = coords(regs, b);
                        shadercore_texture::cube::face_coords(c0[0], c0[1], c0[2]).0
                    } else {
                        0
                    };
                    let st = |l: usize| -> (f32, f32) {
                        let c = coords(regs, l);
                        if kind == TextureKind::Cube {
                            shadercore_texture::cube::coords_on_face(face, c[0], c[1], c[2])
                        } else {
                            (c[0], c[1])
                        }
                    };
                    let (p0, p1, p2) = (st(b), st(b + 1), st(b + 2));
                    let f = Footprint { dudx: p1.0 - p0.0, dvdx: p1.1 - p0.1, dudy: p2.0 - p0.0, dvdy: p2.1 - p0.1 };
                    let lod = shadercore_texture::lod_from_derivatives(f, w, h);
                    lambda[b..b + 4].fill(lod);
                }
            }
            _ => {}
        }
        if op.opcode == Opcode::SampleB {
            for (l, x) in lambda.iter_mut().enumerate().take(lanes) {
                *x += Self::lane_value(regs, stride, op.src[1], l);
            }
        }
        let mut active = exec;
        let mut texels = 0u64;
        let kind_index = Counts::sample_kind(&sampler, kind);
        // Depth comparison (shadow maps) on eight lanes, reading the
        // reference from the coordinate's third component.
        let compare8 = !collect && shadercore_texture::sample8_compare_applies(tex, &sampler);
        if compare8 || (!collect && shadercore_texture::sample8_applies(tex, &sampler)) {
            // Eight lanes at a time where the texture allows it; bit-identical
            // to the lane-by-lane loop below, which takes any lane left over.
            let mut r = shadercore_texture::Samples8::default();
            // Shared samples not yet counted: (minified, LOD bits), LOD, lanes.
            let mut run: Option<((bool, u32), f32, u64)> = None;
            for chunk in 0..self.chunks {
                let base = chunk * CHUNK;
                let mask = ((exec >> base) & 0xff) as u8;
                if mask == 0 {
                    continue;
                }
                let lanes8 = |at: usize| -> [f32; 8] {
                    let mut x = [0.0; 8];
                    x.copy_from_slice(&regs[at + base..at + base + CHUNK]);
                    x
                };
                let (u, v) = (lanes8(c_at), lanes8(c_at + stride));
                let mut lam = [0.0f32; 8];
                lam.copy_from_slice(&lambda[base..base + CHUNK]);
                let sampled = if compare8 {
                    let reference = lanes8(c_at + 2 * stride);
                    shadercore_texture::sample8_compare_into(tex, &sampler, &u, &v, &reference, &lam, mask, &mut r)
                } else {
                    shadercore_texture::sample8_into(tex, &sampler, &u, &v, &lam, mask, &mut r)
                };
                if !sampled {
                    continue;
                }
                // Written as the ALU writes: whole under a full mask, else
                // through the chunk's lane mask.
                let regs8: &mut [f32x8] = wide::bytemuck::cast_slice_mut(regs);
                for (k, values) in r.rgba.iter().enumerate() {
                    let at = (d_at + k * stride) / CHUNK + chunk;
                    let value = f32x8::new(*values);
                    let value = if round { f16::vector::round(value) } else { value };
                    regs8[at] = if full { value } else { self.lane_masks[chunk].select(value, regs8[at]) };
                }
                if r.shared {
                    let (first, n) = (mask.trailing_zeros() as usize, mask.count_ones());
                    texels += (r.taps[first] * n) as u64;
                    // Chunks in a row with the same LOD are counted at once
                    // (finding the LOD bucket took a fifth of this loop).
                    let key = (r.minified[first], r.lod[first].to_bits());
                    match &mut run {
                        Some((k, _, count)) if *k == key => *count += n as u64,
                        _ => {
                            if let Some(((minified, _), lod, count)) = run {
                                counts.record_samples(kind_index, minified, lod, count);
                            }
                            run = Some((key, r.lod[first], n as u64));
                        }
                    }
                } else {
                    let mut m = mask;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        texels += r.taps[i] as u64;
                        counts.record_sample(kind_index, r.minified[i], r.lod[i]);
                    }
                }
                active &= !((mask as u64) << base);
            }
            if let Some(((minified, _), lod, count)) = run {
                counts.record_samples(kind_index, minified, lod, count);
            }
        }
        while active != 0 {
            let l = active.trailing_zeros() as usize;
            active &= active - 1;
            let c = coords(regs, l);
            let r = if collect {
                shadercore_texture::sample_texture_touching(tex, &sampler, c, lambda[l], &mut |face, level, x, y| {
                    lines.push(Line::new(texture_id, face as u8, level as u8, x >> tile_shift, y >> tile_shift));
                })
            } else {
                shadercore_texture::sample_texture(tex, &sampler, c, lambda[l])
            };
            for (k, value) in r.rgba.into_iter().enumerate() {
                regs[d_at + k * stride + l] = if round { f16::scalar::round(value) } else { value };
            }
            texels += r.taps as u64;
            counts.record_sample(kind_index, r.minified, r.lod);
        }
        counts.texels += texels;
        texels
    }

    /// `ddx`/`ddy`: within each quad, the difference right − left (top row) or
    /// bottom − top (left column), the same for the quad's four lanes.
    fn derivative<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp, vertical: bool) {
        let a = op.src[0];
        if !self.quads {
            self.alu::<P, N, 1, F>(op, [a], |_| f32x8::splat(0.0));
            return;
        }
        let other = if vertical { 2 } else { 1 };
        self.alu::<P, N, 1, F>(op, [a], |[v]| {
            let x = v.to_array();
            let mut out = [0.0f32; 8];
            for q in 0..2 {
                let d = x[4 * q + other] - x[4 * q];
                out[4 * q..4 * q + 4].fill(d);
            }
            f32x8::new(out)
        });
    }

    /// Issues the instruction at the program counter.
    #[inline]
    pub fn step(&mut self, kernel: &Kernel, env: &Env, counts: &mut Counts) -> Result<Issue, ExecError> {
        specialized!(self, step_n(kernel, env, counts))
    }

    /// The issues the group may still make before it passes its budget.
    pub fn issues_left(&self) -> u64 {
        self.budget.saturating_sub(self.issued_in_group)
    }

    /// Issues the next `k` instructions, which must all be ALU ones (no mask
    /// changes, no failure), as `k` calls of [`Context::step`] would, each
    /// counted as its own issue under the unchanged mask: a cycle-level
    /// core's stretch of issues from one context that nothing interrupts.
    /// The caller keeps `k` within [`Context::issues_left`].
    pub fn step_alu(&mut self, kernel: &Kernel, counts: &mut Counts, k: usize) {
        debug_assert!(self.bundle.is_empty() && k as u64 <= self.issues_left());
        debug_assert!(kernel.blocks.alu_end(self.pc) >= self.pc + k);
        specialized!(self, step_alu_n(kernel, counts, k))
    }

    #[inline(never)]
    fn step_alu_n<const P: u8, const N: usize>(&mut self, kernel: &Kernel, counts: &mut Counts, k: usize) {
        let pc = self.pc;
        let ops = &kernel.ops[pc..pc + k];
        self.execute_run::<P, N>(ops);
        counts.issue_ops(ops, self.exec, self.helper_mask);
        self.issued_in_group += k as u64;
        self.pc = pc + k;
    }

    /// Runs the loaded group to its end: [`Context::step`] until
    /// [`Context::finished`], with the dispatch chosen once per group.
    pub fn run_group(&mut self, kernel: &Kernel, env: &Env, counts: &mut Counts) -> Result<(), ExecError> {
        // Bundled contexts count by group: their own copies, so the others
        // pay nothing for it.
        match (self.precision, self.chunks, !self.bundle.is_empty()) {
            (Precision::F32, 1, false) => self.run_n::<P_F32, 1, false>(kernel, env, counts),
            (Precision::F32, 2, false) => self.run_n::<P_F32, 2, false>(kernel, env, counts),
            (Precision::F32, 4, false) => self.run_n::<P_F32, 4, false>(kernel, env, counts),
            (Precision::F32, 8, false) => self.run_n::<P_F32, 8, false>(kernel, env, counts),
            (Precision::F32, _, false) => self.run_n::<P_F32, 0, false>(kernel, env, counts),
            (Precision::F16, _, false) => self.run_n::<P_F16, 0, false>(kernel, env, counts),
            (Precision::Fast, 1, false) => self.run_n::<P_FAST, 1, false>(kernel, env, counts),
            (Precision::Fast, 8, false) => self.run_n::<P_FAST, 8, false>(kernel, env, counts),
            (Precision::Fast, _, false) => self.run_n::<P_FAST, 0, false>(kernel, env, counts),
            (Precision::F32, 8, true) => self.run_n::<P_F32, 8, true>(kernel, env, counts),
            (Precision::F32, _, true) => self.run_n::<P_F32, 0, true>(kernel, env, counts),
            (Precision::F16, _, true) => self.run_n::<P_F16, 0, true>(kernel, env, counts),
            (Precision::Fast, 8, true) => self.run_n::<P_FAST, 8, true>(kernel, env, counts),
            (Precision::Fast, _, true) => self.run_n::<P_FAST, 0, true>(kernel, env, counts),
        }
    }

    #[inline(never)]
    fn step_n<const P: u8, const N: usize>(
        &mut self,
        kernel: &Kernel,
        env: &Env,
        counts: &mut Counts,
    ) -> Result<Issue, ExecError> {
        self.step_as::<P, N, false>(kernel, env, counts)
    }

    /// `B`: the context is bundled (counts by group).
    #[inline(never)]
    fn run_n<const P: u8, const N: usize, const B: bool>(
        &mut self,
        kernel: &Kernel,
        env: &Env,
        counts: &mut Counts,
    ) -> Result<(), ExecError> {
        while self.pc < self.n_ops {
            let pc = self.pc;
            let end = kernel.blocks.end(pc);
            let len = (end - pc) as u64;
            // A straight ALU run within the budget goes in one step; anything
            // else (and a run that would pass the budget, to stop at its exact pc) one instruction at a time.
            if len > 1 && self.issued_in_group + len <= self.budget {
                // Executed with its fused instructions; counted as its own.
                let ops = kernel.blocks.fused(pc).unwrap_or(&kernel.ops[pc..end]);
                // Packing needs a mask that leaves fewer chunks packed than the group's.
                let packed = if self.full {
                    None
                } else {
                    let (running, dense, chunks) = (self.running_chunks, pack::dense_chunks(self.exec), self.chunks);
                    let pays = |plan: &&PackPlan| dense < chunks && pack::pays(plan, running, dense, chunks);
                    kernel.blocks.plan(pc).filter(pays).map(|plan| (plan, dense))
                };
                match packed {
                    Some((plan, dense)) => {
                        self.execute_run_packed::<P>(ops, plan, dense, kernel.uniform_base() as usize)
                    }
                    None => self.execute_run::<P, N>(ops),
                }
                self.issued_in_group += len;
                let opcodes = kernel.blocks.opcodes(pc);
                if B {
                    counts.issue_run_grouped(opcodes, len, self.exec, self.helper_mask, &self.bundle);
                } else {
                    counts.issue_run(opcodes, len, self.exec, self.helper_mask);
                }
                self.pc = end;
            } else {
                self.step_as::<P, N, B>(kernel, env, counts)?;
            }
        }
        Ok(())
    }

    /// Runs an ALU instruction (the ISA table's `Alu` class) on the active
    /// lanes; it changes no mask, counts nothing and cannot fail.
    #[inline(always)]
    fn execute_alu<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp) {
        match op.opcode {
            Opcode::Mov => self.unary::<P, N, F>(op, |a| a),
            Opcode::Add => self.binary::<P, N, F>(op, |a, b| a + b),
            Opcode::Sub => self.binary::<P, N, F>(op, |a, b| a - b),
            Opcode::Mul => self.binary::<P, N, F>(op, |a, b| a * b),
            Opcode::Madd => {
                self.alu::<P, N, 3, F>(op, op.src, |[a, b, c]| a * b + c);
            }
            // A uniform bound that `Kernel::compile` found exact for a compare
            // and a select (`a > b ? a : b`, one maxps) takes one instruction
            // instead of nine.
            Opcode::Min => match op.select_bounds {
                0b10 => self.binary::<P, N, F>(op, m::less_or_second),
                0b01 => self.binary::<P, N, F>(op, |a, b| m::less_or_second(b, a)),
                _ => self.binary::<P, N, F>(op, m::min),
            },
            Opcode::Max => match op.select_bounds {
                0b10 => self.binary::<P, N, F>(op, m::greater_or_second),
                0b01 => self.binary::<P, N, F>(op, |a, b| m::greater_or_second(b, a)),
                _ => self.binary::<P, N, F>(op, m::max),
            },
            Opcode::Clmp => match op.select_bounds {
                0b110 => {
                    self.alu::<P, N, 3, F>(op, op.src, |[a, lo, hi]| m::less_or_second(m::greater_or_second(a, lo), hi))
                }
                _ => self.alu::<P, N, 3, F>(op, op.src, |[a, lo, hi]| m::min(m::max(a, lo), hi)),
            },
            Opcode::Rcp if P == P_FAST => self.unary::<P, N, F>(op, fast::vector::rcp),
            Opcode::Sqrt if P == P_FAST => self.unary::<P, N, F>(op, fast::vector::sqrt),
            Opcode::Exp2 if P == P_FAST => self.unary_outlined::<P, N, F>(op, fast::vector::exp2),
            Opcode::Log2 if P == P_FAST => self.unary_outlined::<P, N, F>(op, fast::vector::log2),
            Opcode::Pow if P == P_FAST => self.binary_outlined::<P, N, F>(op, fast::vector::pow),
            Opcode::Rcp => self.unary::<P, N, F>(op, |a| f32x8::splat(1.0) / a),
            Opcode::Rsq => self.unary::<P, N, F>(op, rsq::<P>),
            Opcode::Sqrt => self.unary::<P, N, F>(op, |a| a.sqrt()),
            Opcode::Exp2 => self.unary_outlined::<P, N, F>(op, m::exp2),
            Opcode::Log2 => self.unary_outlined::<P, N, F>(op, m::log2),
            Opcode::Sin => self.unary_outlined::<P, N, F>(op, m::sin),
            Opcode::Cos => self.unary_outlined::<P, N, F>(op, m::cos),
            Opcode::Pow => self.binary_outlined::<P, N, F>(op, m::pow),
            Opcode::Dp3 => match op.normalize {
                Some(fused) => self.normalize3::<P, N, F>(op, fused),
                None => {
                    let [a, b, _] = op.src;
                    let (a1, a2) = (Self::component(a, 1), Self::component(a, 2));
                    let (b1, b2) = (Self::component(b, 1), Self::component(b, 2));
                    self.alu::<P, N, 6, F>(op, [a, a1, a2, b, b1, b2], |[x0, x1, x2, y0, y1, y2]| {
                        dot3([x0, x1, x2], [y0, y1, y2])
                    });
                }
            },
            Opcode::Floor => self.unary::<P, N, F>(op, m::floor),
            Opcode::Fract => self.unary::<P, N, F>(op, m::fract),
            Opcode::Slt => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_lt(b))),
            Opcode::Sge => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_ge(b))),
            Opcode::Sgt => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_gt(b))),
            Opcode::Sle => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_le(b))),
            Opcode::Seq => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_eq(b))),
            Opcode::Sne => self.binary::<P, N, F>(op, |a, b| m::bool(a.simd_ne(b))),
            Opcode::Ddx => self.derivative::<P, N, F>(op, false),
            Opcode::Ddy => self.derivative::<P, N, F>(op, true),
            // Not ALU instructions: `step_as` runs them.
            _ => debug_assert!(false, "{:?} is not an ALU instruction", op.opcode),
        }
    }

    /// A fused normalize ([`Normalize3`]): its
    /// five instructions a chunk at a time, each reading and writing the
    /// register file as it would alone, so slots that overlap read what they
    /// would read in turn; the same operations in the same order as `dp3`,
    /// `rsq` and `mul`, so the same bits.
    #[inline(always)]
    fn normalize3<const P: u8, const N: usize, const F: bool>(&mut self, op: &MicroOp, fused: Normalize3) {
        let a = op.src[0].slot;
        let [o0, o1, o2] = fused.outs;
        let (exec, lane_masks) = (self.exec, &self.lane_masks);
        if N > 1 {
            // The chunk count known: each slot one `[Cell; N]` (one bounds
            // check a slot, none a chunk), and the chunk loop unrolls.
            let (regs, _) = Cell::from_mut(&mut self.regs[..]).as_slice_of_cells().as_chunks::<N>();
            // Written out, not an array map: that was a call.
            let at = |s: u16| chunks::<N>(regs, s);
            let slots = [at(op.dst), at(a), at(a + 1), at(a + 2), at(o0), at(o1), at(o2)];
            for c in 0..N {
                normalize3_chunk::<P, F>(slots.map(|s| &s[c]), fused.whole, exec, c, lane_masks);
            }
        } else {
            let n = if N == 0 { self.chunks } else { N };
            let regs = Cell::from_mut(&mut self.regs[..]).as_slice_of_cells();
            let slot = |s: u16| -> &[Cell<f32x8>] {
                let at = s as usize * n;
                &regs[at..at + n]
            };
            let slots = [slot(op.dst), slot(a), slot(a + 1), slot(a + 2), slot(o0), slot(o1), slot(o2)];
            for c in 0..n {
                normalize3_chunk::<P, F>(slots.map(|s| &s[c]), fused.whole, exec, c, lane_masks);
            }
        }
    }

    /// Runs a straight stretch of ALU instructions under the unchanged mask,
    /// which it tests once. This is the one place [`Context::execute_alu`] is
    /// inlined, one copy for each specialization and mask: a functional run,
    /// a cycle-level stretch and a single instruction all call it. Inlined
    /// into each of those in each specialization, the ALU was copied 92 times
    /// and the crate took 18 minutes to build at opt-level 1; the call costs
    /// a few instructions a run.
    #[inline(never)]
    fn execute_run<const P: u8, const N: usize>(&mut self, ops: &[MicroOp]) {
        if self.full {
            for op in ops {
                self.execute_alu::<P, N, true>(op);
            }
        } else {
            for op in ops {
                self.execute_alu::<P, N, false>(op);
            }
        }
    }

    /// [`Context::execute_run`] on the running lanes packed together
    /// ([`crate::pack`]): `plan`'s reads are packed into `packed_regs`, the
    /// run executes there as on a full group of `dense` chunks, and its
    /// writes are unpacked to their lanes. The uniform slots start at `base`.
    #[inline(never)]
    fn execute_run_packed<const P: u8>(&mut self, ops: &[MicroOp], plan: &PackPlan, dense: usize, base: usize) {
        let (n, exec) = (self.chunks, self.exec);
        if self.packed_regs.is_empty() {
            self.packed_regs = vec![f32x8::splat(0.0); self.regs.len() + 1];
        }
        let (regs, packed) = (&self.regs, &mut self.packed_regs);
        // The uniform slots hold the same values in every run of one width.
        if self.packed_uniforms != dense {
            let slots = regs.len() / n;
            for slot in base..slots {
                packed[slot * dense..slot * dense + dense].fill(regs[slot * n]);
            }
            self.packed_uniforms = dense;
        }
        for &slot in &plan.reads {
            let slot = slot as usize;
            pack::pack(exec, &regs[slot * n..slot * n + n], &mut packed[slot * dense..slot * dense + dense]);
        }
        std::mem::swap(&mut self.regs, &mut self.packed_regs);
        (self.chunks, self.full) = (dense, true);
        // The widths that have their own copy of the ALU (`specialized!`).
        match dense {
            1 if P == P_F32 => self.execute_run::<P_F32, 1>(ops),
            2 if P == P_F32 => self.execute_run::<P_F32, 2>(ops),
            4 if P == P_F32 => self.execute_run::<P_F32, 4>(ops),
            1 if P == P_FAST => self.execute_run::<P_FAST, 1>(ops),
            2 if P == P_FAST => self.execute_run::<P_FAST, 2>(ops),
            4 if P == P_FAST => self.execute_run::<P_FAST, 4>(ops),
            _ => self.execute_run::<P, 0>(ops),
        }
        (self.chunks, self.full) = (n, false);
        std::mem::swap(&mut self.regs, &mut self.packed_regs);
        let (regs, packed) = (&mut self.regs, &self.packed_regs);
        for &slot in &plan.writes {
            let slot = slot as usize;
            pack::unpack(exec, &packed[slot * dense..], &mut regs[slot * n..slot * n + n], &self.lane_masks);
        }
    }

    /// [`Context::step`] in precision `P` (`B`: counted by group, bundled).
    #[inline(always)]
    fn step_as<const P: u8, const N: usize, const B: bool>(
        &mut self,
        kernel: &Kernel,
        env: &Env,
        counts: &mut Counts,
    ) -> Result<Issue, ExecError> {
        let pc = self.pc;
        let op = &kernel.ops[pc];
        self.issued_in_group += 1;
        if self.issued_in_group > self.budget {
            return Err(ExecError::Budget { group: self.group, first_fragment: self.first, pc, budget: self.budget });
        }
        let mut issue = Issue { pc: pc as u32, mask: self.exec, texels: 0 };
        let mut next = pc + 1;
        match op.opcode {
            Opcode::Sample | Opcode::SampleL | Opcode::SampleB => {
                issue.texels = self.sample(op, env, counts, P == P_F16);
                // A request per group with an active lane.
                counts.texture_requests +=
                    if B { Counts::groups_in(issue.mask, &self.bundle.masks) } else { (issue.mask != 0) as u64 };
            }
            Opcode::If => {
                let taken = self.nonzero_lanes(op.src[0]) & self.exec;
                if B {
                    // Each group with a running lane branches on its own lanes.
                    counts.branch_grouped(taken, self.exec, &self.bundle);
                } else {
                    counts.branch(taken, self.exec);
                }
                self.cond_stack.push(self.cond);
                self.cond &= taken | !self.exec;
                self.update_exec();
                if self.exec == 0 {
                    next = op.target as usize;
                }
            }
            Opcode::Else => {
                // Unreachable from input: `Flow::analyze` (run by the assembler and `validate`) rejects an `else` outside an `if`, and a Kernel is only
                // compiled from a checked Program.
                #[allow(clippy::expect_used)]
                let outer = *self.cond_stack.last().expect("validated: else is inside an if");
                if B {
                    self.arrive(pc);
                }
                issue.mask = outer & self.loop_mask & self.alive;
                self.cond = outer & !self.cond;
                self.update_exec();
                if self.exec == 0 {
                    next = op.target as usize;
                }
            }
            Opcode::Endif => {
                // Unreachable from input: `Flow::analyze` rejects an `endif` without its `if`, and a Kernel is only
                // compiled from a checked Program.
                #[allow(clippy::expect_used)]
                let outer = self.cond_stack.pop().expect("validated: endif closes an if");
                if B {
                    self.arrive(pc);
                }
                self.cond = outer;
                self.update_exec();
                issue.mask = self.exec;
                if self.exec == 0 {
                    next = op.skip as usize;
                }
            }
            Opcode::Loop => {
                self.loop_stack.push((self.loop_mask, self.exec));
                self.loop_mask = self.exec;
            }
            Opcode::Break => {
                self.loop_mask &= !self.exec;
                self.update_exec();
                next = op.skip as usize;
            }
            Opcode::Breakc => {
                let leaving = self.nonzero_lanes(op.src[0]) & self.exec;
                counts.branch(leaving, self.exec);
                self.loop_mask &= !leaving;
                self.update_exec();
                if self.exec == 0 {
                    next = op.skip as usize;
                }
            }
            Opcode::Endloop => {
                // Unreachable from input: `Flow::analyze` rejects an `endloop` without its `loop`, and a Kernel is only
                // compiled from a checked Program.
                #[allow(clippy::expect_used)]
                let (outer, entered) = *self.loop_stack.last().expect("validated: endloop closes a loop");
                issue.mask = entered & self.alive;
                if self.exec != 0 {
                    next = op.target as usize + 1;
                } else {
                    self.loop_stack.pop();
                    self.loop_mask = outer;
                    self.update_exec();
                    if self.exec == 0 {
                        next = op.skip as usize;
                    }
                }
            }
            Opcode::Kill => {
                // Helper lanes are not fragments: they can stop, but nothing is discarded.
                counts.killed += (self.exec & !self.helper_mask).count_ones() as u64;
                self.alive &= !self.exec;
                self.update_exec();
                next = op.skip as usize;
            }
            _ => self.execute_run::<P, N>(std::slice::from_ref(op)),
        }
        if B {
            debug_assert!(
                matches!(op.opcode, Opcode::Else | Opcode::Endif)
                    || self.bundle.masks.iter().all(|&g| (issue.mask & g != 0) == (self.absent & g == 0)),
                "away from a marker a group is present exactly when a lane of it runs"
            );
            counts.issue_grouped(op.opcode, issue.mask, self.helper_mask, &self.bundle, !self.absent);
            // Where the bundle goes on, the groups with no lane left running
            // would jump alone: they wait for the jump's target.
            if next == pc + 1 {
                match op.opcode {
                    Opcode::If | Opcode::Else => self.depart(op.target),
                    Opcode::Endif => self.depart(op.skip),
                    _ => {}
                }
            }
        } else {
            counts.issue(op.opcode, issue.mask, self.helper_mask);
        }
        self.pc = next;
        Ok(issue)
    }

    /// Bundled: the absent groups that jumped to `pc` are back.
    #[inline]
    fn arrive(&mut self, pc: usize) {
        if self.absent == 0 {
            return;
        }
        for (k, &g) in self.bundle.masks.iter().enumerate() {
            if self.waiting_for[k] == pc as u32 {
                self.absent &= !g;
                self.waiting_for[k] = u32::MAX;
            }
        }
    }

    /// Bundled: the present groups with no lane running jump, alone, to `to`.
    #[inline]
    fn depart(&mut self, to: u32) {
        // No lane present and off: every present group runs on.
        if self.bundle.union & !self.absent & !self.exec == 0 {
            return;
        }
        for (k, &g) in self.bundle.masks.iter().enumerate() {
            if self.absent & g == 0 && self.exec & g == 0 {
                self.absent |= g;
                self.waiting_for[k] = to;
            }
        }
    }
}
