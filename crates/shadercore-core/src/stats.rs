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
}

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
        }
    }

    #[inline(always)]
    pub fn issue(&mut self, opcode: Opcode, active: u32) {
        self.issued += 1;
        self.lane_ops += active as u64;
        self.active_lanes_histogram[active as usize] += 1;
        self.opcodes[opcode as usize] += 1;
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
    }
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
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Branches {
    pub uniform: u64,
    pub divergent: u64,
}

impl Stats {
    pub fn from_counts(counts: &Counts, fragments: usize, lanes: usize, groups: usize) -> Stats {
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
        }
    }
}
