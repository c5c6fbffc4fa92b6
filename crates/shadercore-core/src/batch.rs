//! A batch of fragments in memory: what the core runs a program on.
//! (Reading one from a file is the batch crate's job; the core knows no files.)

use crate::exec::CHUNK;
use shadercore_isa::{CONSTANTS, INPUT_REGISTERS, SAMPLERS, TEXTURES};
use shadercore_texture::{Sampler, Texture};

/// The largest batch accepted, in fragments.
pub const MAX_FRAGMENTS: usize = 1 << 28;

/// Fragments with their inputs, and the uniform state they are shaded with.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    pub fragments: usize,
    /// `inputs[k]` is register `vk` for every fragment; `None` reads 0.
    pub inputs: [Option<Vec<f32>>; INPUT_REGISTERS as usize],
    /// `cb0`; entries past its end read 0.
    pub constants: Vec<f32>,
    pub textures: [Option<Texture>; TEXTURES as usize],
    pub samplers: [Option<Sampler>; SAMPLERS as usize],
    /// Set when the fragments are an image's pixels, row-major.
    pub image_size: Option<(u32, u32)>,
    /// Set when the fragments already come in 2×2 quads (four consecutive
    /// fragments: top-left, top-right, bottom-left, bottom-right), as a
    /// rasterizer emits them; `true` marks a helper lane, which computes but
    /// writes no output. Takes precedence over `image_size` for the layout.
    pub quad_helpers: Option<Vec<bool>>,
}

impl Batch {
    /// An empty batch of `fragments` fragments.
    pub fn new(fragments: usize) -> Batch {
        Batch { fragments, ..Batch::default() }
    }

    /// Constant `i` (0 past the end of the buffer).
    pub fn constant(&self, i: usize) -> f32 {
        self.constants.get(i).copied().unwrap_or(0.0)
    }

    pub fn set_input(&mut self, register: usize, values: Vec<f32>) {
        self.inputs[register] = Some(values);
    }

    /// Checks internal consistency: every column has one value per fragment.
    pub fn check(&self) -> Result<(), String> {
        if self.fragments > MAX_FRAGMENTS {
            return Err(format!("{} fragments, more than the limit of {MAX_FRAGMENTS}", self.fragments));
        }
        for (k, column) in self.inputs.iter().enumerate() {
            if let Some(c) = column {
                if c.len() != self.fragments {
                    return Err(format!("input v{k} has {} values, expected {}", c.len(), self.fragments));
                }
            }
        }
        // An image's groups cover its pixels, each exactly once.
        if let (Some((w, h)), None) = (self.image_size, &self.quad_helpers) {
            let pixels = w as u64 * h as u64;
            if pixels != self.fragments as u64 {
                return Err(format!(
                    "a {w}x{h} image has {pixels} pixels, but the batch has {} fragments",
                    self.fragments
                ));
            }
        }
        if let Some(h) = &self.quad_helpers {
            if h.len() != self.fragments || !self.fragments.is_multiple_of(4) {
                return Err(format!(
                    "quad helpers: {} flags for {} fragments (fragments come in quads of 4)",
                    h.len(),
                    self.fragments
                ));
            }
        }
        if self.constants.len() > CONSTANTS as usize {
            return Err(format!("{} constants, but cb0 holds {CONSTANTS}", self.constants.len()));
        }
        Ok(())
    }
}

/// Where a lane's inputs come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LaneSource {
    /// A fragment of the batch, by index.
    Fragment(usize),
    /// A helper lane whose inputs are fragment `i` of the batch (a rasterizer's
    /// helper): it computes, but writes no output.
    HelperFragment(usize),
    /// A helper lane: a pixel outside the image that a 2×2 quad at an odd
    /// edge still needs for its derivatives. Its inputs are extrapolated
    /// linearly from the nearest pixels: Σ weight × input of fragment.
    /// It computes, but writes no output.
    Helper([(usize, f32); 3]),
    /// No fragment: the lane stays inactive.
    Empty,
}

/// Where a chunk's eight lanes come from in the batch, found once per group
/// so that inputs and outputs move in runs instead of lane by lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ChunkSource {
    /// Lanes 0..8 are fragments i..i + 8 (a list batch, or listed quads).
    Run(usize),
    /// Two side-by-side quads of an image: lanes 0 1 4 5 are fragments
    /// top..top + 4 of one row, lanes 2 3 6 7 bottom..bottom + 4 of the next.
    RowPair(usize, usize),
    /// Anything else (image edges, helpers, a partial chunk): lane by lane.
    Lanes,
}

/// A chunk of two side-by-side quads from its two rows of four pixels:
/// lanes 0 1 4 5 are the top row, 2 3 6 7 the bottom one (each quad's
/// top-left, top-right, bottom-left, bottom-right). The one statement of
/// that order, with [`split_row_pair`].
#[inline(always)]
pub fn interleave_rows<T: Copy>(top: &[T], bottom: &[T]) -> [T; 8] {
    [top[0], top[1], bottom[0], bottom[1], top[2], top[3], bottom[2], bottom[3]]
}

/// A chunk of two side-by-side quads as its top row and its bottom row of
/// four pixels (the inverse of [`interleave_rows`]).
#[inline(always)]
pub fn split_row_pair<T: Copy>(lanes: [T; 8]) -> ([T; 4], [T; 4]) {
    ([lanes[0], lanes[1], lanes[4], lanes[5]], [lanes[2], lanes[3], lanes[6], lanes[7]])
}

/// How a whole group lies in the batch ([`Layout::whole_group_span`]), so
/// that its inputs and outputs move as one or two runs per column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Span {
    /// The group is fragments first..first + lanes.
    Run(usize),
    /// The group is a rectangle two pixels high, its rows at top.. and
    /// bottom.., lanes/2 pixels each: chunk c is two side-by-side quads.
    Rows(usize, usize),
}

impl Span {
    /// Chunk `c`'s place in the batch.
    #[inline(always)]
    pub(crate) fn chunk(self, c: usize) -> ChunkSource {
        match self {
            Span::Run(first) => ChunkSource::Run(first + c * CHUNK),
            Span::Rows(top, bottom) => ChunkSource::RowPair(top + 4 * c, bottom + 4 * c),
        }
    }
}

impl ChunkSource {
    /// The fragments of the batch in the eight lanes of a `Run` or a
    /// `RowPair` chunk.
    #[inline(always)]
    pub(crate) fn fragments(self) -> Option<[usize; 8]> {
        match self {
            ChunkSource::Run(i) => Some(std::array::from_fn(|l| i + l)),
            ChunkSource::RowPair(t, b) => Some(interleave_rows(&[t, t + 1, t + 2, t + 3], &[b, b + 1, b + 2, b + 3])),
            ChunkSource::Lanes => None,
        }
    }

    /// The chunk whose eight lanes' sources are `lanes`, read lane by lane.
    pub(crate) fn of(lanes: &[LaneSource]) -> ChunkSource {
        let index = |l: usize| match lanes.get(l) {
            Some(LaneSource::Fragment(i) | LaneSource::HelperFragment(i)) => Some(*i),
            _ => None,
        };
        let (Some(first), true) = (index(0), lanes.len() == CHUNK) else {
            return ChunkSource::Lanes;
        };
        if (1..CHUNK).all(|l| index(l) == Some(first + l)) {
            return ChunkSource::Run(first);
        }
        if let Some(bottom) = index(2) {
            let row_pair = ChunkSource::RowPair(first, bottom).fragments().unwrap_or_default();
            if (bottom >= first + 4 || bottom + 4 <= first) && (0..CHUNK).all(|l| index(l) == Some(row_pair[l])) {
                return ChunkSource::RowPair(first, bottom);
            }
        }
        ChunkSource::Lanes
    }
}

/// How fragments map to the lanes of groups.
///
/// A plain list of fragments fills each group's lanes in order. A batch that
/// is an image (width × height) is cut into 2×2 quads of neighbouring pixels,
/// quads row-major over the image, and each group holds floor(W/4) whole
/// quads: lanes 4q..4q+3 are the quad's top-left, top-right, bottom-left and
/// bottom-right pixels. When W is not a multiple of 4 the last W mod 4 lanes
/// of every group stay empty; quads at an odd right or bottom edge are padded
/// with helper lanes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub lanes: usize,
    /// The image size when the lanes hold quads of an image.
    pub quads: Option<(u32, u32)>,
    /// The lanes hold quads the batch lists itself (a rasterizer's output).
    pub quad_list: bool,
    pub groups: usize,
    fragments: usize,
}

impl Layout {
    pub fn new(batch: &Batch, lanes: usize) -> Layout {
        if batch.quad_helpers.is_some() {
            let quads = batch.fragments.div_ceil(4);
            return Layout {
                lanes,
                quads: None,
                quad_list: true,
                groups: quads.div_ceil(lanes / 4),
                fragments: batch.fragments,
            };
        }
        match batch.image_size {
            Some((w, h)) if lanes >= 4 => {
                let quads = (w as usize).div_ceil(2) * (h as usize).div_ceil(2);
                let per_group = lanes / 4;
                Layout {
                    lanes,
                    quads: Some((w, h)),
                    quad_list: false,
                    groups: quads.div_ceil(per_group),
                    fragments: batch.fragments,
                }
            }
            _ => Layout {
                lanes,
                quads: None,
                quad_list: false,
                groups: batch.fragments.div_ceil(lanes),
                fragments: batch.fragments,
            },
        }
    }

    /// Lanes holding fragments or helpers in a full group.
    /// Whether lanes hold 2×2 quads (so derivatives exist).
    pub fn has_quads(&self) -> bool {
        self.quads.is_some() || self.quad_list
    }

    pub fn lanes_used(&self) -> usize {
        if self.has_quads() {
            self.lanes / 4 * 4
        } else {
            self.lanes
        }
    }

    /// The source of lane `lane` of group `group`.
    #[inline]
    pub fn source(&self, group: usize, lane: usize) -> LaneSource {
        self.source_with(group, lane, None)
    }

    /// Every lane's source in group `group`, into `out` (cleared first): the
    /// same as [`Layout::source_with`] lane by lane, with the quads inside an
    /// image found by stepping along the quad rows instead of dividing.
    pub fn sources_into(&self, group: usize, helpers: Option<&[bool]>, out: &mut Vec<LaneSource>) {
        out.clear();
        let Some((w, h)) = self.quads.filter(|_| !self.quad_list) else {
            out.extend((0..self.lanes).map(|lane| self.source_with(group, lane, helpers)));
            return;
        };
        let (w, h) = (w as usize, h as usize);
        let per_group = self.lanes / 4;
        let qw = w.div_ceil(2);
        let q0 = group * per_group;
        let (mut qx, mut qy) = (q0 % qw, q0 / qw);
        for quad in 0..per_group {
            let (x, y) = (2 * qx, 2 * qy);
            if x + 1 < w && y + 1 < h {
                let top = y * w + x;
                let bottom = top + w;
                out.extend([top, top + 1, bottom, bottom + 1].map(LaneSource::Fragment));
            } else {
                out.extend((4 * quad..4 * quad + 4).map(|lane| self.source_with(group, lane, helpers)));
            }
            qx += 1;
            if qx == qw {
                (qx, qy) = (0, qy + 1);
            }
        }
        out.extend((per_group * 4..self.lanes).map(|_| LaneSource::Empty));
    }

    /// The span of the common group whose every lane is a fragment: a full
    /// group of a list, a full group of a quad list without a helper lane
    /// (`helpers`, the batch's `quad_helpers`), or a group of an image inside
    /// one quad row, away from the odd edges (lanes a multiple of 8, so every
    /// chunk is whole).
    /// None for any other group, which [`Layout::sources_into`] lays out
    /// lane by lane (a group that wraps a quad row among them: its chunks are
    /// still runs and row pairs, found by [`ChunkSource::of`]).
    pub(crate) fn whole_group_span(&self, group: usize, helpers: Option<&[bool]>) -> Option<Span> {
        let lanes = self.lanes;
        if !lanes.is_multiple_of(CHUNK) {
            return None;
        }
        if self.quad_list {
            // A quad list's group is its lanes/4 quads in order, fragments
            // group·lanes.. (`source_with`): a run, where no lane is a helper.
            let first = group * lanes;
            let fragments_only =
                helpers.is_none_or(|h| h.get(first..first + lanes).is_some_and(|group| !group.contains(&true)));
            return (first + lanes <= self.fragments && fragments_only).then_some(Span::Run(first));
        }
        let Some((w, h)) = self.quads else {
            let first = group * lanes;
            return (first + lanes <= self.fragments).then_some(Span::Run(first));
        };
        let (w, h) = (w as usize, h as usize);
        // Quad (qx, qy) is inside when qx < w/2 and qy < h/2; the group's
        // lanes/4 quads start at quad q0.
        let q0 = group * (lanes / 4);
        let (qx, qy) = (q0 % w.div_ceil(2), q0 / w.div_ceil(2));
        if qx + lanes / 4 > w / 2 || qy >= h / 2 {
            return None;
        }
        let top = 2 * qy * w + 2 * qx;
        Some(Span::Rows(top, top + w))
    }

    /// [`Layout::source`] for a batch with `quad_helpers`.
    #[inline]
    pub fn source_with(&self, group: usize, lane: usize, helpers: Option<&[bool]>) -> LaneSource {
        if self.quad_list {
            let per_group = self.lanes / 4;
            if lane >= per_group * 4 {
                return LaneSource::Empty;
            }
            let i = (group * per_group + lane / 4) * 4 + lane % 4;
            return match helpers.and_then(|h| h.get(i)) {
                _ if i >= self.fragments => LaneSource::Empty,
                Some(true) => LaneSource::HelperFragment(i),
                _ => LaneSource::Fragment(i),
            };
        }
        let Some((w, h)) = self.quads else {
            let i = group * self.lanes + lane;
            return if i < self.fragments { LaneSource::Fragment(i) } else { LaneSource::Empty };
        };
        let per_group = self.lanes / 4;
        if lane >= per_group * 4 {
            return LaneSource::Empty;
        }
        let (w, h) = (w as usize, h as usize);
        let qw = w.div_ceil(2);
        let q = group * per_group + lane / 4;
        if q >= qw * h.div_ceil(2) {
            return LaneSource::Empty;
        }
        let k = lane % 4;
        let x = 2 * (q % qw) + (k & 1);
        let y = 2 * (q / qw) + (k >> 1);
        let at = |x: usize, y: usize| y * w + x;
        match (x < w, y < h) {
            (true, true) => LaneSource::Fragment(at(x, y)),
            // Outside on one axis: 2·near − far along it (a copy when the image is 1 wide).
            (false, true) => {
                let far = if w >= 2 { at(w - 2, y) } else { at(w - 1, y) };
                LaneSource::Helper([(at(w - 1, y), 2.0), (far, -1.0), (0, 0.0)])
            }
            (true, false) => {
                let far = if h >= 2 { at(x, h - 2) } else { at(x, h - 1) };
                LaneSource::Helper([(at(x, h - 1), 2.0), (far, -1.0), (0, 0.0)])
            }
            // The corner: near + (near − far_x) + (near − far_y).
            (false, false) => {
                let near = at(w - 1, h - 1);
                let fx = if w >= 2 { at(w - 2, h - 1) } else { near };
                let fy = if h >= 2 { at(w - 1, h - 2) } else { near };
                LaneSource::Helper([(near, 3.0), (fx, -1.0), (fy, -1.0)])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An image's size must give the batch's fragment count: its groups
    /// cover exactly its pixels, so a run writes every fragment.
    #[test]
    fn check_rejects_an_image_of_another_size() {
        for (w, h, n) in [(4, 4, 17), (4, 4, 15), (1, 1, 0), (70_000, 70_000, 64)] {
            let batch = Batch { image_size: Some((w, h)), ..Batch::new(n) };
            let err = batch.check().expect_err("the sizes differ");
            let pixels = w as u64 * h as u64;
            assert_eq!(err, format!("a {w}x{h} image has {pixels} pixels, but the batch has {n} fragments"));
        }
        assert_eq!(Batch { image_size: Some((3, 5)), ..Batch::new(15) }.check(), Ok(()));
    }

    /// `sources_into` steps along the quad rows; `source_with` divides for
    /// each lane. They agree on every lane of every group, at image sizes
    /// with odd edges and quad rows that end inside a group, at every width.
    #[test]
    fn sources_into_matches_source_with_lane_by_lane() {
        let mut out = Vec::new();
        for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3), (7, 5), (8, 8), (13, 7), (33, 17), (64, 3)] {
            for lanes in [4, 8, 12, 13, 16, 24, 64] {
                let batch = Batch { image_size: Some((w, h)), ..Batch::new((w * h) as usize) };
                let layout = Layout::new(&batch, lanes);
                for group in 0..layout.groups + 1 {
                    layout.sources_into(group, None, &mut out);
                    let want: Vec<LaneSource> = (0..lanes).map(|l| layout.source_with(group, l, None)).collect();
                    assert_eq!(out, want, "{w}x{h}, {lanes} lanes, group {group}");
                }
            }
        }
    }

    /// `whole_group_span` gives per chunk what `source_with` and
    /// [`ChunkSource::of`] find lane by lane, in each chunk's lane order
    /// ([`ChunkSource::fragments`]), for every group it takes, and takes
    /// every group it may: the full groups of a list, of a quad list where
    /// no lane is a helper (quad lists of 512 and 520 fragments, helpers
    /// scattered and in runs), and the groups of an image inside one quad row.
    #[test]
    fn whole_group_span_matches_source_with_and_chunk_of() {
        let (mut taken, mut left, mut wrapped, mut quad_list_spans) = (0, 0, 0, 0);
        // Lists one short of a whole group at 8, 16, 40 and 64 lanes, and one over.
        let images = [(2, 6), (4, 4), (7, 5), (8, 8), (9, 3), (16, 9), (33, 17), (64, 3), (40, 6)];
        let batches = images.map(|(w, h)| (Some((w, h)), (w * h) as usize, None)).into_iter();
        let lists = [(None, 511, None), (None, 519, None), (None, 513, None)];
        let helpers =
            |n: usize, every: usize| Some((0..n).map(|i| i % every == 0 || (200..230).contains(&i)).collect());
        let quad_lists =
            [(None, 512, helpers(512, 97)), (None, 520, helpers(520, 61)), (None, 512, Some(vec![false; 512]))];
        for (image, fragments, quad_helpers) in batches.chain(lists).chain(quad_lists) {
            for lanes in [8, 12, 16, 24, 40, 64] {
                let batch = Batch { image_size: image, quad_helpers: quad_helpers.clone(), ..Batch::new(fragments) };
                let helpers = batch.quad_helpers.as_deref();
                let layout = Layout::new(&batch, lanes);
                for group in 0..layout.groups + 1 {
                    let what = format!("{image:?}, {fragments} fragments, {lanes} lanes, group {group}");
                    let want: Vec<LaneSource> = (0..lanes).map(|l| layout.source_with(group, l, helpers)).collect();
                    let whole = lanes % CHUNK == 0 && want.iter().all(|s| matches!(s, LaneSource::Fragment(_)));
                    // A group of an image that wraps a quad row is whole but not a span.
                    let one_row = image.is_none_or(|(w, _)| {
                        let qw = (w as usize).div_ceil(2);
                        group * lanes / 4 / qw == ((group + 1) * lanes / 4 - 1) / qw
                    });
                    let Some(span) = layout.whole_group_span(group, helpers) else {
                        assert!(!(whole && one_row), "{what}: a whole group in one row left");
                        wrapped += (whole && !one_row) as usize;
                        left += 1;
                        continue;
                    };
                    taken += 1;
                    quad_list_spans += usize::from(helpers.is_some());
                    assert!(whole && one_row, "{what}: {span:?} taken");
                    for c in 0..lanes / CHUNK {
                        let lanes = &want[c * CHUNK..(c + 1) * CHUNK];
                        assert_eq!(span.chunk(c), ChunkSource::of(lanes), "{what}: chunk {c}");
                        let order: Vec<LaneSource> =
                            span.chunk(c).fragments().unwrap().map(LaneSource::Fragment).to_vec();
                        assert_eq!(order, lanes, "{what}: chunk {c}'s lane order");
                    }
                }
            }
        }
        assert!(
            taken > 100 && left > 100 && wrapped > 10 && quad_list_spans > 30,
            "{taken} taken ({quad_list_spans} of quad lists), {left} left, {wrapped} wrapped"
        );
    }
}
