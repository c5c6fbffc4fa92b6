//! The lecture's lighting models in f64 (glam `DVec3`), one function per
//! program of the library (`programs/lib_*.sasm`), written straight from the
//! lecture's formulas and not through the ISA:
//!
//! ```text
//! ambient  = ambientColor * ambientLight
//! diffuse  = diffuseColor * diffuseLight * clamp(dot(normal, toLight), 0, 1)
//! Phong    = specularColor * specularLight * pow(clamp(dot(reflect(-toLight, normal), toEye), 0, 1), specularPower)
//! Blinn    = specularColor * specularLight * pow(clamp(dot(h, normal), 0, 1), specularPower),
//!            h = normalize(toLight + toEye)
//! toEye    = normalize(eyePosition - worldPos)
//! toLight  = -lightDirection (directional), normalize(lightPosition - worldPos) (point, spot)
//! spot     = smoothstep(cosOuterCone, cosInnerCone, dot(coneDirection, -toLight)),
//!            multiplying the diffuse and specular terms
//! ```
//!
//! and several lights summed. Each function shades one fragment from its
//! varyings (the rasterizer's f32 values, converted exactly to f64), the
//! material's constants and the scene's lights, all given as plain f64
//! structs, so the module knows nothing of scene files.
//!
//! Textures are read through the f64 texture unit of [`crate::texture`]
//! (mip chains of [`crate::mip`] rebuilt from the base level, tent-filter
//! bilinear, linear-mip blending), at the LOD [`quad_lambda`] computes from
//! the fragment's 2×2 quad the way the core does: coarse derivatives, one per
//! quad, `d/dx = uv[1] - uv[0]` (top-right minus top-left) and
//! `d/dy = uv[2] - uv[0]` (bottom-left minus top-left).
//!
//! Every model returns a [`Shaded`]: an interval `[lo, hi]` per channel that
//! is a single point except where the result is discontinuous and the f32
//! core may legitimately decide the other way: a shadow-map tap whose depth
//! is within [`SHADOW_DOUBT`] of the reference depth (it may pass or fail),
//! and a reflection vector within [`CUBE_TIE`] of a cube-map face edge (either
//! face may be read). Trilinear filtering, clamps, `pow` and `smoothstep` are
//! continuous, so they need no such allowance.

use crate::filter::{Filter, TexRef, Wrap};
use crate::mip;
use crate::texture::{self, Compare, CompareF64};
use glam::{DMat4, DVec2, DVec3, DVec4};

/// A shadow-map tap is in doubt when the reference depth is within this of the stored depth.
pub const SHADOW_DOUBT: f64 = 1e-5;
/// A cube-map face is a candidate when its axis' |component| is within this
/// fraction of the largest.
pub const CUBE_TIE: f64 = 1e-5;

/// One fragment's varyings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
    pub world_pos: DVec3,
    /// As interpolated: not necessarily of unit length.
    pub normal: DVec3,
    pub uv: DVec2,
    pub tangent: DVec3,
}

fn v3(a: [f32; 3]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

impl Fragment {
    /// From the rasterizer's f32 varyings (converted exactly).
    pub fn from_f32(world_pos: [f32; 3], normal: [f32; 3], uv: [f32; 2], tangent: [f32; 3]) -> Fragment {
        Fragment {
            world_pos: v3(world_pos),
            normal: v3(normal),
            uv: DVec2::new(uv[0] as f64, uv[1] as f64),
            tangent: v3(tangent),
        }
    }
}

/// The surface properties of the lecture's summary (the material).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Surface {
    pub ambient_color: DVec3,
    pub diffuse_color: DVec3,
    pub specular_color: DVec3,
    pub specular_power: f64,
}

/// The scene properties: ambientLight and eyePosition.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Environment {
    pub ambient_light: DVec3,
    pub eye_position: DVec3,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightKind {
    Directional,
    Point,
    Spot,
}

/// A light source's properties.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    /// Directional: the direction the light travels (`lightDirection`).
    pub direction: DVec3,
    /// Point and spot: `lightPosition`.
    pub position: DVec3,
    /// Spot: the cone's axis (`coneDirection`).
    pub cone_direction: DVec3,
    pub cos_inner_cone: f64,
    pub cos_outer_cone: f64,
    pub diffuse_light: DVec3,
    pub specular_light: DVec3,
}

/// Which specular model a light's contribution uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Specular {
    None,
    Phong,
    BlinnPhong,
}

/// What one light contributes at a fragment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightTerms {
    pub to_light: DVec3,
    /// `clamp(dot(n, toLight), 0, 1)`.
    pub cos: f64,
    /// The specular factor `pow(clamp(..., 0, 1), specularPower)` (0 without a specular model).
    pub spec: f64,
    /// The spot factor (1 for directional and point lights).
    pub spot: f64,
    /// `spot * (diffuseColor*diffuseLight*cos + specularColor*specularLight*spec)`.
    pub color: DVec3,
}

/// What a model found on the way, for tests that check a scene exercises it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Detail {
    /// One entry per light the model uses, in order.
    pub lights: Vec<LightTerms>,
    /// The LOD λ of the quad (textured models), before the sampler's bias and clamps.
    pub lambda: Option<f64>,
    /// The lit fraction's interval (shadow mapping).
    pub lit: Option<(f64, f64)>,
    /// The checker square's parity (procedural): 0 or 1.
    pub parity: Option<f64>,
    /// The cube faces that may be read (environment mapping), +x, -x, +y, -y, +z, -z = 0..5.
    pub cube_faces: Vec<usize>,
    /// The lecture's branch: whether `x > 0`.
    pub branch_taken: Option<bool>,
    /// Normal mapping: the angle in radians between the mapped normal and the interpolated one.
    pub normal_tilt: Option<f64>,
}

/// A model's result: per channel, any value in `[lo, hi]` (usually lo == hi).
#[derive(Clone, Debug, PartialEq)]
pub struct Shaded {
    pub lo: DVec4,
    pub hi: DVec4,
    pub detail: Detail,
}

impl Shaded {
    fn exact(rgb: DVec3, detail: Detail) -> Shaded {
        let c = rgb.extend(1.0);
        Shaded { lo: c, hi: c, detail }
    }

    fn hull(values: &[DVec3], detail: Detail) -> Shaded {
        let mut lo = values[0];
        let mut hi = values[0];
        for v in &values[1..] {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        Shaded { lo: lo.extend(1.0), hi: hi.extend(1.0), detail }
    }

    /// The value when the result is not in doubt (lo == hi), else the midpoint.
    pub fn value(&self) -> DVec4 {
        (self.lo + self.hi) * 0.5
    }
}

/// `clamp(x, a, b)` as the lecture defines it.
pub fn clamp(x: f64, a: f64, b: f64) -> f64 {
    if x < a {
        a
    } else if x > b {
        b
    } else {
        x
    }
}

/// `smoothstep(e0, e1, x)`: 0 below e0, 1 above e1, the cubic Hermite
/// `t*t*(3 - 2t)` with `t = clamp((x - e0)/(e1 - e0), 0, 1)` between. For a
/// hard edge (e1 == e0) it is the step `x >= e0`.
pub fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = if e1 == e0 {
        if x >= e0 {
            1.0
        } else {
            0.0
        }
    } else {
        clamp((x - e0) / (e1 - e0), 0.0, 1.0)
    };
    t * t * (3.0 - 2.0 * t)
}

/// GLSL's `reflect(i, n) = i - 2*dot(n, i)*n` (n of unit length).
pub fn reflect(i: DVec3, n: DVec3) -> DVec3 {
    i - 2.0 * n.dot(i) * n
}

/// `toLight` of a light at a surface point.
pub fn to_light(light: &Light, world_pos: DVec3) -> DVec3 {
    match light.kind {
        LightKind::Directional => -light.direction,
        LightKind::Point | LightKind::Spot => (light.position - world_pos).normalize(),
    }
}

/// The spot factor (1 for lights that are not spots).
pub fn spot_factor(light: &Light, to_light: DVec3) -> f64 {
    match light.kind {
        LightKind::Spot => smoothstep(light.cos_outer_cone, light.cos_inner_cone, light.cone_direction.dot(-to_light)),
        _ => 1.0,
    }
}

/// `ambientColor * ambientLight`.
pub fn ambient_term(surface: &Surface, env: &Environment) -> DVec3 {
    surface.ambient_color * env.ambient_light
}

/// The lambertian `clamp(dot(n, toLight), 0, 1)`.
pub fn lambert(n: DVec3, to_light: DVec3) -> f64 {
    clamp(n.dot(to_light), 0.0, 1.0)
}

/// Phong's `pow(clamp(dot(reflect(-toLight, n), toEye), 0, 1), power)`.
pub fn phong(n: DVec3, to_light: DVec3, to_eye: DVec3, power: f64) -> f64 {
    clamp(reflect(-to_light, n).dot(to_eye), 0.0, 1.0).powf(power)
}

/// Blinn-Phong's `pow(clamp(dot(h, n), 0, 1), power)`, `h = normalize(toLight + toEye)`.
pub fn blinn_phong(n: DVec3, to_light: DVec3, to_eye: DVec3, power: f64) -> f64 {
    let h = (to_light + to_eye).normalize();
    clamp(h.dot(n), 0.0, 1.0).powf(power)
}

/// One light's diffuse + specular contribution at a point with unit normal `n`.
pub fn light_terms(
    surface: &Surface,
    light: &Light,
    n: DVec3,
    world_pos: DVec3,
    to_eye: DVec3,
    model: Specular,
) -> LightTerms {
    let l = to_light(light, world_pos);
    let cos = lambert(n, l);
    let spec = match model {
        Specular::None => 0.0,
        Specular::Phong => phong(n, l, to_eye, surface.specular_power),
        Specular::BlinnPhong => blinn_phong(n, l, to_eye, surface.specular_power),
    };
    let spot = spot_factor(light, l);
    let color = spot
        * (surface.diffuse_color * light.diffuse_light * cos + surface.specular_color * light.specular_light * spec);
    LightTerms { to_light: l, cos, spec, spot, color }
}

fn to_eye(env: &Environment, world_pos: DVec3) -> DVec3 {
    (env.eye_position - world_pos).normalize()
}

/// The sum of the ambient term and the lights' contributions.
fn lit(f: &Fragment, surface: &Surface, env: &Environment, lights: &[Light], model: Specular) -> Shaded {
    let n = f.normal.normalize();
    let v = to_eye(env, f.world_pos);
    let mut color = ambient_term(surface, env);
    let mut detail = Detail::default();
    for light in lights {
        let t = light_terms(surface, light, n, f.world_pos, v, model);
        color += t.color;
        detail.lights.push(t);
    }
    Shaded::exact(color, detail)
}

/// `lib_ambient.sasm`: `ambientColor * ambientLight`.
pub fn ambient(surface: &Surface, env: &Environment) -> Shaded {
    Shaded::exact(ambient_term(surface, env), Detail::default())
}

/// `lib_lambert.sasm`: ambient + Lambert diffuse, one directional light.
pub fn lambert_directional(f: &Fragment, surface: &Surface, env: &Environment, light: &Light) -> Shaded {
    assert_eq!(light.kind, LightKind::Directional, "lib_lambert uses a directional light");
    lit(f, surface, env, std::slice::from_ref(light), Specular::None)
}

/// `lib_phong.sasm`: ambient + diffuse + Phong specular, one point light.
pub fn phong_point(f: &Fragment, surface: &Surface, env: &Environment, light: &Light) -> Shaded {
    assert_eq!(light.kind, LightKind::Point, "lib_phong uses a point light");
    lit(f, surface, env, std::slice::from_ref(light), Specular::Phong)
}

/// `lib_blinn_phong.sasm`: ambient + diffuse + Blinn-Phong specular, one point light.
pub fn blinn_phong_point(f: &Fragment, surface: &Surface, env: &Environment, light: &Light) -> Shaded {
    assert_eq!(light.kind, LightKind::Point, "lib_blinn_phong uses a point light");
    lit(f, surface, env, std::slice::from_ref(light), Specular::BlinnPhong)
}

/// `lib_spot.sasm`: ambient + (diffuse + Blinn-Phong specular) × spotFactor, one spot light.
pub fn spot(f: &Fragment, surface: &Surface, env: &Environment, light: &Light) -> Shaded {
    assert_eq!(light.kind, LightKind::Spot, "lib_spot uses a spot light");
    lit(f, surface, env, std::slice::from_ref(light), Specular::BlinnPhong)
}

/// `lib_multi_light.sasm`: ambient + the Blinn-Phong contributions of every light, summed.
pub fn multi_light(f: &Fragment, surface: &Surface, env: &Environment, lights: &[Light]) -> Shaded {
    lit(f, surface, env, lights, Specular::BlinnPhong)
}

/// λ of a 2×2 quad's texture coordinates (top-left, top-right, bottom-left,
/// bottom-right) on a `width` × `height` texture: coarse derivatives, one
/// pair per quad, `d/dx = uv[1] - uv[0]`, `d/dy = uv[2] - uv[0]`.
pub fn quad_lambda(quad_uv: [DVec2; 4], width: u32, height: u32) -> f64 {
    let dx = quad_uv[1] - quad_uv[0];
    let dy = quad_uv[2] - quad_uv[0];
    mip::lambda_from_derivatives(dx.x, dx.y, dy.x, dy.y, width, height)
}

/// A texture sampled at `uv` with the LOD of the fragment's quad.
fn sample_2d(tex: &texture::Texture, sampler: &texture::Sampler, uv: DVec2, quad_uv: [DVec2; 4]) -> (DVec4, f64) {
    assert_ne!(tex.kind, texture::Kind::Cube, "a 2D sample of a cube map");
    let base = &tex.faces[0][0];
    let lambda = quad_lambda(quad_uv, base.width, base.height);
    let s = texture::sample(tex, sampler, [uv.x, uv.y, 0.0], lambda);
    (DVec4::from_array(s.rgba), lambda)
}

/// `lib_textured_diffuse.sasm`, the lecture's diffuseShader: `kd = tex(uv);
/// kd *= clamp(dot(lightDir, norm), 0, 1)` with `lightDir = -lightDirection`
/// and the interpolated normal used as it is (not normalized, as in the
/// lecture); alpha 1. `quad_uv` are the texture coordinates of the
/// fragment's quad, for the LOD.
pub fn textured_diffuse(
    f: &Fragment,
    quad_uv: [DVec2; 4],
    light: &Light,
    tex: &texture::Texture,
    sampler: &texture::Sampler,
) -> Shaded {
    let (t, lambda) = sample_2d(tex, sampler, f.uv, quad_uv);
    let cos = clamp((-light.direction).dot(f.normal), 0.0, 1.0);
    let detail = Detail { lambda: Some(lambda), ..Detail::default() };
    Shaded::exact(t.truncate() * cos, detail)
}

/// `lib_procedural.sasm`: an 8×8 checker of `color_a` and `color_b` in (u,
/// v), times the ramp `0.5 + 0.5u`, as both the ambient and the diffuse
/// colour, lit by one directional light.
pub fn procedural_checker(f: &Fragment, color_a: DVec3, color_b: DVec3, env: &Environment, light: &Light) -> Shaded {
    let squares = (8.0 * f.uv.x).floor() + (8.0 * f.uv.y).floor();
    let parity = squares.rem_euclid(2.0);
    let kd = (color_a + (color_b - color_a) * parity) * (0.5 + 0.5 * f.uv.x);
    let surface = Surface { ambient_color: kd, diffuse_color: kd, ..Surface::default() };
    let mut s = lambert_directional(f, &surface, env, light);
    s.detail.parity = Some(parity);
    s
}

/// The tangent frame of the lecture's normal mapping: `n = normalize(normal)`,
/// `t = normalize(tangent - n*dot(n, tangent))`, `b = cross(n, t)`.
pub fn tangent_frame(normal: DVec3, tangent: DVec3) -> (DVec3, DVec3, DVec3) {
    let n = normal.normalize();
    let t = (tangent - n * n.dot(tangent)).normalize();
    (t, n.cross(t), n)
}

/// `lib_normal_map.sasm`: ambient + diffuse + Blinn-Phong with one
/// directional light, the normal taken from a tangent-space normal map:
/// `m = tex(uv)*2 - 1`, `n' = normalize(t*m.x + b*m.y + n*m.z)`.
pub fn normal_mapped(
    f: &Fragment,
    quad_uv: [DVec2; 4],
    surface: &Surface,
    env: &Environment,
    light: &Light,
    normal_map: &texture::Texture,
    sampler: &texture::Sampler,
) -> Shaded {
    assert_eq!(light.kind, LightKind::Directional, "lib_normal_map uses a directional light");
    let (texel, lambda) = sample_2d(normal_map, sampler, f.uv, quad_uv);
    let m = texel.truncate() * 2.0 - DVec3::ONE;
    let (t, b, n) = tangent_frame(f.normal, f.tangent);
    let mapped = (t * m.x + b * m.y + n * m.z).normalize();
    let v = to_eye(env, f.world_pos);
    let terms = light_terms(surface, light, mapped, f.world_pos, v, Specular::BlinnPhong);
    let detail = Detail {
        lights: vec![terms],
        lambda: Some(lambda),
        normal_tilt: Some(clamp(mapped.dot(n), -1.0, 1.0).acos()),
        ..Detail::default()
    };
    Shaded::exact(ambient_term(surface, env) + terms.color, detail)
}

/// The face and (s, t) of direction `d` on the face of major axis `axis`
/// (0 = x, 1 = y, 2 = z), by the table of OpenGL §8.13:
///
/// | face | sc | tc | ma |
/// |---|---|---|---|
/// | +x | −z | −y | x |
/// | −x | +z | −y | x |
/// | +y | +x | +z | y |
/// | −y | +x | −z | y |
/// | +z | +x | −y | z |
/// | −z | −x | −y | z |
///
/// `s = (sc/|ma| + 1)/2`, `t = (tc/|ma| + 1)/2`.
pub fn cube_face_on_axis(d: DVec3, axis: usize) -> (usize, f64, f64) {
    let (x, y, z) = (d.x, d.y, d.z);
    let positive = d[axis] > 0.0;
    let (face, sc, tc) = match (axis, positive) {
        (0, true) => (0, -z, -y),
        (0, false) => (1, z, -y),
        (1, true) => (2, x, z),
        (1, false) => (3, x, -z),
        (_, true) => (4, x, -y),
        (_, false) => (5, -x, -y),
    };
    let ma = d[axis].abs();
    (face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
}

/// The cube map read in direction `d` with `filter` on the faces' base level,
/// clamped at the face edges: one value per face that may be read (several
/// only within [`CUBE_TIE`] of an edge), with those faces.
pub fn cube_lookup(cube: &texture::Texture, filter: Filter, d: DVec3) -> Vec<(usize, DVec4)> {
    assert_eq!(cube.kind, texture::Kind::Cube, "environment mapping reads a cube map");
    let a = d.abs();
    let major = a.max_element();
    assert!(major > 0.0 && major.is_finite(), "a reflection vector of zero length");
    (0..3)
        .filter(|&axis| a[axis] >= major * (1.0 - CUBE_TIE))
        .map(|axis| {
            let (face, s, t) = cube_face_on_axis(d, axis);
            (face, filter_level(&cube.faces[face][0], filter, Wrap::Clamp, s, t))
        })
        .collect()
}

/// `lib_env_map.sasm`: `ambientColor*ambientLight + specularColor *
/// envMap(reflect(-toEye, n))`. The sampler must not use mip-maps and must
/// have one filter for magnification and minification (then the core uses no
/// LOD either).
pub fn environment_mapped(
    f: &Fragment,
    surface: &Surface,
    env: &Environment,
    cube: &texture::Texture,
    sampler: &texture::Sampler,
) -> Shaded {
    assert!(
        sampler.mip == mip::Mip::None && sampler.mag == sampler.min,
        "the reference reads cube maps without mip-maps and with one filter"
    );
    let n = f.normal.normalize();
    let v = to_eye(env, f.world_pos);
    let r = reflect(-v, n);
    let reads = cube_lookup(cube, sampler.mag, r);
    let values: Vec<DVec3> =
        reads.iter().map(|(_, e)| ambient_term(surface, env) + surface.specular_color * e.truncate()).collect();
    let detail = Detail { cube_faces: reads.iter().map(|(face, _)| *face).collect(), ..Detail::default() };
    Shaded::hull(&values, detail)
}

/// `filter` on one level at (s, t): the texel containing the point
/// (nearest) or the tent-weighted sum over texel centres (bilinear).
fn filter_level(level: &mip::Level, filter: Filter, wrap: Wrap, s: f64, t: f64) -> DVec4 {
    let (px, py) = (s * level.width as f64, t * level.height as f64);
    let axis = |p: f64, n: u32| -> Vec<(u32, f64)> {
        match filter {
            Filter::Nearest => vec![(texture::wrap(p.floor() as i64, n, wrap), 1.0)],
            Filter::Bilinear => tent(p).into_iter().map(|(i, w)| (texture::wrap(i, n, wrap), w)).collect(),
        }
    };
    let mut out = DVec4::ZERO;
    for (y, wy) in axis(py, level.height) {
        for &(x, wx) in &axis(px, level.width) {
            out += DVec4::from_array(level.at(x, y)) * (wx * wy);
        }
    }
    out
}

/// The tent weights `max(0, 1 - |p - (i + ½)|)` along one axis at `p` texels.
fn tent(p: f64) -> Vec<(i64, f64)> {
    let first = (p - 0.5).floor() as i64;
    (first..=first + 1)
        .filter_map(|i| {
            let w = 1.0 - (p - (i as f64 + 0.5)).abs();
            (w > 0.0).then_some((i, w))
        })
        .collect()
}

/// The fraction of a depth map's taps around `uv` that pass `reference OP
/// depth`, weighted like the sampler's filter (bilinear: percentage-closer
/// filtering of four taps; nearest: one tap), on the base level. An interval,
/// since a tap whose depth is within [`SHADOW_DOUBT`] of the reference may go
/// either way.
pub fn shadow_lit_fraction(depth: TexRef, sampler: &texture::Sampler, uv: DVec2, reference: f64) -> (f64, f64) {
    // Callers pass a comparison sampler (`scenes::model` checks it): a contract, not input.
    #[allow(clippy::expect_used)]
    let op = sampler.compare.expect("shadow mapping needs a comparison sampler");
    assert!(sampler.mip == mip::Mip::None, "the reference's depth maps have no mip-maps");
    let (px, py) = (uv.x * depth.width as f64, uv.y * depth.height as f64);
    let axis = |p: f64, n: u32, mode: Wrap| -> Vec<(u32, f64)> {
        match sampler.mag {
            Filter::Nearest => vec![(texture::wrap(p.floor() as i64, n, mode), 1.0)],
            Filter::Bilinear => tent(p).into_iter().map(|(i, w)| (texture::wrap(i, n, mode), w)).collect(),
        }
    };
    let (mut lo, mut hi) = (0.0, 0.0);
    for (y, wy) in axis(py, depth.height, sampler.wrap_v) {
        for &(x, wx) in &axis(px, depth.width, sampler.wrap_u) {
            let d = depth.at(x, y)[0];
            let w = wx * wy;
            let doubtful = !matches!(op, Compare::Never | Compare::Always) && (reference - d).abs() <= SHADOW_DOUBT;
            if doubtful {
                hi += w;
            } else if op.holds(reference, d) {
                lo += w;
                hi += w;
            }
        }
    }
    (lo, hi)
}

/// `lib_shadow.sasm`: ambient + Lambert with one directional light, the
/// diffuse term multiplied by the lit fraction from the light's depth map:
/// `clip = lightViewProj * (worldPos, 1)`, `ndc = clip.xyz / clip.w`,
/// `uv = (ndc.x*0.5 + 0.5, 0.5 - ndc.y*0.5)`, reference `ndc.z - bias`.
#[allow(clippy::too_many_arguments)]
pub fn shadow_mapped(
    f: &Fragment,
    surface: &Surface,
    env: &Environment,
    light: &Light,
    light_view_proj: &DMat4,
    bias: f64,
    depth: TexRef,
    sampler: &texture::Sampler,
) -> Shaded {
    let clip = *light_view_proj * f.world_pos.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    let uv = DVec2::new(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    let (lit_lo, lit_hi) = shadow_lit_fraction(depth, sampler, uv, ndc.z - bias);
    let n = f.normal.normalize();
    let terms = light_terms(surface, light, n, f.world_pos, DVec3::ZERO, Specular::None);
    let ambient = ambient_term(surface, env);
    let shade = |lit: f64| ambient + terms.color * lit;
    let detail = Detail { lights: vec![terms], lit: Some((lit_lo, lit_hi)), ..Detail::default() };
    Shaded::hull(&[shade(lit_lo), shade(lit_hi)], detail)
}

/// `lib_branchy.sasm`, the lecture's branch with `x = dot(normalize(normal),
/// toLight)` of a directional light, `exp = specularPower`, `Ks =
/// specularColor`, `Ka = ambientColor`:
/// `if (x > 0) { refl = pow(x, exp)*Ks + Ka } else { refl = Ka }`.
pub fn branchy(f: &Fragment, surface: &Surface, light: &Light) -> Shaded {
    let x = f.normal.normalize().dot(to_light(light, f.world_pos));
    let taken = x > 0.0;
    let refl = if taken {
        x.powf(surface.specular_power) * surface.specular_color + surface.ambient_color
    } else {
        surface.ambient_color
    };
    Shaded::exact(refl, Detail { branch_taken: Some(taken), ..Detail::default() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothstep_edges() {
        assert_eq!(smoothstep(0.8, 0.9, 0.7), 0.0);
        assert_eq!(smoothstep(0.8, 0.9, 0.95), 1.0);
        assert!((smoothstep(0.8, 0.9, 0.85) - 0.5).abs() < 1e-12);
        // A hard edge is a step, never NaN.
        assert_eq!(smoothstep(0.9, 0.9, 0.9), 1.0);
        assert_eq!(smoothstep(0.9, 0.9, 0.89), 0.0);
    }

    #[test]
    fn reflect_mirrors() {
        let n = DVec3::Y;
        let l = DVec3::new(1.0, 1.0, 0.0).normalize();
        let r = reflect(-l, n);
        assert!((r - DVec3::new(-1.0, 1.0, 0.0).normalize()).length() < 1e-12);
    }

    #[test]
    fn phong_and_blinn_peak_at_the_mirror_direction() {
        let n = DVec3::Z;
        let l = DVec3::new(0.6, 0.0, 0.8);
        let v = DVec3::new(-0.6, 0.0, 0.8);
        assert!((phong(n, l, v, 20.0) - 1.0).abs() < 1e-12);
        assert!((blinn_phong(n, l, v, 20.0) - 1.0).abs() < 1e-12);
        assert!(phong(n, l, l, 20.0) < 1.0);
    }

    #[test]
    fn cube_faces_follow_the_table() {
        assert_eq!(cube_face_on_axis(DVec3::new(1.0, 0.0, 0.0), 0), (0, 0.5, 0.5));
        assert_eq!(cube_face_on_axis(DVec3::new(-1.0, 0.5, 1.0), 0), (1, 1.0, 0.25));
        assert_eq!(cube_face_on_axis(DVec3::new(0.0, -2.0, 1.0), 1), (3, 0.5, 0.25));
        assert_eq!(cube_face_on_axis(DVec3::new(0.5, 0.0, -1.0), 2), (5, 0.25, 0.5));
    }

    #[test]
    fn pcf_of_a_step() {
        // Depths 0.5 | 1.0 side by side; a reference of 0.75 passes "lequal" on the right texel only.
        let texels = [[0.5f32, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0]];
        let t = TexRef::new(2, 1, &texels);
        let s = texture::Sampler {
            mag: Filter::Bilinear,
            min: Filter::Bilinear,
            mip: mip::Mip::None,
            wrap_u: Wrap::Clamp,
            wrap_v: Wrap::Clamp,
            lod_bias: 0.0,
            min_lod: -1000.0,
            max_lod: 1000.0,
            compare: Some(Compare::LessEqual),
        };
        assert_eq!(shadow_lit_fraction(t, &s, DVec2::new(0.5, 0.5), 0.75), (0.5, 0.5));
        assert_eq!(shadow_lit_fraction(t, &s, DVec2::new(0.25, 0.5), 0.75), (0.0, 0.0));
        assert_eq!(shadow_lit_fraction(t, &s, DVec2::new(0.25, 0.5), 0.5), (0.0, 1.0));
    }
}
