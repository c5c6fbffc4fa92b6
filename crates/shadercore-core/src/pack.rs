//! Lane packing: a run of ALU instructions under a mask that idles many
//! lanes (a branch mixed within every chunk, as a per-pixel checkerboard
//! is, or one that idles whole chunks) computes on its running lanes packed
//! side by side into as few chunks as they fill. The slots the run reads are packed into a
//! second register file, the run executes there as on a full group of that
//! many chunks, and the slots it writes go back to their lanes under the
//! mask. Every instruction of a run computes lane by lane (runs with `ddx`
//! or `ddy` get no plan, [`PackPlan`]), so each running lane gets the value
//! the chunk-by-chunk loop gives it: only the host's work changes, never a
//! result or a count.
//!
//! On AVX2 a chunk packs and unpacks with one `vpermps` through a table
//! indexed by its 8-bit mask; elsewhere with a lane-by-lane copy through the
//! same tables (the same values, slower).

use wide::f32x8;

use crate::exec::CHUNK;
use crate::kernel::PackPlan;

/// Chunks a group has at most (64 lanes).
pub const MAX_CHUNKS: usize = 8;

/// For each 8-bit mask, lane i of the packed vector is lane `PACK[m][i]` of
/// the chunk (the set lanes in order; the rest repeat lane 0, unused).
static PACK: [[i32; 8]; 256] = tables().0;

/// For each mask, lane l of the unpacked vector is packed lane
/// `UNPACK[m][l]`: the number of set lanes below l (0 where l is not set).
static UNPACK: [[i32; 8]; 256] = tables().1;

const fn tables() -> ([[i32; 8]; 256], [[i32; 8]; 256]) {
    let mut pack = [[0i32; 8]; 256];
    let mut unpack = [[0i32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let mut rank = 0;
        let mut l = 0;
        while l < 8 {
            if (m >> l) & 1 != 0 {
                pack[m][rank] = l as i32;
                unpack[m][l] = rank as i32;
                rank += 1;
            }
            l += 1;
        }
        m += 1;
    }
    (pack, unpack)
}

/// Lane i of the result is lane `index[i]` of `v`.
#[inline(always)]
fn permute(v: f32x8, index: &[i32; 8]) -> f32x8 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use safe_arch::{m256, m256i, shuffle_av_f32_all_m256};
        use wide::bytemuck::cast;
        cast(shuffle_av_f32_all_m256(cast::<f32x8, m256>(v), cast::<[i32; 8], m256i>(*index)))
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let a = v.to_array();
        f32x8::new(std::array::from_fn(|i| a[index[i] as usize]))
    }
}

/// The chunks the lanes `exec` fill packed together, rounded up to a width
/// with its own copy of the ALU (1, 2, 4 or 8).
#[inline(always)]
pub fn dense_chunks(exec: u64) -> usize {
    (exec.count_ones() as usize).div_ceil(CHUNK).next_power_of_two()
}

/// Whether running `plan`'s run packed pays, under a mask with a running
/// lane in `running` of the group's `chunks` chunks, which fill `dense`
/// chunks packed. Unpacked, the run computes `running` chunks and, where
/// some chunk is idle, tests every chunk at every instruction (about 3
/// machine instructions); packed, it computes `dense` chunks untested, and
/// the packing costs about 10 instructions a running chunk and moved slot.
#[inline(always)]
pub fn pays(plan: &PackPlan, running: usize, dense: usize, chunks: usize) -> bool {
    let moved = (plan.reads.len() + plan.writes.len()) as u64;
    let (running, dense, chunks) = (running as u64, dense as u64, chunks as u64);
    // A mask with a running lane in every chunk tests none (`Context::alu_fixed`).
    let tests = if running < chunks { plan.ops as u64 * chunks * 3 } else { 0 };
    let saved = running.saturating_sub(dense) * plan.work as u64 + tests;
    plan.forced || saved > running * moved * 10 + 40
}

/// Packs the lanes `exec` of the chunks `src` into `out` in lane order
/// (lane k of the packed values is chunk k / 8, lane k % 8 of `out`); the
/// lanes of `out` past them get other values. `out` must have room for
/// every running lane.
#[inline(always)]
pub fn pack(exec: u64, src: &[f32x8], out: &mut [f32x8]) {
    // Each chunk's whole-vector store may pass the packed lanes by up to 7:
    // into this buffer, not into whatever follows `out`.
    let mut buffer = [f32x8::ZERO; MAX_CHUNKS + 1];
    let flat: &mut [f32] = wide::bytemuck::cast_slice_mut(&mut buffer);
    let mut count = 0;
    for (c, &v) in src.iter().enumerate().take(MAX_CHUNKS) {
        let m = ((exec >> (c * CHUNK)) & 0xff) as usize;
        if m != 0 {
            flat[count..count + CHUNK].copy_from_slice(permute(v, &PACK[m]).as_array());
            count += m.count_ones() as usize;
        }
    }
    let filled = out.len().min(MAX_CHUNKS);
    out[..filled].copy_from_slice(&buffer[..filled]);
}

/// The inverse of [`pack`]: the lanes `exec` of `dst` take their packed
/// values from `packed`, which must hold 7 lanes more than the running
/// lanes (each chunk reads a whole vector); the other
/// lanes keep theirs (`lane_masks[c]` is chunk c's select mask of `exec`).
#[inline(always)]
pub fn unpack(exec: u64, packed: &[f32x8], dst: &mut [f32x8], lane_masks: &[f32x8; MAX_CHUNKS]) {
    let flat: &[f32] = wide::bytemuck::cast_slice(packed);
    let mut count = 0;
    for (c, out) in dst.iter_mut().enumerate().take(MAX_CHUNKS) {
        let m = ((exec >> (c * CHUNK)) & 0xff) as usize;
        if m != 0 {
            let mut lanes = [0.0f32; CHUNK];
            lanes.copy_from_slice(&flat[count..count + CHUNK]);
            *out = lane_masks[c].select(permute(f32x8::new(lanes), &UNPACK[m]), *out);
            count += m.count_ones() as usize;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lane_masks(exec: u64) -> [f32x8; MAX_CHUNKS] {
        std::array::from_fn(|c| {
            f32x8::new(std::array::from_fn(|l| {
                if (exec >> (c * CHUNK + l)) & 1 != 0 {
                    f32::from_bits(u32::MAX)
                } else {
                    0.0
                }
            }))
        })
    }

    proptest! {
        /// The packed lanes are the running lanes in order, and unpacking
        /// gives every running lane its own value back and leaves the
        /// others as they were.
        #[test]
        fn unpack_inverts_pack(exec: u64, chunks in 1usize..=8, seed: u16) {
            let value = |c: usize, l: usize| (c * CHUNK + l) as f32 + f32::from(seed) * 0.5;
            let exec = if chunks == 8 { exec } else { exec & ((1u64 << (chunks * CHUNK)) - 1) };
            let src: Vec<f32x8> = (0..chunks).map(|c| f32x8::new(std::array::from_fn(|l| value(c, l)))).collect();
            let mut packed = [f32x8::splat(-1.0); MAX_CHUNKS + 1];
            let dense = (exec.count_ones() as usize).div_ceil(CHUNK);
            pack(exec, &src, &mut packed[..dense]);
            prop_assert!(packed[dense..].iter().all(|v| v.to_array() == [-1.0; CHUNK]), "nothing past the packed chunks");
            let flat: &[f32] = wide::bytemuck::cast_slice(&packed);
            let running: Vec<usize> = (0..64).filter(|&lane| (exec >> lane) & 1 != 0).collect();
            for (i, &lane) in running.iter().enumerate() {
                prop_assert_eq!(flat[i], value(lane / CHUNK, lane % CHUNK));
            }
            let mut dst = vec![f32x8::splat(-2.0); chunks];
            unpack(exec, &packed, &mut dst, &lane_masks(exec));
            for (c, chunk) in dst.iter().enumerate() {
                for (l, &x) in chunk.to_array().iter().enumerate() {
                    let want = if (exec >> (c * CHUNK + l)) & 1 != 0 { value(c, l) } else { -2.0 };
                    prop_assert_eq!(x, want, "chunk {} lane {}", c, l);
                }
            }
        }
    }

    /// A long run packs under a checkerboard mask, not under a mask that
    /// saves only a chunk, nor a run of a few short instructions.
    #[test]
    fn packing_pays_only_for_work_it_saves() {
        let plan =
            |work, ops, moved: usize| PackPlan { reads: vec![0; moved], writes: vec![], work, ops, forced: false };
        assert!(pays(&plan(600, 10, 5), 8, 4, 8));
        assert!(pays(&plan(300, 10, 5), 8, 4, 8));
        assert!(!pays(&plan(300, 2, 5), 8, 7, 8));
        assert!(!pays(&plan(40, 10, 3), 8, 4, 8));
        assert!(!pays(&plan(600, 10, 5), 1, 1, 1));
        // Whole chunks idle: nothing to pack, but a long run saves its tests.
        assert!(pays(&plan(600, 23, 2), 4, 4, 8));
        assert!(!pays(&plan(600, 3, 2), 4, 4, 8));
    }
}
