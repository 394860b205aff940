//! The expert as a policy flies it: determinism, knots, branches, the guide, hits mid-knot.

use super::*;

use super::testing::*;
use crate::observation::Upcoming;

#[test]
fn the_decision_is_deterministic_and_reset_starts_over() {
    let targets = [
        Target::new(0.4, 0.2),
        Target::new(-0.3, -0.2),
        Target::new(0.1, 0.3),
    ];
    let mut a = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
    let mut b = a.clone();
    let (first, hits) = fly(&mut a, 600, &targets);
    let (second, _) = fly(&mut b, 600, &targets);
    assert_eq!(first, second);
    assert!(hits >= 2, "the expert reaches targets: {hits}");
    a.reset();
    assert_eq!(
        fly(&mut a, 600, &targets).0,
        first,
        "reset forgets everything"
    );
    // Commands change only at knot boundaries.
    for (i, pair) in first.windows(2).enumerate() {
        if (i + 1) % 20 != 0 {
            assert_eq!(pair[0], pair[1], "step {}", i + 1);
        }
    }
}

/// Planning in still air, a steady breeze holds the drone just off each target; shown the
/// wind, the planner flies through them as in still air.
#[test]
fn shown_the_wind_it_plans_in_it_and_reaches_what_a_breeze_denies_it() {
    let targets: Vec<Target> = (0..12)
        .map(|i| {
            let i = f64::from(i);
            Target::new(0.4 * (1.3 * i).sin(), 0.25 * (0.7 * i).cos())
        })
        .collect();
    let config = PlannerConfig {
        horizon_knots: 20,
        look_ahead: 5,
        ..small()
    };
    let expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
    let breeze = [0.1, 0.0];
    let (_, calm) = fly(&mut expert.clone(), 1500, &targets);
    let (_, unaware) = fly_in_wind(&mut expert.clone(), 1500, &targets, breeze, STILL_AIR);
    let (_, aware) = fly_in_wind(&mut expert.clone(), 1500, &targets, breeze, breeze);
    assert!(
        aware + 1 >= calm && aware >= unaware + 3,
        "calm {calm}, unaware {unaware}, aware {aware}"
    );
}

#[test]
fn a_branch_flies_other_plans_and_branch_zero_the_same() {
    let targets = [Target::new(0.3, 0.2), Target::new(-0.2, -0.1)];
    let mut expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
    let (_, _) = fly(&mut expert, 30, &targets);
    let mut same = expert.branched(0);
    let mut other = expert.branched(1);
    let (base, _) = fly(&mut expert.clone(), 200, &targets);
    assert_eq!(fly(&mut same, 200, &targets).0, base);
    let (branch, _) = fly(&mut other, 200, &targets);
    assert_ne!(branch, base);
    assert_eq!(fly(&mut expert.branched(1), 200, &targets).0, branch);
}

#[test]
fn decide_now_plans_from_the_state_given() {
    let mut expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
    let above = Observation::new(State::START, Target::new(0.0, 0.3));
    let climb = expert.decide_now(&above);
    // From rest under a target it climbs: more than hover thrust in all.
    assert!(climb.left + climb.right > 1.05, "{climb:?}");
    // Deterministic: a fresh expert asked the same gives the same.
    let mut fresh = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
    assert_eq!(fresh.decide_now(&above), climb);
    // The answer depends on the state: moving up fast under the target, it brakes.
    let rising = State {
        velocity_y_mps: 1.5,
        ..State::START
    };
    let brake = fresh.decide_now(&Observation::new(rising, Target::new(0.0, 0.3)));
    assert!(
        brake.left + brake.right < climb.left + climb.right,
        "{brake:?}"
    );
    // Planned from that very state, not from one a knot on.
    assert_eq!(fresh.planning.as_ref().unwrap().start, rising);
}

#[test]
fn a_plan_starts_where_the_knot_in_flight_leaves_the_drone() {
    let config = PlannerConfig {
        look_ahead: 1,
        ..small()
    };
    let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
    let moving = State {
        velocity_x_mps: 0.2,
        ..State::START
    };
    // The target just above is hit on the way through the committed knot (hover, on the
    // first call), so the plan chases the one after it.
    let next = Target::new(0.3, 0.3);
    let observation = Observation {
        state: moving,
        target: Target::new(0.0, 0.05),
        upcoming: Upcoming::from_slice(&[next]),
        wind_mps: [0.0; 2],
        position_sigma_m: 0.0,
    };
    expert.act(&observation);
    let planning = expert.planning.as_ref().unwrap();
    assert_eq!(planning.start, flown(moving, HOVER, config.knot_steps));
    assert_eq!(planning.previous, HOVER);
    assert_eq!((planning.chase.len, planning.chase.at(0)), (1, next));
}

/// Told its motors' lag, the planner predicts where each knot leaves the drone exactly, on
/// `vehicle_sim`'s lagged motors, from the thrusts its own commands left; told nothing of
/// it, it does not.
#[test]
fn told_the_motors_lag_a_plan_starts_where_the_lagged_motors_leave_the_drone() {
    use vehicle_sim::disturbance::MotorSettings;
    use vehicle_sim::{Disturbance, Disturbances};
    let sluggish_motors = Disturbances {
        motors: MotorSettings {
            lag_tau_secs: 0.08,
            ..Disturbances::CALM.motors
        },
        ..Disturbances::CALM
    };
    let target = Target::new(0.4, 0.3);
    let mispredicted = |config: PlannerConfig| {
        let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        let mut world = Disturbance::new(&sluggish_motors, &ModelParams::default(), State::START);
        let mut predicted = None;
        let mut wrong = 0;
        for step in 0..config.knot_steps * 12 {
            if step % config.knot_steps == 0
                && let Some(state) = predicted
            {
                wrong += usize::from(state != world.truth().state);
            }
            let seen = Observation::new(world.sensed(), target);
            let thrusts = expert.act(&seen);
            if step % config.knot_steps == 0 {
                predicted = Some(expert.planning.as_ref().unwrap().start);
            }
            world.step(thrusts);
        }
        wrong
    };
    let lagged = PlannerConfig {
        motor_lag_secs: 0.08,
        ..small()
    };
    // Eleven switches are compared; the first plan starts from hover, where a lag is still.
    assert_eq!(mispredicted(lagged), 0);
    let unaware = mispredicted(small());
    assert!(unaware >= 9, "{unaware} of 11 mispredicted");
    // Where another flies, it is told the motors; reset puts them back at hover.
    let mut expert = Expert::new(ModelParams::default(), World::default(), lagged).unwrap();
    expert.set_motors(Thrusts::new(0.7, 0.3));
    assert_eq!(expert.motors, [0.7, 0.3]);
    expert.reset();
    assert_eq!(expert.motors, HOVER);
}

#[test]
fn the_guide_flies_a_knot_when_its_flight_costs_at_most_the_margin_more() {
    let config = small();
    for (guide_cost, flies) in [(-97.0, true), (-94.0, false)] {
        let mut expert = Expert::new(ModelParams::default(), World::default(), config)
            .unwrap()
            .with_guide(constant_guide(0.75, 0.25), 5.0)
            .unwrap();
        let observation = Observation::new(State::START, Target::new(0.2, 0.2));
        for _ in 0..config.knot_steps {
            expert.act(&observation);
        }
        let planning = expert.planning.as_mut().unwrap();
        planning.best_cost = -100.0;
        planning.guide_cost = guide_cost;
        let thrusts = expert.act(&observation);
        let flying_steps = expert.guide.as_ref().unwrap().flying_steps;
        if flies {
            assert_eq!(thrusts, Thrusts::new(0.75, 0.25));
            assert_eq!(flying_steps, config.knot_steps - 1);
        } else {
            assert_ne!(thrusts, Thrusts::new(0.75, 0.25));
            assert_eq!(flying_steps, 0);
        }
    }
}

#[test]
fn each_call_rolls_out_its_share_and_a_finished_plan_waits_for_its_knot() {
    // 190 rollouts per plan, 10 per call over a knot of 20: batches of 8 and 2 per call,
    // and the knot's last calls find the plan done.
    let config = PlannerConfig {
        samples: 100,
        elites: 10,
        iterations: 2,
        ..small()
    };
    let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
    assert_eq!(
        (config.rollouts_per_plan(), expert.rollouts_per_step()),
        (190, 10)
    );
    let observation = Observation::new(State::START, Target::new(0.2, 0.2));
    expert.act(&observation);
    assert_eq!(expert.planning.as_ref().unwrap().costs.len(), 10);
    for _ in 1..config.knot_steps {
        expert.act(&observation);
    }
    let planning = expert.planning.as_ref().unwrap();
    assert_eq!(planning.iteration, config.iterations);
    assert_eq!(planning.costs.len(), config.elites);
    // Each plan its own RNG stream.
    assert_eq!(expert.plans, 1);
    expert.act(&observation);
    assert_eq!(expert.plans, 2);
}

#[test]
fn work_is_spread_evenly_over_a_knot() {
    let config = PlannerConfig::default();
    let expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
    let per_step = expert.rollouts_per_step();
    assert!(per_step * config.knot_steps >= config.rollouts_per_plan());
    assert!((per_step - 1) * config.knot_steps < config.rollouts_per_plan());
    assert_eq!(
        config.model_steps_per_plan(),
        (256 + 3 * (256 - 24)) * 400 + 20
    );
}

#[test]
fn a_guide_flies_after_a_hit_and_the_knots_it_is_preferred_for() {
    let (first, second) = (Target::new(0.3, 0.2), Target::new(-0.4, -0.1));
    let answer = Thrusts::new(f64::from(0.6f32), f64::from(0.45f32));
    let hurried = PlannerConfig {
        replan_at_hit_steps: 4,
        ..small()
    };
    let guided = |config: PlannerConfig, prefer_margin: f64| {
        Expert::new(ModelParams::default(), World::default(), config)
            .unwrap()
            .with_guide(constant_guide(0.6, 0.45), prefer_margin)
            .unwrap()
    };
    // The hover it starts with until the switch at step 7; the guide for the 4 steps the
    // plan for the new target takes; then that plan (a constant answer is no plan's best).
    let mut expert = guided(hurried, 0.0);
    let commands = fly_through_a_switch(&mut expert, 45, 7, first, second);
    assert!(
        commands[..7].iter().all(|c| *c == Thrusts::HALF),
        "{commands:?}"
    );
    assert!(commands[7..11].iter().all(|c| *c == answer), "{commands:?}");
    assert_ne!(commands[11], answer);
    assert!(commands[11..31].iter().all(|c| *c == commands[11]));
    // Deterministic, and reset forgets what the guide flew.
    expert.reset();
    assert_eq!(
        fly_through_a_switch(&mut expert, 45, 7, first, second),
        commands
    );
    assert_eq!(
        fly_through_a_switch(&mut guided(hurried, 0.0), 45, 7, first, second),
        commands
    );
    // Preferred by any margin, it flies every knot from the hit on.
    let commands = fly_through_a_switch(&mut guided(hurried, 1e12), 45, 7, first, second);
    assert!(commands[7..].iter().all(|c| *c == answer), "{commands:?}");
    // Without replanning at hits it waits for the knot, like the planner alone.
    let commands = fly_through_a_switch(&mut guided(small(), 0.0), 25, 7, first, second);
    assert!(commands[..20].iter().all(|c| *c == Thrusts::HALF));
}

#[test]
fn a_guide_must_see_no_more_than_the_planner_and_a_margin_is_not_negative() {
    use crate::features::Feature;
    use crate::mlp::{Mlp, MlpTopology, OutputActivation};
    use crate::neural::Activation;
    let current_only = PlannerConfig {
        look_ahead: 0,
        ..small()
    };
    let expert = Expert::new(ModelParams::default(), World::default(), current_only).unwrap();
    let topology = MlpTopology {
        layers: vec![2, 2],
        hidden_activation: Activation::Tanh,
    };
    let mlp = Mlp::new(topology, OutputActivation::Clip, vec![0.0; 6]).unwrap();
    let next_reader = MlpPolicy::new(mlp, vec![Feature::DxM, Feature::NextDxM]).unwrap();
    let error = expert
        .clone()
        .with_guide(next_reader.clone(), 0.0)
        .unwrap_err();
    assert!(
        error.to_string().contains("guide.network.observation"),
        "{error}"
    );
    // Reading as far as the planner sees is allowed.
    let sees_next = PlannerConfig {
        look_ahead: 1,
        ..small()
    };
    Expert::new(ModelParams::default(), World::default(), sees_next)
        .unwrap()
        .with_guide(next_reader, 0.0)
        .unwrap();
    let error = expert
        .with_guide(constant_guide(0.5, 0.5), -1.0)
        .unwrap_err();
    assert!(error.to_string().contains("guide.prefer_margin"), "{error}");
}

#[test]
fn a_hit_mid_knot_starts_a_plan_over_that_takes_over_hurry_steps_later() {
    let (first, second) = (Target::new(0.3, 0.2), Target::new(-0.4, -0.1));
    let hurried = PlannerConfig {
        replan_at_hit_steps: 4,
        ..small()
    };
    let mut expert = Expert::new(ModelParams::default(), World::default(), hurried).unwrap();
    let commands = fly_through_a_switch(&mut expert, 45, 7, first, second);
    // The first knot flies the hover it started with until 4 steps after the switch at
    // step 7; the plan made from there flies a whole knot (20 steps), then the next.
    assert!(
        commands[..11].iter().all(|c| *c == Thrusts::HALF),
        "{commands:?}"
    );
    assert_ne!(commands[11], Thrusts::HALF);
    assert!(commands[11..31].iter().all(|c| *c == commands[11]));
    assert_ne!(commands[31], commands[11]);
    // A hurried plan's rollouts are spread over its 4 steps, then the pace is the knot's.
    let mut probe = Expert::new(ModelParams::default(), World::default(), hurried).unwrap();
    fly_through_a_switch(&mut probe, 8, 7, first, second);
    assert_eq!(
        probe.hurried_rollouts,
        Some(hurried.rollouts_per_plan().div_ceil(4))
    );
    fly_through_a_switch(&mut probe, 4, 0, second, second);
    assert_eq!(probe.hurried_rollouts, None);

    // Off (the default), the switch waits for the knot: the hover flies all 20 steps.
    let mut paced = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
    let commands = fly_through_a_switch(&mut paced, 25, 7, first, second);
    assert!(commands[..20].iter().all(|c| *c == Thrusts::HALF));
    assert_ne!(commands[20], Thrusts::HALF);

    // Deterministic, and reset forgets the target seen.
    expert.reset();
    assert_eq!(
        fly_through_a_switch(&mut expert, 45, 7, first, second),
        fly_through_a_switch(
            &mut Expert::new(ModelParams::default(), World::default(), hurried).unwrap(),
            45,
            7,
            first,
            second
        )
    );
}
