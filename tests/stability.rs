//! The numerical-stability suite: edge cases of the ISA and of the shader
//! library (`programs/lib_*.sasm`) against the f64 reference, in every
//! precision (`f32`, `f16`, `fast`) and both modes (functional and cycle,
//! `shadercore_core::cycle::run_cycle`, which must agree bit for bit).
//!
//! Every case either lies within its stated bound of the reference or is a
//! documented special value pinned here; no case may panic or leave a NaN in
//! an output unless the inputs held one, except where a NaN is the ISA's
//! documented answer (normalizing a zero vector, `Inf · 0` after an f16
//! overflow), each pinned below.
//!
//! The lighting cases run the library programs verbatim (`include_str!`) and
//! compare each colour channel with an interval: the f64 model (written out
//! below and cross-checked against `shadercore_reference::lighting` at its
//! centre) evaluated with every cosine moved by up to the precision's cosine
//! error, propagated through the clamps, `pow` and `smoothstep`, and each term
//! widened by the precision's relative error. The error model of a
//! precision ([`tol`]), for unit vectors and colours of order 1:
//!
//! | precision | cosine of two normalized vectors | each colour term | pow, relative, y = b·log2 a | absolute floor |
//! |---|---|---|---|---|
//! | f32  | 2e-6 | 2e-6 | 1e-6 + 2e-7·\|y\|          | 1e-30 |
//! | f16  | 8e-3 (16 f16 roundings) | 4e-3 | 2e-3 + 2e-7·\|y\| | 2e-6 (f16 denormals) |
//! | fast | 3e-3 (rsq's 6.6e-4, twice per cosine) | 2e-6 | 4.4e-4 + 3.6e-5·\|y\| | 1e-30 |
//!
//! Blinn-Phong's `h = normalize(l + v)` is ill-conditioned when l and v are
//! nearly opposite, so its cosine error is scaled by `1 + 2/|l + v|`; Phong's
//! reflected vector triples it. A high specular power turns a cosine error δ
//! into a factor of up to `e^(power·δ)`: at power 1e6 the f32 highlight is
//! only known to a factor e, and f16 stores the power as +Inf.
//!
//! Not here: a nearly edge-on triangle and vertices at the near plane are the
//! rasterizer's cases, covered by `crates/shadercore-scene/tests/raster.rs`.

// A channel k indexes the outputs, the case's colours and the reference at once.
#![allow(clippy::needless_range_loop)]

use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::math::f16::scalar::round as f16_round;
use shadercore_core::{run_kernel, Batch, Kernel, Precision, RunConfig};
use shadercore_isa::Program;
use shadercore_reference::glam::{DVec2, DVec3};
use shadercore_reference::lighting::{self, Environment, Fragment, Light, LightKind, Surface};
use shadercore_reference::texture as reftex;
use shadercore_texture::{Filter, MipMode, Sampler, Texture, Wrap};

const PRECISIONS: [Precision; 3] = [Precision::F32, Precision::F16, Precision::Fast];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Functional,
    Cycle,
}
const MODES: [Mode; 2] = [Mode::Functional, Mode::Cycle];

fn assemble(text: &str) -> Program {
    shadercore_isa::assemble("case.sasm", text).unwrap_or_else(|d| panic!("{d:?}\n{text}")).program
}

/// The outputs `values[k][fragment]` of `program` on `batch` at W = 8.
fn run(program: &Program, batch: &Batch, precision: Precision, mode: Mode) -> Vec<Vec<f32>> {
    let kernel = Kernel::compile(program, batch).expect("compiles");
    let config = RunConfig { precision, ..RunConfig::new(8).unwrap() };
    match mode {
        Mode::Functional => run_kernel(&kernel, batch, &config).expect("runs").outputs.values,
        Mode::Cycle => {
            run_cycle(&kernel, batch, &config, &CycleConfig::default(), &mut NoObserver).expect("runs").outputs.values
        }
    }
}

/// Runs in every precision and mode, checks that the two modes agree bit for
/// bit, and hands each precision's outputs to `check`.
fn each(program: &Program, batch: &Batch, check: impl FnMut(Precision, &[Vec<f32>])) {
    each_in(&PRECISIONS, program, batch, check)
}

/// [`each`] in the given precisions only.
fn each_in(precisions: &[Precision], program: &Program, batch: &Batch, mut check: impl FnMut(Precision, &[Vec<f32>])) {
    for &p in precisions {
        let f = run(program, batch, p, Mode::Functional);
        for mode in MODES {
            let out = if mode == Mode::Functional { f.clone() } else { run(program, batch, p, mode) };
            for (a, b) in out.iter().zip(&f) {
                let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()));
                assert!(same, "{p:?}: cycle mode differs from functional mode");
            }
        }
        check(p, &f);
    }
}

/// A value as precision `p` stores it in a register.
fn stored(p: Precision, x: f32) -> f32 {
    if p == Precision::F16 {
        f16_round(x)
    } else {
        x
    }
}

fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

// ---------------------------------------------------------------------------
// The error model.

#[derive(Clone, Copy, Debug)]
struct Tol {
    /// Absolute error of the cosine of two normalized vectors.
    cos: f64,
    /// Relative error of each term of a colour sum.
    rel: f64,
    /// `pow`'s own relative error: `pow0 + pow_slope·|b·log2 a|`.
    pow0: f64,
    pow_slope: f64,
    /// Values this small may come out as 0 (or this far off).
    abs: f64,
}

fn tol(p: Precision) -> Tol {
    match p {
        Precision::F32 => Tol { cos: 2e-6, rel: 2e-6, pow0: 1e-6, pow_slope: 2e-7, abs: 1e-30 },
        Precision::F16 => Tol { cos: 8e-3, rel: 4e-3, pow0: 2e-3, pow_slope: 2e-7, abs: 2e-6 },
        Precision::Fast => Tol { cos: 3e-3, rel: 2e-6, pow0: 4.4e-4 + 1e-6, pow_slope: 3.6e-5 + 2e-7, abs: 1e-30 },
    }
}

fn clamp01(x: f64) -> f64 {
    x.clamp(0.0, 1.0)
}

/// `pow(c, power)` over c in [c_lo, c_hi] ⊂ [0, 1], widened by pow's own error.
fn pow_interval(c_lo: f64, c_hi: f64, power: f64, t: &Tol) -> (f64, f64) {
    let f = |c: f64| if power == 0.0 { 1.0 } else { c.powf(power) };
    let e = |c: f64| {
        let y = if c > 0.0 && power != 0.0 { (power * c.log2()).abs() } else { 0.0 };
        t.pow0 + t.pow_slope * y
    };
    ((f(c_lo) * (1.0 - e(c_lo))).max(0.0), f(c_hi) * (1.0 + e(c_hi)))
}

// ---------------------------------------------------------------------------
// The library's lighting programs, verbatim.

const BLINN: &str = include_str!("../programs/lib_blinn_phong.sasm");
const PHONG: &str = include_str!("../programs/lib_phong.sasm");
const SPOT: &str = include_str!("../programs/lib_spot.sasm");
const MULTI: &str = include_str!("../programs/lib_multi_light.sasm");

#[derive(Clone, Copy, Debug, PartialEq)]
enum Model {
    Blinn,
    Phong,
    Spot,
}

impl Model {
    fn text(self) -> &'static str {
        match self {
            Model::Blinn => BLINN,
            Model::Phong => PHONG,
            Model::Spot => SPOT,
        }
    }
}

/// One fragment lit by one point (or spot) light, in the library's constant
/// layout (cb0[0..29]).
#[derive(Clone, Copy, Debug)]
struct Case {
    pos: [f32; 3],
    normal: [f32; 3],
    eye: [f32; 3],
    light: [f32; 3],
    power: f32,
    ka: [f32; 3],
    kd: [f32; 3],
    ks: [f32; 3],
    la: [f32; 3],
    ld: [f32; 3],
    ls: [f32; 3],
    cone: [f32; 3],
    inner: f32,
    outer: f32,
}

impl Default for Case {
    fn default() -> Case {
        Case {
            pos: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
            eye: [0.0, 0.0, 4.0],
            light: [0.0, 0.0, 4.0],
            power: 16.0,
            ka: [0.1, 0.2, 0.3],
            kd: [0.5, 0.6, 0.7],
            ks: [0.3, 0.3, 0.2],
            la: [0.2, 0.2, 0.2],
            ld: [0.8, 0.9, 1.0],
            ls: [0.6, 0.5, 0.4],
            cone: [0.0, 0.0, -1.0],
            inner: 0.95,
            outer: 0.8,
        }
    }
}

/// Copies of the fragment: one full group of 8 and a partial one.
const COPIES: usize = 11;

impl Case {
    fn constants(&self) -> Vec<f32> {
        let mut c = Vec::new();
        for v in [self.ka, self.kd, self.ks] {
            c.extend(v);
        }
        c.push(self.power);
        for v in [self.la, self.eye, self.light, self.ld, self.ls, self.cone] {
            c.extend(v);
        }
        c.extend([self.inner, self.outer]);
        c
    }

    fn batch(&self) -> Batch {
        let mut b = Batch::new(COPIES);
        for k in 0..3 {
            b.set_input(k, vec![self.pos[k]; COPIES]);
            b.set_input(3 + k, vec![self.normal[k]; COPIES]);
        }
        b.constants = self.constants();
        b
    }
}

fn d3(a: [f32; 3]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// The f64 model of the library program: per channel the colour interval in
/// precision `p`, and the centre (the exact value, NaN where f64 gives NaN).
fn expect(model: Model, c: &Case, p: Precision) -> ([(f64, f64); 3], DVec3) {
    let t = tol(p);
    let n = d3(c.normal).normalize();
    let l = (d3(c.light) - d3(c.pos)).normalize();
    let v = (d3(c.eye) - d3(c.pos)).normalize();
    let dl = n.dot(l);
    let (sd, ds) = match model {
        Model::Phong => (lighting::reflect(-l, n).dot(v), 3.0 * t.cos),
        // l = -v exactly: h = normalize(0) is NaN, which the ISA's clamp turns
        // into 0 (see light_exactly_opposite_the_eye).
        Model::Blinn | Model::Spot if l + v == DVec3::ZERO => (0.0, 0.0),
        Model::Blinn | Model::Spot => ((l + v).normalize().dot(n), t.cos * (1.0 + 2.0 / (l + v).length())),
    };
    let power = c.power as f64;
    let (cos_lo, cos_hi) = (clamp01(dl - t.cos), clamp01(dl + t.cos));
    let (spec_lo, spec_hi) = pow_interval(clamp01(sd - ds), clamp01(sd + ds), power, &t);
    let (e0, e1) = (c.outer as f64, c.inner as f64);
    let (spot_lo, spot_hi, spot) = if model == Model::Spot {
        let x = d3(c.cone).dot(-l);
        // Rounded cone edges shift t as much as a shift of x by the same amount.
        let dx = t.cos * d3(c.cone).length() + t.rel * (e0.abs() + e1.abs()) + 1e-6;
        let s = |x: f64| lighting::smoothstep(e0, e1, x);
        let (a, b) = if e0 == e1 {
            (if x - dx >= e0 { 1.0 } else { 0.0 }, if x + dx >= e0 { 1.0 } else { 0.0 })
        } else {
            (s(x - dx).min(s(x + dx)), s(x - dx).max(s(x + dx)))
        };
        (a, b, s(x))
    } else {
        (1.0, 1.0, 1.0)
    };
    let (amb, dif, spe) = (d3(c.ka) * d3(c.la), d3(c.kd) * d3(c.ld), d3(c.ks) * d3(c.ls));
    let (r, a) = (t.rel, t.abs);
    let interval = std::array::from_fn(|k| {
        let lo = amb[k] * (1.0 - r) + (dif[k] * cos_lo + spe[k] * spec_lo) * spot_lo * (1.0 - r) - a;
        let hi = amb[k] * (1.0 + r) + (dif[k] * cos_hi + spe[k] * spec_hi) * spot_hi * (1.0 + r) + a;
        (lo, hi)
    });
    let spec = if power == 0.0 { 1.0 } else { clamp01(sd).powf(power) };
    let centre = amb + (dif * clamp01(dl) + spe * spec) * spot;
    (interval, centre)
}

/// The same fragment through `shadercore_reference::lighting`.
fn reference(model: Model, c: &Case) -> DVec3 {
    let f = Fragment::from_f32(c.pos, c.normal, [0.0; 2], [0.0; 3]);
    let surface = Surface {
        ambient_color: d3(c.ka),
        diffuse_color: d3(c.kd),
        specular_color: d3(c.ks),
        specular_power: c.power as f64,
    };
    let env = Environment { ambient_light: d3(c.la), eye_position: d3(c.eye) };
    let kind = if model == Model::Spot { LightKind::Spot } else { LightKind::Point };
    let light = Light {
        kind,
        direction: DVec3::ZERO,
        position: d3(c.light),
        cone_direction: d3(c.cone),
        cos_inner_cone: c.inner as f64,
        cos_outer_cone: c.outer as f64,
        diffuse_light: d3(c.ld),
        specular_light: d3(c.ls),
    };
    let s = match model {
        Model::Blinn => lighting::blinn_phong_point(&f, &surface, &env, &light),
        Model::Phong => lighting::phong_point(&f, &surface, &env, &light),
        Model::Spot => lighting::spot(&f, &surface, &env, &light),
    };
    s.value().truncate()
}

/// Runs `case` through `model` in every precision and mode and checks every
/// colour channel against its interval (and alpha = 1).
fn lit(what: &str, model: Model, case: &Case) {
    lit_in(&PRECISIONS, what, model, case)
}

/// [`lit`] in the given precisions only.
fn lit_in(precisions: &[Precision], what: &str, model: Model, case: &Case) {
    let program = assemble(model.text());
    let centre = expect(model, case, Precision::F32).1;
    let r = reference(model, case);
    // (The reference is NaN where h = normalize(0); the ISA's clamp gives 0.)
    for k in (0..3).filter(|_| !r.is_nan()) {
        assert!(
            (centre[k] - r[k]).abs() <= 1e-9 * (1.0 + r[k].abs()),
            "{what}: the test's model {centre} disagrees with lighting.rs {r}"
        );
    }
    each_in(precisions, &program, &case.batch(), |p, out| {
        let (interval, centre) = expect(model, case, p);
        for (k, &(lo, hi)) in interval.iter().enumerate() {
            for &x in &out[k] {
                assert!(!x.is_nan(), "{what} ({model:?}, {p:?}): o{k} is NaN");
                let x = x as f64;
                assert!(
                    lo <= x && x <= hi,
                    "{what} ({model:?}, {p:?}): o{k} = {x:e}, not in [{lo:e}, {hi:e}] (reference {:e})",
                    centre[k]
                );
            }
        }
        assert!(out[3].iter().all(|&a| a == 1.0));
    });
}

/// A light at distance `d` from the origin in direction (sqrt(1 - c²), 0, c).
fn at_cos(c: f64, d: f64) -> [f32; 3] {
    let s = (1.0 - c * c).max(0.0).sqrt();
    [(s * d) as f32, 0.0, (c * d) as f32]
}

#[test]
fn specular_powers_from_0_to_1e6() {
    // Highlight centre (l = v = n), near it, off it, and h·n = 0.
    let geometries: [(&str, [f32; 3], [f32; 3]); 4] = [
        ("centre", [0.0, 0.0, 4.0], [0.0, 0.0, 4.0]),
        ("near", at_cos(0.999_9, 4.0), [0.0, 0.0, 4.0]),
        ("off", at_cos(0.6, 5.0), at_cos(0.8, 3.0)),
        ("h·n = 0", [4.0, 0.0, 0.0], [4.0, 0.0, 0.0]),
    ];
    for power in [0.0, 1.0, 1e3, 1e6] {
        for (name, light, eye) in geometries {
            let case = Case { light, eye, power, ..Case::default() };
            for model in [Model::Blinn, Model::Phong] {
                lit(&format!("power {power}, {name}"), model, &case);
            }
        }
    }
}

#[test]
fn power_0_at_cos_0_is_pow_0_0_which_is_1() {
    // h·n = 0 and n·l = 0 exactly: diffuse 0, specular pow(0, 0) = 1 in every
    // precision, so the colour is ka·La + ks·Ls exactly as f32 products.
    let case = Case { light: [4.0, 0.0, 0.0], eye: [4.0, 0.0, 0.0], power: 0.0, ..Case::default() };
    each(&assemble(BLINN), &case.batch(), |p, out| {
        for k in 0..3 {
            let s = |x: f32| stored(p, x);
            let want =
                stored(p, stored(p, s(case.ks[k]) * s(case.ls[k])) * 1.0 + stored(p, s(case.ka[k]) * s(case.la[k])));
            assert!(out[k].iter().all(|&x| same(x, want)), "{p:?}: o{k} = {:?}, want {want}", out[k][0]);
        }
    });
    // The light behind the surface with power 0: clamp(h·n) = 0, still pow(0, 0) = 1.
    let behind = Case { light: [0.0, 0.0, -4.0], eye: [4.0, 0.0, 0.0], power: 0.0, ..Case::default() };
    lit("power 0, light behind", Model::Blinn, &behind);
    lit("power 0, light behind", Model::Phong, &behind);
}

#[test]
fn grazing_light_and_view() {
    for c in [0.0, 1e-7, -1e-7, 1.0, -1.0, 0.5, -0.5] {
        // n·l = c (the eye straight above).
        let light = Case { light: at_cos(c, 4.0), ..Case::default() };
        // r·v = c for Phong (the light straight above, r = n), h·n for Blinn.
        let view = Case { eye: at_cos(c, 4.0), ..Case::default() };
        for model in [Model::Blinn, Model::Phong] {
            lit(&format!("n·l = {c:e}"), model, &light);
            lit(&format!("view at cos {c:e}"), model, &view);
        }
    }
    // n·l < 0 is clamped: with the light straight below, the diffuse term is
    // exactly 0 and (power 16) so is the specular: the ambient term alone.
    let below = Case { light: [0.0, 0.0, -4.0], eye: [0.0, 0.0, 4.0], ..Case::default() };
    each(&assemble(BLINN), &below.batch(), |p, out| {
        for k in 0..3 {
            let s = |x: f32| stored(p, x);
            let ambient = stored(p, s(below.ka[k]) * s(below.la[k]));
            assert!(
                out[k].iter().all(|&x| same(x, ambient)),
                "{p:?}: o{k} = {}, want the ambient {ambient}",
                out[k][0]
            );
        }
    });
}

#[test]
fn light_exactly_opposite_the_eye() {
    // l = -v: h = normalize(0) = NaN in the ISA, which its clamps turn into 0
    // (`clmp` of NaN is the lower bound), so the specular term is pow(0, p):
    // 0 for p > 0, 1 for p = 0. The f64 reference's clamp passes NaN through
    // (lighting::clamp), so this case is pinned here instead of compared.
    for power in [16.0f32, 0.0] {
        let case = Case { light: [4.0, 0.0, 0.0], eye: [-4.0, 0.0, 0.0], power, ..Case::default() };
        assert!(reference(Model::Blinn, &case).is_nan() == (power != 0.0));
        each(&assemble(BLINN), &case.batch(), |p, out| {
            for k in 0..3 {
                let s = |x: f32| stored(p, x);
                let ambient = stored(p, s(case.ka[k]) * s(case.la[k]));
                let spec = stored(p, s(case.ks[k]) * s(case.ls[k]));
                let want = if power == 0.0 { stored(p, spec + ambient) } else { ambient };
                assert!(
                    out[k].iter().all(|&x| same(x, want)),
                    "{p:?}, power {power}: o{k} = {}, want {want}",
                    out[k][0]
                );
            }
        });
    }
}

#[test]
fn normalizing_zero_and_denormal_vectors() {
    // normalize(v) = v · rsq(dp3(v, v)), as the library writes it.
    let text = "dp3 r0, v0, v0\nrsq r0, r0\nmul o0, v0, r0\nmul o1, v1, r0\nmul o2, v2, r0\n";
    let vectors: [[f32; 3]; 7] = [
        [0.0, 0.0, 0.0],
        [1e-40, 0.0, 0.0],   // f32 denormal; dp3 underflows to 0
        [1e-20, 0.0, 0.0],   // dp3 = 1e-40, an f32 denormal, kept
        [3e-3, 4e-3, 0.0],   // f16: dp3 = 2.5e-5, an f16 denormal
        [1e-3, 0.0, 0.0],    // f16: dp3 = 1e-6, 17 quanta of 2^-24
        [300.0, 400.0, 0.0], // f16: dp3 = 250000 overflows
        [0.6, 0.8, 0.0],
    ];
    let mut b = Batch::new(vectors.len());
    for k in 0..3 {
        b.set_input(k, vectors.iter().map(|v| v[k]).collect());
    }
    let program = assemble(text);
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    each(&program, &b, |p, out| {
        let o = |f: usize| [out[0][f], out[1][f], out[2][f]];
        let pin = |f: usize, want: [f32; 3]| {
            let got = o(f);
            assert!(
                (0..3).all(|k| same(got[k], want[k])),
                "{p:?}: normalize({:?}) = {got:?}, want {want:?}",
                vectors[f]
            );
        };
        // A zero vector: rsq(0) = +Inf, 0·Inf = NaN, in every precision.
        pin(0, [nan, nan, nan]);
        let close = |f: usize, bound: f64| {
            let v = d3(vectors[f]).normalize();
            let got = o(f);
            for k in 0..3 {
                let e = (got[k] as f64 - v[k]).abs();
                assert!(e <= bound, "{p:?}: normalize({:?})[{k}] = {}, want {} ± {bound:e}", vectors[f], got[k], v[k]);
            }
        };
        match p {
            Precision::F32 | Precision::Fast => {
                // dp3 of a denormal vector underflows to 0: (Inf, NaN, NaN).
                pin(1, [inf, nan, nan]);
                // A denormal dp3 has ~17 significant bits: error 2^-17 relative.
                let rsq = if p == Precision::Fast { 6.6e-4 } else { 0.0 };
                close(2, 1e-5 + rsq);
                for f in 3..7 {
                    close(f, 1e-6 + rsq);
                }
            }
            Precision::F16 => {
                // 1e-40 and 1e-20 are 0 in f16: zero vectors.
                pin(1, [nan, nan, nan]);
                pin(2, [nan, nan, nan]);
                // dp3 in the f16 denormals: 2.5e-5 is 419 quanta (0.1% error),
                // 1e-6 is 17 (up to 3%, halved by the square root).
                close(3, 4e-3);
                close(4, 1.6e-2);
                // dp3 overflows to Inf, rsq(Inf) = 0: the "normalized" vector is 0.
                pin(5, [0.0, 0.0, 0.0]);
                close(6, 2e-3);
            }
        }
    });
}

#[test]
fn a_zero_normal_in_the_library_gives_the_ambient_term() {
    // The library does not guard against a zero normal explicitly, but it
    // emits no NaN: n = NaN makes both dot products NaN, and `clmp` maps NaN
    // to its lower bound 0, so diffuse = 0 and specular = pow(0, p) (0, or 1
    // for power 0). The f64 reference gives NaN here (normalize of zero).
    for model in [Model::Blinn, Model::Phong, Model::Spot] {
        for power in [16.0f32, 0.0] {
            let case = Case { normal: [0.0; 3], power, ..Case::default() };
            each(&assemble(model.text()), &case.batch(), |p, out| {
                for k in 0..3 {
                    let s = |x: f32| stored(p, x);
                    let ambient = stored(p, s(case.ka[k]) * s(case.la[k]));
                    let x = out[k][0];
                    assert!(!x.is_nan(), "{model:?}, {p:?}: a zero normal gives NaN");
                    if power != 0.0 {
                        assert!(same(x, ambient), "{model:?}, {p:?}: o{k} = {x}, want the ambient {ambient}");
                    } else {
                        // Power 0: the specular term pow(0, 0) = 1 is added (times the spot factor).
                        let spec = (case.ks[k] * case.ls[k]) as f64;
                        assert!(
                            (x as f64 - ambient as f64 - spec).abs() <= 4e-3 * (1.0 + spec),
                            "{model:?}, {p:?}: {x}"
                        );
                    }
                }
            });
        }
    }
    // A zero toLight (the light at the fragment) likewise: the ambient term.
    let case = Case { light: [0.0; 3], ..Case::default() };
    each(&assemble(BLINN), &case.batch(), |p, out| {
        for k in 0..3 {
            let s = |x: f32| stored(p, x);
            assert!(same(out[k][0], stored(p, s(case.ka[k]) * s(case.la[k]))), "{p:?}: o{k} = {}", out[k][0]);
        }
    });
}

#[test]
fn rsq_and_rcp_special_values() {
    let inputs = [0.0, -0.0, f32::from_bits(1), 1e-40, f32::MIN_POSITIVE, 5.960_464_5e-8, f32::INFINITY, 4.0, 3.0];
    let program = assemble("rsq o0, v0\nrcp o1, v0\nrcp o2, -v0\n");
    let mut b = Batch::new(inputs.len());
    b.set_input(0, inputs.to_vec());
    let inf = f32::INFINITY;
    each(&program, &b, |p, out| {
        for (f, &x) in inputs.iter().enumerate() {
            let x = stored(p, x);
            let (rsq, rcp, rcp_neg) = (out[0][f], out[1][f], out[2][f]);
            // The special values, the same in every precision.
            if x == 0.0 {
                let s = if x.is_sign_negative() { -inf } else { inf };
                assert!(same(rsq, s) && same(rcp, s) && same(rcp_neg, -s), "{p:?}: at {x:e}: {rsq} {rcp} {rcp_neg}");
                continue;
            }
            if x == inf {
                assert!(same(rsq, 0.0) && same(rcp, 0.0) && same(rcp_neg, -0.0), "{p:?}: at Inf");
                continue;
            }
            let (want_rsq, want_rcp) = (1.0 / (x as f64).sqrt(), 1.0 / x as f64);
            let (e_rsq, e_rcp) = match p {
                Precision::F32 => (1.2e-7, 6e-8),
                Precision::Fast => (6.6e-4, 6.7e-6),
                Precision::F16 => (4.9e-4 + 1.2e-7, 4.9e-4 + 6e-8),
            };
            if want_rcp > f32::MAX as f64 {
                // 1/2^-149 overflows: +Inf (f32 and fast alike; in f16 the input was already 0).
                assert!(same(rcp, inf), "{p:?}: rcp({x:e}) = {rcp}");
            } else if p == Precision::F16 && want_rcp > 65_504.0 {
                // rcp(2^-24) = 2^24 overflows f16.
                assert!(same(rcp, inf), "f16: rcp({x:e}) = {rcp}");
            } else {
                assert!((rcp as f64 - want_rcp).abs() <= e_rcp * want_rcp, "{p:?}: rcp({x:e}) = {rcp:e}");
                assert!(same(rcp_neg, -rcp));
            }
            // rsq of a denormal is finite: rsq(2^-149) ≈ 2.7e22 (in f16 the input is 0 and it is Inf).
            assert!(
                (rsq as f64 - want_rsq).abs() <= e_rsq * want_rsq,
                "{p:?}: rsq({x:e}) = {rsq:e}, want {want_rsq:e}"
            );
        }
        if p == Precision::F16 {
            // f32 denormals and 1e-40 are 0 in f16: rsq = +Inf; 2^-24 (an f16 denormal) gives 4096.
            assert!(same(out[0][2], inf) && same(out[0][3], inf) && same(out[0][4], inf));
            assert!(same(out[0][5], 4096.0));
        }
    });
}

#[test]
fn pow_edges() {
    let cases: [(f32, f32, f32); 8] = [
        (0.0, 0.0, 1.0),
        (0.0, 1.0, 0.0),
        (0.0, 1e6, 0.0),
        (1.0, 1e6, 1.0),
        (0.5, 1e6, 0.0),
        (0.3, 0.0, 1.0),
        (0.0, -1.0, f32::INFINITY),
        (0.999_9, 1e3, 0.904_83),
    ];
    let program = assemble("pow o0, v0, v1\n");
    let mut b = Batch::new(cases.len());
    b.set_input(0, cases.iter().map(|c| c.0).collect());
    b.set_input(1, cases.iter().map(|c| c.1).collect());
    each(&program, &b, |p, out| {
        for (f, &(a, e, want)) in cases.iter().enumerate() {
            let got = out[0][f];
            if f == 7 {
                // 0.9999^1000: in f16 0.9999 is 1 - 2^-11·0.2 → 1.0, so the result is 1.
                let want = if p == Precision::F16 { 1.0 } else { (a as f64).powf(e as f64) };
                let t = tol(p);
                let y = (e as f64 * (a as f64).log2()).abs();
                let bound = t.pow0 + t.pow_slope * y + if p == Precision::F32 { 1e-6 * y } else { 0.0 };
                assert!((got as f64 - want).abs() <= bound * want, "{p:?}: pow({a}, {e}) = {got}, want {want}");
            } else if p == Precision::F16 && e == 1e6 {
                // 1e6 is +Inf in f16: pow(0, Inf) = 0, pow(1, Inf) = 1, pow(0.5, Inf) = 0.
                assert!(same(got, want), "f16: pow({a}, Inf) = {got}");
            } else {
                assert!(same(got, want), "{p:?}: pow({a}, {e}) = {got}, want {want}");
            }
        }
    });
}

#[test]
fn spot_hard_edge_and_swapped_cones() {
    // Directions around the cone axis (0, 0, -1) from a light above: x = cos
    // of the angle between the axis and the direction to the fragment.
    let dirs = [1.0, 0.97, 0.9, 0.85, 0.75, 0.3, -0.5];
    for (inner, outer) in [(0.9, 0.9), (0.8, 0.9), (0.95, 0.8), (1.0, 1.0)] {
        for &x in &dirs {
            // The light straight above the fragment, the cone tilted so that
            // dot(cone, -toLight) = x.
            let s = (1.0f64 - x * x).max(0.0).sqrt();
            let cone = [s as f32, 0.0, -x as f32];
            let case = Case { cone, inner, outer, ..Case::default() };
            lit(&format!("spot inner {inner}, outer {outer}, x {x}"), Model::Spot, &case);
        }
    }
    // At the hard edge exactly (x = e0 = 1, f32 products exact): lit, as x >= e0.
    let edge = Case { inner: 1.0, outer: 1.0, ..Case::default() };
    let out = run(&assemble(SPOT), &edge.batch(), Precision::F32, Mode::Functional);
    let r = reference(Model::Spot, &edge);
    for k in 0..3 {
        assert!((out[k][0] as f64 - r[k]).abs() < 1e-6, "hard edge at x = e0: {} vs {}", out[k][0], r[k]);
    }
    // Swapped cones (inner < outer) invert the spot: dark inside, lit outside.
    // The library and the reference compute the same formula; GLSL leaves
    // smoothstep with e0 >= e1 undefined.
    assert_eq!(lighting::smoothstep(0.9, 0.8, 0.95), 0.0);
    assert_eq!(lighting::smoothstep(0.9, 0.8, 0.7), 1.0);
}

#[test]
fn hdr_and_tiny_intensities() {
    // Far above 1: the program does not clamp (only writing a PNG does).
    let hdr = Case { ld: [1e3, 2e3, 500.0], ls: [1e3; 3], kd: [10.0, 5.0, 1.0], la: [50.0; 3], ..Case::default() };
    let tiny = Case { ld: [1e-30; 3], ls: [1e-20; 3], la: [1e-10; 3], ..Case::default() };
    for model in [Model::Blinn, Model::Phong, Model::Spot] {
        lit("HDR", model, &hdr);
        lit("tiny", model, &tiny);
        let out = run(&assemble(model.text()), &hdr.batch(), Precision::F32, Mode::Functional);
        assert!(out[0][0] > 1.0, "HDR colours are not clamped by the program");
        let png = out[0][0].clamp(0.0, 1.0);
        assert_eq!(png, 1.0);
    }
    // f16 underflow in a sum: kd·Ld = 1e-3·1e-5 = 1e-8 is below half the
    // smallest f16 denormal: the diffuse term vanishes (f32: 1e-8).
    let under = Case { kd: [1e-3; 3], ld: [1e-5; 3], ka: [0.0; 3], ks: [0.0; 3], ..Case::default() };
    for p in PRECISIONS {
        let out = run(&assemble(BLINN), &under.batch(), p, Mode::Functional);
        if p == Precision::F16 {
            assert_eq!(out[0][0], 0.0);
        } else {
            assert!((out[0][0] as f64 - 1e-8).abs() < 1e-13, "{p:?}: {}", out[0][0]);
        }
    }
}

#[test]
fn f16_overflow_in_lighting_sums() {
    // A light of 1e5 is beyond 65504: f16 stores it as +Inf. Lit fragments
    // come out +Inf; where cos = 0 the term is Inf·0 = NaN (the library does
    // not guard against it). f32 and fast are finite.
    let strong = Case { ld: [1e5; 3], ls: [0.0; 3], ..Case::default() };
    let unlit = Case { light: [0.0, 0.0, -4.0], ..strong };
    for p in PRECISIONS {
        let lit_out = run(&assemble(BLINN), &strong.batch(), p, Mode::Functional);
        let unlit_out = run(&assemble(BLINN), &unlit.batch(), p, Mode::Functional);
        for k in 0..3 {
            if p == Precision::F16 {
                assert_eq!(lit_out[k][0], f32::INFINITY, "f16: a light of 1e5 overflows");
                assert!(unlit_out[k][0].is_nan(), "f16: Inf·0 where the light does not reach");
            } else {
                assert!(lit_out[k][0].is_finite() && unlit_out[k][0].is_finite());
            }
        }
    }
    for model in [Model::Blinn, Model::Phong] {
        let case = Case { ld: [1e5; 3], ..Case::default() };
        lit_in(&[Precision::F32, Precision::Fast], "a light of 1e5", model, &case);
    }
    // A light more than 256 units away: |lightPosition - worldPos|² overflows
    // f16, rsq(Inf) = 0 and toLight = 0, so in f16 the light's diffuse term
    // vanishes (and h = toEye); f32 and fast are within their bounds.
    let far = Case { light: [0.0, 0.0, 300.0], ..Case::default() };
    lit_in(&[Precision::F32, Precision::Fast], "a light 300 away", Model::Blinn, &far);
    let out = run(&assemble(BLINN), &far.batch(), Precision::F16, Mode::Functional);
    for k in 0..3 {
        let s = |x: f32| stored(Precision::F16, x);
        // ambient + ks·Ls·pow(n·v = 1, 16), no diffuse.
        let want = stored(Precision::F16, s(far.ks[k]) * s(far.ls[k])) as f64 + (s(far.ka[k]) * s(far.la[k])) as f64;
        assert!((out[k][0] as f64 - want).abs() <= 2e-3, "f16, a light 300 away: o{k} = {}, want {want}", out[k][0]);
    }
    // Three lights of 30000 each (every one finite in f16): the sum overflows
    // f16 to +Inf, with no NaN.
    let program = assemble(MULTI);
    let mut b = Batch::new(COPIES);
    for k in 0..3 {
        b.set_input(k, vec![0.0; COPIES]);
        b.set_input(3 + k, vec![[0.0, 0.0, 1.0][k]; COPIES]);
    }
    let mut c = vec![0.0f32; 43];
    c[3..6].copy_from_slice(&[1.0; 3]); // diffuseColor
    c[9] = 16.0;
    c[13..16].copy_from_slice(&[0.0, 0.0, 4.0]); // eyePosition
    c[16..19].copy_from_slice(&[0.0, 0.0, -1.0]); // lightDirection: light 0 from straight above
    c[19..22].copy_from_slice(&[3e4; 3]);
    c[25..28].copy_from_slice(&[0.0, 0.0, 4.0]);
    c[28..31].copy_from_slice(&[3e4; 3]);
    c[34..37].copy_from_slice(&[0.0, 0.0, 8.0]);
    c[37..40].copy_from_slice(&[3e4; 3]);
    b.constants = c;
    each(&program, &b, |p, out| {
        for k in 0..3 {
            let x = out[k][0];
            if p == Precision::F16 {
                assert_eq!(x, f32::INFINITY, "f16: 3 × 30000 overflows");
            } else {
                assert!((x as f64 - 9e4).abs() <= 9e4 * 7e-3, "{p:?}: o{k} = {x}");
            }
        }
    });
}

// ---------------------------------------------------------------------------
// Textures.

fn gradient(w: u32, h: u32) -> Texture {
    let texels = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            [x as f32 / w as f32, y as f32 / h as f32, (x + w * y) as f32 / (w * h) as f32, 1.0]
        })
        .collect();
    Texture::new(w, h, texels).unwrap()
}

/// The unit in the last place of `x` in precision `p` (f16 keeps 11 bits).
fn ulp(p: Precision, x: f32) -> f64 {
    let x = x.abs() as f64;
    if x == 0.0 {
        return 0.0;
    }
    let bits = if p == Precision::F16 { 10 } else { 23 };
    2f64.powi(x.log2().floor() as i32 - bits)
}

#[test]
fn texture_coordinates_far_from_the_origin() {
    // Intended coordinates (f64) and what an f32 batch can hold of them.
    let intended = [1e7 + 0.3, -1e7 - 0.3, 1e7, 1000.3, -1000.3, 0.3, 65_504.2, 7e4, 2.5e6 + 0.7];
    let v = 0.3;
    let w = 4;
    let tex = gradient(w, w);
    let mut b = Batch::new(intended.len());
    b.set_input(0, intended.iter().map(|&u| u as f32).collect());
    b.set_input(1, vec![v as f32; intended.len()]);
    b.textures[0] = Some(tex.clone());
    let samplers = [Sampler::new(Filter::Nearest, Wrap::Repeat), Sampler::new(Filter::Bilinear, Wrap::Repeat)];
    b.samplers[0] = Some(samplers[0]);
    b.samplers[1] = Some(samplers[1]);
    let program = assemble(
        "sample r0, v0, t0, s0\nmov o0, r0\nmov o1, r1\nmov o2, r2\nsample r4, v0, t0, s1\nmov o3, r4\nmov o4, r5\nmov o5, r6\n",
    );
    let rt = reftex::Texture::from_texture(&tex, false);
    each(&program, &b, |p, out| {
        for (f, &u) in intended.iter().enumerate() {
            let us = stored(p, u as f32);
            // The precision loss: the stored coordinate is within half an ulp of the
            // intended one (f32: 0.5 at 1e7, the fraction is gone; f16: 0.25 at 1000),
            // or +-Inf past the f16 range.
            if us.is_finite() {
                let loss = (us as f64 - u).abs();
                let bound = ulp(Precision::F32, u as f32) / 2.0 + ulp(p, us) / 2.0;
                assert!(loss <= bound, "{p:?}: u = {u} is stored as {us}: off by {loss}, more than {bound}");
            } else {
                assert!(p == Precision::F16 && u.abs() >= 65_520.0, "{p:?}: u = {u} is not finite");
            }
            // Inside the texture unit the texel position u·w is rounded to f32
            // again: up to ulp(u·w) texels. Past 2^22/w that is a texel or more,
            // and any texel of the row can come back; the result stays within the
            // texels' range and is never NaN.
            let dp = if us.is_finite() { 2.0 * ulp(Precision::F32, us * w as f32) } else { 0.0 };
            for (s, sampler) in samplers.iter().enumerate() {
                let rs = reftex::Sampler::from(sampler);
                let mut lo = [f64::INFINITY; 4];
                let mut hi = [f64::NEG_INFINITY; 4];
                let mut at = |uu: f64| {
                    let r = reftex::sample(&rt, &rs, [uu, v, 0.0], 0.0).rgba;
                    for c in 0..4 {
                        lo[c] = lo[c].min(r[c]);
                        hi[c] = hi[c].max(r[c]);
                    }
                };
                let pos = us as f64 * w as f64;
                if !us.is_finite() {
                    at(us as f64);
                } else if dp >= w as f64 {
                    for x in 0..w {
                        at((x as f64 + 0.5) / w as f64 + (pos / w as f64).floor());
                    }
                } else {
                    at(us as f64);
                    for d in [-dp, dp] {
                        at((pos + d) / w as f64);
                    }
                    let mut k = (pos - dp - 0.5).floor();
                    while k + 0.5 <= pos + dp {
                        if k + 0.5 >= pos - dp {
                            at((k + 0.5) / w as f64);
                        }
                        k += 1.0;
                    }
                }
                let rel = if p == Precision::F16 { 4.9e-4 } else { 1e-6 };
                for c in 0..3 {
                    let x = out[3 * s + c][f];
                    assert!(!x.is_nan(), "{p:?}: sample at u = {u} is NaN");
                    let x = x as f64;
                    assert!(
                        x >= lo[c] * (1.0 - rel) - 1e-7 && x <= hi[c] * (1.0 + rel) + 1e-7,
                        "{p:?}, sampler {s}: u = {u} (stored {us}): channel {c} = {x}, not in [{}, {}]",
                        lo[c],
                        hi[c]
                    );
                }
            }
        }
    });
}

#[test]
fn lod_at_both_extremes() {
    let w = 8;
    let tex = gradient(w, w);
    let trilinear = Sampler { mip: MipMode::Linear, ..Sampler::new(Filter::Bilinear, Wrap::Repeat) };
    let rt = reftex::Texture::from_texture(&tex, true);
    let rs = reftex::Sampler::from(&trilinear);
    // Explicit LODs: far below 0 (magnified, base level), far above the last
    // level (the 1×1 average), infinite, and the sampler's clamps (±1000).
    let lods = [-1e30, -1000.5, f32::NEG_INFINITY, 0.0, 1.5, 1000.5, 1e30, f32::INFINITY, 3.0, 2.9];
    let mut b = Batch::new(lods.len());
    b.set_input(0, vec![0.3; lods.len()]);
    b.set_input(1, vec![0.6; lods.len()]);
    b.set_input(2, lods.to_vec());
    b.textures[0] = Some(tex.clone());
    b.samplers[0] = Some(trilinear);
    let program = assemble("sample_l r0, v0, v2, t0, s0\nmov o0, r0\nmov o1, r1\nmov o2, r2\n");
    each(&program, &b, |p, out| {
        for (f, &lod) in lods.iter().enumerate() {
            let (u, v) = (stored(p, 0.3) as f64, stored(p, 0.6) as f64);
            let want = reftex::sample(&rt, &rs, [u, v, 0.0], stored(p, lod) as f64).rgba;
            let rel = if p == Precision::F16 { 1e-3 } else { 1e-5 };
            for c in 0..3 {
                let x = out[c][f] as f64;
                assert!(
                    (x - want[c]).abs() <= rel * (1.0 + want[c].abs()),
                    "{p:?}: LOD {lod}: channel {c} = {x}, want {}",
                    want[c]
                );
            }
        }
        // The extremes read the base level and the 1×1 average (0.4375, 0.4375, 0.49...).
        let avg = reftex::sample(&rt, &rs, [0.3, 0.6, 0.0], 1000.0).rgba;
        assert!((out[0][6] as f64 - avg[0]).abs() < 1e-3 && (out[0][7] as f64 - avg[0]).abs() < 1e-3);
    });
    // Implicit LODs from a quad: zero derivatives (λ = -Inf, magnified) and
    // huge ones (uv 1000 apart: λ = log2(8000) ≈ 13, clamped to the last level).
    let program = assemble("sample r0, v0, t0, s0\nmov o0, r0\nmov o1, r1\nmov o2, r2\n");
    for (step, lambda) in [(0.0f32, f64::NEG_INFINITY), (1000.0, 8000.0f64.log2())] {
        let uv = [(0.3, 0.6), (0.3 + step, 0.6), (0.3, 0.6 + step), (0.3 + step, 0.6 + step)];
        let mut b = Batch::new(4);
        b.image_size = Some((2, 2));
        b.set_input(0, uv.iter().map(|c| c.0).collect());
        b.set_input(1, uv.iter().map(|c| c.1).collect());
        b.textures[0] = Some(tex.clone());
        b.samplers[0] = Some(trilinear);
        let lam = lighting::quad_lambda(uv.map(|(u, v)| DVec2::new(u as f64, v as f64)), w, w);
        assert!(lam == lambda || (lam - lambda).abs() < 1e-6, "λ = {lam}");
        each(&program, &b, |p, out| {
            for (f, &(u, v)) in uv.iter().enumerate() {
                let (us, vs) = (stored(p, u) as f64, stored(p, v) as f64);
                let want = reftex::sample(&rt, &rs, [us, vs, 0.0], lambda).rgba;
                for c in 0..3 {
                    let x = out[c][f] as f64;
                    assert!(!x.is_nan());
                    assert!(
                        (x - want[c]).abs() <= 1e-3,
                        "{p:?}: step {step}, lane {f}: channel {c} = {x}, want {}",
                        want[c]
                    );
                }
            }
        });
    }
}
