//! Imitation of the model-based expert: behaviour cloning with DAgger (Ross, Gordon and
//! Bagnell 2011, "A Reduction of Imitation Learning and Structured Prediction to No-Regret
//! Online Learning") into an MLP on named features.
//!
//! Round 0 the teacher (a [`policy::Expert`]) flies training flights; every knot (0.2 s) it is
//! asked what it would do from the state the drone is in ([`policy::Expert::decide_now`]), and
//! the learner's features there are stored with that answer. From round 1 on, the learner
//! flies, the teacher flying a share `teacher_share^round` of the knots, and the teacher labels
//! the states the learner visits: the data grow with the mistakes the learner makes, which
//! plain cloning never sees. After each round the network is fitted to all data so far
//! ([`regress`]) and flown on selection flights from the training stream; the round that hits
//! most there is kept. Optionally the evolution strategy then fine-tunes it on hits.
//!
//! The stages, each in its module:
//! - `config`: [`DistillConfig`] (`[distill]`), [`Finetune`], [`EdgeTargets`].
//! - `label`: one training flight, its pilots and the teacher's labels.
//! - `dagger`: the rounds, the labels so far and the network fitted to them.
//! - `selection`: the selection flights and the keep-the-best rule.
//! - `finetune`: the evolution strategy from the kept round.
//! - [`regress`]: the regression itself (backpropagation and Adam).
//!
//! Deterministic: targets from the training stream of `seed`, each flight's teacher/learner
//! choices from its own stream, labelling in parallel but collected in flight order, the
//! regression's sums in sample order on any thread count.

mod config;
mod dagger;
mod finetune;
mod label;
pub mod regress;
mod selection;

use policy::policy_file::ExpertGuide;
use policy::{Expert, Feature, MlpPolicy};
use vehicle_sim::SimConfig;
use vehicle_sim::targets::TargetArea;

pub use self::config::{DistillConfig, EdgeTargets, Finetune};
use self::dagger::Dagger;
use self::finetune::Tuning;
use self::selection::{Selection, Source};
use crate::curve::CurvePoint;
use crate::error::ConfigError;
use crate::progress::Progress;
use crate::streams;

/// What distillation produced.
#[derive(Debug)]
pub struct DistillOutcome {
    /// The kept round's network, reading `features`.
    pub policy: MlpPolicy,
    pub features: Vec<Feature>,
    /// Per round: validation hits (sum over the sets), error, data size.
    pub curve: Vec<CurvePoint>,
    /// Hits of each round's network (then each fine-tuning checkpoint's) on the selection
    /// flights (summed), which pick the kept one.
    pub round_selection_hits: Vec<usize>,
    /// Validation hits of the same networks, per set (reported, not used).
    pub round_validation_hits: Vec<Vec<usize>>,
    /// The DAgger round the kept network comes from, and the fine-tuning generation if the
    /// evolution strategy improved on it.
    pub kept_round: usize,
    pub kept_generation: Option<u64>,
    pub labels: usize,
    /// Model steps simulated: training and validation flights and the teacher's rollouts.
    pub steps: u64,
    /// Of which the teacher's rollouts.
    pub teacher_steps: u64,
}

/// Runs DAgger, then the fine-tuning; see the module docs. `teacher_guide`: the network of
/// `config.teacher_guide`, read (the teacher plans without one when `None`).
pub fn train(
    config: &DistillConfig,
    teacher_guide: Option<&ExpertGuide>,
    sim: &SimConfig,
    area: TargetArea,
    progress: &dyn Progress,
) -> Result<DistillOutcome, ConfigError> {
    config.validate()?;
    if let Some(edge) = &config.edge_targets {
        edge.validate(area)?;
    }
    let features = config.parsed_features();
    let teacher = teacher(config, teacher_guide, sim)?;
    let motors_teacher = motors_teacher(config, &teacher, sim)?;
    let mut targets_rng = streams::rng(config.seed, streams::TRAINING);
    let mut fit_rng = streams::rng(config.seed, streams::DISTILL_FIT);
    let mut selection = Selection::new(
        config.seed,
        config.selection_flights,
        config.calm_share,
        sim,
        &features,
        area,
    );
    let mut dagger = Dagger::new(
        config,
        sim,
        area,
        &features,
        &teacher,
        motors_teacher.as_ref(),
    );
    let mut curve = Vec::new();
    for round in 0..config.rounds {
        let fitted = dagger.round(round, &mut targets_rng, &mut fit_rng);
        let net = dagger.network().ok_or_else(no_rounds)?;
        let scored = selection.offer(net, net.parameters(), Source::Round(round))?;
        curve.push(CurvePoint {
            iteration: round as u64 + 1,
            mean_hits: scored.total as f64 / config.selection_flights as f64,
            mean_reward: -fitted.error,
            exploration: fitted.teacher_share,
        });
        progress.update(
            round as u64 + 1,
            &format!(
                "round {}: {} labels, error {:.4}, selection hits {}, validation {:?}",
                round + 1,
                dagger.label_count(),
                fitted.error,
                scored.total,
                scored.validation
            ),
        );
    }
    let net = dagger.network().ok_or_else(no_rounds)?;
    let start = selection.kept_parameters().ok_or_else(no_rounds)?.to_vec();
    let tuning = Tuning {
        config,
        sim,
        area,
        features: &features,
        net,
    };
    let tune_steps = tuning.run(
        &start,
        &mut targets_rng,
        &mut selection,
        &mut curve,
        progress,
    )?;
    let (kept_round, kept_generation) = selection.kept_from().ok_or_else(no_rounds)?;
    let policy = selection
        .kept_parameters()
        .and_then(|kept| net.mlp_with(kept))
        .and_then(|mlp| MlpPolicy::new(mlp, features.clone()).ok())
        .ok_or_else(|| ConfigError::Invalid("distill: the kept network is not finite".into()))?;
    Ok(DistillOutcome {
        policy,
        kept_generation,
        features: features.clone(),
        curve,
        round_selection_hits: selection.selection_hits,
        round_validation_hits: selection.validation_hits,
        kept_round,
        labels: dagger.label_count(),
        steps: dagger.steps + selection.steps + tune_steps + dagger.teacher_steps,
        teacher_steps: dagger.teacher_steps,
    })
}

/// `validate` refuses `rounds = 0`, so a network exists after the rounds.
fn no_rounds() -> ConfigError {
    ConfigError::Invalid("field `distill.rounds`: must be >= 1".into())
}

/// The teacher: the planner of `[distill.teacher]`, flying with `teacher_guide` if given.
fn teacher(
    config: &DistillConfig,
    teacher_guide: Option<&ExpertGuide>,
    sim: &SimConfig,
) -> Result<Expert, ConfigError> {
    let teacher = Expert::new(sim.model, sim.world, config.teacher)
        .map_err(|e| ConfigError::Invalid(format!("distill.teacher: {e}")))?;
    let Some(guide) = teacher_guide else {
        return Ok(teacher);
    };
    // The margin only matters where the expert flies; a teacher answers with its best plan.
    guide
        .to_mlp_policy()
        .map_err(|e| e.to_string())
        .and_then(|network| teacher.with_guide(network, 0.0).map_err(|e| e.to_string()))
        .map_err(|e| ConfigError::Invalid(format!("distill.teacher_guide: {e}")))
}

/// With `teacher_knows_motors`, the teacher of the flights in the configured world: planning
/// on its motors' lag (none when the world's motors are instant or the world is calm).
fn motors_teacher(
    config: &DistillConfig,
    teacher: &Expert,
    sim: &SimConfig,
) -> Result<Option<Expert>, ConfigError> {
    let lag_secs = sim.disturbances.motors.lag_tau_secs;
    if !config.teacher_knows_motors || lag_secs == 0.0 || sim.disturbances.is_calm() {
        return Ok(None);
    }
    teacher
        .clone()
        .with_motor_lag(lag_secs)
        .map(Some)
        .map_err(|e| ConfigError::Invalid(format!("distill.teacher_knows_motors: {e}")))
}

/// The learning rate of step `index` of `count`: geometric from `start` at the first to `end`
/// at the last (a single step takes `start`).
fn geometric_rate((start, end): (f64, f64), index: u64, count: u64) -> f64 {
    let fraction = index as f64 / (count.max(2) - 1) as f64;
    start * (end / start).powf(fraction)
}

#[cfg(test)]
mod tests;
