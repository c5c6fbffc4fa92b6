//! Exact counts of what the core did.

use serde::Serialize;
use shadercore_isa::Opcode;
use std::collections::BTreeMap;

/// Counts from executing a program; every figure is exact.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Counts {
    /// Instructions issued (each runs on all W lanes under the mask).
    pub issued: u64,
    /// Sum over issues of the active lanes.
    pub lane_ops: u64,
    /// `histogram[k]` issues had exactly k active lanes (0..=W).
    pub active_lanes_histogram: Vec<u64>,
    /// Issues per opcode, indexed like [`Opcode::ALL`].
    pub opcodes: Vec<u64>,
    /// `if`/`breakc` issues whose active lanes all agreed.
    pub branches_uniform: u64,
    /// `if`/`breakc` issues whose active lanes disagreed.
    pub branches_divergent: u64,
    /// Texels read by the texture unit.
    pub texels: u64,
    /// `sample` issues with at least one active lane.
    pub texture_requests: u64,
    /// Fragments discarded by `kill`.
    pub killed: u64,
    /// Lane ops of helper lanes (included in `lane_ops`).
    pub helper_lane_ops: u64,
    /// Lane samples per [`SAMPLE_KINDS`] entry.
    pub samples: [u64; SAMPLE_KINDS.len()],
    /// Lane samples by LOD: `[0]` magnified, `[1 + k]` minified with floor(LOD) = k (k ≤ 15, more clamps to 15).
    pub lod_histogram: [u64; 17],
}

/// The kinds of lane samples counted: the filter (by the sampler) and the texture kind.
pub const SAMPLE_KINDS: [&str; 12] = [
    "nearest",
    "bilinear",
    "trilinear",
    "mixed",
    "cube_nearest",
    "cube_bilinear",
    "cube_trilinear",
    "cube_mixed",
    "compare_nearest",
    "compare_bilinear",
    "compare_trilinear",
    "compare_mixed",
];

impl Counts {
    pub fn new(lanes: usize) -> Counts {
        Counts {
            issued: 0,
            lane_ops: 0,
            active_lanes_histogram: vec![0; lanes + 1],
            opcodes: vec![0; Opcode::ALL.len()],
            branches_uniform: 0,
            branches_divergent: 0,
            texels: 0,
            texture_requests: 0,
            killed: 0,
            helper_lane_ops: 0,
            samples: [0; SAMPLE_KINDS.len()],
            lod_histogram: [0; 17],
        }
    }

    #[inline(always)]
    pub fn issue(&mut self, opcode: Opcode, mask: u64, helpers: u64) {
        self.issue_run(&[(opcode, 1)], 1, mask, helpers);
    }

    /// `len` issues under the same `mask`, of the instructions `opcodes` (each with its number).
    #[inline(always)]
    pub fn issue_run(&mut self, opcodes: &[(Opcode, u32)], len: u64, mask: u64, helpers: u64) {
        self.lanes_of(len, mask, helpers);
        self.issued += len;
        self.opcodes_of(opcodes, 1);
    }

    /// [`Counts::issue_run`] for a bundle of groups run side by side in one
    /// wider context, `groups` holding each group's lanes: each group whose
    /// lanes of `mask` are not all off issues the run, as it would alone.
    /// Exact for runs of ALU instructions, where a group that would be there
    /// alone is a group with a lane running ([`crate::exec::Context::bundling`]).
    #[inline]
    pub fn issue_run_grouped(&mut self, opcodes: &[(Opcode, u32)], len: u64, mask: u64, helpers: u64, groups: &Bundle) {
        let issuing = self.lanes_of_groups(len, mask, helpers, groups, mask);
        self.issued += len * issuing;
        self.opcodes_of(opcodes, issuing);
    }

    /// One issue of each of `ops`, all under `mask`.
    #[inline]
    pub fn issue_ops(&mut self, ops: &[crate::kernel::MicroOp], mask: u64, helpers: u64) {
        self.lanes_of(ops.len() as u64, mask, helpers);
        self.issued += ops.len() as u64;
        for op in ops {
            self.opcodes[op.opcode as usize] += 1;
        }
    }

    /// One issue in a bundle ([`Counts::issue_run_grouped`]) by the groups
    /// with a lane in `present`: those that, alone, would be at this
    /// instruction, even with every lane off (an `else` or `endif` that
    /// a group reaches after its lanes were killed).
    #[inline]
    pub fn issue_grouped(&mut self, opcode: Opcode, mask: u64, helpers: u64, groups: &Bundle, present: u64) {
        let issuing = self.lanes_of_groups(1, mask, helpers, groups, present);
        self.issued += issuing;
        self.opcodes[opcode as usize] += issuing;
    }

    /// The lane counts of `len` issues under `mask`.
    #[inline(always)]
    fn lanes_of(&mut self, len: u64, mask: u64, helpers: u64) {
        let active = mask.count_ones();
        self.lane_ops += len * active as u64;
        self.helper_lane_ops += len * (mask & helpers).count_ones() as u64;
        self.active_lanes_histogram[active as usize] += len;
    }

    /// [`Counts::lanes_of`] for each of `groups` with a lane in `present`,
    /// `len` issues under `mask`; returns how many groups that is. The lane
    /// sums are taken once over those groups' union; only the histogram
    /// needs each group's count, and not even that where the groups present
    /// are the whole groups `mask` is made of.
    #[inline(always)]
    fn lanes_of_groups(&mut self, len: u64, mask: u64, helpers: u64, groups: &Bundle, present: u64) -> u64 {
        if let Some((issuing, w)) = groups.whole(mask).filter(|_| groups.union & present == mask) {
            self.active_lanes_histogram[w as usize] += len * issuing;
            self.lane_ops += len * mask.count_ones() as u64;
            self.helper_lane_ops += len * (mask & helpers).count_ones() as u64;
            return issuing;
        }
        if groups.block_lanes == 8 {
            return self.lanes_of_bytes(len, mask, helpers, groups.union & present);
        }
        let mut issuing = 0;
        let mut lanes = 0;
        for &g in &groups.masks {
            if present & g != 0 {
                self.active_lanes_histogram[(mask & g).count_ones() as usize] += len;
                lanes |= g;
                issuing += 1;
            }
        }
        let active = mask & lanes;
        self.lane_ops += len * active.count_ones() as u64;
        self.helper_lane_ops += len * (active & helpers).count_ones() as u64;
        issuing
    }

    /// [`Counts::lanes_of_groups`] for groups that are the aligned bytes of
    /// the mask (8-lane groups bundled, the common case), with the groups'
    /// lanes in `present`: each byte's count at once (SWAR), and one
    /// histogram entry when every group issuing has the same count, as in a
    /// branch that splits each group alike.
    #[inline(always)]
    fn lanes_of_bytes(&mut self, len: u64, mask: u64, helpers: u64, present: u64) -> u64 {
        const LOW: u64 = 0x0101_0101_0101_0101;
        // Bytes count at most 8, so adding 0x7f carries into no neighbour.
        let nonzero = |counts: u64| ((counts + 0x7f * LOW) >> 7) & LOW;
        let issuing = nonzero(byte_counts(present));
        if issuing == 0 {
            return 0;
        }
        let lanes = issuing * 0xff;
        let counts = byte_counts(mask) & lanes;
        let first = (counts >> issuing.trailing_zeros()) & 0xff;
        if counts == first * issuing {
            self.active_lanes_histogram[first as usize] += len * issuing.count_ones() as u64;
        } else {
            let mut bytes = issuing;
            while bytes != 0 {
                let at = bytes.trailing_zeros();
                bytes &= bytes - 1;
                self.active_lanes_histogram[((counts >> at) & 0xff) as usize] += len;
            }
        }
        let active = mask & lanes;
        self.lane_ops += len * active.count_ones() as u64;
        self.helper_lane_ops += len * (active & helpers).count_ones() as u64;
        issuing.count_ones() as u64
    }

    /// A branch under `exec` that `taken` of its lanes take: uniform when
    /// all or none do.
    #[inline(always)]
    pub fn branch(&mut self, taken: u64, exec: u64) {
        if taken == 0 || taken == exec {
            self.branches_uniform += 1;
        } else {
            self.branches_divergent += 1;
        }
    }

    /// [`Counts::branch`] for each of `groups` with a lane running, on its
    /// own lanes: all uniform where both masks are made of whole groups.
    #[inline]
    pub fn branch_grouped(&mut self, taken: u64, exec: u64, groups: &Bundle) {
        if let (Some((running, _)), Some(_)) = (groups.whole(exec), groups.whole(taken)) {
            self.branches_uniform += running;
            return;
        }
        for &g in &groups.masks {
            if exec & g != 0 {
                self.branch(taken & g, exec & g);
            }
        }
    }

    /// The opcode counts of `times` issues of the run `opcodes`.
    #[inline(always)]
    fn opcodes_of(&mut self, opcodes: &[(Opcode, u32)], times: u64) {
        for &(opcode, n) in opcodes {
            self.opcodes[opcode as usize] += n as u64 * times;
        }
    }

    /// How many of `groups` (lane masks) have a lane on in `mask`: in a
    /// bundle each group makes its own request of the texture unit.
    #[inline]
    pub fn groups_in(mask: u64, groups: &[u64]) -> u64 {
        groups.iter().filter(|&&g| mask & g != 0).count() as u64
    }

    /// The [`SAMPLE_KINDS`] index of a sampler on a texture.
    pub fn sample_kind(sampler: &shadercore_texture::Sampler, kind: shadercore_texture::TextureKind) -> usize {
        // SAMPLE_KINDS lists the filter kinds in declaration order, per texture kind.
        let filter = sampler.filter_kind() as usize;
        let texture = if kind == shadercore_texture::TextureKind::Cube {
            1
        } else if sampler.compare.is_some() {
            2
        } else {
            0
        };
        texture * 4 + filter
    }

    #[inline(always)]
    pub fn record_sample(&mut self, kind: usize, minified: bool, lod: f32) {
        self.record_samples(kind, minified, lod, 1);
    }

    /// `n` samples of one kind, all in the LOD bucket of `lod`.
    #[inline]
    pub fn record_samples(&mut self, kind: usize, minified: bool, lod: f32, n: u64) {
        self.samples[kind] += n;
        let bucket = if minified { 1 + (lod.floor().clamp(0.0, 15.0) as usize) } else { 0 };
        self.lod_histogram[bucket] += n;
    }

    pub fn add(&mut self, other: &Counts) {
        self.issued += other.issued;
        self.lane_ops += other.lane_ops;
        for (a, b) in self.active_lanes_histogram.iter_mut().zip(&other.active_lanes_histogram) {
            *a += b;
        }
        for (a, b) in self.opcodes.iter_mut().zip(&other.opcodes) {
            *a += b;
        }
        self.branches_uniform += other.branches_uniform;
        self.branches_divergent += other.branches_divergent;
        self.texels += other.texels;
        self.texture_requests += other.texture_requests;
        self.killed += other.killed;
        self.helper_lane_ops += other.helper_lane_ops;
        for (a, b) in self.samples.iter_mut().zip(&other.samples) {
            *a += b;
        }
        for (a, b) in self.lod_histogram.iter_mut().zip(&other.lod_histogram) {
            *a += b;
        }
    }
}

/// The groups of a bundle of narrower groups run side by side in one wider
/// context ([`crate::exec::Context::bundling`]): each group's lanes
/// (disjoint), their union and, where the groups are the aligned blocks of
/// w lanes, what counts a mask made of whole groups without a loop.
#[derive(Clone, Debug, Default)]
pub struct Bundle {
    pub masks: Vec<u64>,
    /// The lanes of all the groups.
    pub union: u64,
    /// w for groups that are the aligned blocks of w lanes, else 0.
    block_lanes: u32,
    /// A bit at each block's first lane.
    block_lows: u64,
}

impl Bundle {
    pub fn new(masks: &[u64]) -> Bundle {
        let w = masks.first().map_or(0, |g| g.count_ones());
        let aligned =
            (1..64).contains(&w) && masks.iter().enumerate().all(|(k, &g)| g == ((1u64 << w) - 1) << (k as u32 * w));
        let (block_lanes, block_lows) =
            if aligned { (w, masks.iter().fold(0u64, |lows, &g| lows | (g & g.wrapping_neg()))) } else { (0, 0) };
        Bundle { masks: masks.to_vec(), union: masks.iter().fold(0, |u, &g| u | g), block_lanes, block_lows }
    }

    pub fn is_empty(&self) -> bool {
        self.masks.is_empty()
    }

    /// Whether `mask` is made of whole groups (each group's lanes all on or
    /// all off), for aligned blocks: then how many, and their width.
    #[inline(always)]
    fn whole(&self, mask: u64) -> Option<(u64, u32)> {
        let (w, lows) = (self.block_lanes, self.block_lows);
        // Each group's first lane spread over its block (no carries: a block
        // of w lanes times a w-bit run stays in the block).
        (w != 0 && mask == (mask & lows).wrapping_mul((1u64 << w) - 1)).then(|| ((mask & lows).count_ones() as u64, w))
    }
}

/// Each byte of `x`'s count of set bits, in that byte.
#[inline(always)]
fn byte_counts(x: u64) -> u64 {
    let x = x - ((x >> 1) & 0x5555_5555_5555_5555);
    let x = (x & 0x3333_3333_3333_3333) + ((x >> 2) & 0x3333_3333_3333_3333);
    (x + (x >> 4)) & 0x0f0f_0f0f_0f0f_0f0f
}

/// The statistics of a run, in the shape of the output contract.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stats {
    pub fragments: usize,
    pub lanes: usize,
    pub groups: usize,
    pub issued: u64,
    pub lane_ops: u64,
    /// lane_ops / (issued × lanes); 0 when nothing issued.
    pub simd_efficiency: f64,
    pub active_lanes_histogram: Vec<u64>,
    /// Issues per mnemonic (only opcodes that issued).
    pub opcodes: BTreeMap<String, u64>,
    pub branches: Branches,
    pub texels: u64,
    pub texture_requests: u64,
    pub killed: u64,
    /// Helper lanes loaded (pixels outside the image that quads need).
    pub helper_lanes: u64,
    /// Lane ops of helper lanes, included in `lane_ops`.
    pub helper_lane_ops: u64,
    /// Lane samples per kind (filter, and cube or comparison), only kinds used.
    pub samples: BTreeMap<String, u64>,
    /// Lane samples by level of detail: "magnified", or floor(LOD) of minified ones ("15" holds 15 and above).
    pub lod_histogram: BTreeMap<String, u64>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Branches {
    pub uniform: u64,
    pub divergent: u64,
}

impl Stats {
    /// Adds the counts of another run on the same lanes (a further draw of a scene).
    pub fn merge(&mut self, o: &Stats) {
        self.fragments += o.fragments;
        self.groups += o.groups;
        self.issued += o.issued;
        self.lane_ops += o.lane_ops;
        if self.active_lanes_histogram.len() < o.active_lanes_histogram.len() {
            self.active_lanes_histogram.resize(o.active_lanes_histogram.len(), 0);
        }
        for (a, b) in self.active_lanes_histogram.iter_mut().zip(&o.active_lanes_histogram) {
            *a += b;
        }
        for (k, v) in &o.opcodes {
            *self.opcodes.entry(k.clone()).or_default() += v;
        }
        self.branches.uniform += o.branches.uniform;
        self.branches.divergent += o.branches.divergent;
        self.texels += o.texels;
        self.texture_requests += o.texture_requests;
        self.killed += o.killed;
        self.helper_lanes += o.helper_lanes;
        self.helper_lane_ops += o.helper_lane_ops;
        for (k, v) in &o.samples {
            *self.samples.entry(k.clone()).or_default() += v;
        }
        for (k, v) in &o.lod_histogram {
            *self.lod_histogram.entry(k.clone()).or_default() += v;
        }
        self.simd_efficiency =
            if self.issued == 0 { 0.0 } else { self.lane_ops as f64 / (self.issued as f64 * self.lanes as f64) };
    }

    /// No work yet, on `lanes` lanes.
    pub fn empty(lanes: usize) -> Stats {
        Stats::from_counts(&Counts::new(lanes), 0, lanes, 0, 0)
    }

    pub fn from_counts(counts: &Counts, fragments: usize, lanes: usize, groups: usize, helper_lanes: u64) -> Stats {
        let simd_efficiency =
            if counts.issued == 0 { 0.0 } else { counts.lane_ops as f64 / (counts.issued as f64 * lanes as f64) };
        Stats {
            fragments,
            lanes,
            groups,
            issued: counts.issued,
            lane_ops: counts.lane_ops,
            simd_efficiency,
            active_lanes_histogram: counts.active_lanes_histogram.clone(),
            opcodes: Opcode::ALL
                .iter()
                .zip(&counts.opcodes)
                .filter(|(_, &n)| n > 0)
                .map(|(op, &n)| (op.mnemonic().to_string(), n))
                .collect(),
            branches: Branches { uniform: counts.branches_uniform, divergent: counts.branches_divergent },
            texels: counts.texels,
            texture_requests: counts.texture_requests,
            killed: counts.killed,
            helper_lanes,
            helper_lane_ops: counts.helper_lane_ops,
            samples: SAMPLE_KINDS
                .iter()
                .zip(&counts.samples)
                .filter(|(_, &n)| n > 0)
                .map(|(k, &n)| (k.to_string(), n))
                .collect(),
            lod_histogram: counts
                .lod_histogram
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(b, &n)| (if b == 0 { "magnified".to_string() } else { (b - 1).to_string() }, n))
                .collect(),
        }
    }
}
