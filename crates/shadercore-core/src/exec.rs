//! One execution context: a group of W fragments with its own registers,
//! program counter and mask stacks, stepped one instruction at a time.
//!
//! The masks follow Mesa's `tgsi_exec.c`: a condition mask for `if`/`else`,
//! a loop mask for `loop`/`break`, a kill mask, each as a u64 of lanes, and
//! the execution mask is their intersection. Registers are structure of
//! arrays: slot `s` of the register file is `chunks` vectors of 8 lanes.

use crate::batch::Batch;
use crate::kernel::{Kernel, MicroOp, SrcRef, ABS, NEG};
use crate::math::vector as m;
use crate::stats::Counts;
use shadercore_isa::Opcode;
use shadercore_texture::{Sampler, Texture};
use wide::f32x8;

/// Lanes per vector chunk.
pub const CHUNK: usize = 8;

const fn lane_mask_table() -> [[u32; 8]; 256] {
    let mut t = [[0u32; 8]; 256];
    let mut b = 0;
    while b < 256 {
        let mut l = 0;
        while l < 8 {
            if b & (1 << l) != 0 {
                t[b][l] = u32::MAX;
            }
            l += 1;
        }
        b += 1;
    }
    t
}
static LANE_MASKS: [[u32; 8]; 256] = lane_mask_table();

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
    cond_stack: Vec<u64>,
    /// (the enclosing loop mask, the lanes that entered this loop)
    loop_stack: Vec<(u64, u64)>,
    issued_in_group: u64,
    budget: u64,
    group: usize,
    first: usize,
    count: usize,
}

impl Context {
    /// A context for `kernel` on `lanes` ALUs; `budget` caps the issues of one group.
    pub fn new(kernel: &Kernel, lanes: usize, budget: u64) -> Context {
        let chunks = lanes.div_ceil(CHUNK);
        let mut regs = vec![f32x8::splat(0.0); kernel.slots() * chunks];
        let base = kernel.uniform_base() as usize;
        for (i, &u) in kernel.uniforms.iter().enumerate() {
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
            cond_stack: Vec::with_capacity(kernel.max_depth + 1),
            loop_stack: Vec::with_capacity(kernel.max_depth + 1),
            issued_in_group: 0,
            budget,
            group: 0,
            first: 0,
            count: 0,
        }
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

    /// Loads group `group`: fragments `first..first+count` (count ≤ lanes).
    pub fn load(&mut self, kernel: &Kernel, batch: &Batch, group: usize, first: usize, count: usize) {
        debug_assert!(count >= 1 && count <= self.lanes);
        self.group = group;
        self.first = first;
        self.count = count;
        self.pc = 0;
        self.issued_in_group = 0;
        self.group_mask = if count == 64 { u64::MAX } else { (1u64 << count) - 1 };
        self.cond = u64::MAX;
        self.loop_mask = u64::MAX;
        self.alive = self.group_mask;
        self.cond_stack.clear();
        self.loop_stack.clear();
        self.update_exec();
        let chunks = self.chunks;
        let stride = chunks * CHUNK;
        let regs: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut self.regs);
        // Temporaries and outputs start at 0 in every group, so results never
        // depend on which fragments shared a context before.
        let clear_from = crate::kernel::TEMP_BASE as usize * stride;
        let clear_to = kernel.uniform_base() as usize * stride;
        regs[clear_from..clear_to].fill(0.0);
        for &v in &kernel.inputs {
            let dst = &mut regs[v as usize * stride..(v as usize + 1) * stride];
            match &batch.inputs[v as usize] {
                Some(column) => {
                    dst[..count].copy_from_slice(&column[first..first + count]);
                    dst[count..].fill(0.0);
                }
                None => dst.fill(0.0),
            }
        }
    }

    /// Writes the group's outputs: `values[k]` is output `kernel.outputs[k]`.
    pub fn store(&self, kernel: &Kernel, values: &mut [Vec<f32>], killed: &mut [bool]) {
        let stride = self.chunks * CHUNK;
        let regs: &[f32] = wide::bytemuck::cast_slice(&self.regs);
        let base = kernel.output_base() as usize;
        for (k, &o) in kernel.outputs.iter().enumerate() {
            let src = &regs[(base + o as usize) * stride..][..self.count];
            values[k][self.first..self.first + self.count].copy_from_slice(src);
        }
        for l in 0..self.count {
            killed[self.first + l] = self.alive & (1 << l) == 0;
        }
    }

    #[inline(always)]
    fn update_exec(&mut self) {
        self.exec = self.cond & self.loop_mask & self.alive;
        self.full = self.exec == self.group_mask;
        if !self.full {
            for c in 0..self.chunks {
                self.lane_masks[c] = chunk_mask(self.exec, c);
            }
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

    /// Computes `f` for every chunk and writes it to `dst` on the active lanes.
    #[inline(always)]
    fn alu(&mut self, dst: u16, f: impl Fn(&Context, usize) -> f32x8) {
        let base = dst as usize * self.chunks;
        if self.full {
            for c in 0..self.chunks {
                let v = f(self, c);
                self.regs[base + c] = v;
            }
        } else {
            for c in 0..self.chunks {
                let v = f(self, c);
                let mask = self.lane_masks[c];
                self.regs[base + c] = mask.select(v, self.regs[base + c]);
            }
        }
    }

    #[inline(always)]
    fn unary(&mut self, op: &MicroOp, f: impl Fn(f32x8) -> f32x8) {
        let a = op.src[0];
        self.alu(op.dst, |s, c| f(s.fetch(a, c)));
    }

    #[inline(always)]
    fn binary(&mut self, op: &MicroOp, f: impl Fn(f32x8, f32x8) -> f32x8) {
        let [a, b, _] = op.src;
        self.alu(op.dst, |s, c| f(s.fetch(a, c), s.fetch(b, c)));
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

    fn sample(&mut self, op: &MicroOp, env: &Env, counts: &mut Counts) -> u64 {
        let Some(tex) = env.textures[op.tex as usize] else {
            unreachable!("textures are checked before the run starts")
        };
        let sampler = env.samplers[op.sampler as usize];
        let stride = self.chunks * CHUNK;
        let regs: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut self.regs);
        let u_at = op.src[0].slot as usize * stride;
        let v_at = u_at + stride;
        let d_at = op.dst as usize * stride;
        let mut lanes = self.exec;
        // Only active lanes fetch texels.
        while lanes != 0 {
            let l = lanes.trailing_zeros() as usize;
            lanes &= lanes - 1;
            let texel = shadercore_texture::sample(tex, sampler, regs[u_at + l], regs[v_at + l]);
            for (k, value) in texel.into_iter().enumerate() {
                regs[d_at + k * stride + l] = value;
            }
        }
        let active = self.exec.count_ones() as u64;
        let texels = active * sampler.filter.texels_per_lane();
        counts.texels += texels;
        counts.texture_requests += (active > 0) as u64;
        texels
    }

    #[inline(always)]
    fn branch_stat(counts: &mut Counts, taken: u64, exec: u64) {
        if taken == 0 || taken == exec {
            counts.branches_uniform += 1;
        } else {
            counts.branches_divergent += 1;
        }
    }

    /// Issues the instruction at the program counter.
    #[inline]
    pub fn step(&mut self, kernel: &Kernel, env: &Env, counts: &mut Counts) -> Result<Issue, ExecError> {
        let pc = self.pc;
        let op = kernel.ops[pc];
        self.issued_in_group += 1;
        if self.issued_in_group > self.budget {
            return Err(ExecError::Budget { group: self.group, first_fragment: self.first, pc, budget: self.budget });
        }
        let mut issue = Issue { pc: pc as u32, mask: self.exec, texels: 0 };
        let mut next = pc + 1;
        match op.opcode {
            Opcode::Mov => self.unary(&op, |a| a),
            Opcode::Add => self.binary(&op, |a, b| a + b),
            Opcode::Sub => self.binary(&op, |a, b| a - b),
            Opcode::Mul => self.binary(&op, |a, b| a * b),
            Opcode::Madd => {
                let [a, b, c3] = op.src;
                self.alu(op.dst, |s, c| s.fetch(a, c) * s.fetch(b, c) + s.fetch(c3, c));
            }
            Opcode::Min => self.binary(&op, m::min),
            Opcode::Max => self.binary(&op, m::max),
            Opcode::Clmp => {
                let [a, lo, hi] = op.src;
                self.alu(op.dst, |s, c| m::min(m::max(s.fetch(a, c), s.fetch(lo, c)), s.fetch(hi, c)));
            }
            Opcode::Rcp => self.unary(&op, |a| f32x8::splat(1.0) / a),
            Opcode::Rsq => self.unary(&op, m::rsq),
            Opcode::Sqrt => self.unary(&op, |a| a.sqrt()),
            Opcode::Exp2 => self.unary(&op, m::exp2),
            Opcode::Log2 => self.unary(&op, m::log2),
            Opcode::Pow => self.binary(&op, m::pow),
            Opcode::Dp3 => {
                let [a, b, _] = op.src;
                self.alu(op.dst, |s, c| {
                    let x = s.fetch(a, c) * s.fetch(b, c);
                    let y = s.fetch(Self::component(a, 1), c) * s.fetch(Self::component(b, 1), c);
                    let z = s.fetch(Self::component(a, 2), c) * s.fetch(Self::component(b, 2), c);
                    (x + y) + z
                });
            }
            Opcode::Floor => self.unary(&op, m::floor),
            Opcode::Fract => self.unary(&op, m::fract),
            Opcode::Slt => self.binary(&op, |a, b| m::bool(a.simd_lt(b))),
            Opcode::Sge => self.binary(&op, |a, b| m::bool(a.simd_ge(b))),
            Opcode::Sgt => self.binary(&op, |a, b| m::bool(a.simd_gt(b))),
            Opcode::Sle => self.binary(&op, |a, b| m::bool(a.simd_le(b))),
            Opcode::Seq => self.binary(&op, |a, b| m::bool(a.simd_eq(b))),
            Opcode::Sne => self.binary(&op, |a, b| m::bool(a.simd_ne(b))),
            Opcode::Sample => issue.texels = self.sample(&op, env, counts),
            Opcode::If => {
                let taken = self.nonzero_lanes(op.src[0]) & self.exec;
                Self::branch_stat(counts, taken, self.exec);
                self.cond_stack.push(self.cond);
                self.cond &= taken | !self.exec;
                self.update_exec();
                if self.exec == 0 {
                    next = op.target as usize;
                }
            }
            Opcode::Else => {
                let outer = *self.cond_stack.last().expect("validated: else is inside an if");
                issue.mask = outer & self.loop_mask & self.alive;
                self.cond = outer & !self.cond;
                self.update_exec();
                if self.exec == 0 {
                    next = op.target as usize;
                }
            }
            Opcode::Endif => {
                self.cond = self.cond_stack.pop().expect("validated: endif closes an if");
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
                Self::branch_stat(counts, leaving, self.exec);
                self.loop_mask &= !leaving;
                self.update_exec();
                if self.exec == 0 {
                    next = op.skip as usize;
                }
            }
            Opcode::Endloop => {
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
                counts.killed += self.exec.count_ones() as u64;
                self.alive &= !self.exec;
                self.update_exec();
                next = op.skip as usize;
            }
        }
        counts.issue(op.opcode, issue.mask.count_ones());
        self.pc = next;
        Ok(issue)
    }
}
