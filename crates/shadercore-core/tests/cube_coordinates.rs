//! A cube map (or a comparison) reads its coordinate's third register c+2
//! even when no other instruction names it: that register is a temporary of
//! its own, initially 0, never an output slot (found by the pipeline fuzz
//! target: `sample o0, r0, t0, s0` on a cube map read r2 from o0 when the
//! program named only r0 and r1).

use shadercore_core::{run_functional, Batch, RunConfig};
use shadercore_isa::assemble;
use shadercore_texture::{Filter, Image, Sampler, Texture, Wrap};

fn cube() -> Texture {
    // Face k is one texel of value k.
    let faces = [0, 1, 2, 3, 4, 5].map(|k| Image::new(1, 1, vec![[k as f32; 4]]).unwrap());
    Texture::cube(faces).unwrap()
}

fn face_read(src: &str) -> f32 {
    let mut b = Batch::new(8);
    b.textures[0] = Some(cube());
    b.samplers[0] = Some(Sampler::new(Filter::Nearest, Wrap::Clamp));
    let program = assemble("cube.sasm", src).unwrap().program;
    let r = run_functional(&program, &b, &RunConfig::new(8).unwrap()).unwrap();
    let k = r.outputs.registers.iter().position(|&o| o == 4).unwrap();
    r.outputs.values[k][0]
}

#[test]
fn an_unnamed_third_coordinate_is_a_zero_temporary() {
    // Direction (0, 0, r2): r2 was never written, so it is 0 and the zero
    // direction reads face +x (0); before the fix r2 was o0 = -1, face -z (5).
    assert_eq!(face_read("mov r0, 0.0\nmov r1, 0.0\nmov o0, -1.0\nsample o4, r0, t0, s0\n"), 0.0);
    // Named, it is the same register.
    assert_eq!(face_read("mov r0, 0.0\nmov r1, 0.0\nmov r2, -1.0\nmov o0, 1.0\nsample o4, r0, t0, s0\n"), 5.0);
}
