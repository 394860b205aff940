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
//! ([`regress`]) and flown on selection flights from the training stream; the round that hits most there is
//! kept.
//!
//! Deterministic: targets from the training stream of `seed`, each flight's teacher/learner
//! choices from its own stream, labelling in parallel but collected in flight order, fitting on
//! one thread.

pub mod regress;

use policy::neural::Activation;
use policy::policy_file::ExpertGuide;
use policy::{Expert, Feature, MlpPolicy, Observation, PlannerConfig, Policy};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vehicle_sim::targets::{TargetArea, generate_with};
use vehicle_sim::{SimConfig, Target};

use self::regress::{Normalizer, Regressor, TRAINABLE};
use crate::benchmark::{EVALUATION_SET_SIZE, VALIDATION_SEEDS};
use crate::curve::CurvePoint;
use crate::error::ConfigError;
use crate::eval::{EvalSettings, fly};
use crate::flight::{DelayLine, Flight};
use crate::neuro::{Adam, Fitness, FitnessFlight, NeuroRewards, es_step, policy_flights_fitness};
use crate::progress::Progress;
use crate::streams;

/// `[distill.edge_targets]`: training targets near the border of the target area, where a
/// student that saw few of them circles a target or overshoots the screen's edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeTargets {
    /// Share of each training flight's targets drawn so, in [0, 1].
    pub share: f64,
    /// Width of the band along the area's border, m: such a target lies within it of one
    /// edge (x or y, the other coordinate anywhere), or of two (a corner), one in three each.
    pub band_m: f64,
}

impl EdgeTargets {
    fn validate(&self, area: TargetArea) -> Result<(), ConfigError> {
        if !(0.0..=1.0).contains(&self.share) {
            return Err(ConfigError::Invalid(format!(
                "distill.edge_targets.share: {} is not in [0, 1]",
                self.share
            )));
        }
        let narrower_half_m = area.half_width_m.min(area.half_height_m);
        if !(self.band_m > 0.0 && self.band_m <= narrower_half_m) {
            return Err(ConfigError::Invalid(format!(
                "distill.edge_targets.band_m: {} is not in (0, {narrower_half_m}] m",
                self.band_m
            )));
        }
        Ok(())
    }

    /// Replaces `share` of `targets` (each by a draw) with border targets.
    fn apply<R: Rng>(&self, rng: &mut R, targets: &mut [Target], area: TargetArea) {
        let border = |rng: &mut R, half: f64| {
            let inward = rng.random_range(0.0..=self.band_m);
            if rng.random_bool(0.5) {
                half - inward
            } else {
                inward - half
            }
        };
        for target in targets {
            if !rng.random_bool(self.share) {
                continue;
            }
            let (w, h) = (area.half_width_m, area.half_height_m);
            match rng.random_range(0..3) {
                0 => {
                    target.x_m = border(rng, w);
                    target.y_m = rng.random_range(-h..=h);
                }
                1 => {
                    target.x_m = rng.random_range(-w..=w);
                    target.y_m = border(rng, h);
                }
                _ => {
                    target.x_m = border(rng, w);
                    target.y_m = border(rng, h);
                }
            }
        }
    }
}

/// `[distill]`: the teacher, the student and the DAgger schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistillConfig {
    /// Seed of the training targets, the initial weights, the shuffles and the mixing.
    pub seed: u64,
    /// The teacher's planner (`[distill.teacher]`, as an expert policy file's `planner`).
    /// Default: the expert's defaults seeing the next target, 128 samples x 4 iterations, 16
    /// elites.
    pub teacher: PlannerConfig,
    /// The network's inputs, as a policy file's `observation` names. Default: the offset to
    /// the target and to the next one, velocity, pitch, pitch rate and position (the edge).
    pub features: Vec<String>,
    /// Hidden layer widths. Default [64, 64].
    pub hidden: Vec<usize>,
    /// Hidden activation. Default tanh.
    pub hidden_activation: Activation,
    /// DAgger rounds (round 0: the teacher flies). Default 16.
    pub rounds: usize,
    /// Training flights per round. Default 24.
    pub flights_per_round: usize,
    /// Length of a training flight, s. Default 30.
    pub flight_secs: f64,
    /// Targets per training flight (more than any flight hits). Default 60.
    pub targets_per_flight: usize,
    /// Share of knots the teacher flies in round r: `teacher_share^r`. Default 0.5.
    pub teacher_share: f64,
    /// Each training flight's student sees states up to this many steps old (one delay per
    /// flight, drawn from its stream; the teacher labels the state the drone is in), so it
    /// learns to act on late states as real time hands them over. Default 0.
    pub max_delay_steps: usize,
    /// Each training flight starts with a hold at home of up to this long (drawn per flight):
    /// the autopilot holds there before a mission starts, so a network that cannot hover
    /// still would start its missions from wherever its circling left it. Default 3.
    pub hold_secs: f64,
    /// A flight ends when the drone is farther than this outside the screen, m. Default 0.3.
    pub abandon_outside_m: f64,
    /// Some of the training flights' targets drawn near the target area's border
    /// (`[distill.edge_targets]`). Default none (and then not written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edge_targets: Option<EdgeTargets>,
    /// Passes over all data after each round. Default 20.
    pub epochs: usize,
    /// Minibatch size. Default 256.
    pub batch: usize,
    /// Adam's step size at each round's first epoch. Default 1e-3.
    pub learning_rate: f64,
    /// ... and at its last (geometric in between): the fit settles instead of ending on a
    /// noisy step. Default 1e-4.
    pub learning_rate_end: f64,
    /// 120 s flights on training-stream sets that pick the round kept. Default 8.
    pub selection_flights: usize,
    /// `[distill.finetune]`: the evolution strategy after the rounds (off by default).
    pub finetune: Finetune,
    /// A network file (an MLP of `layers` reading at most `teacher.look_ahead` upcoming
    /// targets) the teacher plans with as its guide: its closed-loop flight competes among each
    /// plan's samples (README, "An expert guided by the network"). Given the student's own
    /// earlier network, the student learns from a teacher that starts from what it flies.
    /// Default none; the trainer reads the file, `train` takes it as [`ExpertGuide`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub teacher_guide: Option<std::path::PathBuf>,
}

/// Fine-tuning of the kept round's network by the evolution strategy of [`crate::neuro`]
/// (antithetic pairs, centred ranks, Adam) on hit rewards, in the standardised parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Finetune {
    /// Generations. Default 0 (no fine-tuning).
    pub generations: u64,
    /// Antithetic pairs per generation. Default 32.
    pub pairs: usize,
    /// Standard deviation of the perturbations. Default 0.02.
    pub sigma: f64,
    /// Adam's step size at the first generation, parameter units. Default 0.002.
    pub learning_rate: f64,
    /// ... and at the last (geometric in between). Default 0.0005.
    pub learning_rate_end: f64,
    /// Fitness flights per candidate (the same for every candidate of a generation). Default 4.
    pub flights: usize,
    /// Length of a fitness flight, s. Default 30.
    pub flight_secs: f64,
    /// Generations between checkpoints offered to the selection. Default 25.
    pub checkpoint_every: u64,
    /// Rewards of a fitness flight. Default: 10 per hit, 1 per metre-second from the target,
    /// 5 per second off screen, early stop below -100 (and no progress reward).
    pub rewards: NeuroRewards,
}

impl Default for Finetune {
    fn default() -> Self {
        Self {
            generations: 0,
            pairs: 32,
            sigma: 0.02,
            learning_rate: 0.002,
            learning_rate_end: 0.0005,
            flights: 4,
            flight_secs: 30.0,
            checkpoint_every: 25,
            rewards: NeuroRewards {
                out_of_bounds_per_s: 5.0,
                ..NeuroRewards::default()
            },
        }
    }
}

impl Finetune {
    fn validate(&self) -> Result<(), ConfigError> {
        for (field, value) in [("pairs", self.pairs), ("flights", self.flights)] {
            if value == 0 {
                return Err(ConfigError::Invalid(format!(
                    "field `distill.finetune.{field}`: must be >= 1"
                )));
            }
        }
        if self.checkpoint_every == 0 {
            return Err(ConfigError::Invalid(
                "field `distill.finetune.checkpoint_every`: must be >= 1".into(),
            ));
        }
        ConfigError::positive("distill.finetune.sigma", self.sigma)?;
        ConfigError::positive("distill.finetune.learning_rate", self.learning_rate)?;
        ConfigError::positive("distill.finetune.learning_rate_end", self.learning_rate_end)?;
        ConfigError::positive("distill.finetune.flight_secs", self.flight_secs)
    }
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            // Half the shipped expert's rollouts per plan (128 x 4): twice the labels for the
            // same time taught more than a better teacher did (README).
            teacher: PlannerConfig {
                samples: 128,
                iterations: 4,
                elites: 16,
                look_ahead: 1,
                ..PlannerConfig::default()
            },
            features: [
                "dx_m",
                "dy_m",
                "next_dx_m",
                "next_dy_m",
                "velocity_x_mps",
                "velocity_y_mps",
                "pitch_rad",
                "pitch_velocity_radps",
                "x_m",
                "y_m",
            ]
            .map(String::from)
            .to_vec(),
            hidden: vec![64, 64],
            hidden_activation: Activation::Tanh,
            rounds: 16,
            flights_per_round: 24,
            flight_secs: 30.0,
            targets_per_flight: 60,
            teacher_share: 0.5,
            max_delay_steps: 0,
            hold_secs: 3.0,
            abandon_outside_m: 0.3,
            edge_targets: None,
            epochs: 20,
            batch: 256,
            learning_rate: 1e-3,
            learning_rate_end: 1e-4,
            selection_flights: 8,
            finetune: Finetune::default(),
            teacher_guide: None,
        }
    }
}

impl DistillConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |field: &str, reason: String| {
            Err(ConfigError::Invalid(format!(
                "field `distill.{field}`: {reason}"
            )))
        };
        self.teacher
            .validate()
            .map_err(|e| ConfigError::Invalid(format!("distill.teacher: {e}")))?;
        if let Err(e) = Feature::parse_list(&self.features) {
            return invalid("features", e.to_string());
        }
        if self.features.is_empty() {
            return invalid("features", "needs at least one".into());
        }
        if self.hidden.contains(&0) {
            return invalid("hidden", format!("a layer of width 0 in {:?}", self.hidden));
        }
        if !TRAINABLE.contains(&self.hidden_activation) {
            return invalid(
                "hidden_activation",
                format!("{:?} cannot be trained here", self.hidden_activation),
            );
        }
        for (field, value) in [
            ("rounds", self.rounds),
            ("flights_per_round", self.flights_per_round),
            ("targets_per_flight", self.targets_per_flight),
            ("batch", self.batch),
            ("epochs", self.epochs),
            ("selection_flights", self.selection_flights),
        ] {
            if value == 0 {
                return invalid(field, "must be >= 1".into());
            }
        }
        ConfigError::positive("distill.flight_secs", self.flight_secs)?;
        ConfigError::positive("distill.learning_rate", self.learning_rate)?;
        ConfigError::positive("distill.learning_rate_end", self.learning_rate_end)?;
        ConfigError::positive("distill.abandon_outside_m", self.abandon_outside_m)?;
        if !(self.hold_secs.is_finite() && self.hold_secs >= 0.0) {
            return invalid("hold_secs", format!("{} is not a duration", self.hold_secs));
        }
        self.finetune.validate()?;
        if !(0.0..=1.0).contains(&self.teacher_share) {
            return invalid(
                "teacher_share",
                format!("{} is not in [0, 1]", self.teacher_share),
            );
        }
        Ok(())
    }

    fn parsed_features(&self) -> Vec<Feature> {
        Feature::parse_list(&self.features).unwrap_or_default()
    }

    /// Widths from the inputs to the two thrusts.
    pub fn layers(&self) -> Vec<usize> {
        let mut layers = vec![self.features.len()];
        layers.extend(&self.hidden);
        layers.push(2);
        layers
    }
}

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

/// The labelled states of one training flight.
struct Labelled {
    inputs: Vec<f32>,
    labels: Vec<f32>,
    steps: u64,
    teacher_steps: u64,
}

/// Runs DAgger; see the module docs. `teacher_guide`: the network of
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
    let width = features.len();
    let teacher = Expert::new(sim.model, sim.world, config.teacher)
        .map_err(|e| ConfigError::Invalid(format!("distill.teacher: {e}")))?;
    let teacher = match teacher_guide {
        // The margin only matters where the expert flies; a teacher answers with its best plan.
        Some(guide) => guide
            .to_mlp_policy()
            .map_err(|e| e.to_string())
            .and_then(|network| teacher.with_guide(network, 0.0).map_err(|e| e.to_string()))
            .map_err(|e| ConfigError::Invalid(format!("distill.teacher_guide: {e}")))?,
        None => teacher,
    };
    let mut targets_rng = streams::rng(config.seed, streams::TRAINING);
    let mut fit_rng = streams::rng(config.seed, streams::DISTILL_FIT);
    let flight_steps = crate::eval::step_count(config.flight_secs, sim.model.dt_secs);
    // Drawn first, so the training flights' targets do not depend on how many there are.
    let mut selection_rng = streams::rng(config.seed, streams::DISTILL_SELECTION);
    let selection: Vec<_> = (0..config.selection_flights)
        .map(|_| generate_with(&mut selection_rng, EVALUATION_SET_SIZE, area))
        .collect();
    let validation: Vec<_> = VALIDATION_SEEDS
        .iter()
        .map(|&seed| vehicle_sim::targets::generate(seed, EVALUATION_SET_SIZE, area))
        .collect();
    let settings = EvalSettings::default();
    let validation_steps = crate::eval::step_count(settings.duration_secs, sim.model.dt_secs);

    // Hits on the selection flights (which choose what is kept) and on the validation sets
    // (reported for people choosing configurations, never used here).
    let score =
        |net: &Regressor, params: &[f32]| -> Result<(Vec<usize>, Vec<usize>), ConfigError> {
            let mlp = net.mlp_with(params).ok_or_else(|| {
                ConfigError::Invalid(
                    "distill: training made a parameter non-finite (lower distill.learning_rate)"
                        .into(),
                )
            })?;
            let student = MlpPolicy::new(mlp, features.clone())
                .map_err(|e| ConfigError::Invalid(format!("distill: {e}")))?;
            let mut flown: Vec<usize> = selection
                .iter()
                .chain(&validation)
                .collect::<Vec<_>>()
                .par_iter()
                .map(|set| fly(&mut student.clone(), sim, set, &settings).hits)
                .collect();
            let hits = flown.split_off(selection.len());
            Ok((flown, hits))
        };

    let (mut inputs, mut labels) = (Vec::new(), Vec::new());
    let mut regressor: Option<Regressor> = None;
    let mut curve = Vec::new();
    let mut round_validation_hits = Vec::new();
    let mut round_selection_hits = Vec::new();
    // (round, selection hits, parameters on standardised inputs)
    let mut best: Option<(usize, usize, Vec<f32>)> = None;
    let (mut steps, mut teacher_steps) = (0u64, 0u64);
    for round in 0..config.rounds {
        let share = config.teacher_share.powi(round as i32);
        let flights: Vec<_> = (0..config.flights_per_round)
            .map(|i| {
                let mut targets = generate_with(&mut targets_rng, config.targets_per_flight, area);
                if let Some(edge) = &config.edge_targets {
                    edge.apply(&mut targets_rng, &mut targets, area);
                }
                let stream = streams::distill_flight(round, i, config.flights_per_round);
                (targets, streams::rng(config.seed, stream))
            })
            .collect();
        let learner = regressor.as_ref().and_then(Regressor::to_mlp);
        let data: Vec<Labelled> = flights
            .into_par_iter()
            .map(|(targets, mix)| {
                let student = learner
                    .clone()
                    .and_then(|mlp| MlpPolicy::new(mlp, features.clone()).ok());
                label_flight(
                    config,
                    sim,
                    &targets,
                    Pilots {
                        teacher: teacher.clone(),
                        student,
                        teacher_share: share,
                        mix,
                    },
                    &features,
                    flight_steps,
                )
            })
            .collect();
        for flight in data {
            inputs.extend(flight.inputs);
            labels.extend(flight.labels);
            steps += flight.steps;
            teacher_steps += flight.teacher_steps;
        }
        let net = regressor.get_or_insert_with(|| {
            Regressor::new(
                config.layers(),
                config.hidden_activation,
                Normalizer::fit(&inputs, width),
                &mut fit_rng,
            )
        });
        let mut error = 0.0;
        for epoch in 0..config.epochs {
            let rate = geometric_rate(
                (config.learning_rate, config.learning_rate_end),
                epoch as u64,
                config.epochs as u64,
            );
            error = net.epoch(&inputs, &labels, config.batch, rate as f32, &mut fit_rng);
        }
        let (selection_hits, hits) = score(net, net.parameters())?;
        steps += validation_steps * (selection.len() + validation.len()) as u64;
        let total: usize = selection_hits.iter().sum();
        if best.as_ref().is_none_or(|(_, kept, _)| total > *kept) {
            best = Some((round, total, net.parameters().to_vec()));
        }
        curve.push(CurvePoint {
            iteration: round as u64 + 1,
            mean_hits: total as f64 / selection.len() as f64,
            mean_reward: -error,
            exploration: share,
        });
        progress.update(
            round as u64 + 1,
            &format!(
                "round {}: {} labels, error {error:.4}, selection hits {total}, validation {hits:?}",
                round + 1,
                labels.len() / 2
            ),
        );
        round_selection_hits.push(total);
        round_validation_hits.push(hits);
    }
    let (kept_round, mut kept_hits, mut kept) = best.expect("rounds >= 1");
    let net = regressor.expect("rounds >= 1");
    let mut kept_generation = None;

    // The evolution strategy from the kept round, on hits, in the standardised parameters
    // (so one noise size suits every input); its checkpoints compete on the same selection.
    let tune = &config.finetune;
    let mut mean = kept.clone();
    let mut adam = Adam::new(mean.len());
    let tune_steps = crate::eval::step_count(tune.flight_secs, sim.model.dt_secs);
    let stream_base = streams::distill_flight(config.rounds, 0, config.flights_per_round);
    // The fitness flights carry the upcoming targets the student reads and no more: the
    // features read the same numbers either way, and building eight per step is waste.
    let student_reads = Feature::look_ahead_of(&features);
    for generation in 0..tune.generations {
        let rate = geometric_rate(
            (tune.learning_rate, tune.learning_rate_end),
            generation,
            tune.generations,
        );
        let flights: Vec<FitnessFlight> = (0..tune.flights)
            .map(|_| FitnessFlight {
                targets: generate_with(&mut targets_rng, config.targets_per_flight, area),
                delay_steps: 0,
                look_ahead: student_reads,
            })
            .collect();
        let fitness = |params: &[f32]| {
            let Some(mut student) = net
                .mlp_with(params)
                .and_then(|mlp| MlpPolicy::new(mlp, features.clone()).ok())
            else {
                return Fitness {
                    reward: f64::NEG_INFINITY,
                    hits: 0,
                    steps: 0,
                };
            };
            policy_flights_fitness(&mut student, sim, &flights, tune_steps, &tune.rewards)
        };
        let stream0 = stream_base + generation * (tune.pairs as u64 + 1);
        let step = es_step(
            tune.pairs,
            config.seed,
            &mut mean,
            &mut adam,
            (tune.sigma, rate),
            stream0,
            &fitness,
        );
        steps += step.steps;
        let index = config.rounds as u64 + generation + 1;
        let mut message = format!(
            "ES generation {}: training hits {}",
            generation + 1,
            step.reported.hits
        );
        if (generation + 1) % tune.checkpoint_every == 0 || generation + 1 == tune.generations {
            let (selection_hits, hits) = score(&net, &mean)?;
            steps += validation_steps * (selection.len() + validation.len()) as u64;
            let total: usize = selection_hits.iter().sum();
            if total > kept_hits {
                (kept_hits, kept) = (total, mean.clone());
                kept_generation = Some(generation + 1);
            }
            message += &format!(", selection hits {total}, validation {hits:?}");
            round_selection_hits.push(total);
            round_validation_hits.push(hits);
        }
        curve.push(CurvePoint {
            iteration: index,
            // At the selection flights' length (the rounds' points), so one axis fits both.
            mean_hits: step.reported.hits as f64 / tune.flights as f64 * validation_steps as f64
                / tune_steps as f64,
            mean_reward: step.reported.reward / tune.flights as f64,
            exploration: tune.sigma,
        });
        progress.update(index, &message);
    }
    let policy = net
        .mlp_with(&kept)
        .and_then(|mlp| MlpPolicy::new(mlp, features.clone()).ok())
        .ok_or_else(|| ConfigError::Invalid("distill: the kept network is not finite".into()))?;
    Ok(DistillOutcome {
        policy,
        kept_generation,
        features,
        curve,
        round_selection_hits,
        round_validation_hits,
        kept_round,
        labels: labels.len() / 2,
        steps: steps + teacher_steps,
        teacher_steps,
    })
}

/// The learning rate of step `index` of `count`: geometric from `start` at the first to `end`
/// at the last (a single step takes `start`).
fn geometric_rate((start, end): (f64, f64), index: u64, count: u64) -> f64 {
    let fraction = index as f64 / (count.max(2) - 1) as f64;
    start * (end / start).powf(fraction)
}

/// Who flies a training flight: the teacher alone (no student yet), or per knot the teacher
/// with probability `teacher_share`, else the student.
struct Pilots {
    teacher: Expert,
    student: Option<MlpPolicy>,
    teacher_share: f64,
    mix: rand_chacha::ChaCha8Rng,
}

/// The labelling of one step's decision.
struct Labeller<'a> {
    pilots: Pilots,
    features: &'a [Feature],
    knot_steps: usize,
    teacher_flies: bool,
    label: vehicle_sim::Thrusts,
    last: [f32; 2],
    row: Vec<f32>,
    out: Labelled,
}

impl Labeller<'_> {
    /// The command of the step: at each knot the teacher answers from `truth` (the state the
    /// drone is in) and the student's features of `seen` are stored with its answer.
    fn decide(&mut self, truth: &Observation, seen: &Observation) -> vehicle_sim::Thrusts {
        // `out.steps` counts the decisions so far: the hold's and the flight's.
        if (self.out.steps as usize).is_multiple_of(self.knot_steps) {
            self.label = self.pilots.teacher.decide_now(truth);
            self.out.teacher_steps += self.pilots.teacher.config().model_steps_per_plan() as u64;
            Feature::fill(self.features, seen, self.last, &mut self.row);
            self.out.inputs.extend_from_slice(&self.row);
            self.out
                .labels
                .extend([self.label.left as f32, self.label.right as f32]);
            self.teacher_flies = self.pilots.student.is_none()
                || self.pilots.mix.random::<f64>() < self.pilots.teacher_share;
        }
        let thrusts = match &mut self.pilots.student {
            Some(student) => {
                let own = student.act(seen);
                if self.teacher_flies { self.label } else { own }
            }
            None => self.label,
        };
        self.last = [thrusts.left as f32, thrusts.right as f32];
        self.out.steps += 1;
        thrusts
    }
}

/// One training flight: first a hold at home of a drawn length (the autopilot holds there
/// before a mission, the target home and nothing after it), then the targets, labelled at
/// every knot.
fn label_flight(
    config: &DistillConfig,
    sim: &SimConfig,
    targets: &[vehicle_sim::Target],
    mut pilots: Pilots,
    features: &[Feature],
    flight_steps: u64,
) -> Labelled {
    let delay_steps = if config.max_delay_steps > 0 {
        pilots.mix.random_range(0..=config.max_delay_steps)
    } else {
        0
    };
    let hold_steps = crate::eval::step_count(config.hold_secs, sim.model.dt_secs);
    let hold_steps = if hold_steps > 0 {
        pilots.mix.random_range(0..=hold_steps)
    } else {
        0
    };
    let mut labeller = Labeller {
        knot_steps: pilots.teacher.config().knot_steps,
        pilots,
        features,
        teacher_flies: true,
        label: vehicle_sim::Thrusts::HALF,
        last: MlpPolicy::INITIAL_OUTPUTS,
        row: vec![0.0; features.len()],
        out: Labelled {
            inputs: Vec::new(),
            labels: Vec::new(),
            steps: 0,
            teacher_steps: 0,
        },
    };
    let mut line = DelayLine::new(delay_steps, vehicle_sim::State::START);
    let mut state = vehicle_sim::State::START;
    for _ in 0..hold_steps {
        let home = Target::ORIGIN;
        let truth = Observation::new(state, home);
        let seen = Observation::new(line.push(state), home);
        let thrusts = labeller.decide(&truth, &seen);
        state = vehicle_sim::step(&sim.model, &state, thrusts);
        if outside_by(sim, &state) > config.abandon_outside_m {
            return labeller.out;
        }
    }
    let mut flight = Flight::new(sim, targets, delay_steps)
        .with_look_ahead(policy::MAX_LOOK_AHEAD)
        .starting_from(state, line);
    for _ in 0..flight_steps {
        let truth = flight.observation();
        flight.step(|seen| labeller.decide(&truth, seen));
        if outside_by(sim, &flight.state()) > config.abandon_outside_m {
            break;
        }
    }
    labeller.out
}

/// How far outside the screen `state` is, m (0 on screen).
fn outside_by(sim: &SimConfig, state: &vehicle_sim::State) -> f64 {
    if !state.is_finite() {
        return f64::INFINITY;
    }
    let w = &sim.world;
    let dx = (w.x_min_m - state.x_m).max(state.x_m - w.x_max_m);
    let dy = (w.y_min_m - state.y_m).max(state.y_m - w.y_max_m);
    dx.max(dy).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    /// A run small enough for a debug build: a weak teacher, two rounds, a little ES.
    /// The kept network's parameters, bit for bit.
    fn parameter_bits(outcome: &DistillOutcome) -> Vec<u32> {
        let parameters = outcome.policy.mlp().parameters();
        parameters.iter().map(|p| p.to_bits()).collect()
    }

    fn tiny() -> DistillConfig {
        DistillConfig {
            teacher: PlannerConfig {
                samples: 8,
                iterations: 2,
                elites: 2,
                horizon_knots: 5,
                ..DistillConfig::default().teacher
            },
            hidden: vec![8],
            rounds: 2,
            flights_per_round: 3,
            flight_secs: 2.0,
            hold_secs: 1.0,
            epochs: 3,
            batch: 16,
            selection_flights: 1,
            finetune: Finetune {
                generations: 2,
                pairs: 2,
                flights: 1,
                flight_secs: 1.0,
                checkpoint_every: 1,
                ..Finetune::default()
            },
            ..DistillConfig::default()
        }
    }

    /// The progress reports' counts, in order.
    #[derive(Default)]
    struct Counted(std::sync::Mutex<Vec<u64>>);

    impl Progress for Counted {
        fn update(&self, done: u64, _message: &str) {
            self.0.lock().unwrap().push(done);
        }
    }

    #[test]
    fn distillation_is_deterministic_across_thread_counts() {
        let sim = SimConfig::default();
        let counted = Counted::default();
        let run = |threads, progress: &dyn Progress| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(&tiny(), None, &sim, TargetArea::default(), progress).unwrap())
        };
        let (a, b) = (run(1, &counted), run(2, &Silent));
        // A report per round, then per generation.
        assert_eq!(*counted.0.lock().unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parameter_bits(&a), parameter_bits(&b));
        assert_eq!(
            (a.steps, a.labels, a.kept_round, a.kept_generation),
            (b.steps, b.labels, b.kept_round, b.kept_generation)
        );
        // One label per knot of every flight (none leaves the screen in 3 s): 2 s of
        // targets after a hold of up to 1 s, two rounds of three flights.
        assert!(
            (2 * 3 * 10..=2 * 3 * 16).contains(&a.labels),
            "{} labels",
            a.labels
        );
        // Two rounds and two checkpoints compared; the kept one scored best among them.
        assert_eq!(a.round_selection_hits.len(), 4);
        let kept = match a.kept_generation {
            Some(generation) => tiny().rounds + generation as usize - 1,
            None => a.kept_round,
        };
        assert_eq!(
            a.round_selection_hits[kept],
            *a.round_selection_hits.iter().max().unwrap()
        );
        assert_eq!(a.curve.len(), 4);
        assert_eq!(
            a.features.iter().map(|f| f.name()).collect::<Vec<_>>(),
            tiny().features
        );
        let config = tiny();
        // Kept: the first round with the most selection hits, then a checkpoint only where it
        // beats everything before it.
        let rounds = &a.round_selection_hits[..config.rounds];
        let most = *rounds.iter().max().unwrap();
        assert_eq!(
            a.kept_round,
            rounds.iter().position(|&h| h == most).unwrap()
        );
        let (mut kept_hits, mut kept_generation) = (most, None);
        for (generation, &hits) in (1..).zip(&a.round_selection_hits[config.rounds..]) {
            if hits > kept_hits {
                (kept_hits, kept_generation) = (hits, Some(generation));
            }
        }
        assert_eq!(a.kept_generation, kept_generation);
        // The curve: a point per round (its selection hits per flight, minus its fitting error,
        // the teacher's share of the flying), then per generation at the ES's noise.
        for (index, point) in a.curve.iter().enumerate() {
            assert_eq!(point.iteration, index as u64 + 1);
            if index < config.rounds {
                let per_flight =
                    a.round_selection_hits[index] as f64 / config.selection_flights as f64;
                assert_eq!(point.mean_hits, per_flight);
                // The linear outputs' error in training is not bounded by the clip's 1.
                assert!(
                    point.mean_reward < 0.0 && point.mean_reward.is_finite(),
                    "{point:?}"
                );
                assert_eq!(point.exploration, config.teacher_share.powi(index as i32));
            } else {
                assert_eq!(point.exploration, config.finetune.sigma);
            }
        }
        // The teacher's rollouts: a whole plan per label.
        let per_plan = config.teacher.model_steps_per_plan() as u64;
        assert_eq!(a.teacher_steps, a.labels as u64 * per_plan);
        assert!(a.steps > a.teacher_steps);
    }

    /// What the tiny run trains, as recorded when it was written: a change to the labelling,
    /// the fitting or its schedule changes it. (It hits no target, so the fine-tuning's noise
    /// streams and checkpoints go unseen: docs/testing.md.) A change meant to change training
    /// updates these numbers (and retrains the shipped files).
    #[test]
    fn the_tiny_run_trains_what_it_trained_when_recorded() {
        let outcome = train(
            &tiny(),
            None,
            &SimConfig::default(),
            TargetArea::default(),
            &Silent,
        )
        .unwrap();
        // FNV-1a over the kept parameters' bits and the curve's (every round's fitting error
        // and every generation's reward: the rounds and generations not kept count too).
        let curve_bits = outcome
            .curve
            .iter()
            .flat_map(|point| [point.mean_hits.to_bits(), point.mean_reward.to_bits()]);
        let hash = parameter_bits(&outcome)
            .into_iter()
            .map(u64::from)
            .chain(curve_bits)
            .fold(0xcbf2_9ce4_8422_2325u64, |hash, bits| {
                (hash ^ bits).wrapping_mul(0x0000_0100_0000_01b3)
            });
        assert_eq!(
            (
                hash,
                outcome.labels,
                outcome.steps,
                outcome.kept_round,
                outcome.kept_generation
            ),
            (18_019_141_129_439_763_202, 75, 300_943, 0, None),
            "{:?}",
            outcome.round_selection_hits
        );
    }

    #[test]
    fn learning_rates_fall_geometrically_from_the_first_step_to_the_last() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        assert!(close(geometric_rate((1e-2, 1e-4), 0, 3), 1e-2));
        assert!(close(geometric_rate((1e-2, 1e-4), 1, 3), 1e-3));
        assert!(close(geometric_rate((1e-2, 1e-4), 2, 3), 1e-4));
        assert!(close(
            geometric_rate((1e-2, 1e-4), 1, 5),
            1e-2 * 0.01f64.powf(0.25)
        ));
        // A single step (or none) takes the first rate.
        assert!(close(geometric_rate((1e-2, 1e-4), 0, 1), 1e-2));
    }

    #[test]
    fn bad_settings_are_refused_by_name() {
        for (config, field) in [
            (
                DistillConfig {
                    features: vec!["dx_m".into(), "speed".into()],
                    ..tiny()
                },
                "features",
            ),
            (
                DistillConfig {
                    hidden: vec![8, 0],
                    ..tiny()
                },
                "hidden",
            ),
            (
                DistillConfig {
                    hidden_activation: Activation::Silu,
                    ..tiny()
                },
                "hidden_activation",
            ),
            (
                DistillConfig {
                    teacher_share: 1.5,
                    ..tiny()
                },
                "teacher_share",
            ),
            (
                DistillConfig {
                    rounds: 0,
                    ..tiny()
                },
                "rounds",
            ),
            (
                DistillConfig {
                    hold_secs: f64::INFINITY,
                    ..tiny()
                },
                "hold_secs",
            ),
            (
                DistillConfig {
                    teacher: PlannerConfig {
                        elites: 99,
                        ..tiny().teacher
                    },
                    ..tiny()
                },
                "planner.elites",
            ),
            (
                DistillConfig {
                    finetune: Finetune {
                        sigma: 0.0,
                        ..Finetune::default()
                    },
                    ..tiny()
                },
                "finetune.sigma",
            ),
        ] {
            let error = config.validate().unwrap_err().to_string();
            assert!(error.contains(field), "{field}: {error}");
        }
        assert!(DistillConfig::default().validate().is_ok());
    }

    #[test]
    fn edge_targets_lie_in_the_border_band() {
        let area = TargetArea::default();
        let edge = EdgeTargets {
            share: 1.0,
            band_m: 0.1,
        };
        let mut rng = streams::rng(1, streams::TRAINING);
        let uniform = generate_with(&mut rng, 300, area);
        let mut targets = uniform.clone();
        EdgeTargets { share: 0.0, ..edge }.apply(&mut rng, &mut targets, area);
        assert_eq!(targets, uniform);
        edge.apply(&mut rng, &mut targets, area);
        let (w, h) = (area.half_width_m, area.half_height_m);
        let (mut x_only, mut y_only, mut corners) = (0, 0, 0);
        for t in &targets {
            assert!(
                t.x_m.abs() <= w && t.y_m.abs() <= h,
                "{t:?} outside the area"
            );
            let near_x = t.x_m.abs() >= w - 0.1;
            let near_y = t.y_m.abs() >= h - 0.1;
            match (near_x, near_y) {
                (true, true) => corners += 1,
                (true, false) => x_only += 1,
                (false, true) => y_only += 1,
                (false, false) => panic!("{t:?} is not within 0.1 m of an edge"),
            }
        }
        // One in three of each kind is drawn (a uniform coordinate may land in a band too).
        assert!(
            x_only > 50 && y_only > 50 && corners > 80,
            "{x_only} {y_only} {corners}"
        );
    }

    #[test]
    fn edge_targets_train_deterministically_and_change_what_is_learned() {
        let sim = SimConfig::default();
        let with_edges = DistillConfig {
            edge_targets: Some(EdgeTargets {
                share: 0.5,
                band_m: 0.1,
            }),
            finetune: Finetune::default(),
            ..tiny()
        };
        let run = |config: &DistillConfig, threads| {
            let outcome = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(config, None, &sim, TargetArea::default(), &Silent).unwrap());
            parameter_bits(&outcome)
        };
        let edges = run(&with_edges, 1);
        assert_eq!(edges, run(&with_edges, 2));
        let without = DistillConfig {
            edge_targets: None,
            ..with_edges.clone()
        };
        assert_ne!(edges, run(&without, 1));
        // Not set, it is not written: configs (and provenances) made before it keep their bytes.
        let text = serde_json::to_string(&without).unwrap();
        assert!(!text.contains("edge_targets"), "{text}");
        assert!(
            serde_json::to_string(&with_edges)
                .unwrap()
                .contains("edge_targets")
        );
    }

    /// A teacher guided by a network teaches other lessons, as deterministically, and one that
    /// would read more of the mission than the teacher sees is refused by name.
    #[test]
    fn a_teacher_guide_changes_the_lessons_and_must_see_no_more_than_the_teacher() {
        let sim = SimConfig::default();
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../policies/distilled.json");
        let text = std::fs::read_to_string(path).unwrap();
        let policy::PolicyFile::Neural(network) = policy::PolicyFile::from_json_str(&text).unwrap()
        else {
            panic!("{path}: not a neural policy file");
        };
        let guide = ExpertGuide {
            prefer_margin: 0.0,
            network,
        };
        let run = |config: &DistillConfig, guide| {
            train(config, guide, &sim, TargetArea::default(), &Silent)
        };
        let plain = run(&tiny(), None).unwrap();
        let guided = run(&tiny(), Some(&guide)).unwrap();
        let again = run(&tiny(), Some(&guide)).unwrap();
        assert_eq!(parameter_bits(&guided), parameter_bits(&again));
        assert_ne!(parameter_bits(&plain), parameter_bits(&guided));
        // The network reads the next target; a teacher seeing the current one only may not.
        let blind = DistillConfig {
            teacher: PlannerConfig {
                look_ahead: 0,
                ..tiny().teacher
            },
            features: [
                "dx_m",
                "dy_m",
                "velocity_x_mps",
                "velocity_y_mps",
                "x_m",
                "y_m",
            ]
            .map(String::from)
            .to_vec(),
            ..tiny()
        };
        let Err(error) = run(&blind, Some(&guide)) else {
            panic!("a guide reading the next target accepted by a teacher that does not");
        };
        let error = error.to_string();
        assert!(
            error.contains("distill.teacher_guide") && error.contains("planner.look_ahead"),
            "{error}"
        );
    }

    #[test]
    fn bad_edge_targets_are_refused_by_name() {
        let sim = SimConfig::default();
        for (share, band_m, field) in [
            (1.5, 0.1, "edge_targets.share"),
            (-0.1, 0.1, "edge_targets.share"),
            (0.2, 0.0, "edge_targets.band_m"),
            (0.2, 0.5, "edge_targets.band_m"),
            (0.2, f64::NAN, "edge_targets.band_m"),
        ] {
            let config = DistillConfig {
                edge_targets: Some(EdgeTargets { share, band_m }),
                ..tiny()
            };
            let Err(error) = train(&config, None, &sim, TargetArea::default(), &Silent) else {
                panic!("{field}: {share}, {band_m} accepted");
            };
            let error = error.to_string();
            assert!(error.contains(field), "{field}: {error}");
        }
    }

    #[test]
    fn fitness_flights_carrying_only_what_the_student_reads_score_the_same_bits() {
        use policy::{Mlp, MlpTopology, OutputActivation};
        let sim = SimConfig::default();
        let features = vec![
            Feature::DxM,
            Feature::DyM,
            Feature::NextDxM,
            Feature::NextDyM,
            Feature::VelocityXMps,
            Feature::VelocityYMps,
        ];
        let topology = MlpTopology {
            layers: vec![features.len(), 16, 2],
            hidden_activation: Activation::Tanh,
        };
        let mut rng = streams::rng(7, 0);
        let parameters = (0..topology.parameter_count())
            .map(|_| rng.random_range(-1.0..=1.0))
            .collect();
        let mlp = Mlp::new(topology, OutputActivation::Clip, parameters).unwrap();
        let mut student = MlpPolicy::new(mlp, features.clone()).unwrap();
        // A set starting where the drone does (hit at once), and one used up in two steps, so
        // the look-ahead's end (the hold point, then nothing) is read too.
        let home = Target::ORIGIN;
        let mut targets = vec![home];
        targets.extend(generate_with(&mut rng, 30, TargetArea::default()));
        let sets = [targets, vec![home, home]];
        let rewards = NeuroRewards::default();
        let score = |student: &mut MlpPolicy, look_ahead| {
            let flights: Vec<_> = sets
                .iter()
                .map(|targets| FitnessFlight {
                    targets: targets.clone(),
                    delay_steps: 0,
                    look_ahead,
                })
                .collect();
            let fitness = policy_flights_fitness(student, &sim, &flights, 2_000, &rewards);
            (fitness.reward.to_bits(), fitness.hits, fitness.steps)
        };
        let reads = Feature::look_ahead_of(&features);
        assert_eq!(reads, 1);
        let all = score(&mut student, policy::MAX_LOOK_AHEAD);
        assert!(all.1 >= 3, "the sets' first targets are hit: {all:?}");
        assert_eq!(score(&mut student, reads), all);
        // It does read the next target: without look-ahead its `next_*` read the current one.
        assert_ne!(score(&mut student, 0).0, all.0);
    }

    #[test]
    fn outside_by_measures_from_the_nearest_edge() {
        let sim = SimConfig::default();
        let at = |x_m, y_m| vehicle_sim::State {
            x_m,
            y_m,
            ..vehicle_sim::State::START
        };
        assert_eq!(outside_by(&sim, &at(0.0, 0.0)), 0.0);
        assert!((outside_by(&sim, &at(0.95, 0.0)) - 0.2).abs() < 1e-12);
        assert!((outside_by(&sim, &at(0.0, -0.8)) - 0.3).abs() < 1e-12);
        // Beyond the other two edges.
        assert!((outside_by(&sim, &at(-0.95, 0.0)) - 0.2).abs() < 1e-12);
        assert!((outside_by(&sim, &at(0.0, 0.8)) - 0.3).abs() < 1e-12);
        assert_eq!(outside_by(&sim, &at(f64::NAN, 0.0)), f64::INFINITY);
    }
}
