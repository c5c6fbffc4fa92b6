//! Bilinear footprints stored whole: for each texel position a bilinear
//! lookup can start at, its four taps side by side in one 64-byte record,
//! with the sampler's wrapping already applied. A lookup then reads one
//! record (one cache line) with two 32-byte loads and filters the top and
//! bottom rows in one 8-wide operation, instead of wrapping four indices and
//! reading four texels from two rows.
//!
//! The records depend on the wrap modes (the neighbour of the last column is
//! the first under repeat, itself under clamp), so a texture keeps one set per
//! pair of wrap modes, built the first time a sampler with that pair asks and
//! only for power-of-two colour textures whose records fit in
//! [`MAX_QUAD_BYTES`]. They cost 4× the texel storage (16× with mirror on both
//! axes), and change no result: the taps are the same texels, filtered in the
//! same order.

use crate::filter::wrap_index;
use crate::sampler::Wrap;
use crate::Texture;
use std::sync::OnceLock;

/// The largest record storage one pair of wrap modes may take (all levels).
pub const MAX_QUAD_BYTES: usize = 64 << 20;

/// One bilinear footprint: the taps `[p1, p2, p3, p4]` = (x0, y0), (x0, y1),
/// (x1, y0), (x1, y1), so that `[p1 | p2]` and `[p3 | p4]` are each one
/// 8-wide vector: lerping them by s gives `[top | bottom]`.
pub type Quad = [[f32; 4]; 4];

/// One level's records, `rows × cols`, row-major.
#[derive(Clone, Debug)]
pub struct QuadLevel {
    pub cols: u32,
    pub quads: Vec<Quad>,
}

/// Every level's records for one pair of wrap modes.
#[derive(Clone, Debug)]
pub struct Quads {
    pub levels: Vec<QuadLevel>,
}

/// A texture's records, one lazily built set per pair of wrap modes
/// (`None` inside: the texture does not qualify), unless turned off.
#[derive(Clone, Debug, Default)]
pub(crate) struct QuadCache {
    sets: [OnceLock<Option<Quads>>; 9],
    pub(crate) off: bool,
}

/// Caches are not part of a texture's value.
impl PartialEq for QuadCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// How many record columns an axis of `size` texels needs under `wrap`: one
/// per distinct (x0, x1) pair a lookup can read (see [`column`]).
pub fn columns(size: u32, wrap: Wrap) -> u32 {
    match wrap {
        Wrap::Repeat => size,
        Wrap::Mirror => 2 * size,
        Wrap::Clamp => size + 1,
    }
}

/// The taps (x0, x1) of record column `c`: the inverse of the column a
/// lookup at integer position x0 takes ([`crate::filter`]'s `quad_column8`).
fn taps_of_column(c: u32, size: u32, wrap: Wrap) -> (u32, u32) {
    let c = c as i64;
    match wrap {
        // Column x0 mod size (mod 2·size under mirror): the period of both taps.
        Wrap::Repeat | Wrap::Mirror => (wrap_index(c, size, wrap), wrap_index(c + 1, size, wrap)),
        // Column clamp(x0, −1, size − 1) + 1: beyond either edge both taps are the edge.
        Wrap::Clamp => (wrap_index(c - 1, size, wrap), wrap_index(c, size, wrap)),
    }
}

fn wrap_slot(w: Wrap) -> usize {
    match w {
        Wrap::Repeat => 0,
        Wrap::Clamp => 1,
        Wrap::Mirror => 2,
    }
}

impl QuadCache {
    pub(crate) fn get(&self, tex: &Texture, wrap_u: Wrap, wrap_v: Wrap) -> Option<&Quads> {
        if self.off {
            return None;
        }
        self.sets[3 * wrap_slot(wrap_u) + wrap_slot(wrap_v)].get_or_init(|| build(tex, wrap_u, wrap_v)).as_ref()
    }
}

fn build(tex: &Texture, wrap_u: Wrap, wrap_v: Wrap) -> Option<Quads> {
    let base = tex.base();
    if tex.kind() != crate::TextureKind::Color || !base.width().is_power_of_two() || !base.height().is_power_of_two() {
        return None;
    }
    let records: usize = (0..tex.levels())
        .map(|l| {
            let img = tex.level(0, l);
            columns(img.width(), wrap_u) as usize * columns(img.height(), wrap_v) as usize
        })
        .sum();
    if records * std::mem::size_of::<Quad>() > MAX_QUAD_BYTES {
        return None;
    }
    let levels = (0..tex.levels())
        .map(|l| {
            let img = tex.level(0, l);
            let (w, h) = (img.width(), img.height());
            let (cols, rows) = (columns(w, wrap_u), columns(h, wrap_v));
            let mut quads = Vec::with_capacity(cols as usize * rows as usize);
            for r in 0..rows {
                let (y0, y1) = taps_of_column(r, h, wrap_v);
                for c in 0..cols {
                    let (x0, x1) = taps_of_column(c, w, wrap_u);
                    quads.push([img.texel(x0, y0), img.texel(x0, y1), img.texel(x1, y0), img.texel(x1, y1)]);
                }
            }
            QuadLevel { cols, quads }
        })
        .collect();
    Some(Quads { levels })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every integer position a lookup can start at (well past both edges)
    /// finds the record whose taps are the two wrapped texels it would read.
    #[test]
    fn each_position_finds_its_taps() {
        for wrap in [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror] {
            for size in [1u32, 2, 4, 8, 16] {
                let cols = columns(size, wrap);
                for x0 in -40i32..40 {
                    let c = crate::filter::quad_column(x0, size as i32, wrap);
                    assert!((0..cols as i32).contains(&c), "{wrap:?} size {size} x0 {x0}: column {c} of {cols}");
                    let want = (wrap_index(x0 as i64, size, wrap), wrap_index(x0 as i64 + 1, size, wrap));
                    assert_eq!(taps_of_column(c as u32, size, wrap), want, "{wrap:?} size {size} x0 {x0}");
                }
            }
        }
    }

    #[test]
    fn records_are_built_only_where_they_apply() {
        let tex = |w, h| {
            let mut t = Texture::new(w, h, vec![[0.25; 4]; (w * h) as usize]).unwrap();
            t.build_mips();
            t
        };
        let square = tex(8, 4);
        let q = square.quads(Wrap::Repeat, Wrap::Clamp).expect("a power-of-two colour texture");
        assert_eq!(q.levels.len(), square.levels());
        assert_eq!((q.levels[0].cols, q.levels[0].quads.len()), (8, 8 * 5));
        assert!(tex(3, 4).quads(Wrap::Repeat, Wrap::Repeat).is_none(), "not a power of two");
        let mut off = tex(8, 8);
        off.set_footprint_records(false);
        assert!(off.quads(Wrap::Repeat, Wrap::Repeat).is_none(), "turned off");
        // 2048 x 2048 under mirror on both axes: 16x its 85 MB of texels.
        assert!(columns(2048, Wrap::Mirror) as usize * columns(2048, Wrap::Mirror) as usize * 64 > MAX_QUAD_BYTES);
    }
}
