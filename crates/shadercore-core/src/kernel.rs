//! A program compiled for execution: every operand resolved to a slot of the
//! context's register file, constants and immediates pre-splatted into slots,
//! modifiers on uniform values folded, jump targets precomputed.

use crate::batch::Batch;
use shadercore_isa::{
    validate, Instruction, OpClass, Opcode, Operand, OperandKind, Program, Reg, RegFile, Src, SrcBase, ValidationError,
};

/// Source modifier bits.
pub const NEG: u8 = 1;
pub const ABS: u8 = 2;

/// A source: a slot of the register file and its modifiers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SrcRef {
    pub slot: u16,
    pub mods: u8,
}

/// One instruction, ready to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MicroOp {
    pub opcode: Opcode,
    pub dst: u16,
    pub src: [SrcRef; 3],
    pub tex: u8,
    pub sampler: u8,
    /// See [`shadercore_isa::Flow::target`].
    pub target: u32,
    /// See [`shadercore_isa::Flow::skip`].
    pub skip: u32,
    /// For texture instructions: whether the coordinate register c+2 exists
    /// (cube maps and depth comparisons read three coordinates).
    pub coord3: bool,
    /// For `max`, `min` and `clmp`: bit k is set when source k is a uniform
    /// value that a plain compare-and-select bounds exactly as IEEE
    /// `maximumNumber`/`minimumNumber` do (see [`select_bound`]).
    pub select_bounds: u8,
    /// An ALU write that may fill every lane of the destination, not only
    /// the running ones: no lane that is off reads what it leaves there
    /// ([`shadercore_isa::live::whole_writes`]), so the executor skips the
    /// blend with the old values.
    pub writes_whole: bool,
    /// No source has a modifier (`-`, `abs`): the ALU's one test for the
    /// plain path, where checking each source's was a load and a test apiece.
    pub plain: bool,
    /// Set only in a run's fused list ([`Blocks::fused`]): this `dp3` and the
    /// four instructions after it normalize a vector ([`Normalize3`]).
    pub normalize: Option<Normalize3>,
}

/// `dp3 t, a, a; rsq t, t; mul x, a.x, t; mul y, a.y, t; mul z, a.z, t`
/// (every source plain), the `normalize` of shaders, run as one instruction:
/// each chunk takes the five in their order, through the register file, so
/// any overlap of t, a and x, y, z reads what five instructions would. It
/// saves four dispatches and decodes a group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Normalize3 {
    /// The three `mul`s' destinations.
    pub outs: [u16; 3],
    /// Each of the five instructions' [`MicroOp::writes_whole`].
    pub whole: [bool; 5],
}

impl Normalize3 {
    /// The normalize that starts at `ops[0]`, if it does.
    fn at(ops: &[MicroOp]) -> Option<Normalize3> {
        let [dp3, rsq, muls @ ..] = ops.get(..5)? else {
            return None;
        };
        let (t, a) = (dp3.dst, dp3.src[0].slot);
        let plain = ops[..5].iter().all(|op| op.plain);
        let is_rsq = rsq.opcode == Opcode::Rsq && rsq.dst == t && rsq.src[0].slot == t;
        let is_dp3 = dp3.opcode == Opcode::Dp3 && dp3.src[1].slot == a;
        let is_mul =
            |k: usize, op: &MicroOp| op.opcode == Opcode::Mul && op.src[0].slot == a + k as u16 && op.src[1].slot == t;
        let muls_ok = muls.iter().enumerate().all(|(k, op)| is_mul(k, op));
        (plain && is_dp3 && is_rsq && muls_ok).then(|| Normalize3 {
            outs: [muls[0].dst, muls[1].dst, muls[2].dst],
            whole: std::array::from_fn(|k| ops[k].writes_whole),
        })
    }
}

/// Whether a uniform `bound` of `max(x, bound)` (`upper` false) or
/// `min(x, bound)` (`upper` true) gives the same bits as a compare and a
/// select, `x > bound ? x : bound` (or `<`): it does unless the bound is NaN,
/// or the zero whose sign the IEEE functions would not pick on a tie (−0 for
/// max, +0 for min). Checked in f32 and, for f16 runs, after rounding.
pub fn select_bound(bound: f32, upper: bool) -> bool {
    let ok = |b: f32| !(b.is_nan() || (b == 0.0 && b.is_sign_negative() != upper));
    ok(bound) && ok(crate::math::f16::scalar::round(bound))
}

/// The writable registers (temporaries and outputs) an instruction reads or
/// writes: what a scoreboard must find ready before the instruction issues.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Deps {
    pub slots: [u16; 13],
    pub len: u8,
}

impl Deps {
    pub fn as_slice(&self) -> &[u16] {
        &self.slots[..self.len as usize]
    }
}

/// The register file's layout: `v0..v15`, then the temporaries the program
/// uses, then `o0..o7`, then the uniform slots.
#[derive(Clone, Debug)]
pub struct Kernel {
    pub ops: Vec<MicroOp>,
    pub temp_registers: u8,
    /// Inputs the program reads (the only ones loaded per group).
    pub inputs: Vec<u8>,
    /// Outputs the program writes (the only ones stored per group).
    pub outputs: Vec<u8>,
    /// The values of the uniform slots, which start at [`Kernel::uniform_base`].
    pub uniforms: Vec<f32>,
    pub max_depth: usize,
    /// `(texture, sampler)` pairs the program samples.
    pub texture_uses: Vec<(u8, u8)>,
    /// Per instruction, the registers a scoreboard checks.
    pub deps: Vec<Deps>,
    /// The temporary and output slots a group must find at 0: those some
    /// lane's path may read (or store: outputs count as read at the end,
    /// where a killed lane's are stored too) before writing them, and those
    /// another lane may read (`ddx`, `ddy`, a texture access's coordinates):
    /// [`shadercore_isa::live::live_registers`] at pc 0 and
    /// [`shadercore_isa::live::read_across`]. Outputs the program never
    /// writes are not stored, so not cleared.
    pub cleared: Vec<u16>,
    /// The straight runs of ALU instructions, which a functional run issues whole.
    pub blocks: Blocks,
}

/// Straight runs of ALU instructions (the ISA table's `Alu` class: no control
/// flow, texture access or kill). The exec mask cannot change inside one, so
/// a run issues it without looking at control flow or the budget between its
/// instructions, and counts it in one step: it issues each instruction under
/// the same mask. Runs start at 0 or after a non-ALU instruction, which is
/// where every branch lands.
#[derive(Clone, Debug, Default)]
pub struct Blocks {
    /// Per pc: the range of `opcodes` that counts the run that starts there.
    summary: Vec<(u32, u32)>,
    /// Each run's opcodes with their numbers of instructions.
    opcodes: Vec<(Opcode, u32)>,
    /// Per pc: the end of the ALU instructions from pc on (pc itself when
    /// the instruction at pc is not one), wherever in its run pc is.
    alu_end: Vec<u32>,
    /// Per pc where a run starts: how it runs on its lanes packed together,
    /// where it may ([`PackPlan`]).
    plans: Vec<Option<Box<PackPlan>>>,
    /// Per pc where a run starts: the run with its fused instructions
    /// ([`Normalize3`]) where it has any.
    fused: Vec<Option<Box<[MicroOp]>>>,
}

/// What a run needs to compute on its running lanes packed into as few
/// chunks as they fill ([`crate::pack`]): the slots it reads and writes.
/// Only runs without `ddx` and `ddy` (which read the other lanes of a quad)
/// have one.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PackPlan {
    /// The slots below the uniforms that the run reads before writing them,
    /// in ascending order: packed before the run (the uniform slots hold
    /// the same value in every lane, and are copied once a width).
    pub reads: Vec<u16>,
    /// The slots the run writes that may be read after it (live at its end,
    /// or read across lanes), ascending: unpacked after it. The others are
    /// written before anything reads them again, so their lanes may keep
    /// the values from before the run.
    pub writes: Vec<u16>,
    /// The run's host work a chunk, in rough machine instructions: a long
    /// polynomial ~70 (`pow` ~150), any other instruction ~4.
    pub work: u32,
    /// The run's instructions.
    pub ops: u32,
    /// Packed whenever that leaves fewer chunks, paying or not (tests:
    /// [`Kernel::pack_every_run`]).
    pub forced: bool,
}

impl PackPlan {
    /// The plan of `ops`, a run whose instructions read the register slots
    /// `reads` (one list an instruction: uniform operands are not registers,
    /// and hold the same value in every lane) and after which the slots
    /// `kept` may be read; `None` where it reads across lanes.
    fn new(ops: &[MicroOp], reads: &[Vec<u16>], kept: &[u16]) -> Option<PackPlan> {
        let mut plan = PackPlan::default();
        let mut written = Vec::new();
        for (op, reads) in ops.iter().zip(reads) {
            if matches!(op.opcode, Opcode::Ddx | Opcode::Ddy) {
                return None;
            }
            plan.reads.extend(reads.iter().filter(|slot| !written.contains(*slot)));
            written.push(op.dst);
            plan.ops += 1;
            plan.work += match op.opcode {
                Opcode::Pow => 150,
                Opcode::Exp2 | Opcode::Log2 | Opcode::Sin | Opcode::Cos => 70,
                _ => 4,
            };
        }
        for list in [&mut plan.reads, &mut written] {
            list.sort_unstable();
            list.dedup();
        }
        written.retain(|slot| kept.contains(slot));
        plan.writes = written;
        Some(plan)
    }
}

/// The run `ops` with each [`Normalize3`] as one instruction, if it has one.
fn fuse(ops: &[MicroOp]) -> Option<Box<[MicroOp]>> {
    let mut fused = Vec::with_capacity(ops.len());
    let mut pc = 0;
    while pc < ops.len() {
        match Normalize3::at(&ops[pc..]) {
            Some(n) => {
                fused.push(MicroOp { normalize: Some(n), ..ops[pc] });
                pc += 5;
            }
            None => {
                fused.push(ops[pc]);
                pc += 1;
            }
        }
    }
    (fused.len() < ops.len()).then(|| fused.into_boxed_slice())
}

impl Blocks {
    /// The runs of `ops`; `reads[pc]`: the register slots instruction pc
    /// reads; `kept(end)`: the slots that may be read after a run that ends
    /// at `end` (for its [`PackPlan`]).
    pub fn new(ops: &[MicroOp], reads: &[Vec<u16>], kept: impl Fn(usize) -> Vec<u16>) -> Blocks {
        let alu = |op: &MicroOp| op.opcode.class() == OpClass::Alu;
        let mut blocks = Blocks {
            summary: vec![(0, 0); ops.len()],
            opcodes: Vec::new(),
            alu_end: (0..ops.len() as u32).collect(),
            plans: vec![None; ops.len()],
            fused: vec![None; ops.len()],
        };
        let mut start = 0;
        while start < ops.len() {
            if !alu(&ops[start]) {
                start += 1;
                continue;
            }
            let end = start + ops[start..].iter().take_while(|op| alu(op)).count();
            let first = blocks.opcodes.len() as u32;
            for op in &ops[start..end] {
                let at = blocks.opcodes[first as usize..].iter().position(|&(o, _)| o == op.opcode);
                match at {
                    Some(k) => blocks.opcodes[first as usize + k].1 += 1,
                    None => blocks.opcodes.push((op.opcode, 1)),
                }
            }
            blocks.alu_end[start..end].fill(end as u32);
            blocks.summary[start] = (first, blocks.opcodes.len() as u32);
            blocks.plans[start] = PackPlan::new(&ops[start..end], &reads[start..end], &kept(end)).map(Box::new);
            blocks.fused[start] = fuse(&ops[start..end]);
            start = end;
        }
        blocks
    }

    /// The end of the run that starts at `pc` (`pc` where none starts).
    #[inline(always)]
    pub fn end(&self, pc: usize) -> usize {
        let end = self.alu_end[pc] as usize;
        // The run starts at pc where the instruction before is not in it.
        if pc == 0 || self.alu_end[pc - 1] as usize != end {
            end
        } else {
            pc
        }
    }

    /// The end of the ALU instructions from `pc` on, wherever in a run `pc` is.
    #[inline(always)]
    pub fn alu_end(&self, pc: usize) -> usize {
        self.alu_end[pc] as usize
    }

    /// Every plan packs whenever that leaves fewer chunks: see [`Kernel::pack_every_run`].
    fn force_packing(&mut self) {
        for plan in self.plans.iter_mut().flatten() {
            plan.forced = true;
        }
    }

    /// The packing plan of the run that starts at `pc`, if it has one.
    #[inline(always)]
    pub fn plan(&self, pc: usize) -> Option<&PackPlan> {
        self.plans[pc].as_deref()
    }

    /// The run that starts at `pc` with its fused instructions, where it has
    /// any: what a whole run executes (its counts are the instructions').
    #[inline(always)]
    pub fn fused(&self, pc: usize) -> Option<&[MicroOp]> {
        self.fused[pc].as_deref()
    }

    /// How many normalizes the runs' fused lists hold ([`Normalize3`]).
    pub fn fused_normalizes(&self) -> usize {
        self.fused.iter().flatten().flat_map(|run| run.iter()).filter(|op| op.normalize.is_some()).count()
    }

    /// The opcodes of the run that starts at `pc`, with their numbers of instructions.
    #[inline(always)]
    pub fn opcodes(&self, pc: usize) -> &[(Opcode, u32)] {
        let (a, b) = self.summary[pc];
        &self.opcodes[a as usize..b as usize]
    }
}

pub const INPUT_BASE: u16 = 0;
pub const TEMP_BASE: u16 = 16;

impl Kernel {
    /// Whether narrower groups may run bundled side by side in one wider
    /// context ([`crate::exec::Context::bundling`]) with exact per-group
    /// counts: no loops, so every group issues each instruction at most once,
    /// in program order, and the bundle can follow each group's forward
    /// jumps (`if`, `else`, `endif`, `kill`); and no more instructions than
    /// the per-group `budget`, so no group is stopped.
    pub fn bundles(&self, budget: u64) -> bool {
        let looping =
            |op: &MicroOp| matches!(op.opcode, Opcode::Loop | Opcode::Endloop | Opcode::Break | Opcode::Breakc);
        !self.ops.iter().any(looping) && self.ops.len() as u64 <= budget
    }

    /// Makes every run that has a plan run packed ([`crate::pack`]) under
    /// any mask that leaves fewer chunks packed than the group has, whether that
    /// pays or not: for tests, which hold the packed runs to the same oracle.
    #[doc(hidden)]
    pub fn pack_every_run(&mut self) {
        self.blocks.force_packing();
    }

    pub fn output_base(&self) -> u16 {
        TEMP_BASE + self.temp_registers as u16
    }

    pub fn uniform_base(&self) -> u16 {
        self.output_base() + 8
    }

    /// Slots per context.
    pub fn slots(&self) -> usize {
        self.uniform_base() as usize + self.uniforms.len()
    }

    /// Compiles `program` with the batch's constant buffer.
    pub fn compile(program: &Program, batch: &Batch) -> Result<Kernel, Vec<ValidationError>> {
        let flow = validate(program)?;
        // A cube map or a depth comparison also reads the coordinate c+2,
        // which the program alone does not tell (it depends on the binding).
        let third = |instr: &Instruction| -> Option<Reg> {
            let (Some(Operand::Src(Src { base: SrcBase::Reg(c), .. })), Some(t), Some(s)) =
                (instr.operands.get(1), texture_of(instr), sampler_of(instr))
            else {
                return None;
            };
            let cube =
                batch.textures[t as usize].as_ref().is_some_and(|t| t.kind() == shadercore_texture::TextureKind::Cube);
            let compare = batch.samplers[s as usize].is_some_and(|s| s.compare.is_some());
            ((cube || compare) && c.index + 2 < c.file.size()).then(|| c.offset(2))
        };
        // Temporaries up to the last one read or written, c+2 included: a
        // c+2 past the program's own temporaries would read an output slot.
        let temp_registers = program
            .instructions
            .iter()
            .filter_map(third)
            .filter(|r| r.file == RegFile::Temp)
            .map(|r| r.index + 1)
            .fold(program.temp_registers(), u8::max);
        let output_base = TEMP_BASE + temp_registers as u16;
        let uniform_base = output_base + 8;
        let mut uniforms: Vec<f32> = Vec::new();
        let mut uniform_slot = |values: &[f32]| -> u16 {
            // Dedupe single values; runs of three stay together for dp3.
            if values.len() == 1 {
                if let Some(i) = uniforms.iter().position(|u| u.to_bits() == values[0].to_bits()) {
                    return uniform_base + i as u16;
                }
            }
            let slot = uniform_base + uniforms.len() as u16;
            uniforms.extend_from_slice(values);
            slot
        };
        let reg_slot = |file: RegFile, index: u8| -> u16 {
            match file {
                RegFile::Input => INPUT_BASE + index as u16,
                RegFile::Temp => TEMP_BASE + index as u16,
                RegFile::Output => output_base + index as u16,
            }
        };
        let mut ops = Vec::with_capacity(program.instructions.len());
        let mut deps = Vec::with_capacity(program.instructions.len());
        let mut extra_inputs: Vec<u8> = Vec::new();
        let whole = shadercore_isa::live::whole_writes(&program.instructions, &flow);
        // The slots that may be read from pc on: live there, or read across lanes.
        let live = shadercore_isa::live::live_registers(&program.instructions, &flow);
        let across = shadercore_isa::live::read_across(&program.instructions);
        let kept = |pc: usize| -> Vec<u16> {
            shadercore_isa::live::registers(live[pc] | across).map(|r| reg_slot(r.file, r.index)).collect()
        };
        // Per instruction, the register slots it reads.
        let mut read_slots = Vec::with_capacity(program.instructions.len());
        for (pc, instr) in program.instructions.iter().enumerate() {
            let mut d = Deps::default();
            let mut reads = instr.read_registers();
            if let Some(c2) = third(instr) {
                reads.push(c2);
                if c2.file == RegFile::Input && !extra_inputs.contains(&c2.index) {
                    extra_inputs.push(c2.index);
                }
            }
            read_slots.push(reads.iter().map(|r| reg_slot(r.file, r.index)).collect::<Vec<u16>>());
            for r in reads.into_iter().chain(instr.written_registers()) {
                let slot = reg_slot(r.file, r.index);
                if r.file != RegFile::Input && !d.as_slice().contains(&slot) {
                    d.slots[d.len as usize] = slot;
                    d.len += 1;
                }
            }
            deps.push(d);
            let mut op = MicroOp {
                opcode: instr.opcode,
                dst: 0,
                src: [SrcRef::default(); 3],
                tex: 0,
                sampler: 0,
                target: flow.target[pc],
                skip: flow.skip[pc],
                coord3: false,
                select_bounds: 0,
                writes_whole: whole[pc],
                plain: true,
                normalize: None,
            };
            if let Some(Operand::Src(Src { base: SrcBase::Reg(r), .. })) = instr.operands.get(1) {
                op.coord3 = instr.opcode.class() == shadercore_isa::OpClass::Tex && r.index + 2 < r.file.size();
            }
            let mut next_src = 0;
            for (kind, operand) in instr.opcode.operands().iter().zip(&instr.operands) {
                match operand {
                    Operand::Dst(r) => op.dst = reg_slot(r.file, r.index),
                    Operand::Tex(t) => op.tex = *t,
                    Operand::Sampler(s) => op.sampler = *s,
                    Operand::Src(s) => {
                        let width = if *kind == OperandKind::Src3 { 3 } else { 1 };
                        op.src[next_src] = resolve(s, width, batch, &reg_slot, &mut uniform_slot);
                        next_src += 1;
                    }
                }
            }
            op.plain = op.src.iter().all(|s| s.mods == 0);
            ops.push(op);
        }
        for op in &mut ops {
            op.select_bounds = select_bounds(op, uniform_base, &uniforms);
        }
        Ok(Kernel {
            blocks: Blocks::new(&ops, &read_slots, kept),
            ops,
            temp_registers,
            inputs: {
                let mut v = program.read_inputs();
                v.extend(extra_inputs.iter().filter(|i| !v.contains(i)).collect::<Vec<_>>());
                v.sort_unstable();
                v
            },
            outputs: program.written_outputs(),
            uniforms,
            max_depth: flow.max_depth,
            texture_uses: program.texture_uses(),
            deps,
            cleared: {
                let written = program.written_outputs();
                let stored = |r: &Reg| r.file == RegFile::Temp || written.contains(&r.index);
                let start = shadercore_isa::live::registers(live[0] | across);
                start.filter(stored).map(|r| reg_slot(r.file, r.index)).collect()
            },
        })
    }
}

/// [`MicroOp::select_bounds`] of `op`, with the uniform slots from `base`.
fn select_bounds(op: &MicroOp, base: u16, uniforms: &[f32]) -> u8 {
    let bound = |k: usize, upper: bool| {
        let slot = op.src[k].slot;
        let value = slot.checked_sub(base).and_then(|i| uniforms.get(i as usize));
        u8::from(value.is_some_and(|&v| select_bound(v, upper))) << k
    };
    match op.opcode {
        Opcode::Max => bound(0, false) | bound(1, false),
        Opcode::Min => bound(0, true) | bound(1, true),
        Opcode::Clmp => bound(1, false) | bound(2, true),
        _ => 0,
    }
}

fn apply_mods(x: f32, s: &Src) -> f32 {
    let x = if s.abs { x.abs() } else { x };
    if s.negate {
        -x
    } else {
        x
    }
}

fn resolve(
    s: &Src,
    width: usize,
    batch: &Batch,
    reg_slot: &impl Fn(RegFile, u8) -> u16,
    uniform_slot: &mut impl FnMut(&[f32]) -> u16,
) -> SrcRef {
    match s.base {
        SrcBase::Reg(r) => SrcRef {
            slot: reg_slot(r.file, r.index),
            mods: if s.negate { NEG } else { 0 } | if s.abs { ABS } else { 0 },
        },
        SrcBase::Const(c) => {
            let values: Vec<f32> = (0..width).map(|k| apply_mods(batch.constant(c as usize + k), s)).collect();
            SrcRef { slot: uniform_slot(&values), mods: 0 }
        }
        SrcBase::Imm(v) => {
            let values = vec![apply_mods(v, s); width];
            SrcRef { slot: uniform_slot(&values), mods: 0 }
        }
    }
}

fn texture_of(instr: &shadercore_isa::Instruction) -> Option<u8> {
    instr.operands.iter().find_map(|o| match o {
        Operand::Tex(t) => Some(*t),
        _ => None,
    })
}

fn sampler_of(instr: &shadercore_isa::Instruction) -> Option<u8> {
    instr.operands.iter().find_map(|o| match o {
        Operand::Sampler(s) => Some(*s),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds_of(text: &str) -> u8 {
        let program = match shadercore_isa::assemble("t.sasm", text) {
            Ok(a) => a.program,
            Err(d) => panic!("{d}"),
        };
        match Kernel::compile(&program, &Batch::new(1)) {
            Ok(k) => k.ops[0].select_bounds,
            Err(e) => panic!("{e:?}"),
        }
    }

    /// The bounds marked for a compare and a select follow `select_bound`'s
    /// rule: uniform (an immediate), not NaN, not the zero IEEE max (−0) or
    /// min (+0) would break a tie with, not a value f16 rounds to that zero.
    /// The fast form must be taken where it is exact, or the speed-up is lost.
    #[test]
    fn compare_and_select_bounds_are_marked_where_exact() {
        assert_eq!(bounds_of("clmp o0, v0, l(0.0), l(1.0)"), 0b110);
        assert_eq!(bounds_of("clmp o0, v0, l(-0.0), l(1.0)"), 0b100);
        assert_eq!(bounds_of("clmp o0, v0, l(-1.0), l(0.0)"), 0b010);
        assert_eq!(bounds_of("clmp o0, v0, v1, v2"), 0);
        assert_eq!(bounds_of("max o0, v0, l(0.0)"), 0b10);
        assert_eq!(bounds_of("max o0, l(2.0), v0"), 0b01);
        assert_eq!(bounds_of("max o0, v0, l(-0.0)"), 0);
        assert_eq!(bounds_of("min o0, v0, l(-0.0)"), 0b10);
        assert_eq!(bounds_of("min o0, v0, l(0.0)"), 0);
        // 1e-9 is not zero in f32, but f16 rounds it to +0.
        assert_eq!(bounds_of("min o0, v0, l(1e-9)"), 0);
        assert_eq!(bounds_of("max o0, v0, l(1e-9)"), 0b10);
        assert_eq!(bounds_of("add o0, v0, l(1.0)"), 0);
    }
}
