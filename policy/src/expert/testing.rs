//! What the expert's tests share: a small planner and flights of it.

// What the tests of every part read, in one glob.
pub(super) use rand::SeedableRng;
pub(super) use rand_chacha::ChaCha8Rng;
pub(super) use vehicle_sim::model::ModelParams;
pub(super) use vehicle_sim::{State, Target, Thrusts, World, step};

pub(super) use super::{Expert, Knot, PlannerConfig, ROLLOUT_LANES};
pub(super) use crate::mlp::MlpPolicy;
pub(super) use crate::observation::{Observation, Policy, Upcoming};

pub(super) const HOVER: Knot = [0.5, 0.5];
pub(super) const STILL_AIR: Knot = [0.0, 0.0];

pub(super) fn small() -> PlannerConfig {
    PlannerConfig {
        samples: 32,
        iterations: 2,
        elites: 4,
        horizon_knots: 10,
        ..PlannerConfig::default()
    }
}

pub(super) fn fly(expert: &mut Expert, steps: usize, targets: &[Target]) -> (Vec<Thrusts>, usize) {
    fly_in_wind(expert, steps, targets, STILL_AIR, STILL_AIR)
}

/// [`fly`] in a steady wind of `wind_mps`, the expert shown `shown_mps` as the wind.
pub(super) fn fly_in_wind(
    expert: &mut Expert,
    steps: usize,
    targets: &[Target],
    wind_mps: Knot,
    shown_mps: Knot,
) -> (Vec<Thrusts>, usize) {
    let model = ModelParams::default();
    let world = World::default();
    let mut state = State::START;
    let mut next = 0;
    let mut commands = Vec::new();
    for _ in 0..steps {
        let observation = Observation {
            state,
            target: targets.get(next).copied().unwrap_or(Target::ORIGIN),
            upcoming: Upcoming::from_slice(targets.get(next + 1..).unwrap_or(&[])),
            wind_mps: shown_mps,
            position_sigma_m: 0.0,
        };
        let thrusts = expert.act(&observation);
        commands.push(thrusts);
        state = vehicle_sim::step_in_wind(&model, &state, thrusts, wind_mps);
        if next < targets.len() && world.is_hit(&state, targets[next]) {
            next += 1;
        }
    }
    (commands, next)
}

/// `steps` steps of `knot` from `state`, on the default model.
pub(super) fn flown(mut state: State, knot: Knot, steps: usize) -> State {
    for _ in 0..steps {
        state = step(
            &ModelParams::default(),
            &state,
            Thrusts::new(knot[0], knot[1]),
        );
    }
    state
}

/// A network that always answers `left`, `right` (no hidden layer: zero weights, the
/// biases), reading the offset to the target.
pub(super) fn constant_guide(left: f32, right: f32) -> MlpPolicy {
    use crate::features::Feature;
    use crate::mlp::{Mlp, MlpTopology, OutputActivation};
    use crate::neural::Activation;
    let topology = MlpTopology {
        layers: vec![2, 2],
        hidden_activation: Activation::Tanh,
    };
    let parameters = vec![0.0, 0.0, 0.0, 0.0, left, right];
    let mlp = Mlp::new(topology, OutputActivation::Clip, parameters).unwrap();
    MlpPolicy::new(mlp, vec![Feature::DxM, Feature::DyM]).unwrap()
}

/// Flies `steps` from rest seeing `first` as the target until step `switch`, then
/// `second` (a hit as the autopilot and `trainer eval` show it), and returns the commands.
pub(super) fn fly_through_a_switch(
    expert: &mut Expert,
    steps: usize,
    switch: usize,
    first: Target,
    second: Target,
) -> Vec<Thrusts> {
    let model = ModelParams::default();
    let mut state = State::START;
    (0..steps)
        .map(|index| {
            let target = if index < switch { first } else { second };
            let thrusts = expert.act(&Observation::new(state, target));
            state = step(&model, &state, thrusts);
            thrusts
        })
        .collect()
}
