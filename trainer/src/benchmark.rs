//! The benchmark a trained policy is scored on: the report's 120 s test on generated
//! evaluation sets whose seeds training never uses (training draws from another stream).

use policy::Policy;
use policy::policy_file::{BenchmarkSummary, SetScore};
use vehicle_sim::SimConfig;
use vehicle_sim::targets::{TargetArea, generate};

use crate::eval::{EvalSettings, fly_sets};

/// Seeds of the evaluation sets in the results table and in policy provenance.
pub const EVALUATION_SEEDS: [u64; 3] = [101, 102, 103];
/// Seeds of the validation sets: what a sweep or a person may choose configurations on, so
/// the evaluation sets stay unseen.
pub const VALIDATION_SEEDS: [u64; 3] = [201, 202, 203];
/// Targets per evaluation set: more than any policy hits in 120 s.
pub const EVALUATION_SET_SIZE: usize = 200;

/// Flies `policy` on each evaluation set.
pub fn evaluate(
    policy: &mut dyn Policy,
    sim: &SimConfig,
    area: TargetArea,
    settings: &EvalSettings,
) -> BenchmarkSummary {
    evaluate_on(&EVALUATION_SEEDS, policy, sim, area, settings)
}

/// Flies `policy` on the generated sets of `seeds` (200 targets each), through [`fly_sets`].
pub fn evaluate_on(
    seeds: &[u64],
    policy: &mut dyn Policy,
    sim: &SimConfig,
    area: TargetArea,
    settings: &EvalSettings,
) -> BenchmarkSummary {
    let sets: Vec<_> = seeds
        .iter()
        .map(|&seed| generate(seed, EVALUATION_SET_SIZE, area))
        .collect();
    let flown: Vec<&[_]> = sets.iter().map(Vec::as_slice).collect();
    let reports = fly_sets(policy, sim, &flown, settings);
    let sets = seeds
        .iter()
        .zip(&sets)
        .zip(reports)
        .map(|((&seed, targets), report)| SetScore {
            target_seed: seed,
            target_count: targets.len(),
            hits: report.hits,
            out_of_bounds_secs: report.out_of_bounds_secs,
            diverged: report.diverged,
        })
        .collect();
    BenchmarkSummary {
        duration_secs: settings.duration_secs,
        sets,
    }
}
