//! The ceiling, searched: what an expert's planner could hit on a set if it could fly each
//! stretch several ways and keep the best, an offline optimiser with hindsight.
//!
//! At the start and after each hit, `branches` copies of the planner ([`Expert::branched`]:
//! the same planner drawing other samples; branch 0 is the planner itself) fly on from the
//! same state until `legs` more targets are hit; the branch with the most hits, then the
//! fewest steps (then the lowest index) is kept up to its first hit, and the search goes on
//! from there. Every step is the eval loop's (the [`Flight`] and look-ahead `trainer eval`
//! feeds), so the hits are a flight that exists; what no real-time policy has is the choice
//! among its futures. So it is a lower bound on the best achievable with the information the
//! look-ahead gives (`legs` 1 keeps the choice from seeing a target before it is current),
//! above the planner's own flight by what its sampling leaves on the table. With one branch
//! it is `trainer eval`'s flight, hit for hit.
//!
//! The branches fly in parallel (rayon); the result is the same whatever the thread count.

use policy::{Expert, Policy};
use rayon::prelude::*;
use serde::Serialize;
use vehicle_sim::{SimConfig, Target};

use crate::error::ConfigError;
use crate::eval::{EvalSettings, ThrustActivity, step_count};
use crate::flight::Flight;

/// How a search is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Planner copies tried from each hit (1: the planner's own flight).
    pub branches: u64,
    /// Hits each branch flies to before they are compared.
    pub legs: usize,
    /// The flight: its length, look-ahead, start state and end, as `trainer eval` flies it.
    pub eval: EvalSettings,
}

/// What a search flew.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchReport {
    pub hits: usize,
    /// Model steps flown (fewer than the flight's when every target was hit).
    pub steps: u64,
    pub out_of_bounds_secs: f64,
    /// Step index (0-based) of each hit, in order, as `trainer eval` reports them.
    pub hit_steps: Vec<u64>,
    /// How often each branch was kept.
    pub kept_branches: Vec<u64>,
    /// Thrust activity of the flight kept, as [`crate::FlightReport`]'s.
    pub thrust_change_per_step: f64,
    pub saturated_share: f64,
}

/// `H hits, S s off screen, C change per step, P% at a limit`.
impl std::fmt::Display for SearchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} hits, {:.2} s off screen, {:.4} change per step, {:.1}% at a limit",
            self.hits,
            self.out_of_bounds_secs,
            self.thrust_change_per_step,
            self.saturated_share * 100.0,
        )
    }
}

/// Where a branch got: everything as it was at its first hit, and at its end (every branch
/// starts from the same point, so their ends compare by hits and steps as they are).
struct Branch<'a> {
    at_first_hit: Option<Kept<'a>>,
    at_end: Kept<'a>,
}

/// A flight, its planner and its tallies, at the point a branch is kept to.
#[derive(Clone)]
struct Kept<'a> {
    flight: Flight<'a>,
    expert: Expert,
    steps: u64,
    off_screen_steps: u64,
    activity: ThrustActivity,
}

fn fly_branch<'a>(from: &Kept<'a>, branch: u64, legs: usize, total_steps: u64) -> Branch<'a> {
    let mut now = Kept {
        flight: from.flight.clone(),
        expert: from.expert.branched(branch),
        steps: from.steps,
        off_screen_steps: from.off_screen_steps,
        activity: from.activity.clone(),
    };
    let mut hits = 0;
    let mut at_first_hit = None;
    while now.steps < total_steps && hits < legs && !now.flight.is_exhausted() {
        let expert = &mut now.expert;
        let step = now.flight.step(|observation| expert.act(observation));
        now.steps += 1;
        now.off_screen_steps += u64::from(!step.in_bounds);
        now.activity.add(step.thrusts);
        if step.hit {
            hits += 1;
            if hits == 1 {
                at_first_hit = Some(now.clone());
            }
        }
    }
    Branch {
        at_first_hit,
        at_end: now,
    }
}

/// Searches `expert`'s futures on `targets`; see the module docs.
pub fn search(
    expert: &Expert,
    sim: &SimConfig,
    targets: &[Target],
    settings: &SearchSettings,
) -> Result<SearchReport, ConfigError> {
    ConfigError::at_least_one("branches", settings.branches)?;
    ConfigError::at_least_one("legs", settings.legs as u64)?;
    let total_steps = step_count(settings.eval.duration_secs, sim.model.dt_secs);
    let mut expert = expert.clone();
    expert.reset();
    let mut now = Kept {
        flight: crate::eval::flight_for(sim, targets, &settings.eval, expert.reads_wind()),
        expert,
        steps: 0,
        off_screen_steps: 0,
        activity: ThrustActivity::default(),
    };
    let mut hit_steps = Vec::new();
    let mut kept_branches = vec![0u64; settings.branches as usize];
    while now.steps < total_steps && !now.flight.is_exhausted() {
        let branches: Vec<Branch> = (0..settings.branches)
            .into_par_iter()
            .map(|k| fly_branch(&now, k, settings.legs, total_steps))
            .collect();
        // Most hits, then fewest steps, then the lowest branch (min_by_key keeps the first).
        let (k, best) = branches
            .into_iter()
            .enumerate()
            .min_by_key(|(_, b)| (std::cmp::Reverse(b.at_end.flight.hits()), b.at_end.steps))
            .expect("branches >= 1");
        kept_branches[k] += 1;
        now = match best.at_first_hit {
            Some(at) => {
                hit_steps.push(at.steps - 1);
                at
            }
            // No hit before the end: the flight ends on this branch.
            None => best.at_end,
        };
    }
    Ok(SearchReport {
        hits: now.flight.hits(),
        steps: now.steps,
        out_of_bounds_secs: now.off_screen_steps as f64 * sim.model.dt_secs,
        hit_steps,
        kept_branches,
        thrust_change_per_step: now.activity.change_per_step(),
        saturated_share: now.activity.saturated_share(),
    })
}

#[cfg(test)]
mod tests {
    use policy::PlannerConfig;
    use vehicle_sim::targets::{TargetArea, generate};

    use super::*;

    /// A planner small enough for a debug build, seeing the next target.
    fn small_expert(sim: &SimConfig) -> Expert {
        let config = PlannerConfig {
            samples: 16,
            iterations: 2,
            elites: 4,
            horizon_knots: 8,
            look_ahead: 1,
            ..PlannerConfig::default()
        };
        Expert::new(sim.model, sim.world, config).expect("a valid planner")
    }

    fn settings(branches: u64, legs: usize) -> SearchSettings {
        SearchSettings {
            branches,
            legs,
            eval: EvalSettings {
                duration_secs: 8.0,
                look_ahead: 1,
                ..EvalSettings::default()
            },
        }
    }

    #[test]
    fn one_branch_is_the_eval_flight_hit_for_hit() {
        let sim = SimConfig::default();
        let targets = generate(7, 50, TargetArea::default());
        let expert = small_expert(&sim);
        let searched = search(&expert, &sim, &targets, &settings(1, 2)).expect("valid settings");
        let flown = crate::eval::fly(&mut expert.clone(), &sim, &targets, &settings(1, 2).eval);
        assert!(flown.hits > 0, "the small planner hits something in 8 s");
        assert_eq!(searched.hits, flown.hits);
        assert_eq!(searched.hit_steps, flown.hit_steps);
        assert_eq!(searched.steps, flown.steps);
        assert_eq!(searched.out_of_bounds_secs, flown.out_of_bounds_secs);
        assert_eq!(
            searched.thrust_change_per_step.to_bits(),
            flown.thrust_change_per_step.to_bits()
        );
        assert_eq!(searched.saturated_share, flown.saturated_share);
        assert_eq!(searched.kept_branches, vec![searched.hits as u64 + 1]);
    }

    #[test]
    fn a_search_is_the_same_on_any_thread_count_and_keeps_other_branches() {
        let sim = SimConfig::default();
        let targets = generate(7, 50, TargetArea::default());
        let expert = small_expert(&sim);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool")
                .install(|| search(&expert, &sim, &targets, &settings(4, 2)))
                .expect("valid settings")
        };
        let one = run(1);
        assert_eq!(one, run(2));
        // The search chose: some stretch was flown by a branch other than the planner's own.
        assert!(one.kept_branches[1..].iter().sum::<u64>() > 0, "{one:?}");
        assert_eq!(
            one.kept_branches.iter().sum::<u64>(),
            one.hit_steps.len() as u64 + 1
        );
    }

    #[test]
    fn no_branches_or_legs_are_refused_by_name() {
        let sim = SimConfig::default();
        let targets = generate(7, 5, TargetArea::default());
        let expert = small_expert(&sim);
        for (bad, field) in [(settings(0, 2), "branches"), (settings(2, 0), "legs")] {
            let error = search(&expert, &sim, &targets, &bad)
                .expect_err("refused")
                .to_string();
            assert!(error.contains(field), "{error}");
        }
    }
}
