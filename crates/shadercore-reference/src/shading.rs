//! The lecture's diffuse shader in f64:
//!
//! ```text
//! float4 diffuseShader(float3 norm, float2 uv)
//! {
//!     float3 kd;
//!     kd = myTex.Sample(mySamp, uv);
//!     kd *= clamp( dot(lightDir, norm), 0.0, 1.0);
//!     return float4(kd, 1.0);
//! }
//! ```

use crate::filter::{self, Filter, TexRef, Wrap};
use glam::{DVec2, DVec3, DVec4};

/// `clamp(x, a, b)` as the lecture defines it.
fn clamp(x: f64, a: f64, b: f64) -> f64 {
    if x < a {
        a
    } else if x > b {
        b
    } else {
        x
    }
}

/// The lambertian factor `clamp(dot(light_dir, normal), 0, 1)`.
pub fn lambert(normal: DVec3, light_dir: DVec3) -> f64 {
    clamp(light_dir.dot(normal), 0.0, 1.0)
}

/// The shader's result for an albedo `kd` already fetched: `(kd * lambert, 1)`.
pub fn shade_albedo(kd: DVec3, normal: DVec3, light_dir: DVec3) -> DVec4 {
    (kd * lambert(normal, light_dir)).extend(1.0)
}

/// The diffuse shader: albedo from `tex` filtered at `uv`, times the clamped
/// cosine between `normal` and `light_dir`; alpha 1.
pub fn diffuse(normal: DVec3, uv: DVec2, light_dir: DVec3, tex: TexRef, filter: Filter, wrap: Wrap) -> DVec4 {
    let t = filter::sample(tex, filter, wrap, uv.x, uv.y);
    shade_albedo(DVec3::new(t[0], t[1], t[2]), normal, light_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn facing_and_away() {
        let texels = [[0.5f32, 0.25, 1.0, 0.0]];
        let t = TexRef::new(1, 1, &texels);
        let n = DVec3::Z;
        let lit = diffuse(n, DVec2::new(0.3, 0.7), DVec3::Z, t, Filter::Bilinear, Wrap::Repeat);
        assert_eq!(lit, DVec4::new(0.5, 0.25, 1.0, 1.0));
        let dark = diffuse(n, DVec2::ZERO, -DVec3::Z, t, Filter::Nearest, Wrap::Clamp);
        assert_eq!(dark, DVec4::new(0.0, 0.0, 0.0, 1.0));
    }
}
