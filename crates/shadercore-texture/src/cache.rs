//! An optional texture-cache model: texels stored in square tiles (one tile
//! per cache line), a set-associative cache with LRU replacement, and a hit
//! and a miss latency. Only the cycle-level core uses it, and only when the
//! configuration asks for it.

use serde::Serialize;

/// The cache's shape and latencies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CacheConfig {
    /// Side of a tile in texels; a line holds tile × tile texels.
    pub tile: u32,
    /// Number of sets.
    pub sets: u32,
    /// Lines per set.
    pub ways: u32,
    /// Latency of a request whose texels all hit.
    pub hit_latency: u64,
    /// Latency of a request with at least one missing line.
    pub miss_latency: u64,
}

impl Default for CacheConfig {
    fn default() -> CacheConfig {
        CacheConfig { tile: 4, sets: 64, ways: 4, hit_latency: 20, miss_latency: 200 }
    }
}

impl CacheConfig {
    pub fn validate(&self) -> Result<(), String> {
        let check = |name: &str, v: u64, lo: u64, hi: u64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("cache.{name} must be {lo}..={hi}, found {v}"))
            }
        };
        check("tile", self.tile as u64, 1, 64)?;
        if !self.tile.is_power_of_two() {
            return Err(format!("cache.tile must be a power of two, found {}", self.tile));
        }
        check("sets", self.sets as u64, 1, 65_536)?;
        check("ways", self.ways as u64, 1, 64)?;
        check("hit_latency", self.hit_latency, 1, 100_000)?;
        check("miss_latency", self.miss_latency, 1, 100_000)?;
        if self.miss_latency < self.hit_latency {
            return Err(format!(
                "cache.miss_latency ({}) must be at least cache.hit_latency ({})",
                self.miss_latency, self.hit_latency
            ));
        }
        Ok(())
    }

    /// Capacity in texels.
    pub fn texels(&self) -> u64 {
        self.tile as u64 * self.tile as u64 * self.sets as u64 * self.ways as u64
    }
}

/// The address of one tile: texture, face, level and tile coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Line(pub u64);

impl Line {
    pub fn new(texture: u8, face: u8, level: u8, tile_x: u32, tile_y: u32) -> Line {
        Line(
            (texture as u64) << 56
                | (face as u64) << 52
                | (level as u64) << 46
                | ((tile_y as u64) & 0x7f_ffff) << 23
                | (tile_x as u64 & 0x7f_ffff),
        )
    }
}

/// Hit and miss counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    pub accesses: u64,
    pub hits: u64,
    pub misses: u64,
    pub requests: u64,
    pub requests_missed: u64,
}

/// The cache state.
pub struct Cache {
    pub config: CacheConfig,
    /// `tags[set * ways + way]`, `u64::MAX` when empty.
    tags: Vec<u64>,
    /// Last-use stamps for LRU.
    stamps: Vec<u64>,
    clock: u64,
    pub stats: CacheStats,
}

impl Cache {
    pub fn new(config: CacheConfig) -> Cache {
        let n = config.sets as usize * config.ways as usize;
        Cache { config, tags: vec![u64::MAX; n], stamps: vec![0; n], clock: 0, stats: CacheStats::default() }
    }

    fn set_of(&self, line: Line) -> usize {
        // Mix the bits so that neighbouring tiles spread over the sets.
        let mut x = line.0;
        x ^= x >> 33;
        x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
        x ^= x >> 33;
        (x % self.config.sets as u64) as usize
    }

    /// Looks `line` up, filling it on a miss; returns whether it hit.
    pub fn access(&mut self, line: Line) -> bool {
        self.clock += 1;
        self.stats.accesses += 1;
        let ways = self.config.ways as usize;
        let base = self.set_of(line) * ways;
        let set = base..base + ways;
        if let Some(i) = set.clone().find(|&i| self.tags[i] == line.0) {
            self.stamps[i] = self.clock;
            self.stats.hits += 1;
            return true;
        }
        let victim = set.min_by_key(|&i| (self.tags[i] != u64::MAX, self.stamps[i])).unwrap_or(base);
        self.tags[victim] = line.0;
        self.stamps[victim] = self.clock;
        self.stats.misses += 1;
        false
    }

    /// Looks up every line of one request (deduplicated); returns its latency.
    pub fn request(&mut self, lines: &mut Vec<Line>) -> u64 {
        lines.sort_unstable();
        lines.dedup();
        let mut missed = false;
        for &l in lines.iter() {
            missed |= !self.access(l);
        }
        self.stats.requests += 1;
        self.stats.requests_missed += missed as u64;
        if missed {
            self.config.miss_latency
        } else {
            self.config.hit_latency
        }
    }
}
