//! Bilinear footprints stored whole: for each texel position a bilinear
//! lookup can start at, its four taps side by side in one 64-byte record,
//! with the sampler's wrapping already applied. A lookup then reads one
//! record (one cache line: records are 64-byte aligned) with two 32-byte
//! loads and filters the top and bottom rows in one 8-wide operation, instead
//! of wrapping four indices and reading four texels from two rows.
//!
//! The records depend on the wrap modes (the neighbour of the last column is
//! the first under repeat, itself under clamp), so a texture keeps one set per
//! pair of wrap modes, built the first time a sampler with that pair asks and
//! only for power-of-two colour textures whose records, all levels, fit in
//! [`MAX_QUAD_BYTES`] (each pair on its own: nine pairs could take nine
//! times that). They cost 4× the texel storage (16× with mirror on both
//! axes): a 1024² texture's chain takes 90 MB, a 2048² one's would take 358
//! MB and is left without. Clones of a texture share them. They change no
//! result: the taps are the same texels, filtered in the same order.

use crate::filter::wrap_index;
use crate::sampler::Wrap;
use crate::Texture;
use std::sync::OnceLock;

/// The largest record storage one pair of wrap modes may take (all levels).
pub const MAX_QUAD_BYTES: usize = 128 << 20;

/// One bilinear footprint: the taps `[p1, p2, p3, p4]` = (x0, y0), (x0, y1),
/// (x1, y0), (x1, y1), so that `[p1 | p2]` and `[p3 | p4]` are each one
/// 8-wide vector: lerping them by s gives `[top | bottom]`. Aligned so that
/// a record is one cache line and neither load is split across two.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Quad(pub [[f32; 4]; 4]);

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
#[derive(Debug, Default)]
pub(crate) struct QuadCache {
    sets: [OnceLock<Option<Quads>>; 9],
    off: bool,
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
    /// An empty cache, which builds no records if `off`.
    pub(crate) fn new(off: bool) -> QuadCache {
        QuadCache { off, ..QuadCache::default() }
    }

    pub(crate) fn is_off(&self) -> bool {
        self.off
    }

    pub(crate) fn get(&self, tex: &Texture, wrap_u: Wrap, wrap_v: Wrap) -> Option<&Quads> {
        if self.off {
            return None;
        }
        let slot = 3 * wrap_slot(wrap_u) + wrap_slot(wrap_v);
        self.sets[slot].get_or_init(|| build(tex, wrap_u, wrap_v, MAX_QUAD_BYTES)).as_ref()
    }
}

/// The records of `tex` under (`wrap_u`, `wrap_v`), if they take at most `cap` bytes.
fn build(tex: &Texture, wrap_u: Wrap, wrap_v: Wrap, cap: usize) -> Option<Quads> {
    let base = tex.base();
    if tex.kind() != crate::TextureKind::Color || !base.width().is_power_of_two() || !base.height().is_power_of_two() {
        return None;
    }
    let mut bytes = 0usize;
    for l in 0..tex.levels() {
        let img = tex.level(0, l);
        let records = (columns(img.width(), wrap_u) as usize).checked_mul(columns(img.height(), wrap_v) as usize)?;
        bytes = bytes.checked_add(records.checked_mul(std::mem::size_of::<Quad>())?)?;
    }
    if bytes > cap {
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
                    quads.push(Quad([img.texel(x0, y0), img.texel(x0, y1), img.texel(x1, y0), img.texel(x1, y1)]));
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
        let wide = tex(8, 4);
        let q = wide.quads(Wrap::Repeat, Wrap::Clamp).expect("a power-of-two colour texture");
        assert_eq!(q.levels.len(), wide.levels());
        assert_eq!((q.levels[0].cols, q.levels[0].quads.len()), (8, 8 * 5));
        // Under mirror each side doubles: 16x8, 8x4, 4x2 and 2x2 records for
        // the levels 8x4, 4x2, 2x1 and 1x1, 172 of 64 bytes.
        assert!(build(&wide, Wrap::Mirror, Wrap::Mirror, 172 * 64).is_some());
        assert!(build(&wide, Wrap::Mirror, Wrap::Mirror, 172 * 64 - 1).is_none(), "over the cap");
        // Clones share the records.
        let twin = wide.clone();
        assert!(std::ptr::eq(twin.quads(Wrap::Repeat, Wrap::Clamp).unwrap(), q));
        assert!(tex(3, 4).quads(Wrap::Repeat, Wrap::Repeat).is_none(), "not a power of two");
        let mut off = tex(8, 8);
        off.set_footprint_records(false);
        assert!(off.quads(Wrap::Repeat, Wrap::Repeat).is_none(), "turned off");
        // A 1024² chain's records fit under repeat; a 2048² one's do not.
        let chain = |side: u32| (0..=side.trailing_zeros()).map(|l| ((side >> l) as usize).pow(2) * 64).sum::<usize>();
        assert!(chain(1024) <= MAX_QUAD_BYTES && chain(2048) > MAX_QUAD_BYTES);
    }
}
