//! The cycle-level core: one fetcher issues at most one instruction per cycle,
//! from one of several resident contexts, chosen by a scheduler; `sample`
//! results arrive after the texture latency, through a texture unit of finite
//! throughput; a context whose next instruction needs a pending result waits.
//!
//! The model decides only *when* each instruction issues. What it computes is
//! [`Context::step`], exactly as in functional mode, so outputs are identical.
//! Simulation cost follows issues, not cycles: stretches in which no context
//! can issue are skipped in one step, split at every event that changes why.

use crate::batch::Batch;
use crate::batch::Layout;
use crate::exec::{Context, ExecError, Issue};
use crate::kernel::Kernel;
use crate::run::{environment, helper_lanes, prepare_textures, Outputs, RunConfig, RunError};
use crate::stats::{Counts, Stats};
use serde::Serialize;
use shadercore_texture::cache::{Cache, CacheConfig, CacheStats};

/// How the fetcher picks the context that issues.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheduler {
    /// Loose round robin (GPGPU-Sim's `lrr`): priority starts at the slot after
    /// the one that issued last and passes to the next until one is ready.
    Lrr,
    /// Greedy then oldest: keep issuing from the context slot that issued
    /// last while it is ready (also with the next group loaded into it),
    /// otherwise from the ready slot holding the oldest group.
    Gto,
}

/// When a context waits for a texture result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TexturePolicy {
    /// Right after the `sample`, until its result arrives.
    StallOnIssue,
    /// Only when an instruction reads (or overwrites) a register still pending.
    Scoreboard,
}

/// The parameters of the timing model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CycleConfig {
    /// Context slots the core has (resident contexts may be fewer: see `register_file`).
    pub contexts: usize,
    /// Scalar registers per lane shared by all resident contexts.
    pub register_file: u32,
    /// Cycles from a `sample`'s issue to the earliest issue of an instruction reading its result, minus one.
    pub tex_latency: u64,
    /// Texels the texture unit reads per cycle; `None` is unbounded.
    pub tex_rate: Option<u64>,
    pub policy: TexturePolicy,
    pub scheduler: Scheduler,
    /// Cycles without issue when the fetcher switches to another context.
    pub switch_cost: u64,
    /// Cycles to load a new group into a free context slot.
    pub launch_cost: u64,
    /// Cycles from an ALU instruction's issue to the earliest issue of one that reads its result.
    pub alu_latency: u64,
    /// The texture cache, modelled only when set; then a request's latency is
    /// the cache's hit or miss latency instead of `tex_latency`.
    pub cache: Option<CacheConfig>,
}

impl Default for CycleConfig {
    fn default() -> CycleConfig {
        CycleConfig {
            contexts: 4,
            register_file: 256,
            tex_latency: 200,
            tex_rate: None,
            policy: TexturePolicy::Scoreboard,
            scheduler: Scheduler::Gto,
            switch_cost: 0,
            launch_cost: 0,
            alu_latency: 1,
            cache: None,
        }
    }
}

/// The accepted range of each parameter, for validation and help text.
pub mod limits {
    use std::ops::RangeInclusive;
    pub const CONTEXTS: RangeInclusive<u64> = 1..=64;
    pub const REGISTER_FILE: RangeInclusive<u64> = 1..=65_536;
    pub const TEX_LATENCY: RangeInclusive<u64> = 1..=100_000;
    pub const TEX_RATE: RangeInclusive<u64> = 1..=65_536;
    pub const SWITCH_COST: RangeInclusive<u64> = 0..=10_000;
    pub const LAUNCH_COST: RangeInclusive<u64> = 0..=100_000;
    pub const ALU_LATENCY: RangeInclusive<u64> = 1..=1_000;
}

impl CycleConfig {
    /// Checks every parameter against its range; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let check = |name: &str, v: u64, r: std::ops::RangeInclusive<u64>| {
            if r.contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} must be {}..={}, found {v}", r.start(), r.end()))
            }
        };
        check("contexts", self.contexts as u64, limits::CONTEXTS)?;
        check("register_file", self.register_file as u64, limits::REGISTER_FILE)?;
        check("tex_latency", self.tex_latency, limits::TEX_LATENCY)?;
        if let Some(r) = self.tex_rate {
            check("tex_rate", r, limits::TEX_RATE)?;
        }
        check("switch_cost", self.switch_cost, limits::SWITCH_COST)?;
        check("launch_cost", self.launch_cost, limits::LAUNCH_COST)?;
        check("alu_latency", self.alu_latency, limits::ALU_LATENCY)?;
        match &self.cache {
            Some(c) => c.validate(),
            None => Ok(()),
        }
    }

    /// Registers one context of `kernel` needs: its temporaries (at least one).
    pub fn registers_per_context(kernel: &Kernel) -> u32 {
        (kernel.temp_registers as u32).max(1)
    }

    /// Resident contexts: min(contexts, floor(register_file / registers per context)).
    pub fn resident_contexts(&self, kernel: &Kernel) -> usize {
        let fit = (self.register_file / Self::registers_per_context(kernel)) as usize;
        self.contexts.min(fit)
    }
}

/// Why a cycle issued nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StallReason {
    /// Every resident context waits on a texture result that is still in flight.
    TextureWait,
    /// ...and the result is late because the texture unit was busy with earlier requests.
    TextureQueue,
    /// Every resident context waits on an ALU result (only with alu_latency > 1).
    AluWait,
    /// The tail: fewer groups left than context slots, and the busy ones wait.
    Drain,
    /// A context slot is loading its next group.
    Launch,
    /// The fetcher is switching to another context.
    Switch,
}

pub const STALL_REASONS: [StallReason; 6] = [
    StallReason::TextureWait,
    StallReason::TextureQueue,
    StallReason::AluWait,
    StallReason::Drain,
    StallReason::Launch,
    StallReason::Switch,
];

/// Cycles without an issue, split by reason; they sum to cycles − issued.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct StallCycles {
    pub texture_wait: u64,
    pub texture_queue: u64,
    pub alu_wait: u64,
    pub drain: u64,
    pub launch: u64,
    pub switch: u64,
}

impl StallCycles {
    pub fn add(&mut self, reason: StallReason, cycles: u64) {
        match reason {
            StallReason::TextureWait => self.texture_wait += cycles,
            StallReason::TextureQueue => self.texture_queue += cycles,
            StallReason::AluWait => self.alu_wait += cycles,
            StallReason::Drain => self.drain += cycles,
            StallReason::Launch => self.launch += cycles,
            StallReason::Switch => self.switch += cycles,
        }
    }

    pub fn total(&self) -> u64 {
        self.texture_wait + self.texture_queue + self.alu_wait + self.drain + self.launch + self.switch
    }
}

/// What cycle mode adds to the statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CycleStats {
    pub cycles: u64,
    /// Resident contexts (for several draws in sequence: the most any draw had).
    pub contexts: usize,
    /// Registers per context (for several draws: the most any draw had).
    pub registers_per_context: u32,
    /// For several draws in sequence whose programs fit different numbers of
    /// contexts: each draw's `[contexts, registers_per_context]`, in order
    /// (empty when every draw had the same).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub residency_per_draw: Vec<[u32; 2]>,
    /// Runs merged into these figures (1 for a single run).
    #[serde(skip)]
    pub draws: usize,
    /// issued / cycles.
    pub issue_utilization: f64,
    /// lane_ops / (cycles × lanes).
    pub alu_utilization: f64,
    pub stall_cycles: StallCycles,
    /// Issues per context slot.
    pub context_issued: Vec<u64>,
    /// Hits and misses, when the cache is modelled.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cache: Option<CacheStats>,
    pub config: CycleConfig,
}

impl CycleStats {
    /// Appends another run that followed this one on the same core (a further draw).
    pub fn merge(&mut self, o: &CycleStats, lanes: usize, issued: u64, lane_ops: u64) {
        self.cycles += o.cycles;
        let mine = [self.contexts as u32, self.registers_per_context];
        let theirs = [o.contexts as u32, o.registers_per_context];
        if self.residency_per_draw.is_empty() && theirs != mine {
            // The first draw that differs: every earlier one had this run's residency.
            self.residency_per_draw = vec![mine; self.draws];
        }
        if !self.residency_per_draw.is_empty() {
            self.residency_per_draw.push(theirs);
        }
        self.draws += 1;
        self.contexts = self.contexts.max(o.contexts);
        self.registers_per_context = self.registers_per_context.max(o.registers_per_context);
        let s = &mut self.stall_cycles;
        let t = &o.stall_cycles;
        s.texture_wait += t.texture_wait;
        s.texture_queue += t.texture_queue;
        s.alu_wait += t.alu_wait;
        s.drain += t.drain;
        s.launch += t.launch;
        s.switch += t.switch;
        if self.context_issued.len() < o.context_issued.len() {
            self.context_issued.resize(o.context_issued.len(), 0);
        }
        for (a, b) in self.context_issued.iter_mut().zip(&o.context_issued) {
            *a += b;
        }
        if let (Some(a), Some(b)) = (&mut self.cache, &o.cache) {
            a.accesses += b.accesses;
            a.hits += b.hits;
            a.misses += b.misses;
            a.requests += b.requests;
            a.requests_missed += b.requests_missed;
        }
        // Utilizations of the whole sequence, from its totals.
        self.issue_utilization = if self.cycles == 0 { 0.0 } else { issued as f64 / self.cycles as f64 };
        self.alu_utilization =
            if self.cycles == 0 { 0.0 } else { lane_ops as f64 / (self.cycles as f64 * lanes as f64) };
    }
}

/// Watches a cycle-level run (for traces); every method has an empty default.
pub trait Observer {
    /// The runs that follow are draw `draw` of a render (each draw's run counts its
    /// cycles from 0); a single run never calls it, so its events belong to draw 0.
    fn draw(&mut self, _draw: usize) {}
    /// `slot` issued at `cycle` an instruction of group `group`.
    fn issue(&mut self, _cycle: u64, _slot: usize, _group: usize, _issue: &Issue) {}
    /// No issue in `from..to`, for `reason`.
    fn stall(&mut self, _from: u64, _to: u64, _reason: StallReason) {}
    /// A `sample` from `slot` at `issued` enters the texture unit at `start`; its result is ready at `ready`.
    fn texture(&mut self, _slot: usize, _issued: u64, _start: u64, _ready: u64) {}
    /// `slot` starts loading `group` at `at`; it can issue from `ready`.
    fn launch(&mut self, _slot: usize, _group: usize, _at: u64, _ready: u64) {}
    /// `slot` finished `group`: its last instruction issued, all its results land at `at`.
    fn finish(&mut self, _slot: usize, _group: usize, _at: u64) {}
    /// `slot`'s next instruction cannot issue in `from..until`: it waits on a texture
    /// result (`on_texture`; the part from `unqueued` on is the texture unit's queue)
    /// or on an ALU result.
    fn wait(&mut self, _slot: usize, _from: u64, _until: u64, _unqueued: u64, _on_texture: bool) {}
    /// Whether every issue goes through the core's general path, one a
    /// cycle, instead of stretches of ALU issues from one context run in one
    /// go. Results, figures and events are the same either way: this is the
    /// reference the tests hold the stretches to.
    fn one_issue_at_a_time(&self) -> bool {
        false
    }
}

/// An observer that watches nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum SlotState {
    /// Running a group.
    Running,
    /// Finished a group; free at `free_at` (when its pending results have landed).
    Draining { free_at: u64 },
    /// No group left for it.
    Empty,
}

struct Slot {
    ctx: Context,
    state: SlotState,
    /// When each register's pending value lands.
    reg_ready: Vec<u64>,
    /// When it would land with an idle texture unit (for the queue/wait split).
    reg_unqueued: Vec<u64>,
    /// Whether the pending value comes from the texture unit (else from an ALU).
    reg_texture: Vec<bool>,
    /// The group's launch cost ends here.
    launch_until: u64,
    /// Set by stall-on-issue: no issue before this cycle.
    block_until: u64,
    block_unqueued: u64,
    /// Earliest issue of the next instruction (valid while running).
    ready_at: u64,
    ready_unqueued: u64,
    /// The next instruction waits on a texture (true) or an ALU result (false).
    waits_on_texture: bool,
    /// Load order of the group it holds, for greedy-then-oldest.
    age: u64,
    issued: u64,
}

impl Slot {
    fn pending_until(&self) -> u64 {
        self.reg_ready.iter().copied().max().unwrap_or(0).max(self.block_until)
    }
}

/// The texture unit's queue: texels stream through at `rate` per cycle.
struct TextureUnit {
    rate: Option<u64>,
    latency: u64,
    /// When the unit is free, in texel-times (cycles × rate).
    free_tx: u128,
}

impl TextureUnit {
    /// A request of `texels` issued at `t` whose data takes `latency` cycles:
    /// (start cycle, ready cycle, ready cycle with an idle unit).
    fn request(&mut self, t: u64, texels: u64, latency: u64) -> (u64, u64, u64) {
        self.latency = latency;
        let earliest = t + 1 + self.latency;
        let Some(rate) = self.rate else { return (t, earliest, earliest) };
        let r = rate as u128;
        let arrive = t as u128 * r;
        let start = self.free_tx.max(arrive);
        let end = start + texels as u128;
        self.free_tx = end;
        let ceil = |x: u128| x.div_ceil(r) as u64;
        let unqueued = earliest.max(ceil(arrive + texels as u128) + self.latency);
        let ready = earliest.max(ceil(end) + self.latency);
        (ceil(start), ready, unqueued)
    }
}

/// The result of a cycle-level run.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleResult {
    pub outputs: Outputs,
    pub stats: Stats,
    pub cycle: CycleStats,
}

/// Runs `kernel` over `batch` on the cycle-level core.
pub fn run_cycle(
    kernel: &Kernel,
    batch: &Batch,
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
) -> Result<CycleResult, RunError> {
    run_cycle_groups(kernel, batch, run, config, observer, None)
}

/// [`run_cycle`] over groups `range` only (all groups for `None`), as if the
/// batch held just those: the sampled fidelity mode simulates chunks this way.
/// A run over a range is for timing: it stores no outputs (they are empty).
pub fn run_cycle_groups(
    kernel: &Kernel,
    batch: &Batch,
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
    range: Option<std::ops::Range<usize>>,
) -> Result<CycleResult, RunError> {
    let prepared = prepare_textures(kernel, batch)?;
    run_cycle_prepared(kernel, batch, &prepared, run, config, observer, range)
}

/// [`run_cycle_groups`] with the textures already prepared ([`prepare_textures`]),
/// so that many runs over parts of one batch build the mip chains once.
pub fn run_cycle_prepared(
    kernel: &Kernel,
    batch: &Batch,
    prepared: &[Option<shadercore_texture::Texture>],
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
    range: Option<std::ops::Range<usize>>,
) -> Result<CycleResult, RunError> {
    config.validate().map_err(RunError::Config)?;
    let mut env = environment(batch, prepared);
    if let Some(c) = &config.cache {
        env.collect_lines = true;
        env.tile = c.tile;
    }
    let lanes = run.lanes;
    let n = batch.fragments;
    let layout = Layout::new(batch, lanes);
    // A partial run (a sample's chunk) is for timing only: it stores no outputs.
    let store = range.is_none();
    let range = range.unwrap_or(0..layout.groups);
    let groups = range.end.min(layout.groups);
    let kept = if store { n } else { 0 };
    let mut stream = BatchStream {
        batch,
        layout: &layout,
        next: range.start,
        end: groups,
        store,
        outputs: Outputs {
            registers: kernel.outputs.clone(),
            values: vec![vec![0.0; kept]; kernel.outputs.len()],
            killed: vec![false; kept],
        },
    };
    let (counts, cycle) = simulate(kernel, &env, run, config, observer, &mut stream)?;
    let whole = range.start == 0 && groups == layout.groups;
    let stats = Stats::from_counts(
        &counts,
        if whole { n - batch.quad_helpers.as_ref().map_or(0, |h| h.iter().filter(|&&x| x).count()) } else { 0 },
        lanes,
        groups - range.start.min(groups),
        if whole { helper_lanes(&layout, batch) } else { 0 },
    );
    Ok(CycleResult { outputs: stream.outputs, stats, cycle })
}

/// Where the cycle-level core gets its groups from, one at a time as
/// context slots free up, and where a finished group's results go.
pub trait GroupStream {
    /// Loads the next group into `ctx` and returns its number, or `None`
    /// when there are no more.
    fn load_next(&mut self, ctx: &mut Context, kernel: &Kernel) -> Option<usize>;
    /// `ctx` has finished group `group`: take its results.
    fn finish(&mut self, ctx: &Context, kernel: &Kernel, group: usize);
}

/// The groups of a batch, in order.
struct BatchStream<'a> {
    batch: &'a Batch,
    layout: &'a Layout,
    next: usize,
    end: usize,
    store: bool,
    outputs: Outputs,
}

impl GroupStream for BatchStream<'_> {
    fn load_next(&mut self, ctx: &mut Context, kernel: &Kernel) -> Option<usize> {
        if self.next >= self.end {
            return None;
        }
        let g = self.next;
        ctx.load(kernel, self.batch, self.layout, g);
        self.next += 1;
        Some(g)
    }

    fn finish(&mut self, ctx: &Context, kernel: &Kernel, _group: usize) {
        if self.store {
            ctx.store(kernel, &mut self.outputs.values, &mut self.outputs.killed);
        }
    }
}

/// Runs the cycle-level core over the groups of `stream` until it is empty
/// and the last result has landed: the exact counts and the cycle figures.
pub fn simulate(
    kernel: &Kernel,
    env: &crate::exec::Env,
    run: &RunConfig,
    config: &CycleConfig,
    observer: &mut impl Observer,
    stream: &mut impl GroupStream,
) -> Result<(Counts, CycleStats), RunError> {
    config.validate().map_err(RunError::Config)?;
    let lanes = run.lanes;
    if kernel.ops.is_empty() {
        // Nothing to issue: no cycles pass; every group still hands back its (zero) outputs.
        let mut ctx = Context::with_precision(kernel, lanes, run.max_issues, run.precision);
        while let Some(g) = stream.load_next(&mut ctx, kernel) {
            stream.finish(&ctx, kernel, g);
        }
        let resident = config.resident_contexts(kernel).max(1);
        let cycle = CycleStats {
            cycles: 0,
            contexts: resident,
            registers_per_context: CycleConfig::registers_per_context(kernel),
            issue_utilization: 0.0,
            alu_utilization: 0.0,
            stall_cycles: StallCycles::default(),
            context_issued: vec![0; resident],
            cache: config.cache.map(|_| CacheStats::default()),
            config: *config,
            residency_per_draw: Vec::new(),
            draws: 1,
        };
        return Ok((Counts::new(lanes), cycle));
    }
    let mut cache = config.cache.map(Cache::new);
    let resident = config.resident_contexts(kernel);
    if resident == 0 {
        return Err(RunError::Config(format!(
            "the program needs {} registers per context, more than the register file's {}",
            CycleConfig::registers_per_context(kernel),
            config.register_file
        )));
    }
    let mut counts = Counts::new(lanes);
    let mut stalls = StallCycles::default();
    let mut unit = TextureUnit { rate: config.tex_rate, latency: config.tex_latency, free_tx: 0 };
    let nslots = kernel.slots();
    let mut slots: Vec<Slot> = (0..resident)
        .map(|_| Slot {
            ctx: Context::with_precision(kernel, lanes, run.max_issues, run.precision),
            state: SlotState::Empty,
            reg_ready: vec![0; nslots],
            reg_unqueued: vec![0; nslots],
            reg_texture: vec![false; nslots],
            launch_until: 0,
            block_until: 0,
            block_unqueued: 0,
            ready_at: 0,
            ready_unqueued: 0,
            waits_on_texture: false,
            age: 0,
            issued: 0,
        })
        .collect();

    // Loads the stream's next group into a slot (false: the stream is empty).
    let load = |slot: &mut Slot,
                slot_index: usize,
                at: u64,
                stream: &mut dyn FnMut(&mut Context) -> Option<usize>,
                observer: &mut dyn FnMut(usize, usize, u64, u64)|
     -> bool {
        let Some(group) = stream(&mut slot.ctx) else { return false };
        slot.state = SlotState::Running;
        slot.reg_ready.fill(0);
        slot.reg_unqueued.fill(0);
        slot.reg_texture.fill(false);
        slot.launch_until = at + config.launch_cost;
        slot.block_until = 0;
        slot.block_unqueued = 0;
        slot.ready_at = at + config.launch_cost;
        slot.ready_unqueued = slot.ready_at;
        slot.waits_on_texture = false;
        slot.age = group as u64;
        observer(slot_index, group, at, slot.ready_at);
        true
    };
    for (i, slot) in slots.iter_mut().enumerate() {
        if !load(slot, i, 0, &mut |ctx| stream.load_next(ctx, kernel), &mut |s, g, a, r| observer.launch(s, g, a, r)) {
            break;
        }
    }

    let mut now: u64 = 0;
    let mut last: Option<usize> = None;
    loop {
        // Free the slots whose group has finished, and load the next groups.
        for (i, slot) in slots.iter_mut().enumerate() {
            if let SlotState::Draining { free_at } = slot.state {
                if free_at <= now
                    && !load(slot, i, free_at, &mut |ctx| stream.load_next(ctx, kernel), &mut |s, g, a, r| {
                        observer.launch(s, g, a, r)
                    })
                {
                    slot.state = SlotState::Empty;
                }
            }
        }
        let rr_start = last.map_or(0, |l| (l + 1) % slots.len());
        let chosen = pick(&slots, now, config.scheduler, last, rr_start);
        let Some(i) = chosen else {
            // Nobody can issue: skip to the next event.
            let mut next = u64::MAX;
            for s in &slots {
                match s.state {
                    SlotState::Running => next = next.min(s.ready_at),
                    SlotState::Draining { free_at } => next = next.min(free_at),
                    SlotState::Empty => {}
                }
            }
            if next == u64::MAX {
                break;
            }
            attribute(&slots, now, next, &mut stalls, observer);
            now = next;
            continue;
        };
        if config.switch_cost > 0 && last.is_some_and(|l| l != i) {
            observer.stall(now, now + config.switch_cost, StallReason::Switch);
            stalls.switch += config.switch_cost;
            now += config.switch_cost;
        }
        // A stretch of ALU issues from this slot that nothing interrupts (no
        // load, no other slot's turn, no operand still pending) runs in one
        // go, with the cycles, counts and events of one issue at a time;
        // its last issue goes through the general path below.
        let stretch = if observer.one_issue_at_a_time() { 1 } else { alu_stretch(&mut slots, i, now, kernel, config) };
        let slot = &mut slots[i];
        let group = slot.ctx.group();
        if stretch > 1 {
            let (start, mask) = (slot.ctx.pc(), slot.ctx.exec_mask());
            slot.ctx.step_alu(kernel, &mut counts, stretch - 1);
            for k in 0..stretch - 1 {
                observer.issue(now + k as u64, i, group, &Issue { pc: (start + k) as u32, mask, texels: 0 });
            }
            slot.issued += stretch as u64 - 1;
            now += stretch as u64 - 1;
        }
        let pc = slot.ctx.pc();
        let issue = slot.ctx.step(kernel, env, &mut counts).map_err(RunError::Exec)?;
        slot.issued += 1;
        observer.issue(now, i, group, &issue);
        let op = &kernel.ops[pc];
        if op.opcode.class() == shadercore_isa::OpClass::Tex {
            let latency = match &mut cache {
                Some(c) => c.request(slot.ctx.lines()),
                None => config.tex_latency,
            };
            let (start, ready, unqueued) = unit.request(now, issue.texels, latency);
            observer.texture(i, now, start, ready);
            for k in 0..4u16 {
                let r = (op.dst + k) as usize;
                slot.reg_ready[r] = ready;
                slot.reg_unqueued[r] = unqueued;
                slot.reg_texture[r] = true;
            }
            if config.policy == TexturePolicy::StallOnIssue {
                slot.block_until = ready;
                slot.block_unqueued = unqueued;
            }
        } else if op.opcode.has_destination() && config.alu_latency > 1 {
            slot.reg_ready[op.dst as usize] = now + config.alu_latency;
            slot.reg_unqueued[op.dst as usize] = now + config.alu_latency;
            slot.reg_texture[op.dst as usize] = false;
        }
        last = Some(i);
        if slot.ctx.finished() {
            stream.finish(&slot.ctx, kernel, group);
            let free_at = (now + 1).max(slot.pending_until());
            observer.finish(i, group, free_at);
            slot.state = SlotState::Draining { free_at };
        } else {
            update_ready(slot, kernel, now + 1);
            if slot.ready_at > now + 1 {
                observer.wait(i, now + 1, slot.ready_at, slot.ready_unqueued, slot.waits_on_texture);
            }
        }
        now += 1;
    }
    // The run ends when the last result has landed.
    let cycles = now;
    let cycle = CycleStats {
        cycles,
        contexts: resident,
        registers_per_context: CycleConfig::registers_per_context(kernel),
        issue_utilization: if cycles == 0 { 0.0 } else { counts.issued as f64 / cycles as f64 },
        alu_utilization: if cycles == 0 { 0.0 } else { counts.lane_ops as f64 / (cycles as f64 * lanes as f64) },
        stall_cycles: stalls,
        context_issued: slots.iter().map(|s| s.issued).collect(),
        cache: cache.map(|c| c.stats),
        config: *config,
        residency_per_draw: Vec::new(),
        draws: 1,
    };
    debug_assert_eq!(cycles, counts.issued + stalls.total());
    Ok((counts, cycle))
}

/// How many instructions slot `i`, picked at `now`, issues one a cycle
/// before anything else can happen (at least 1): ALU instructions only,
/// within the group's budget, before any draining slot frees (a load), before
/// any other slot gets ready under round robin (greedy-then-oldest keeps the
/// slot while it is ready), and before an operand still pending. Under an
/// ALU latency above 1 it marks the destinations it issues, as their issues
/// would.
fn alu_stretch(slots: &mut [Slot], i: usize, now: u64, kernel: &Kernel, config: &CycleConfig) -> usize {
    let pc = slots[i].ctx.pc();
    let run = kernel.blocks.alu_end(pc).saturating_sub(pc);
    if run < 2 {
        return 1;
    }
    let mut most = (run as u64).min(slots[i].ctx.issues_left());
    for (j, s) in slots.iter().enumerate() {
        let event = match s.state {
            _ if j == i => continue,
            SlotState::Draining { free_at } => free_at,
            SlotState::Running if config.scheduler == Scheduler::Lrr => s.ready_at,
            _ => continue,
        };
        most = most.min(event.saturating_sub(now));
    }
    let slot = &mut slots[i];
    // With one-cycle ALU results only texture results are ever pending:
    // where none lands after the next cycle, no operand can hold the stretch.
    if config.alu_latency == 1 && slot.reg_ready.iter().all(|&t| t <= now + 1) {
        return most as usize;
    }
    let mut k = 1usize;
    while (k as u64) < most {
        let (at, t) = (pc + k, now + k as u64);
        // The instruction before, issued at t - 1 (the general path marks the
        // stretch's last one again, the same way).
        let previous = &kernel.ops[at - 1];
        if config.alu_latency > 1 && previous.opcode.has_destination() {
            let d = previous.dst as usize;
            slot.reg_ready[d] = t - 1 + config.alu_latency;
            slot.reg_unqueued[d] = t - 1 + config.alu_latency;
            slot.reg_texture[d] = false;
        }
        if kernel.deps[at].as_slice().iter().any(|&r| slot.reg_ready[r as usize] > t) {
            break;
        }
        k += 1;
    }
    k
}

/// Recomputes when a running slot's next instruction can issue (not before `not_before`).
fn update_ready(slot: &mut Slot, kernel: &Kernel, not_before: u64) {
    let pc = slot.ctx.pc();
    let mut ready = not_before.max(slot.block_until);
    let mut unqueued = not_before.max(slot.block_unqueued);
    let mut on_texture = slot.block_until > not_before;
    for &r in kernel.deps[pc].as_slice() {
        let t = slot.reg_ready[r as usize];
        if t > ready {
            ready = t;
            on_texture = slot.reg_texture[r as usize];
        }
        unqueued = unqueued.max(slot.reg_unqueued[r as usize]);
    }
    slot.ready_at = ready;
    slot.ready_unqueued = unqueued.min(ready);
    slot.waits_on_texture = on_texture;
}

/// Picks the context that issues at `now`, if any is ready.
fn pick(slots: &[Slot], now: u64, scheduler: Scheduler, last: Option<usize>, rr_start: usize) -> Option<usize> {
    let ready = |s: &Slot| s.state == SlotState::Running && s.ready_at <= now;
    match scheduler {
        Scheduler::Lrr => (0..slots.len()).map(|k| (rr_start + k) % slots.len()).find(|&i| ready(&slots[i])),
        Scheduler::Gto => {
            // Greedy on the slot, also across the group boundary: the next group
            // loaded into a context continues its stream of instructions.
            if let Some(l) = last {
                if ready(&slots[l]) {
                    return Some(l);
                }
            }
            (0..slots.len()).filter(|&i| ready(&slots[i])).min_by_key(|&i| slots[i].age)
        }
    }
}

/// Splits the issue-free stretch `now..next` into stall reasons.
fn attribute(slots: &[Slot], now: u64, next: u64, stalls: &mut StallCycles, observer: &mut impl Observer) {
    let empty = slots.iter().any(|s| s.state == SlotState::Empty);
    let launching = slots.iter().any(|s| s.state == SlotState::Running && s.launch_until > now);
    let mut add = |from: u64, to: u64, reason: StallReason| {
        if to > from {
            stalls.add(reason, to - from);
            observer.stall(from, to, reason);
        }
    };
    if empty {
        return add(now, next, StallReason::Drain);
    }
    if launching {
        return add(now, next, StallReason::Launch);
    }
    // The context that becomes ready first ends the stretch; was it waiting on a texture or an ALU?
    let first =
        slots.iter().filter(|s| s.state == SlotState::Running && s.ready_at == next).min_by_key(|s| s.ready_unqueued);
    match first {
        Some(s) if s.waits_on_texture => {
            let split = s.ready_unqueued.clamp(now, next);
            add(now, split, StallReason::TextureWait);
            add(split, next, StallReason::TextureQueue);
        }
        Some(_) => add(now, next, StallReason::AluWait),
        // Only draining slots: their last texture results are in flight.
        None => add(now, next, StallReason::TextureWait),
    }
}

/// Runs a whole program in cycle mode (compile, bind, run) with no observer.
pub fn run_cycle_program(
    program: &shadercore_isa::Program,
    batch: &Batch,
    run: &RunConfig,
    config: &CycleConfig,
) -> Result<CycleResult, RunError> {
    batch.check().map_err(RunError::Batch)?;
    let kernel = Kernel::compile(program, batch).map_err(RunError::Program)?;
    run_cycle(&kernel, batch, run, config, &mut NoObserver)
}

impl From<ExecError> for RunError {
    fn from(e: ExecError) -> RunError {
        RunError::Exec(e)
    }
}
