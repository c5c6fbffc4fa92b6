//! The Mesa peer benchmark's CPU reference (`ref_pixel` of
//! `/work/shared/peers/mesa/bench.c`, issue 7) in f64, independent of the ISA
//! programs in `programs/peer/`: the seven fragment shaders evaluated at a
//! pixel centre of a `width`×`height` framebuffer, from the same affine
//! attributes and uniforms as the peer.
//!
//! Like the peer's, the `diffuse_tex` reference samples the analytic texture
//! function `tex_fn` at the fragment's uv instead of filtering the 8-bit
//! texture: the texture is smooth, so trilinear filtering of its box-filtered
//! mips stays within a fraction of an 8-bit step of it.

use glam::DVec3;

/// The texture's side, in texels.
pub const TEX_SIZE: u32 = 256;
/// uv is scaled so that one pixel steps 2.5 texels (LOD ≈ 1.32).
pub const TEXELS_PER_PIXEL: f64 = 2.5;

pub const LIGHT_DIR_RAW: [f64; 3] = [0.3, 0.4, 0.866];
pub const SPOT_POS: [f64; 3] = [0.3, -0.2, 2.0];
pub const SPOT_DIR_RAW: [f64; 3] = [-0.15, 0.1, -1.0];
pub const EYE_POS: [f64; 3] = [0.0, 0.0, 3.0];
pub const LIGHT_COLOR: [f64; 3] = [1.0, 0.95, 0.9];
pub const AMBIENT: [f64; 3] = [0.10, 0.10, 0.12];
pub const KD: [f64; 3] = [0.8, 0.6, 0.4];
pub const KS: [f64; 3] = [0.5, 0.5, 0.5];
/// cos 25°.
pub const COS_INNER: f64 = 0.906_307_787_036_649_9;
/// cos 35°.
pub const COS_OUTER: f64 = 0.819_152_044_288_991_8;
pub const BR_E: f64 = 1.7;
pub const BR_KS: f64 = 1.2;
pub const BR_KA: f64 = 0.1;

/// The peer's shaders, in bench.c's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shader {
    DiffuseTex,
    BlinnPhongSpot,
    BranchyBlock4,
    BranchyPixel,
    BranchyHeavyBlock4,
    BranchyHeavyPixel,
    Passthrough,
}

impl Shader {
    pub const ALL: [Shader; 7] = [
        Shader::DiffuseTex,
        Shader::BlinnPhongSpot,
        Shader::BranchyBlock4,
        Shader::BranchyPixel,
        Shader::BranchyHeavyBlock4,
        Shader::BranchyHeavyPixel,
        Shader::Passthrough,
    ];

    /// bench.c's name, also the program's file stem in `programs/peer/`.
    pub fn name(self) -> &'static str {
        match self {
            Shader::DiffuseTex => "diffuse_tex",
            Shader::BlinnPhongSpot => "blinn_phong_spot",
            Shader::BranchyBlock4 => "branchy_block4",
            Shader::BranchyPixel => "branchy_pixel",
            Shader::BranchyHeavyBlock4 => "branchy_heavy_block4",
            Shader::BranchyHeavyPixel => "branchy_heavy_pixel",
            Shader::Passthrough => "passthrough",
        }
    }

    pub fn from_name(name: &str) -> Option<Shader> {
        Shader::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The checkerboard's cell size in pixels (branchy shaders only).
    pub fn cell_px(self) -> Option<f64> {
        match self {
            Shader::BranchyBlock4 | Shader::BranchyHeavyBlock4 => Some(4.0),
            Shader::BranchyPixel | Shader::BranchyHeavyPixel => Some(1.0),
            _ => None,
        }
    }

    fn heavy(self) -> bool {
        matches!(self, Shader::BranchyHeavyBlock4 | Shader::BranchyHeavyPixel)
    }

    /// The uniforms in the order the program's `cb0` holds them, rounded to
    /// f32 as bench.c's `set_uniforms` (glUniform*f) does, for a framebuffer
    /// of `width`×`height`.
    pub fn constants(self, width: u32, height: u32) -> Vec<f32> {
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let n = |v: [f64; 3]| nrm(DVec3::from_array(v)).to_array();
        match self {
            Shader::DiffuseTex => f(&n(LIGHT_DIR_RAW)),
            Shader::BlinnPhongSpot => {
                let mut v = Vec::new();
                for part in [SPOT_POS, n(SPOT_DIR_RAW), EYE_POS, LIGHT_COLOR, AMBIENT, KD, KS] {
                    v.extend(part);
                }
                v.extend([COS_INNER, COS_OUTER]);
                f(&v)
            }
            Shader::Passthrough => Vec::new(),
            _ => {
                // Only the branchy shaders reach this arm, and each has a cell size.
                #[allow(clippy::expect_used)]
                let cell = self.cell_px().expect("a branchy shader");
                let (uvx, uvy) = uv_range(width, height);
                f(&[width as f64 / (uvx * cell), height as f64 / (uvy * cell), BR_E, BR_KS, BR_KA])
            }
        }
    }
}

/// The uv range across the screen: (UVX, UVY).
pub fn uv_range(width: u32, height: u32) -> (f64, f64) {
    (TEXELS_PER_PIXEL * width as f64 / TEX_SIZE as f64, TEXELS_PER_PIXEL * height as f64 / TEX_SIZE as f64)
}

fn nrm(a: DVec3) -> DVec3 {
    a * (1.0 / a.dot(a).sqrt())
}

fn clamp01(x: f64) -> f64 {
    x.clamp(0.0, 1.0)
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = clamp01((x - e0) / (e1 - e0));
    t * t * (3.0 - 2.0 * t)
}

/// The vertex attributes, affine in NDC (x, y): (vWorld, vNormal, vUV).
pub fn attributes(x: f64, y: f64, width: u32, height: u32) -> (DVec3, DVec3, [f64; 2]) {
    let (uvx, uvy) = uv_range(width, height);
    let world = DVec3::new(2.0 * x, 2.0 * y, 0.25 * x);
    let normal = DVec3::new(0.4 * x, 0.3 * y, 1.0);
    (world, normal, [(x + 1.0) * 0.5 * uvx, (y + 1.0) * 0.5 * uvy])
}

/// NDC of the centre of pixel (px, py), py counted from the bottom as in GL.
pub fn ndc(px: u32, py: u32, width: u32, height: u32) -> (f64, f64) {
    ((px as f64 + 0.5) / width as f64 * 2.0 - 1.0, (py as f64 + 0.5) / height as f64 * 2.0 - 1.0)
}

/// The attributes of every pixel centre of a `width`×`height` framebuffer as
/// f32 columns v0..v7 (vWorld, vNormal, vUV), in image order: rows top
/// first, so image row r is GL row `height - 1 - r`.
pub fn attribute_columns(width: u32, height: u32) -> [Vec<f32>; 8] {
    let n = width as usize * height as usize;
    let mut columns: [Vec<f32>; 8] = std::array::from_fn(|_| Vec::with_capacity(n));
    for r in 0..height {
        for px in 0..width {
            let (x, y) = ndc(px, height - 1 - r, width, height);
            let (w, nrm, uv) = attributes(x, y, width, height);
            for (column, a) in columns.iter_mut().zip([w.x, w.y, w.z, nrm.x, nrm.y, nrm.z, uv[0], uv[1]]) {
                column.push(a as f32);
            }
        }
    }
    columns
}

/// The smooth periodic texture function.
pub fn tex_fn(u: f64, v: f64) -> [f64; 3] {
    let tp = 2.0 * std::f64::consts::PI;
    [0.5 + 0.45 * (tp * u).sin(), 0.5 + 0.45 * (tp * v).cos(), 0.5 + 0.45 * (tp * (u + v)).sin()]
}

/// The 256×256 RGBA8 texture bench.c uploads: tex_fn at texel centres,
/// each channel `lround(v * 255)`, row j at v = (j + 0.5) / 256.
pub fn texture_rgba8() -> Vec<u8> {
    let n = TEX_SIZE as usize;
    let mut out = Vec::with_capacity(n * n * 4);
    for j in 0..n {
        for i in 0..n {
            let rgb = tex_fn((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
            out.extend(rgb.map(|c| (c * 255.0).round() as u8));
            out.push(255);
        }
    }
    out
}

/// The reference colour (r, g, b; unclamped) of pixel (px, py), py from the bottom.
pub fn ref_pixel(shader: Shader, px: u32, py: u32, width: u32, height: u32) -> [f64; 3] {
    let (x, y) = ndc(px, py, width, height);
    let (world, normal, [u, v]) = attributes(x, y, width, height);
    let n = nrm(normal);
    match shader {
        Shader::DiffuseTex => {
            let kd = tex_fn(u, v);
            let ndl = clamp01(nrm(DVec3::from_array(LIGHT_DIR_RAW)).dot(n));
            kd.map(|k| k * ndl)
        }
        Shader::BlinnPhongSpot => {
            let lp = DVec3::from_array(SPOT_POS);
            let cd = nrm(DVec3::from_array(SPOT_DIR_RAW));
            let eye = DVec3::from_array(EYE_POS);
            let l = nrm(lp - world);
            let vv = nrm(eye - world);
            let h = nrm(l + vv);
            let spot = smoothstep(COS_OUTER, COS_INNER, cd.dot(-l));
            let diff = clamp01(n.dot(l));
            let spec = clamp01(h.dot(n)).powf(32.0);
            let kd = DVec3::from_array(KD);
            let ks = DVec3::from_array(KS);
            let lc = DVec3::from_array(LIGHT_COLOR);
            let c = DVec3::from_array(AMBIENT) * kd + (lc * (kd * diff + ks * spec)) * spot;
            c.to_array()
        }
        Shader::Passthrough => [u - u.floor(), v - v.floor(), normal.x * 0.5 + 0.5],
        _ => {
            // Only the branchy shaders reach this arm, and each has a cell size.
            #[allow(clippy::expect_used)]
            let cell = shader.cell_px().expect("a branchy shader");
            let (uvx, uvy) = uv_range(width, height);
            let cx = u * (width as f64 / (uvx * cell));
            let cy = v * (height as f64 / (uvy * cell));
            let fx = (cx * 0.5 - (cx * 0.5).floor()) - 0.5;
            let fy = (cy * 0.5 - (cy * 0.5).floor()) - 0.5;
            let mag = 0.25 + 0.5 * clamp01(0.5 + 0.25 * world.x);
            let bx = if fx * fy > 0.0 { mag } else { -mag };
            let mut refl = BR_KA;
            if bx > 0.0 {
                let mut yy = bx.powf(BR_E) * BR_KS;
                if shader.heavy() {
                    yy += 0.05 * (7.0 * bx).sin() + 0.05 * (5.0 * bx).cos();
                    yy += 0.05 * (-3.0 * bx).exp2() + 0.05 * (1.0 + bx).log2();
                    yy += 0.05 * bx.sqrt() * (bx + 0.5).powf(1.3);
                }
                refl = yy + BR_KA;
            }
            [refl; 3]
        }
    }
}

/// The 8-bit value the peer's check expects: `lround(clamp01(v) * 255)`.
pub fn to_u8(v: f64) -> u8 {
    (clamp01(v) * 255.0).round() as u8
}
