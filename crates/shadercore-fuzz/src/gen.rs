//! A valid program, a batch and a run configuration built from the fuzzer's
//! bytes with `arbitrary::Unstructured` (every byte string gives some case;
//! when the bytes run out, every choice takes its smallest value).
//!
//! Programs: straight-line code of every ALU opcode (`ddx`/`ddy` included),
//! `sample`, `sample_l` and `sample_b` on colour, depth and cube textures,
//! nested `if`/`else`, `kill`, and loops, some bounded by a counter register
//! no other instruction writes (r60..r63, tested in r56..r59), some left to
//! `break`/`breakc` on arbitrary conditions: those may never end, and the
//! instruction budget (`max_issues`) stops them on every side alike.

use arbitrary::{Result, Unstructured};
use shadercore_core::cycle::{CycleConfig, Scheduler, TexturePolicy};
use shadercore_core::{Batch, Precision};
use shadercore_isa::{Instruction, OpClass, Opcode, Operand, OperandKind, Program, Reg, RegFile, Src, SrcBase};
use shadercore_scene::screen::Screen;
use shadercore_texture::cache::CacheConfig;
use shadercore_texture::{Compare, Filter, MipMode, Sampler, Texture, Wrap};

const COUNTER: u8 = 60;
const COUNTER_TEST: u8 = 56;
const MAX_DEPTH: usize = 4;
/// Instructions a generated program may have (before block closers).
const MAX_INSTRUCTIONS: usize = 48;

/// Every ALU opcode of the ISA table, derivatives included.
static ALU_OPS: std::sync::LazyLock<Vec<Opcode>> =
    std::sync::LazyLock::new(|| Opcode::ALL.iter().copied().filter(|o| o.class() == OpClass::Alu).collect());

const SPECIAL: &[f32] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    3.0,
    0.25,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    f32::MIN_POSITIVE,
    1e-45,
    f32::MAX,
    f32::MIN,
    128.0,
    -150.0,
    1e-20,
    1e20,
    0.999_999_94,
    65_504.0,
    65_520.0,
    5.960_464_5e-8,
    2.980_232_2e-8,
    8.507_059e37,
    5.877_472e-39,
];

pub fn f32_value(u: &mut Unstructured) -> Result<f32> {
    Ok(match u.int_in_range(0u8..=7)? {
        0..=3 => *u.choose(SPECIAL)?,
        4..=6 => u.int_in_range(-64i32..=64)? as f32 / 8.0,
        _ => f32::from_bits(u.arbitrary()?),
    })
}

fn reg(file: RegFile, index: u8) -> Reg {
    Reg::new(file, index)
}

/// A readable register with `width - 1` more after it.
fn read_reg(u: &mut Unstructured, width: u8) -> Result<Reg> {
    Ok(match u.int_in_range(0u8..=8)? {
        0..=2 => reg(RegFile::Input, u.int_in_range(0..=5)?),
        3..=6 => reg(RegFile::Temp, u.int_in_range(0..=7)?),
        7 => reg(RegFile::Input, u.int_in_range(0..=16 - width)?),
        _ => reg(RegFile::Temp, u.int_in_range(0..=64 - width)?),
    })
}

fn src(u: &mut Unstructured, width: u8) -> Result<Src> {
    let (negate, abs) = (u.ratio(1u8, 4)?, u.ratio(1u8, 5)?);
    Ok(match u.int_in_range(0u8..=7)? {
        0..=4 => Src { base: SrcBase::Reg(read_reg(u, width)?), negate, abs },
        // cb0 holds 0..6 entries: indices up to 9 read past its end too.
        5 => Src { base: SrcBase::Const(u.int_in_range(0..=9)?), negate, abs },
        // Modifiers on an immediate are folded into its value.
        _ => Src::imm(f32_value(u)?),
    })
}

fn dst(u: &mut Unstructured, width: u8) -> Result<Reg> {
    Ok(match u.int_in_range(0u8..=6)? {
        0..=3 => reg(RegFile::Temp, u.int_in_range(0..=7)?),
        4 => reg(RegFile::Temp, u.int_in_range(0..=COUNTER_TEST - width)?),
        _ => reg(RegFile::Output, u.int_in_range(0..=8 - width)?),
    })
}

fn operand(u: &mut Unstructured, kind: OperandKind) -> Result<Operand> {
    Ok(match kind {
        OperandKind::Dst => Operand::Dst(dst(u, 1)?),
        OperandKind::Dst4 => Operand::Dst(dst(u, 4)?),
        OperandKind::Src => Operand::Src(src(u, 1)?),
        OperandKind::Src3 => Operand::Src(src(u, 3)?),
        // Three registers, so that cube maps and comparisons have c+2.
        OperandKind::Coord2 => Operand::Src(Src::reg(read_reg(u, 3)?)),
        OperandKind::Tex => Operand::Tex(u.int_in_range(0..=TEXTURES - 1)?),
        OperandKind::Sampler => Operand::Sampler(u.int_in_range(0..=SAMPLERS - 1)?),
    })
}

fn instruction(u: &mut Unstructured, op: Opcode) -> Result<Instruction> {
    let operands = op.operands().iter().map(|&k| operand(u, k)).collect::<Result<Vec<_>>>()?;
    Ok(Instruction::new(op, operands))
}

fn imm(x: f32) -> Operand {
    Operand::Src(Src::imm(x))
}

struct ProgramGen<'u, 'a> {
    u: &'u mut Unstructured<'a>,
    out: Vec<Instruction>,
}

impl ProgramGen<'_, '_> {
    /// `dp3 t, a, a; rsq t, t; mul x, a.x, t; mul y, a.y, t; mul z, a.z, t`,
    /// which the core runs as one fused instruction, with any registers
    /// (overlapping or not).
    fn normalize(&mut self) -> Result<()> {
        let a = read_reg(self.u, 3)?;
        // Read back, so a temporary (an output is write-only).
        let t = reg(RegFile::Temp, self.u.int_in_range(0..=7)?);
        let (dp3, rsq, mul) = (Opcode::Dp3, Opcode::Rsq, Opcode::Mul);
        let (va, vt) = (Operand::Src(Src::reg(a)), Operand::Src(Src::reg(t)));
        self.out.push(Instruction::new(dp3, vec![Operand::Dst(t), va, va]));
        self.out.push(Instruction::new(rsq, vec![Operand::Dst(t), vt]));
        for k in 0..3 {
            let out = Operand::Dst(dst(self.u, 1)?);
            self.out.push(Instruction::new(mul, vec![out, Operand::Src(Src::reg(a.offset(k))), vt]));
        }
        Ok(())
    }

    fn block(&mut self, depth: usize, loops: usize) -> Result<()> {
        let n = self.u.int_in_range(0u8..=6)?;
        for _ in 0..n {
            if self.out.len() >= MAX_INSTRUCTIONS {
                return Ok(());
            }
            match self.u.int_in_range(0u8..=15)? {
                0..=6 => {
                    let op = *self.u.choose(&ALU_OPS)?;
                    let i = instruction(self.u, op)?;
                    self.out.push(i);
                }
                7 => self.normalize()?,
                8 | 9 => {
                    let op = *self.u.choose(&[Opcode::Sample, Opcode::SampleL, Opcode::SampleB])?;
                    let i = instruction(self.u, op)?;
                    self.out.push(i);
                }
                10 | 11 if depth < MAX_DEPTH => {
                    let c = src(self.u, 1)?;
                    self.out.push(Instruction::new(Opcode::If, vec![Operand::Src(c)]));
                    self.block(depth + 1, loops)?;
                    if self.u.arbitrary()? {
                        self.out.push(Instruction::new(Opcode::Else, vec![]));
                        self.block(depth + 1, loops)?;
                    }
                    self.out.push(Instruction::new(Opcode::Endif, vec![]));
                }
                12 if depth < MAX_DEPTH && loops < 4 => {
                    let counted = self.u.ratio(3u8, 4)?;
                    let trips = self.u.int_in_range(1u8..=4)? as f32;
                    let test_at_end: bool = self.u.arbitrary()?;
                    let counter = reg(RegFile::Temp, COUNTER + loops as u8);
                    let test = reg(RegFile::Temp, COUNTER_TEST + loops as u8);
                    let exit = [
                        Instruction::new(
                            Opcode::Add,
                            vec![Operand::Dst(counter), Operand::Src(Src::reg(counter)), imm(1.0)],
                        ),
                        Instruction::new(
                            Opcode::Sge,
                            vec![Operand::Dst(test), Operand::Src(Src::reg(counter)), imm(trips)],
                        ),
                        Instruction::new(Opcode::Breakc, vec![Operand::Src(Src::reg(test))]),
                    ];
                    if counted {
                        self.out.push(Instruction::new(Opcode::Mov, vec![Operand::Dst(counter), imm(0.0)]));
                    }
                    self.out.push(Instruction::new(Opcode::Loop, vec![]));
                    if counted && !test_at_end {
                        self.out.extend(exit.iter().cloned());
                    }
                    self.block(depth + 1, loops + 1)?;
                    if counted && test_at_end {
                        self.out.extend(exit.iter().cloned());
                    }
                    self.out.push(Instruction::new(Opcode::Endloop, vec![]));
                }
                13 if loops > 0 => {
                    let c = src(self.u, 1)?;
                    self.out.push(Instruction::new(Opcode::Breakc, vec![Operand::Src(c)]));
                }
                14 if loops > 0 => self.out.push(Instruction::new(Opcode::Break, vec![])),
                15 => self.out.push(Instruction::new(Opcode::Kill, vec![])),
                _ => {}
            }
        }
        Ok(())
    }
}

const TEXTURES: u8 = 5;
const SAMPLERS: u8 = 8;

pub fn program(u: &mut Unstructured) -> Result<Program> {
    let mut g = ProgramGen { u, out: Vec::new() };
    g.block(0, 0)?;
    Ok(Program { name: None, bindings: Vec::new(), instructions: g.out })
}

fn side(u: &mut Unstructured) -> Result<u32> {
    u.int_in_range(1u32..=6)
}

fn texels(u: &mut Unstructured, n: usize) -> Result<Vec<[f32; 4]>> {
    (0..n).map(|_| Ok([0, 1, 2, 3].map(|_| u.int_in_range(-16i32..=16).unwrap_or(0) as f32 / 8.0))).collect()
}

fn color_texture(u: &mut Unstructured) -> Result<Texture> {
    let (w, h) = (side(u)?, side(u)?);
    let t = texels(u, (w * h) as usize)?;
    Ok(Texture::new(w, h, t).expect("a valid size"))
}

fn sampler(u: &mut Unstructured) -> Result<Sampler> {
    let filter = |u: &mut Unstructured| -> Result<Filter> { Ok(*u.choose(&[Filter::Nearest, Filter::Bilinear])?) };
    let wrap = |u: &mut Unstructured| -> Result<Wrap> { Ok(*u.choose(&[Wrap::Repeat, Wrap::Clamp, Wrap::Mirror])?) };
    let lod = |u: &mut Unstructured| -> Result<f32> {
        Ok(*u.choose(&[0.0, 0.5, 1.0, -1.0, 2.5, -1000.0, 1000.0, 0.25, 3.0, f32::NAN, f32::INFINITY])?)
    };
    let compare = if u.ratio(1u8, 4)? {
        Some(*u.choose(&[
            Compare::Never,
            Compare::Less,
            Compare::LessEqual,
            Compare::Equal,
            Compare::NotEqual,
            Compare::GreaterEqual,
            Compare::Greater,
            Compare::Always,
        ])?)
    } else {
        None
    };
    let (min_lod, max_lod) = (lod(u)?, lod(u)?);
    Ok(Sampler {
        mag: filter(u)?,
        min: filter(u)?,
        mip: *u.choose(&[MipMode::None, MipMode::Nearest, MipMode::Linear])?,
        wrap_u: wrap(u)?,
        wrap_v: wrap(u)?,
        lod_bias: lod(u)?,
        min_lod: if min_lod.is_nan() { -1000.0 } else { min_lod },
        max_lod: if max_lod.is_nan() { 1000.0 } else { max_lod },
        compare,
    })
}

/// The shape of a generated batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A list of fragments: no quads, the scalar interpreter applies.
    List,
    /// An image of 2×2 quads.
    Image,
    /// A rasterizer's quad list with helper lanes.
    QuadList,
    /// Screen-space triangles for the streaming rasterizer of
    /// `shadercore_scene::screen` (the batch holds only the uniforms).
    Screen,
}

pub fn batch(u: &mut Unstructured) -> Result<(Batch, Shape)> {
    let shape = *u.choose(&[Shape::List, Shape::List, Shape::Image, Shape::QuadList, Shape::Screen])?;
    let mut b = match shape {
        Shape::List => Batch::new(u.int_in_range(1usize..=140)?),
        Shape::Image => {
            let (w, h) = (u.int_in_range(1u32..=12)?, u.int_in_range(1u32..=10)?);
            let mut b = Batch::new((w * h) as usize);
            b.image_size = Some((w, h));
            b
        }
        Shape::QuadList => {
            let quads = u.int_in_range(1usize..=24)?;
            let mut b = Batch::new(4 * quads);
            let helpers = (0..4 * quads).map(|_| u.ratio(1u8, 5).unwrap_or(false)).collect();
            b.quad_helpers = Some(helpers);
            b
        }
        Shape::Screen => Batch::new(0),
    };
    let n = b.fragments;
    for k in 0..16 {
        if shape != Shape::Screen && u.ratio(4u8, 5)? {
            let ramp = u.ratio(1u8, 3)?;
            let (a, d) = (f32_value(u)?, u.int_in_range(-8i32..=8)? as f32 / 16.0);
            let column = (0..n).map(|f| if ramp { a + d * f as f32 } else { f32_value(u).unwrap_or(0.0) }).collect();
            b.set_input(k, column);
        }
    }
    let constants = u.int_in_range(0usize..=6)?;
    b.constants = (0..constants).map(|_| f32_value(u)).collect::<Result<_>>()?;
    b.textures[0] = Some(color_texture(u)?);
    b.textures[1] = Some(color_texture(u)?);
    let (w, h) = (side(u)?, side(u)?);
    let depths: Vec<f32> = (0..w * h).map(|_| u.int_in_range(0u8..=8).unwrap_or(0) as f32 / 8.0).collect();
    b.textures[2] = Some(Texture::depth(w, h, &depths).expect("a valid size"));
    let s = side(u)?;
    let faces = [0, 1, 2, 3, 4, 5].map(|_| {
        shadercore_texture::Image::new(s, s, texels(u, (s * s) as usize).unwrap_or_default())
            .unwrap_or_else(|_| shadercore_texture::Image::new(s, s, vec![[0.0; 4]; (s * s) as usize]).unwrap())
    });
    b.textures[3] = Some(Texture::cube(faces).expect("six square faces"));
    if u.arbitrary()? {
        b.textures[4] = Some(color_texture(u)?);
    }
    // The scalar interpreter samples the batch's textures: give it the mip
    // chains the core builds for mip-mapped samplers (idempotent there).
    for t in b.textures.iter_mut().flatten() {
        t.build_mips();
    }
    let mut i = 0;
    for filter in [Filter::Bilinear, Filter::Nearest] {
        for wrap in [Wrap::Repeat, Wrap::Clamp] {
            b.samplers[i] = Some(Sampler::new(filter, wrap));
            i += 1;
        }
    }
    b.samplers[4] = Some(Sampler::trilinear(Wrap::Repeat));
    for s in 5..8 {
        if u.ratio(7u8, 8)? {
            b.samplers[s] = Some(sampler(u)?);
        }
    }
    Ok((b, shape))
}

/// A position coordinate: mostly on or near the image, sometimes far
/// outside it (finite, as a screen file's are).
fn coordinate(u: &mut Unstructured) -> Result<f32> {
    Ok(match u.int_in_range(0u8..=9)? {
        0..=6 => u.int_in_range(-20i32..=20)? as f32 / 16.0,
        7 => *u.choose(&[0.0, -0.0, 1e-30, 3.0, -3.0, 1e6, -1e6, 1e30, -1e30, f32::MAX, f32::MIN, 0.999_999_94])?,
        _ => Some(f32::from_bits(u.arbitrary()?)).filter(|x| x.is_finite()).unwrap_or(0.5),
    })
}

/// A small screen of triangles over `uniforms` (constants, textures, samplers).
pub fn screen(u: &mut Unstructured, uniforms: Batch) -> Result<Screen> {
    let (width, height) = (u.int_in_range(1u32..=24)?, u.int_in_range(1u32..=20)?);
    let vertices = u.int_in_range(3usize..=8)?;
    let positions = (0..vertices).map(|_| Ok([coordinate(u)?, coordinate(u)?])).collect::<Result<Vec<_>>>()?;
    let last = vertices as u32 - 1;
    let triangles = (0..u.int_in_range(1usize..=6)?)
        .map(|_| Ok([u.int_in_range(0..=last)?, u.int_in_range(0..=last)?, u.int_in_range(0..=last)?]))
        .collect::<Result<Vec<_>>>()?;
    let mut inputs = Vec::new();
    for k in 0..16u8 {
        if u.ratio(3u8, 4)? {
            let values = (0..vertices)
                .map(|_| if u.ratio(3u8, 4)? { Ok(u.int_in_range(-32i32..=32)? as f32 / 8.0) } else { f32_value(u) })
                .collect::<Result<Vec<_>>>()?;
            inputs.push((k, values));
        }
    }
    Ok(Screen { width, height, positions, triangles, inputs, uniforms })
}

pub fn lanes(u: &mut Unstructured, shape: Shape) -> Result<usize> {
    if matches!(shape, Shape::List | Shape::Screen) {
        u.int_in_range(8usize..=64)
    } else {
        // Quads: whole quads per group.
        Ok(4 * u.int_in_range(2usize..=16)?)
    }
}

pub fn precision(u: &mut Unstructured) -> Result<Precision> {
    Ok(*u.choose(&[Precision::F32, Precision::F32, Precision::F16, Precision::Fast])?)
}

pub fn cycle_config(u: &mut Unstructured) -> Result<CycleConfig> {
    let cache = if u.ratio(1u8, 3)? {
        let hit_latency = u.int_in_range(1u64..=40)?;
        Some(CacheConfig {
            tile: *u.choose(&[1, 2, 4, 8])?,
            sets: u.int_in_range(1u32..=16)?,
            ways: u.int_in_range(1u32..=4)?,
            hit_latency,
            miss_latency: hit_latency + u.int_in_range(0u64..=300)?,
        })
    } else {
        None
    };
    Ok(CycleConfig {
        contexts: u.int_in_range(1usize..=8)?,
        register_file: u.int_in_range(64u32..=1024)?,
        tex_latency: u.int_in_range(1u64..=300)?,
        tex_rate: if u.arbitrary()? { Some(u.int_in_range(1u64..=64)?) } else { None },
        policy: *u.choose(&[TexturePolicy::Scoreboard, TexturePolicy::StallOnIssue])?,
        scheduler: *u.choose(&[Scheduler::Gto, Scheduler::Lrr])?,
        switch_cost: u.int_in_range(0u64..=4)?,
        launch_cost: u.int_in_range(0u64..=20)?,
        alu_latency: u.int_in_range(1u64..=8)?,
        cache,
    })
}
