//! Watching the core: a recorder of a cycle-level run, the terminal views
//! (one group's issues with lane masks, a timeline of the contexts), and the
//! Chrome Trace Event file that Perfetto and chrome://tracing open.

use serde_json::{json, Value};
use shadercore_core::cycle::{Observer, StallReason};
use shadercore_core::Issue;
use shadercore_isa::Program;
use std::fmt::Write;
use std::ops::Range;

/// More events than this and the trace must be narrowed to a window.
pub const MAX_TRACE_EVENTS: usize = 2_000_000;
/// The widest timeline the terminal view prints.
pub const MAX_TIMELINE_CYCLES: u64 = 400;

#[derive(Clone, Copy, Debug)]
pub struct IssueRecord {
    /// The draw of a render it belongs to (0 for a single run).
    pub draw: usize,
    pub cycle: u64,
    pub slot: usize,
    pub group: usize,
    pub pc: u32,
    pub mask: u64,
}

/// Records what a cycle-level run did inside a window of cycles, plus every
/// issue of one chosen group. Of a render's runs, one per draw, each counting
/// its cycles from 0, every event keeps the draw it came from (the first field),
/// so that its instructions are looked up in that draw's program.
pub struct Recorder {
    pub window: Range<u64>,
    pub group: usize,
    pub issues: Vec<IssueRecord>,
    pub group_issues: Vec<IssueRecord>,
    /// (draw, slot, from, until, unqueued, on_texture)
    pub waits: Vec<(usize, usize, u64, u64, u64, bool)>,
    /// (draw, from, to, reason)
    pub stalls: Vec<(usize, u64, u64, StallReason)>,
    /// (draw, slot, group, at, ready)
    pub launches: Vec<(usize, usize, usize, u64, u64)>,
    /// (draw, slot, group, last issue, free at)
    pub finishes: Vec<(usize, usize, usize, u64, u64)>,
    /// The draw whose run the events come from now.
    draw: usize,
    last_issue: Vec<u64>,
    events: usize,
    pub overflow: bool,
}

impl Recorder {
    pub fn new(window: Range<u64>, group: usize) -> Recorder {
        Recorder {
            window,
            group,
            issues: Vec::new(),
            group_issues: Vec::new(),
            waits: Vec::new(),
            stalls: Vec::new(),
            launches: Vec::new(),
            finishes: Vec::new(),
            draw: 0,
            last_issue: Vec::new(),
            events: 0,
            overflow: false,
        }
    }

    fn overlaps(&self, from: u64, to: u64) -> bool {
        from < self.window.end && to > self.window.start
    }

    fn count(&mut self) -> bool {
        self.events += 1;
        if self.events > MAX_TRACE_EVENTS {
            self.overflow = true;
        }
        !self.overflow
    }
}

impl Observer for Recorder {
    fn draw(&mut self, draw: usize) {
        self.draw = draw;
        self.last_issue.clear();
    }

    fn issue(&mut self, cycle: u64, slot: usize, group: usize, issue: &Issue) {
        let rec = IssueRecord { draw: self.draw, cycle, slot, group, pc: issue.pc, mask: issue.mask };
        if group == self.group && self.group_issues.len() < MAX_TRACE_EVENTS {
            self.group_issues.push(rec);
        }
        if self.last_issue.len() <= slot {
            self.last_issue.resize(slot + 1, 0);
        }
        self.last_issue[slot] = cycle;
        if self.overlaps(cycle, cycle + 1) && self.count() {
            self.issues.push(rec);
        }
    }

    fn stall(&mut self, from: u64, to: u64, reason: StallReason) {
        if self.overlaps(from, to) && self.count() {
            self.stalls.push((self.draw, from, to, reason));
        }
    }

    fn launch(&mut self, slot: usize, group: usize, at: u64, ready: u64) {
        if self.overlaps(at, u64::MAX) && self.count() {
            self.launches.push((self.draw, slot, group, at, ready));
        }
    }

    fn finish(&mut self, slot: usize, group: usize, at: u64) {
        let last = self.last_issue.get(slot).copied().unwrap_or(0);
        if self.overlaps(0, at) && self.count() {
            self.finishes.push((self.draw, slot, group, last, at));
        }
    }

    fn wait(&mut self, slot: usize, from: u64, until: u64, unqueued: u64, on_texture: bool) {
        if self.overlaps(from, until) && self.count() {
            self.waits.push((self.draw, slot, from, until, unqueued, on_texture));
        }
    }
}

fn lane_marks(mask: u64, lanes: usize, count: usize) -> String {
    let mut s = String::new();
    for l in 0..lanes {
        // A space between lanes, or between groups of 8 when there are many.
        if l > 0 && (lanes <= 16 || l % 8 == 0) {
            s.push(' ');
        }
        s.push(if l >= count {
            '-'
        } else if mask & (1 << l) != 0 {
            'T'
        } else {
            'F'
        });
    }
    s
}

/// Part (a): every issue of one group, with its lane mask as T/F per ALU.
pub fn group_listing(rec: &Recorder, program: &Program, lanes: usize, fragments: usize, quads: bool) -> String {
    let mut out = String::new();
    let (first, count) = if quads {
        (0, lanes / 4 * 4)
    } else {
        let first = rec.group * lanes;
        (first, lanes.min(fragments.saturating_sub(first)))
    };
    let which = if quads {
        format!("{} 2x2 quads of the image", lanes / 4)
    } else {
        format!("fragments {}..{}", first, first + count)
    };
    let _ = writeln!(
        out,
        "group {}: {which} on {lanes} ALUs sharing one fetcher (T: lane active, F: masked off, -: no fragment)",
        rec.group
    );
    let header: String = if lanes <= 16 {
        (1..=lanes).map(|l| format!("{}", l % 10)).collect::<Vec<_>>().join(" ")
    } else {
        format!("lanes 0..{}", lanes - 1)
    };
    let _ = writeln!(out, "  cycle    pc  {:<32}  {header}", "instruction");
    let mut active = 0u64;
    for r in &rec.group_issues {
        let text = program.instructions[r.pc as usize].to_string();
        let _ = writeln!(out, "{:>7} {:>5}  {text:<32}  {}", r.cycle, r.pc, lane_marks(r.mask, lanes, count));
        active += r.mask.count_ones() as u64;
    }
    let issued = rec.group_issues.len() as u64;
    if issued > 0 {
        let _ = writeln!(
            out,
            "  {issued} issues, {active} lane ops: SIMD efficiency {:.1}% for this group",
            100.0 * active as f64 / (issued as f64 * lanes as f64)
        );
    }
    out
}

fn slot_char(slot: usize) -> char {
    std::char::from_digit((slot % 36) as u32, 36).unwrap_or('?')
}

/// Part (b): one row per context slot, one column per cycle of the window.
pub fn timeline(rec: &Recorder, slots: usize) -> String {
    let (a, b) = (rec.window.start, rec.window.end);
    let width = (b - a) as usize;
    let mut fetch = vec![' '; width];
    let mut rows = vec![vec![' '; width]; slots];
    let clip = |from: u64, to: u64| -> Range<usize> {
        let f = from.clamp(a, b) - a;
        let t = to.clamp(a, b) - a;
        f as usize..t as usize
    };
    // Ready but not chosen, from each launch's end to the group's last issue.
    for &(draw, slot, group, at, ready) in &rec.launches {
        let end =
            rec.finishes.iter().find(|f| f.0 == draw && f.1 == slot && f.2 == group).map_or(u64::MAX, |f| f.3 + 1);
        for c in clip(at, ready) {
            rows[slot][c] = 'L';
        }
        for c in clip(ready, end) {
            rows[slot][c] = '.';
        }
    }
    for &(_, slot, from, until, unqueued, on_texture) in &rec.waits {
        for c in clip(from, until) {
            let cycle = a + c as u64;
            rows[slot][c] = if !on_texture {
                'A'
            } else if cycle >= unqueued {
                'Q'
            } else {
                'T'
            };
        }
    }
    for &(_, slot, _, last, free_at) in &rec.finishes {
        for c in clip(last + 1, free_at) {
            rows[slot][c] = 'T';
        }
    }
    // The recorder may hold more than the window (a --trace of the whole run): show only the window.
    for r in rec.issues.iter().filter(|r| (a..b).contains(&r.cycle)) {
        let c = (r.cycle - a) as usize;
        rows[r.slot][c] = 'I';
        fetch[c] = slot_char(r.slot);
    }
    for &(_, from, to, reason) in &rec.stalls {
        let ch = match reason {
            StallReason::TextureWait => 't',
            StallReason::TextureQueue => 'q',
            StallReason::AluWait => 'a',
            StallReason::Drain => 'd',
            StallReason::Launch => 'l',
            StallReason::Switch => 's',
        };
        for c in clip(from, to) {
            fetch[c] = ch;
        }
    }
    let mut out = String::new();
    let _ = writeln!(out, "cycles {a}..{b}, one column per cycle");
    let mut ruler = String::new();
    let mut c = a;
    while c < b {
        let label = c.to_string();
        if c % 10 == 0 && ruler.len() + label.len() <= width {
            ruler.push_str(&label);
            c += label.len() as u64;
        } else {
            ruler.push(' ');
            c += 1;
        }
    }
    let _ = writeln!(out, "          {ruler}");
    let _ = writeln!(out, "fetcher   {}", fetch.iter().collect::<String>());
    for (s, row) in rows.iter().enumerate() {
        let _ = writeln!(out, "context {:<2}{}", s, row.iter().collect::<String>());
    }
    let _ = writeln!(
        out,
        "fetcher: the context that issued, or why none did: t texture wait, q texture queue, a ALU wait, d drain, l launch, s switch\n\
         contexts: I issues, T waits on a texture result, Q waits behind the texture unit's queue, A waits on an ALU result,\n\
         \x20         . ready but another context issued, L loads its group, blank: no group"
    );
    out
}

/// One run a Chrome trace shows: its process track's name and the program its
/// instructions come from.
pub struct TracedRun<'a> {
    pub name: String,
    pub program: &'a Program,
}

/// The Chrome Trace Event document: for each run (`runs[d]` is draw `d`'s; a
/// single run is draw 0, and a draw that did not run is `None`) a process
/// (pid `d`) with one track per context slot, a fetcher track with the stall
/// reasons, and a counter of active lanes. 1 cycle = 1 µs, from each run's start.
pub fn chrome_trace(rec: &Recorder, runs: &[Option<TracedRun>], slots: usize) -> Result<Value, String> {
    let mut events = Vec::new();
    let fetcher = slots;
    for (pid, run) in runs.iter().enumerate() {
        let Some(run) = run else { continue };
        events.push(json!({"name": "process_name", "ph": "M", "pid": pid, "args": {"name": run.name}}));
        if runs.len() > 1 {
            events.push(json!({"name": "process_sort_index", "ph": "M", "pid": pid, "args": {"sort_index": pid}}));
        }
        for s in 0..slots {
            events.push(
                json!({"name": "thread_name", "ph": "M", "pid": pid, "tid": s, "args": {"name": format!("context {s}")}}),
            );
            events.push(
                json!({"name": "thread_sort_index", "ph": "M", "pid": pid, "tid": s, "args": {"sort_index": s + 1}}),
            );
        }
        events.push(
            json!({"name": "thread_name", "ph": "M", "pid": pid, "tid": fetcher, "args": {"name": "fetcher (idle cycles)"}}),
        );
        events.push(
            json!({"name": "thread_sort_index", "ph": "M", "pid": pid, "tid": fetcher, "args": {"sort_index": 0}}),
        );
    }
    for r in &rec.issues {
        let instr = runs
            .get(r.draw)
            .and_then(Option::as_ref)
            .and_then(|run| run.program.instructions.get(r.pc as usize))
            .ok_or_else(|| {
                format!(
                    "internal error: the trace has an issue at pc {} of draw {}, which has no such instruction",
                    r.pc, r.draw
                )
            })?;
        let pid = r.draw;
        events.push(json!({
            "name": instr.opcode.mnemonic(), "cat": "issue", "ph": "X", "ts": r.cycle, "dur": 1, "pid": pid, "tid": r.slot,
            "args": {"pc": r.pc, "group": r.group, "active_lanes": r.mask.count_ones(), "instruction": instr.to_string()}
        }));
        events.push(
            json!({"name": "active lanes", "ph": "C", "ts": r.cycle, "pid": pid, "args": {"lanes": r.mask.count_ones()}}),
        );
    }
    for &(pid, from, to, reason) in &rec.stalls {
        let name = serde_json::to_value(reason).unwrap_or(Value::Null);
        events.push(
            json!({"name": name, "cat": "stall", "ph": "X", "ts": from, "dur": to - from, "pid": pid, "tid": fetcher}),
        );
        events.push(json!({"name": "active lanes", "ph": "C", "ts": from, "pid": pid, "args": {"lanes": 0}}));
    }
    for &(pid, slot, from, until, unqueued, on_texture) in &rec.waits {
        if on_texture {
            if unqueued > from {
                let end = unqueued.min(until);
                events.push(json!({"name": "texture wait", "cat": "wait", "ph": "X", "ts": from, "dur": end - from, "pid": pid, "tid": slot}));
            }
            if until > unqueued.max(from) {
                let start = unqueued.max(from);
                events.push(json!({"name": "texture queue", "cat": "wait", "ph": "X", "ts": start, "dur": until - start, "pid": pid, "tid": slot}));
            }
        } else {
            events.push(json!({"name": "alu wait", "cat": "wait", "ph": "X", "ts": from, "dur": until - from, "pid": pid, "tid": slot}));
        }
    }
    for &(pid, slot, group, at, ready) in &rec.launches {
        if ready > at {
            events.push(json!({"name": "launch", "cat": "launch", "ph": "X", "ts": at, "dur": ready - at, "pid": pid, "tid": slot, "args": {"group": group}}));
        } else {
            events.push(json!({"name": "launch", "cat": "launch", "ph": "i", "s": "t", "ts": at, "pid": pid, "tid": slot, "args": {"group": group}}));
        }
    }
    Ok(json!({"traceEvents": events, "displayTimeUnit": "ms", "otherData": {"time_unit": "1 us = 1 cycle"}}))
}

/// Parses `A..B`.
pub fn parse_window(text: &str) -> Result<Range<u64>, String> {
    let (a, b) =
        text.split_once("..").ok_or_else(|| format!("--cycles: expected A..B, such as 0..100, found '{text}'"))?;
    let a: u64 = a.trim().parse().map_err(|_| format!("--cycles: '{a}' is not a cycle number"))?;
    let b: u64 = b.trim().parse().map_err(|_| format!("--cycles: '{b}' is not a cycle number"))?;
    if b <= a {
        return Err(format!("--cycles: the window {a}..{b} is empty: the end must be after the start"));
    }
    Ok(a..b)
}
