//! The cycle-level core runs a stretch of ALU issues from one context in one
//! go where nothing can interrupt it (no load, no other context's turn, no
//! operand pending). Its reference is the core's general path, one issue a
//! cycle through the scheduler, which an observer can ask for: on random
//! programs (loops, branches, samples), batches and timing parameters, both
//! must give the same outputs, counts, cycle figures, errors and the same
//! events in the same order.

use proptest::prelude::*;
use shadercore_core::cycle::{run_cycle, CycleConfig, Observer, Scheduler, StallReason, TexturePolicy};
use shadercore_core::{Issue, Kernel, RunConfig};

use crate::common;
use common::{batch, program, with_blocky_inputs};

#[derive(Debug, PartialEq)]
enum Event {
    Issue(u64, usize, usize, Issue),
    Stall(u64, u64, StallReason),
    Texture(usize, u64, u64, u64),
    Launch(usize, usize, u64, u64),
    Finish(usize, usize, u64),
    Wait(usize, u64, u64, u64, bool),
}

struct Recorder {
    alone: bool,
    events: Vec<Event>,
}

impl Observer for Recorder {
    fn issue(&mut self, cycle: u64, slot: usize, group: usize, issue: &Issue) {
        self.events.push(Event::Issue(cycle, slot, group, *issue));
    }
    fn stall(&mut self, from: u64, to: u64, reason: StallReason) {
        self.events.push(Event::Stall(from, to, reason));
    }
    fn texture(&mut self, slot: usize, issued: u64, start: u64, ready: u64) {
        self.events.push(Event::Texture(slot, issued, start, ready));
    }
    fn launch(&mut self, slot: usize, group: usize, at: u64, ready: u64) {
        self.events.push(Event::Launch(slot, group, at, ready));
    }
    fn finish(&mut self, slot: usize, group: usize, at: u64) {
        self.events.push(Event::Finish(slot, group, at));
    }
    fn wait(&mut self, slot: usize, from: u64, until: u64, unqueued: u64, on_texture: bool) {
        self.events.push(Event::Wait(slot, from, until, unqueued, on_texture));
    }
    fn one_issue_at_a_time(&self) -> bool {
        self.alone
    }
}

fn timing() -> impl Strategy<Value = CycleConfig> {
    ((1usize..9, 1u64..300, prop::option::of(1u64..16), any::<bool>(), any::<bool>()), (0u64..4, 0u64..30, 1u64..6))
        .prop_map(|((contexts, tex_latency, tex_rate, lrr, stall), (switch_cost, launch_cost, alu_latency))| {
            CycleConfig {
                contexts,
                tex_latency,
                tex_rate,
                scheduler: if lrr { Scheduler::Lrr } else { Scheduler::Gto },
                policy: if stall { TexturePolicy::StallOnIssue } else { TexturePolicy::Scoreboard },
                switch_cost,
                launch_cost,
                alu_latency,
                ..CycleConfig::default()
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn stretches_of_alu_issues_equal_one_issue_at_a_time(
        program in program(),
        batch in with_blocky_inputs(batch()),
        lanes in prop::sample::select(vec![8usize, 13, 16, 32, 64]),
        config in timing(),
        max_issues in prop_oneof![Just(1_000_000u64), 1u64..60],
    ) {
        let kernel = Kernel::compile(&program, &batch).unwrap();
        let run = RunConfig { max_issues, ..RunConfig::new(lanes).unwrap() };
        let mut alone = Recorder { alone: true, events: Vec::new() };
        let mut stretched = Recorder { alone: false, events: Vec::new() };
        let reference = run_cycle(&kernel, &batch, &run, &config, &mut alone);
        let fast = run_cycle(&kernel, &batch, &run, &config, &mut stretched);
        match (reference, fast) {
            (Ok(a), Ok(b)) => {
                prop_assert_eq!(&a.cycle, &b.cycle);
                prop_assert_eq!(&a.stats, &b.stats);
                common::same_outputs("one issue at a time against stretched", &a.outputs, &b.outputs)?;
            }
            (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
            (a, b) => prop_assert!(false, "one failed, the other did not: {:?} / {:?}", a.err(), b.err()),
        }
        // Events are only compared in full: the first difference with some context.
        if let Some(at) = alone.events.iter().zip(&stretched.events).position(|(a, b)| a != b) {
            prop_assert!(false, "event {} differs: {:?} one at a time, {:?} stretched", at, alone.events[at], stretched.events[at]);
        }
        prop_assert_eq!(alone.events.len(), stretched.events.len());
    }
}
