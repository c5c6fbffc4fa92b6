//! The core configuration file (`--config core.json`): every key optional,
//! named like the command-line flags with '_' for '-'.

use crate::json::{self, At, JsonError};
use shadercore_core::cycle::{limits, Scheduler, TexturePolicy};
use shadercore_texture::cache::CacheConfig;
use std::path::Path;

/// Parameters from a configuration file; `None` where the file is silent.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CoreFile {
    /// "functional" or "cycle".
    pub mode: Option<String>,
    pub lanes: Option<u64>,
    pub contexts: Option<u64>,
    pub register_file: Option<u64>,
    pub tex_latency: Option<u64>,
    /// `Some(None)` is "unbounded".
    pub tex_rate: Option<Option<u64>>,
    pub policy: Option<TexturePolicy>,
    pub scheduler: Option<Scheduler>,
    pub switch_cost: Option<u64>,
    pub launch_cost: Option<u64>,
    pub alu_latency: Option<u64>,
    pub max_issues: Option<u64>,
    /// The texture cache, when the file has a `"cache"` object.
    pub cache: Option<CacheConfig>,
}

pub const KEYS: [&str; 13] = [
    "cache",
    "mode",
    "lanes",
    "contexts",
    "register_file",
    "tex_latency",
    "tex_rate",
    "policy",
    "scheduler",
    "switch_cost",
    "launch_cost",
    "alu_latency",
    "max_issues",
];

pub fn load_core_config(path: &Path) -> Result<CoreFile, JsonError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| JsonError {
        file: file.clone(),
        path: String::new(),
        message: format!("cannot read the configuration: {e}"),
    })?;
    parse_core_config(&file, &text)
}

pub fn parse_core_config(file: &str, text: &str) -> Result<CoreFile, JsonError> {
    let root = json::parse(file, text)?;
    let at = At::root(file);
    let map = at.object(&root, &KEYS)?;
    let mut c = CoreFile::default();
    let uint = |key: &str, range: std::ops::RangeInclusive<u64>| -> Result<Option<u64>, JsonError> {
        map.get(key).map(|v| at.field(key).uint(v, range)).transpose()
    };
    c.lanes = uint("lanes", 8..=64)?;
    c.contexts = uint("contexts", limits::CONTEXTS)?;
    c.register_file = uint("register_file", limits::REGISTER_FILE)?;
    c.tex_latency = uint("tex_latency", limits::TEX_LATENCY)?;
    c.switch_cost = uint("switch_cost", limits::SWITCH_COST)?;
    c.launch_cost = uint("launch_cost", limits::LAUNCH_COST)?;
    c.alu_latency = uint("alu_latency", limits::ALU_LATENCY)?;
    c.max_issues = uint("max_issues", 1..=u64::MAX)?;
    if let Some(v) = map.get("mode") {
        c.mode = Some(at.field("mode").string(v, &["functional", "analytical", "sampled", "cycle"])?.to_string());
    }
    if let Some(v) = map.get("tex_rate") {
        let a = at.field("tex_rate");
        c.tex_rate = Some(match v {
            serde_json::Value::String(s) if s == "unbounded" => None,
            _ => Some(
                a.uint(v, limits::TEX_RATE)
                    .map_err(|_| a.expected("texels per cycle, 1..=65536, or \"unbounded\"", v))?,
            ),
        });
    }
    if let Some(v) = map.get("policy") {
        c.policy = Some(match at.field("policy").string(v, &["stall-on-issue", "scoreboard"])? {
            "stall-on-issue" => TexturePolicy::StallOnIssue,
            _ => TexturePolicy::Scoreboard,
        });
    }
    if let Some(v) = map.get("scheduler") {
        c.scheduler = Some(match at.field("scheduler").string(v, &["lrr", "gto"])? {
            "lrr" => Scheduler::Lrr,
            _ => Scheduler::Gto,
        });
    }
    if let Some(v) = map.get("cache") {
        let cat = at.field("cache");
        if !v.is_null() {
            let cm = cat.object(v, &["tile", "sets", "ways", "hit_latency", "miss_latency"])?;
            let d = CacheConfig::default();
            let get = |k: &str, r: std::ops::RangeInclusive<u64>, dv: u64| -> Result<u64, JsonError> {
                cm.get(k).map(|x| cat.field(k).uint(x, r)).transpose().map(|o| o.unwrap_or(dv))
            };
            let cache = CacheConfig {
                tile: get("tile", 1..=64, d.tile as u64)? as u32,
                sets: get("sets", 1..=65_536, d.sets as u64)? as u32,
                ways: get("ways", 1..=64, d.ways as u64)? as u32,
                hit_latency: get("hit_latency", 1..=100_000, d.hit_latency)?,
                miss_latency: get("miss_latency", 1..=100_000, d.miss_latency)?,
            };
            cache.validate().map_err(|e| cat.err(e))?;
            c.cache = Some(cache);
        }
    }
    Ok(c)
}
