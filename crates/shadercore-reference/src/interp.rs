//! A scalar interpreter of [`Program`]: the semantic oracle for the vector core.
//!
//! It is written independently of `shadercore-core`'s executor. The program is
//! parsed here into a tree of blocks (its own matching of `if`/`else`/`endif`
//! and `loop`/`endloop`, not `shadercore_isa::flow`), and then used two ways:
//!
//! * [`Interpreter::fragment`] runs one fragment alone, as an ordinary
//!   sequential program: `if` takes one side, `loop` repeats until `break`,
//!   `kill` stops the fragment. Per-lane masking is simply absent, which is
//!   the point: whatever the vector core does with masks must come to this.
//! * [`Interpreter::group_run`] walks the same tree for a group of lanes held
//!   as a set, recursively: an `if` runs its then-part with the lanes whose
//!   condition holds (skipping it when there are none), then its else-part
//!   with the rest; a loop repeats its body while any lane is still in it.
//!   It reproduces the issue counts of the ISA's counting rules.
//!
//! Arithmetic uses the scalar specification in [`shadercore_core::math::scalar`]
//! and plain f32 operations otherwise; `sample`, `sample_l` and `sample_b` call
//! [`shadercore_texture::sample_texture`] at the LOD a list of fragments has
//! (0, or the explicit b); `ddx`/`ddy` are +0, as a list has no quads.
//!
//! The [`Precision`] of [`Interpreter::with_precision`] is applied the way the
//! ISA manual's Precision section defines it, here per scalar value:
//! [`Precision::F16`] rounds every input, constant and immediate as it is
//! read and every value an instruction writes (samples included) to the
//! nearest f16 with the `half` crate ([`shadercore_core::math::f16::scalar`]);
//! [`Precision::Fast`] takes `rcp rsq sqrt exp2 log2 pow` from
//! [`shadercore_core::math::fast::scalar`].

use shadercore_core::math::scalar as spec;
use shadercore_core::math::{f16, fast};
use shadercore_core::{Batch, Precision, Stats};
use shadercore_isa::{
    Instruction, OpClass, Opcode, Operand, Program, Reg, RegFile, Src, SrcBase, INPUT_REGISTERS, OUTPUT_REGISTERS,
    TEMP_REGISTERS,
};
use shadercore_texture::{Sampler, Texture, TextureKind};
use std::collections::BTreeMap;

/// The default per-fragment (and per-group) instruction budget.
pub const DEFAULT_BUDGET: u64 = 1 << 24;

/// Why the interpreter could not run a program.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InterpError {
    /// The blocks do not nest (the instruction index and what is wrong).
    Structure { pc: usize, message: String },
    /// An operand the interpreter cannot evaluate (the program was not validated?).
    Operand { pc: usize, message: String },
    /// `sample` names a texture or sampler the environment does not bind.
    Unbound { pc: usize, texture: u8, sampler: u8 },
    /// One fragment (or, for [`Interpreter::group_run`], one group starting at
    /// this fragment) executed more than `budget` instructions.
    Budget { fragment: usize, budget: u64 },
}

impl std::fmt::Display for InterpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InterpError::Structure { pc, message } => write!(f, "instruction {pc}: {message}"),
            InterpError::Operand { pc, message } => write!(f, "instruction {pc}: {message}"),
            InterpError::Unbound { pc, texture, sampler } => {
                write!(f, "instruction {pc} samples t{texture} with s{sampler}, which are not bound")
            }
            InterpError::Budget { fragment, budget } => {
                write!(f, "fragment {fragment} executed more than {budget} instructions")
            }
        }
    }
}

impl std::error::Error for InterpError {}

/// The uniform state a program runs with.
#[derive(Clone, Copy, Debug)]
pub struct Env<'a> {
    /// `cb0`; entries past its end read 0.
    pub constants: &'a [f32],
    pub textures: [Option<&'a Texture>; 8],
    pub samplers: [Option<Sampler>; 8],
}

impl<'a> Env<'a> {
    pub fn from_batch(batch: &'a Batch) -> Env<'a> {
        let mut textures = [None; 8];
        for (slot, t) in textures.iter_mut().zip(&batch.textures) {
            *slot = t.as_ref();
        }
        Env { constants: &batch.constants, textures, samplers: batch.samplers }
    }
}

/// What one fragment produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Fragment {
    /// `o0..o7` at the end (or at the `kill`); outputs never written stay 0.
    pub outputs: [f32; OUTPUT_REGISTERS as usize],
    pub killed: bool,
    /// Instructions this fragment passed through as a scalar program
    /// (every instruction, including `else`/`endif`/`endloop`, counts one).
    pub executed: u64,
}

/// The counts the vector core reports, recomputed at group level.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RefCounts {
    pub issued: u64,
    pub lane_ops: u64,
    /// `active_lanes_histogram[k]` issues had exactly k active lanes (0..=W).
    pub active_lanes_histogram: Vec<u64>,
    /// Issues per mnemonic, only opcodes that issued.
    pub opcodes: BTreeMap<String, u64>,
    pub branches_uniform: u64,
    pub branches_divergent: u64,
    pub texels: u64,
    pub texture_requests: u64,
    pub killed: u64,
}

/// The result of [`Interpreter::group_run`].
#[derive(Clone, Debug, PartialEq)]
pub struct GroupRun {
    pub lanes: usize,
    pub groups: usize,
    pub counts: RefCounts,
    /// Per-fragment results of the group-level walk (their `executed` is 0).
    pub fragments: Vec<Fragment>,
}

impl GroupRun {
    /// Every difference between these counts and a run's statistics, in words
    /// (empty when they agree).
    pub fn diff_stats(&self, stats: &Stats) -> Vec<String> {
        let c = &self.counts;
        let mut out = Vec::new();
        let mut check = |name: &str, want: String, got: String| {
            if want != got {
                out.push(format!("{name}: reference {want}, core {got}"));
            }
        };
        check("fragments", self.fragments.len().to_string(), stats.fragments.to_string());
        check("lanes", self.lanes.to_string(), stats.lanes.to_string());
        check("groups", self.groups.to_string(), stats.groups.to_string());
        check("issued", c.issued.to_string(), stats.issued.to_string());
        check("lane_ops", c.lane_ops.to_string(), stats.lane_ops.to_string());
        check(
            "active_lanes_histogram",
            format!("{:?}", c.active_lanes_histogram),
            format!("{:?}", stats.active_lanes_histogram),
        );
        check("opcodes", format!("{:?}", c.opcodes), format!("{:?}", stats.opcodes));
        check("branches.uniform", c.branches_uniform.to_string(), stats.branches.uniform.to_string());
        check("branches.divergent", c.branches_divergent.to_string(), stats.branches.divergent.to_string());
        check("texels", c.texels.to_string(), stats.texels.to_string());
        check("texture_requests", c.texture_requests.to_string(), stats.texture_requests.to_string());
        check("killed", c.killed.to_string(), stats.killed.to_string());
        let efficiency = if c.issued == 0 { 0.0 } else { c.lane_ops as f64 / (c.issued as f64 * self.lanes as f64) };
        check("simd_efficiency", format!("{efficiency:?}"), format!("{:?}", stats.simd_efficiency));
        out
    }
}

/// The block structure of a program.
#[derive(Clone, Debug)]
enum Node {
    /// An ALU instruction or `sample`.
    Simple(usize),
    If {
        at: usize,
        then_part: Vec<Node>,
        else_at: Option<usize>,
        else_part: Vec<Node>,
        endif_at: usize,
    },
    Loop {
        at: usize,
        body: Vec<Node>,
        endloop_at: usize,
    },
    Break(usize),
    Breakc(usize),
    Kill(usize),
}

/// A parsed block and the closer that ended it (its pc and opcode), if any.
type Parsed = (Vec<Node>, Option<(usize, Opcode)>);

struct Parser<'a> {
    code: &'a [Instruction],
    pos: usize,
    loops: usize,
}

impl Parser<'_> {
    fn error(pc: usize, message: impl Into<String>) -> InterpError {
        InterpError::Structure { pc, message: message.into() }
    }

    /// Parses instructions up to (and consuming) the next `else`, `endif` or
    /// `endloop` at this level, or to the end; returns that closer.
    fn block(&mut self) -> Result<Parsed, InterpError> {
        let mut nodes = Vec::new();
        while self.pos < self.code.len() {
            let pc = self.pos;
            self.pos += 1;
            let op = self.code[pc].opcode;
            match op {
                Opcode::Else | Opcode::Endif | Opcode::Endloop => {
                    return Ok((nodes, Some((pc, op))));
                }
                Opcode::If => {
                    let (then_part, closer) = self.block()?;
                    let (else_at, else_part, endif_at) = match closer {
                        Some((e, Opcode::Else)) => {
                            let (else_part, closer) = self.block()?;
                            match closer {
                                Some((end, Opcode::Endif)) => (Some(e), else_part, end),
                                Some((c, _)) => return Err(Self::error(c, "expected endif after else")),
                                None => return Err(Self::error(pc, "if without endif")),
                            }
                        }
                        Some((end, Opcode::Endif)) => (None, Vec::new(), end),
                        Some((c, _)) => return Err(Self::error(c, "endloop closes an if")),
                        None => return Err(Self::error(pc, "if without endif")),
                    };
                    nodes.push(Node::If { at: pc, then_part, else_at, else_part, endif_at });
                }
                Opcode::Loop => {
                    self.loops += 1;
                    let (body, closer) = self.block()?;
                    self.loops -= 1;
                    match closer {
                        Some((end, Opcode::Endloop)) => nodes.push(Node::Loop { at: pc, body, endloop_at: end }),
                        Some((c, _)) => return Err(Self::error(c, "else/endif closes a loop")),
                        None => return Err(Self::error(pc, "loop without endloop")),
                    }
                }
                Opcode::Break | Opcode::Breakc if self.loops == 0 => {
                    return Err(Self::error(pc, "break outside a loop"));
                }
                Opcode::Break => nodes.push(Node::Break(pc)),
                Opcode::Breakc => nodes.push(Node::Breakc(pc)),
                Opcode::Kill => nodes.push(Node::Kill(pc)),
                _ => nodes.push(Node::Simple(pc)),
            }
        }
        Ok((nodes, None))
    }
}

/// One lane's registers.
#[derive(Clone, Debug)]
struct Lane {
    v: [f32; INPUT_REGISTERS as usize],
    r: [f32; TEMP_REGISTERS as usize],
    o: [f32; OUTPUT_REGISTERS as usize],
}

impl Lane {
    fn new(inputs: [f32; INPUT_REGISTERS as usize]) -> Lane {
        Lane { v: inputs, r: [0.0; TEMP_REGISTERS as usize], o: [0.0; OUTPUT_REGISTERS as usize] }
    }

    fn get(&self, reg: Reg, pc: usize) -> Result<f32, InterpError> {
        let i = reg.index as usize;
        let value = match reg.file {
            RegFile::Input => self.v.get(i),
            RegFile::Temp => self.r.get(i),
            RegFile::Output => None,
        };
        value.copied().ok_or_else(|| InterpError::Operand { pc, message: format!("cannot read {reg}") })
    }

    fn set(&mut self, reg: Reg, value: f32, pc: usize) -> Result<(), InterpError> {
        let i = reg.index as usize;
        let slot = match reg.file {
            RegFile::Temp => self.r.get_mut(i),
            RegFile::Output => self.o.get_mut(i),
            RegFile::Input => None,
        };
        match slot {
            Some(s) => {
                *s = value;
                Ok(())
            }
            None => Err(InterpError::Operand { pc, message: format!("cannot write {reg}") }),
        }
    }

    /// Component `k` of source `s` (k > 0 only for dp3's three-wide sources),
    /// with its modifiers: the absolute value first, then the negation.
    /// `half` rounds constants and immediates to f16 (registers already are).
    fn read(&self, s: &Src, k: u8, env: &Env, pc: usize, half: bool) -> Result<f32, InterpError> {
        let uniform = |x: f32| if half { f16::scalar::round(x) } else { x };
        let raw = match s.base {
            SrcBase::Reg(reg) => self.get(reg.offset(k), pc)?,
            SrcBase::Const(c) => uniform(env.constants.get(c as usize + k as usize).copied().unwrap_or(0.0)),
            SrcBase::Imm(x) => uniform(x),
        };
        let x = if s.abs { raw.abs() } else { raw };
        Ok(if s.negate { -x } else { x })
    }
}

fn operand_error(pc: usize, message: &str) -> InterpError {
    InterpError::Operand { pc, message: message.to_string() }
}

fn src_at(instr: &Instruction, i: usize, pc: usize) -> Result<&Src, InterpError> {
    match instr.operands.get(i) {
        Some(Operand::Src(s)) => Ok(s),
        _ => Err(operand_error(pc, "expected a source operand")),
    }
}

fn dst_of(instr: &Instruction, pc: usize) -> Result<Reg, InterpError> {
    match instr.operands.first() {
        Some(Operand::Dst(r)) => Ok(*r),
        _ => Err(operand_error(pc, "expected a destination register")),
    }
}

/// The scalar interpreter; see the module documentation.
pub struct Interpreter<'p> {
    program: &'p Program,
    tree: Vec<Node>,
    precision: Precision,
}

impl<'p> Interpreter<'p> {
    /// Parses the program's blocks; the arithmetic is f32.
    pub fn new(program: &'p Program) -> Result<Interpreter<'p>, InterpError> {
        Interpreter::with_precision(program, Precision::F32)
    }

    /// Parses the program's blocks, to run them in `precision`.
    pub fn with_precision(program: &'p Program, precision: Precision) -> Result<Interpreter<'p>, InterpError> {
        let mut parser = Parser { code: &program.instructions, pos: 0, loops: 0 };
        let (tree, closer) = parser.block()?;
        if let Some((pc, op)) = closer {
            return Err(Parser::error(pc, format!("{op} closes nothing")));
        }
        Ok(Interpreter { program, tree, precision })
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    fn instr(&self, pc: usize) -> &Instruction {
        &self.program.instructions[pc]
    }

    fn half(&self) -> bool {
        self.precision == Precision::F16
    }

    /// A value as the precision stores it in a register.
    fn store(&self, x: f32) -> f32 {
        if self.half() {
            f16::scalar::round(x)
        } else {
            x
        }
    }

    /// A lane with `inputs` loaded into v0..v15 (rounded under F16).
    fn lane(&self, inputs: [f32; INPUT_REGISTERS as usize]) -> Lane {
        Lane::new(inputs.map(|x| self.store(x)))
    }

    /// Whether source 0 of the instruction at `pc` is not zero (NaN is not zero).
    fn condition(&self, pc: usize, lane: &Lane, env: &Env) -> Result<bool, InterpError> {
        let x = lane.read(src_at(self.instr(pc), 0, pc)?, 0, env, pc, self.half())?;
        Ok(x != 0.0)
    }

    /// Executes an ALU instruction or a sample on one lane; returns the texels it read.
    fn simple(&self, pc: usize, lane: &mut Lane, env: &Env) -> Result<u64, InterpError> {
        let instr = self.instr(pc);
        let half = self.half();
        let fast = self.precision == Precision::Fast;
        let a = |i: usize| -> Result<f32, InterpError> { lane.read(src_at(instr, i, pc)?, 0, env, pc, half) };
        let b2 = |f: fn(f32, f32) -> f32| -> Result<f32, InterpError> { Ok(f(a(1)?, a(2)?)) };
        let cmp = |f: fn(f32, f32) -> bool| -> Result<f32, InterpError> { Ok(spec::bool(f(a(1)?, a(2)?))) };
        let value = match instr.opcode {
            Opcode::Mov => a(1)?,
            Opcode::Add => b2(|x, y| x + y)?,
            Opcode::Sub => b2(|x, y| x - y)?,
            Opcode::Mul => b2(|x, y| x * y)?,
            Opcode::Madd => {
                let product = a(1)? * a(2)?;
                product + a(3)?
            }
            Opcode::Min => b2(spec::min)?,
            Opcode::Max => b2(spec::max)?,
            Opcode::Clmp => spec::clmp(a(1)?, a(2)?, a(3)?),
            Opcode::Rcp if fast => fast::scalar::rcp(a(1)?),
            Opcode::Rsq if fast => fast::scalar::rsq(a(1)?),
            Opcode::Sqrt if fast => fast::scalar::sqrt(a(1)?),
            Opcode::Exp2 if fast => fast::scalar::exp2(a(1)?),
            Opcode::Log2 if fast => fast::scalar::log2(a(1)?),
            Opcode::Pow if fast => b2(fast::scalar::pow)?,
            Opcode::Rcp => 1.0 / a(1)?,
            Opcode::Rsq => spec::rsq(a(1)?),
            Opcode::Sqrt => a(1)?.sqrt(),
            Opcode::Exp2 => spec::exp2(a(1)?),
            Opcode::Log2 => spec::log2(a(1)?),
            Opcode::Sin => spec::sin(a(1)?),
            Opcode::Cos => spec::cos(a(1)?),
            Opcode::Pow => b2(spec::pow)?,
            Opcode::Dp3 => {
                let (x, y) = (src_at(instr, 1, pc)?, src_at(instr, 2, pc)?);
                let term = |k: u8| -> Result<f32, InterpError> {
                    Ok(lane.read(x, k, env, pc, half)? * lane.read(y, k, env, pc, half)?)
                };
                let (t0, t1, t2) = (term(0)?, term(1)?, term(2)?);
                (t0 + t1) + t2
            }
            Opcode::Floor => a(1)?.floor(),
            Opcode::Fract => spec::fract(a(1)?),
            Opcode::Slt => cmp(|x, y| x < y)?,
            Opcode::Sge => cmp(|x, y| x >= y)?,
            Opcode::Sgt => cmp(|x, y| x > y)?,
            Opcode::Sle => cmp(|x, y| x <= y)?,
            Opcode::Seq => cmp(|x, y| x == y)?,
            Opcode::Sne => cmp(|x, y| x != y)?,
            // A list of fragments has no quads: the derivatives are +0.
            Opcode::Ddx | Opcode::Ddy => {
                a(1)?;
                0.0
            }
            Opcode::Sample | Opcode::SampleL | Opcode::SampleB => return self.sample(pc, lane, env),
            op => return Err(operand_error(pc, &format!("{op} is not an ALU instruction"))),
        };
        lane.set(dst_of(instr, pc)?, self.store(value), pc)?;
        Ok(0)
    }

    /// `sample`, `sample_l` and `sample_b` on one lane of a list of fragments,
    /// where the LOD from derivatives is 0: λ is 0, b, or 0 + b, before the
    /// sampler's bias and clamps. A cube map or a comparison also reads c+2.
    /// Returns the texels read.
    fn sample(&self, pc: usize, lane: &mut Lane, env: &Env) -> Result<u64, InterpError> {
        let instr = self.instr(pc);
        let opcode = instr.opcode;
        let coord = src_at(instr, 1, pc)?;
        let SrcBase::Reg(r) = coord.base else {
            return Err(operand_error(pc, "sample coordinates must be registers"));
        };
        let lambda = match opcode {
            Opcode::Sample => 0.0,
            Opcode::SampleL => lane.read(src_at(instr, 2, pc)?, 0, env, pc, self.half())?,
            _ => 0.0 + lane.read(src_at(instr, 2, pc)?, 0, env, pc, self.half())?,
        };
        let at = if opcode == Opcode::Sample { 2 } else { 3 };
        let (t, s) = match (instr.operands.get(at), instr.operands.get(at + 1)) {
            (Some(Operand::Tex(t)), Some(Operand::Sampler(s))) => (*t, *s),
            _ => return Err(operand_error(pc, "sample needs a texture and a sampler")),
        };
        let tex = env.textures.get(t as usize).copied().flatten();
        let sampler = env.samplers.get(s as usize).copied().flatten();
        let (Some(tex), Some(sampler)) = (tex, sampler) else {
            return Err(InterpError::Unbound { pc, texture: t, sampler: s });
        };
        let three = tex.kind() == TextureKind::Cube || sampler.compare.is_some();
        let c = [lane.get(r, pc)?, lane.get(r.offset(1), pc)?, if three { lane.get(r.offset(2), pc)? } else { 0.0 }];
        let result = shadercore_texture::sample_texture(tex, &sampler, c, lambda);
        let d = dst_of(instr, pc)?;
        for (k, x) in result.rgba.into_iter().enumerate() {
            lane.set(d.offset(k as u8), self.store(x), pc)?;
        }
        Ok(result.taps as u64)
    }

    /// Runs one fragment alone. `budget` caps the instructions it may execute
    /// (a [`InterpError::Budget`] from here names fragment 0).
    pub fn fragment(
        &self,
        inputs: [f32; INPUT_REGISTERS as usize],
        env: &Env,
        budget: u64,
    ) -> Result<Fragment, InterpError> {
        let mut lane = self.lane(inputs);
        let mut steps = 0u64;
        let exit = self.scalar_block(&self.tree, &mut lane, env, &mut steps, budget)?;
        Ok(Fragment { outputs: lane.o, killed: exit == Exit::Kill, executed: steps })
    }

    /// Runs every fragment of `batch` alone, in order.
    pub fn run_batch(&self, batch: &Batch, budget: u64) -> Result<Vec<Fragment>, InterpError> {
        let env = Env::from_batch(batch);
        (0..batch.fragments)
            .map(|f| {
                self.fragment(inputs_of(batch, f), &env, budget).map_err(|e| match e {
                    InterpError::Budget { budget, .. } => InterpError::Budget { fragment: f, budget },
                    e => e,
                })
            })
            .collect()
    }

    fn scalar_block(
        &self,
        nodes: &[Node],
        lane: &mut Lane,
        env: &Env,
        steps: &mut u64,
        budget: u64,
    ) -> Result<Exit, InterpError> {
        for node in nodes {
            match node {
                Node::Simple(pc) => {
                    tick(steps, budget)?;
                    self.simple(*pc, lane, env)?;
                }
                Node::If { at, then_part, else_at, else_part, .. } => {
                    tick(steps, budget)?;
                    let exit = if self.condition(*at, lane, env)? {
                        let exit = self.scalar_block(then_part, lane, env, steps, budget)?;
                        // The else (if any) jumps over the else-part.
                        if exit == Exit::Fallthrough && else_at.is_some() {
                            tick(steps, budget)?;
                        }
                        exit
                    } else if else_at.is_some() {
                        tick(steps, budget)?;
                        self.scalar_block(else_part, lane, env, steps, budget)?
                    } else {
                        Exit::Fallthrough
                    };
                    if exit != Exit::Fallthrough {
                        return Ok(exit);
                    }
                    tick(steps, budget)?; // endif
                }
                Node::Loop { body, .. } => {
                    tick(steps, budget)?;
                    loop {
                        match self.scalar_block(body, lane, env, steps, budget)? {
                            Exit::Fallthrough => tick(steps, budget)?, // endloop, back to the top
                            Exit::Break => break,
                            Exit::Kill => return Ok(Exit::Kill),
                        }
                    }
                }
                Node::Break(_) => {
                    tick(steps, budget)?;
                    return Ok(Exit::Break);
                }
                Node::Breakc(pc) => {
                    tick(steps, budget)?;
                    if self.condition(*pc, lane, env)? {
                        return Ok(Exit::Break);
                    }
                }
                Node::Kill(_) => {
                    tick(steps, budget)?;
                    return Ok(Exit::Kill);
                }
            }
        }
        Ok(Exit::Fallthrough)
    }

    /// Runs `batch` in groups of `lanes` consecutive fragments at group level,
    /// counting as the vector core does. `budget` caps the issues of one group.
    pub fn group_run(&self, batch: &Batch, lanes: usize, budget: u64) -> Result<GroupRun, InterpError> {
        assert!((1..=64).contains(&lanes), "lanes must be 1..=64");
        let env = Env::from_batch(batch);
        let mut counts = RefCounts {
            issued: 0,
            lane_ops: 0,
            active_lanes_histogram: vec![0; lanes + 1],
            opcodes: BTreeMap::new(),
            branches_uniform: 0,
            branches_divergent: 0,
            texels: 0,
            texture_requests: 0,
            killed: 0,
        };
        let mut fragments = Vec::with_capacity(batch.fragments);
        let mut groups = 0;
        let mut first = 0;
        while first < batch.fragments {
            let count = lanes.min(batch.fragments - first);
            let mut group = Group {
                interp: self,
                env: &env,
                lanes: (first..first + count).map(|f| self.lane(inputs_of(batch, f))).collect(),
                alive: 0,
                counts: &mut counts,
                issued: 0,
                budget,
                first,
            };
            let everyone = (0..count).fold(0u64, |m, l| m | 1 << l);
            group.alive = everyone;
            group.block(&self.tree, everyone)?;
            for (l, lane) in group.lanes.iter().enumerate() {
                fragments.push(Fragment { outputs: lane.o, killed: group.alive & (1 << l) == 0, executed: 0 });
            }
            groups += 1;
            first += count;
        }
        Ok(GroupRun { lanes, groups, counts, fragments })
    }
}

fn tick(steps: &mut u64, budget: u64) -> Result<(), InterpError> {
    *steps += 1;
    if *steps > budget {
        Err(InterpError::Budget { fragment: 0, budget })
    } else {
        Ok(())
    }
}

/// How a block was left by one lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Exit {
    Fallthrough,
    Break,
    Kill,
}

/// Fragment `f`'s inputs `v0..v15` (0 for inputs the batch does not provide).
pub fn inputs_of(batch: &Batch, f: usize) -> [f32; INPUT_REGISTERS as usize] {
    let mut v = [0.0; INPUT_REGISTERS as usize];
    for (k, column) in batch.inputs.iter().enumerate() {
        if let Some(c) = column {
            v[k] = c[f];
        }
    }
    v
}

/// One group at group level: the lanes' registers and which lanes are alive.
struct Group<'i, 'p, 'e, 'c> {
    interp: &'i Interpreter<'p>,
    env: &'e Env<'e>,
    lanes: Vec<Lane>,
    alive: u64,
    counts: &'c mut RefCounts,
    issued: u64,
    budget: u64,
    first: usize,
}

fn members(mask: u64) -> impl Iterator<Item = usize> {
    (0..64).filter(move |l| mask & (1u64 << l) != 0)
}

impl Group<'_, '_, '_, '_> {
    /// Counts one issue of the instruction at `pc` with `active` lanes.
    fn issue(&mut self, pc: usize, active: u64) -> Result<(), InterpError> {
        self.issued += 1;
        if self.issued > self.budget {
            return Err(InterpError::Budget { fragment: self.first, budget: self.budget });
        }
        let n = active.count_ones() as usize;
        let c = &mut *self.counts;
        c.issued += 1;
        c.lane_ops += n as u64;
        c.active_lanes_histogram[n] += 1;
        let mnemonic = self.interp.instr(pc).opcode.mnemonic().to_string();
        *c.opcodes.entry(mnemonic).or_insert(0) += 1;
        Ok(())
    }

    /// The lanes of `active` whose condition (source 0 at `pc`) is not zero,
    /// counted as a uniform or divergent branch.
    fn branch(&mut self, pc: usize, active: u64) -> Result<u64, InterpError> {
        let mut yes = 0u64;
        for l in members(active) {
            if self.interp.condition(pc, &self.lanes[l], self.env)? {
                yes |= 1 << l;
            }
        }
        if yes == 0 || yes == active {
            self.counts.branches_uniform += 1;
        } else {
            self.counts.branches_divergent += 1;
        }
        Ok(yes)
    }

    /// Runs `nodes` with the lanes `active` (never empty); returns the lanes
    /// still running at the end of the block: not killed, not broken out of
    /// the innermost loop. When none is left the rest of the block is skipped.
    fn block(&mut self, nodes: &[Node], active: u64) -> Result<u64, InterpError> {
        let mut active = active;
        for node in nodes {
            if active == 0 {
                break;
            }
            match node {
                Node::Simple(pc) => {
                    self.issue(*pc, active)?;
                    let mut texels = 0;
                    for l in members(active) {
                        texels += self.interp.simple(*pc, &mut self.lanes[l], self.env)?;
                    }
                    if self.interp.instr(*pc).opcode.class() == OpClass::Tex {
                        self.counts.texels += texels;
                        self.counts.texture_requests += 1;
                    }
                }
                Node::If { at, then_part, else_at, else_part, endif_at } => {
                    self.issue(*at, active)?;
                    let taken = self.branch(*at, active)?;
                    let rest = active & !taken;
                    let then_left = if taken != 0 { self.block(then_part, taken)? } else { 0 };
                    let else_left = match else_at {
                        Some(e) => {
                            // The else counts the block's lanes still running.
                            self.issue(*e, then_left | rest)?;
                            if rest != 0 {
                                self.block(else_part, rest)?
                            } else {
                                0
                            }
                        }
                        None => rest,
                    };
                    active = then_left | else_left;
                    self.issue(*endif_at, active)?;
                }
                Node::Loop { at, body, endloop_at } => {
                    self.issue(*at, active)?;
                    let entered = active;
                    let mut looping = active;
                    loop {
                        looping = self.block(body, looping)?;
                        // The endloop counts every lane that entered and is alive.
                        self.issue(*endloop_at, entered & self.alive)?;
                        if looping == 0 {
                            break;
                        }
                    }
                    // Lanes that broke out continue after the loop.
                    active = entered & self.alive;
                }
                Node::Break(pc) => {
                    self.issue(*pc, active)?;
                    active = 0;
                }
                Node::Breakc(pc) => {
                    self.issue(*pc, active)?;
                    let leaving = self.branch(*pc, active)?;
                    active &= !leaving;
                }
                Node::Kill(pc) => {
                    self.issue(*pc, active)?;
                    self.counts.killed += active.count_ones() as u64;
                    self.alive &= !active;
                    active = 0;
                }
            }
        }
        Ok(active)
    }
}

/// Whether two f32 results agree bit for bit, except that every NaN equals
/// every NaN (NaN payloads are not part of the ISA's results).
pub fn same_value(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn program(text: &str) -> Program {
        shadercore_isa::assemble("test.sasm", text).map_err(|d| format!("{d:?}")).unwrap().program
    }

    #[test]
    fn loop_with_counter() {
        let p = program("mov r0, l(0.0)\nloop\nadd r0, r0, l(1.0)\nsge r1, r0, v0\nbreakc r1\nendloop\nmov o0, r0\n");
        let interp = Interpreter::new(&p).unwrap();
        let mut batch = Batch::new(3);
        batch.set_input(0, vec![1.0, 3.0, 2.0]);
        let out = interp.run_batch(&batch, 1000).unwrap();
        let got: Vec<f32> = out.iter().map(|f| f.outputs[0]).collect();
        assert_eq!(got, vec![1.0, 3.0, 2.0]);
        let g = interp.group_run(&batch, 8, 1000).unwrap();
        // mov, loop, 3 x (add, sge, breakc, endloop), mov
        assert_eq!(g.counts.issued, 2 + 3 * 4 + 1);
        assert_eq!(g.counts.branches_uniform, 1);
        assert_eq!(g.counts.branches_divergent, 2);
        assert_eq!(g.fragments.iter().map(|f| f.outputs[0]).collect::<Vec<_>>(), got);
    }

    #[test]
    fn kill_and_budget() {
        let p = program("if v0\nkill\nendif\nmov o0, l(2.0)\n");
        let interp = Interpreter::new(&p).unwrap();
        let mut batch = Batch::new(2);
        batch.set_input(0, vec![1.0, 0.0]);
        let out = interp.run_batch(&batch, 100).unwrap();
        assert!(out[0].killed && !out[1].killed);
        assert_eq!(out[0].outputs[0], 0.0);
        assert_eq!(out[1].outputs[0], 2.0);
        let spin = program("loop\nendloop\n");
        let interp = Interpreter::new(&spin).unwrap();
        assert!(matches!(interp.run_batch(&Batch::new(1), 50), Err(InterpError::Budget { fragment: 0, .. })));
        assert!(matches!(interp.group_run(&Batch::new(1), 8, 50), Err(InterpError::Budget { .. })));
    }
}
