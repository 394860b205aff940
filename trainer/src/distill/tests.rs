//! DAgger and its fine-tuning end to end on a tiny teacher.

use policy::PlannerConfig;
use policy::neural::Activation;
use rand::Rng;
use vehicle_sim::Target;
use vehicle_sim::targets::generate_with;

use super::*;
use crate::neuro::{FitnessFlight, NeuroRewards, policy_flights_fitness};
use crate::progress::Silent;

/// A run small enough for a debug build: a weak teacher, two rounds, a little ES.
/// The kept network's parameters, bit for bit.
fn parameter_bits(outcome: &DistillOutcome) -> Vec<u32> {
    let parameters = outcome.policy.mlp().parameters();
    parameters.iter().map(|p| p.to_bits()).collect()
}

/// `train` of `config` in `sim` on a pool of `threads` threads.
fn train_on(threads: usize, config: &DistillConfig, sim: &SimConfig) -> DistillOutcome {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| train(config, None, sim, TargetArea::default(), &Silent).unwrap())
}

/// The default world under the disturbance preset `name`.
fn world(name: &str) -> SimConfig {
    SimConfig {
        disturbances: vehicle_sim::Disturbances::preset(name).unwrap(),
        ..SimConfig::default()
    }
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
            let per_flight = a.round_selection_hits[index] as f64 / config.selection_flights as f64;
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
        (3_107_041_971_054_526_200, 75, 300_743, 0, None),
        "{:?}",
        outcome.round_selection_hits
    );
}

/// Domain randomisation: in a gusty world each labelling and fine-tuning flight draws its own
/// disturbances, deterministically on any thread count, and a student reading the wind learns
/// other lessons than in still air.
#[test]
fn a_disturbed_world_trains_deterministically_and_teaches_other_lessons() {
    let mut config = tiny();
    config
        .features
        .extend(["wind_x_mps".to_string(), "wind_y_mps".to_string()]);
    let gusty = world("gusty");
    let (a, b) = (train_on(1, &config, &gusty), train_on(2, &config, &gusty));
    assert_eq!(parameter_bits(&a), parameter_bits(&b));
    assert_eq!((a.steps, a.labels), (b.steps, b.labels));
    let calm = train_on(2, &config, &SimConfig::default());
    assert_ne!(parameter_bits(&a), parameter_bits(&calm));
    // Half the flights in still air: a third lesson, as deterministic.
    let half = DistillConfig {
        calm_share: 0.5,
        ..config.clone()
    };
    let (c, d) = (train_on(1, &half, &gusty), train_on(2, &half, &gusty));
    assert_eq!(parameter_bits(&c), parameter_bits(&d));
    assert_ne!(parameter_bits(&c), parameter_bits(&a));
    assert_ne!(parameter_bits(&c), parameter_bits(&calm));
}

/// A teacher that knows the motors teaches other lessons where the motors lag, as
/// deterministically; where they do not, it is the teacher it was, bit for bit.
#[test]
fn a_teacher_knowing_the_motors_teaches_other_lessons_where_they_lag() {
    let knowing = DistillConfig {
        teacher_knows_motors: true,
        ..tiny()
    };
    let sluggish = world("sluggish");
    let (a, b) = (
        train_on(1, &knowing, &sluggish),
        train_on(2, &knowing, &sluggish),
    );
    assert_eq!(parameter_bits(&a), parameter_bits(&b));
    let unknowing = train_on(2, &tiny(), &sluggish);
    assert_ne!(parameter_bits(&a), parameter_bits(&unknowing));
    let gusty = world("gusty");
    assert_eq!(
        parameter_bits(&train_on(2, &knowing, &gusty)),
        parameter_bits(&train_on(2, &tiny(), &gusty))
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
                calm_share: -0.1,
                ..tiny()
            },
            "calm_share",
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
        (
            DistillConfig {
                finetune: Finetune {
                    calm_share: Some(2.0),
                    ..Finetune::default()
                },
                ..tiny()
            },
            "finetune.calm_share",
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
    let run = |config: &DistillConfig, threads| parameter_bits(&train_on(threads, config, &sim));
    let edges = run(&with_edges, 1);
    assert_eq!(edges, run(&with_edges, 2));
    let without = DistillConfig {
        edge_targets: None,
        ..with_edges.clone()
    };
    assert_ne!(edges, run(&without, 1));
    // Not set, it is not written: a config (and a provenance) says only what was set.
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
    let path = crate::test_support::repo_file("policies/distilled.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let policy::PolicyFile::Neural(network) = policy::PolicyFile::from_json_str(&text).unwrap()
    else {
        panic!("{}: not a neural policy file", path.display());
    };
    let guide = ExpertGuide {
        prefer_margin: 0.0,
        network,
    };
    let run =
        |config: &DistillConfig, guide| train(config, guide, &sim, TargetArea::default(), &Silent);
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
                world: crate::flight::FlightWorld::AsConfigured,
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
