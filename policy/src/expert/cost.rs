//! What a rollout costs (the terms of the module docs): the running tally of one rollout, and
//! a plan's rollouts scored side by side.

use vehicle_sim::{Band, State, Thrusts, World, step};

use super::chase::Chase;
use super::settings::CostWeights;
use super::{Expert, Knot};

/// The running cost of one rollout (the terms of the module docs), shared by the plans'
/// rollouts and the guide's. Its methods are `#[inline]`: the rollouts call them after every
/// model step, from the planning loop's module (another codegen unit).
pub(super) struct Tally<'a> {
    weights: &'a CostWeights,
    world: &'a World,
    chase: &'a Chase,
    dt_secs: f64,
    /// The band along the edges (charged when its weight is > 0), made once per rollout.
    near_edge: Band,
    pub(super) hits: usize,
    steps: usize,
    cost: f64,
}

impl<'a> Tally<'a> {
    #[inline]
    pub(super) fn new(expert: &'a Expert, chase: &'a Chase) -> Self {
        let weights = &expert.config.weights;
        Self {
            weights,
            world: &expert.world,
            chase,
            dt_secs: expert.model.dt_secs,
            near_edge: expert.world.band(weights.near_edge_band_m),
            hits: 0,
            steps: 0,
            cost: 0.0,
        }
    }

    #[inline]
    pub(super) fn thrust_change(&mut self, before: Knot, after: Knot) {
        let w = self.weights.thrust_change;
        if w > 0.0 {
            self.cost += w * ((after[0] - before[0]).abs() + (after[1] - before[1]).abs());
        }
    }

    /// After each model step.
    #[inline]
    pub(super) fn stepped(&mut self, state: &State) {
        let w = self.weights;
        let dt = self.dt_secs;
        self.steps += 1;
        // The hit test's distance is the cost's too, unless the target is hit: one square root.
        let mut distance_m = World::distance_m(state, self.chase.at(self.hits));
        if self.hits < self.chase.len && distance_m < self.world.hit_radius_m {
            self.hits += 1;
            self.cost += -w.hit + w.hit_time_per_s * self.steps as f64 * dt;
            distance_m = World::distance_m(state, self.chase.at(self.hits));
        }
        self.cost += w.distance_per_m_s * distance_m * dt;
        if !self.world.in_bounds(state) {
            self.cost += w.off_screen_per_s * dt;
        }
        if w.near_edge_per_m_s > 0.0 {
            let depth_m = self.near_edge.depth_m(state.x_m, state.y_m);
            if depth_m > 0.0 {
                self.cost += w.near_edge_per_m_s * depth_m * dt;
            }
        }
    }

    /// The total, with the end state's terms.
    #[inline]
    pub(super) fn finish(self, state: &State) -> f64 {
        if !state.is_finite() {
            return f64::INFINITY;
        }
        let w = self.weights;
        let speed_sq = state.velocity_x_mps.powi(2) + state.velocity_y_mps.powi(2);
        self.cost
            + w.end_distance_per_m * World::distance_m(state, self.chase.at(self.hits))
            + w.end_speed * speed_sq
            + w.end_pitch * state.pitch_rad.powi(2)
            + w.end_pitch_rate * state.pitch_velocity_radps.powi(2)
    }
}

impl Expert {
    /// The cost of flying `plan` from `start` after `previous`, chasing `chase`.
    #[inline]
    pub(super) fn rollout(
        &self,
        start: State,
        previous: Knot,
        chase: &Chase,
        plan: &[Knot],
    ) -> f64 {
        let [cost] = self.rollouts(start, previous, chase, [plan]);
        cost
    }

    /// The costs of `N` plans from the same start, rolled side by side: each is the same
    /// arithmetic as alone, but `N` independent chains of model steps let the core overlap
    /// them where one chain leaves it waiting on each step's latency.
    #[inline]
    pub(super) fn rollouts<const N: usize>(
        &self,
        start: State,
        previous: Knot,
        chase: &Chase,
        plans: [&[Knot]; N],
    ) -> [f64; N] {
        let mut tallies: [Tally; N] = std::array::from_fn(|_| Tally::new(self, chase));
        let mut states = [start; N];
        let mut before = [previous; N];
        let knots = plans.iter().map(|plan| plan.len()).min().unwrap_or(0);
        debug_assert!(plans.iter().all(|plan| plan.len() == knots));
        #[allow(
            clippy::needless_range_loop,
            reason = "one knot index into all N plans"
        )]
        for knot in 0..knots {
            let thrusts: [Thrusts; N] = std::array::from_fn(|lane| {
                let after = plans[lane][knot];
                tallies[lane].thrust_change(before[lane], after);
                before[lane] = after;
                Thrusts::new(after[0], after[1])
            });
            for _ in 0..self.config.knot_steps {
                for lane in 0..N {
                    states[lane] = step(&self.model, &states[lane], thrusts[lane]);
                    tallies[lane].stepped(&states[lane]);
                }
            }
        }
        let mut costs = [0.0; N];
        for ((cost, tally), state) in costs.iter_mut().zip(tallies).zip(&states) {
            *cost = tally.finish(state);
        }
        costs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expert::testing::*;

    #[test]
    fn thrust_changes_cost_only_when_weighted() {
        let plain = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let smooth = Expert::new(
            ModelParams::default(),
            World::default(),
            PlannerConfig {
                weights: CostWeights {
                    thrust_change: 3.0,
                    ..CostWeights::default()
                },
                ..small()
            },
        )
        .unwrap();
        let chase = Chase::new(&Observation::new(State::START, Target::new(0.0, 0.3)), 0);
        let zigzag: Vec<Knot> = (0..10)
            .map(|i| {
                let up = f64::from(i % 2);
                [0.5 + 0.1 * up, 0.5 - 0.05 * up]
            })
            .collect();
        let cost = |e: &Expert| e.rollout(State::START, HOVER, &chase, &zigzag);
        // Nine changes of 0.1 (left) and 0.05 (right) between knots, none from hover into the
        // first: each propeller's change is paid.
        assert!((cost(&smooth) - cost(&plain) - 3.0 * (0.1 + 0.05) * 9.0).abs() < 1e-9);
    }

    #[test]
    fn the_end_state_and_the_time_off_screen_cost_their_weights() {
        let cost_with = |weights: CostWeights, start: State, chase: &Chase, plan: &[Knot]| {
            let config = PlannerConfig { weights, ..small() };
            Expert::new(ModelParams::default(), World::default(), config)
                .unwrap()
                .rollout(start, HOVER, chase, plan)
        };
        let no_end = CostWeights {
            end_distance_per_m: 0.0,
            end_speed: 0.0,
            end_pitch: 0.0,
            end_pitch_rate: 0.0,
            ..CostWeights::default()
        };
        let ends = CostWeights {
            end_distance_per_m: 3.0,
            end_speed: 5.0,
            end_pitch: 7.0,
            end_pitch_rate: 11.0,
            ..no_end
        };
        // A turn, then a climb: the end has speed, pitch, pitch rate and a distance left.
        let plan: Vec<Knot> = (0..10)
            .map(|knot| if knot < 3 { [0.7, 0.6] } else { [0.55, 0.55] })
            .collect();
        let target = Target::new(-0.5, -0.3);
        let chase = Chase::new(&Observation::new(State::START, target), 0);
        let end = plan.iter().fold(State::START, |state, knot| {
            flown(state, *knot, small().knot_steps)
        });
        let speed_sq = end.velocity_x_mps.powi(2) + end.velocity_y_mps.powi(2);
        for term in [
            speed_sq,
            end.pitch_rad.powi(2),
            end.pitch_velocity_radps.powi(2),
        ] {
            assert!(term > 1e-3 && term < 0.5, "{end:?}");
        }
        let expected = 3.0 * World::distance_m(&end, target)
            + 5.0 * speed_sq
            + 7.0 * end.pitch_rad.powi(2)
            + 11.0 * end.pitch_velocity_radps.powi(2);
        let difference = cost_with(ends, State::START, &chase, &plan)
            - cost_with(no_end, State::START, &chase, &plan);
        assert!(
            (difference - expected).abs() < 1e-9,
            "{difference} vs {expected}"
        );

        // Hovering beyond the right edge: its weight for each second there.
        let outside = State {
            x_m: World::default().x_max_m + 0.1,
            ..State::START
        };
        let chase = Chase::new(&Observation::new(outside, Target::new(0.0, 0.0)), 0);
        let hover = vec![HOVER; 10];
        let off_screen = |off_screen_per_s| {
            let weights = CostWeights {
                off_screen_per_s,
                ..CostWeights::default()
            };
            cost_with(weights, outside, &chase, &hover)
        };
        let secs = 10.0 * small().knot_steps as f64 * ModelParams::default().dt_secs;
        assert!((off_screen(1000.0) - off_screen(0.0) - 1000.0 * secs).abs() < 1e-9);
    }

    #[test]
    fn the_tally_counts_hits_as_the_world_does_and_none_past_the_chase() {
        let expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let target = Target::new(0.0, 0.3);
        let chase = Chase::new(&Observation::new(State::START, target), 0);
        let mut tally = Tally::new(&expert, &chase);
        // On the radius: the world's hit test is strict, and so is the planner's.
        let on_radius = State {
            x_m: 0.1,
            y_m: 0.3,
            ..State::START
        };
        assert_eq!(World::distance_m(&on_radius, target), 0.1);
        assert!(!World::default().is_hit(&on_radius, target));
        tally.stepped(&on_radius);
        assert_eq!(tally.hits, 0);
        tally.stepped(&State {
            x_m: 0.0,
            y_m: 0.3,
            ..State::START
        });
        assert_eq!(tally.hits, 1);
        // All chased targets hit, the rollout heads for the origin; reaching it is no hit.
        tally.stepped(&State::START);
        assert_eq!(tally.hits, 1);
    }

    #[test]
    fn the_band_along_the_edge_costs_its_depth_per_second_only_when_weighted() {
        let weighted = |near_edge_per_m_s, near_edge_band_m| PlannerConfig {
            weights: CostWeights {
                near_edge_per_m_s,
                near_edge_band_m,
                ..CostWeights::default()
            },
            ..small()
        };
        let plain = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let banded = Expert::new(
            ModelParams::default(),
            World::default(),
            weighted(40.0, 0.1),
        )
        .unwrap();
        // Hovering at rest 0.05 m into the band by the right edge, the target below.
        let near_edge = State {
            x_m: 0.7,
            ..State::START
        };
        let chase = Chase::new(&Observation::new(near_edge, Target::new(0.7, -0.3)), 0);
        let hover = vec![HOVER; 10];
        let cost = |e: &Expert| e.rollout(near_edge, HOVER, &chase, &hover);
        let steps = 10 * small().knot_steps;
        let expected = 40.0 * 0.05 * ModelParams::default().dt_secs * steps as f64;
        assert!((cost(&banded) - cost(&plain) - expected).abs() < 1e-9);
        // Well inside, the band costs nothing.
        let centre = Chase::new(&Observation::new(State::START, Target::new(0.0, -0.3)), 0);
        assert_eq!(
            banded
                .rollout(State::START, HOVER, &centre, &hover)
                .to_bits(),
            plain
                .rollout(State::START, HOVER, &centre, &hover)
                .to_bits()
        );
        // A weight needs a band; neither may be negative.
        for (config, field) in [
            (weighted(40.0, 0.0), "planner.weights.near_edge_band_m"),
            (weighted(-1.0, 0.1), "planner.weights.near_edge_per_m_s"),
            (weighted(0.0, -0.1), "planner.weights.near_edge_band_m"),
        ] {
            let error = Expert::new(ModelParams::default(), World::default(), config).unwrap_err();
            assert!(error.to_string().contains(field), "{error}");
        }
    }

    /// Rolled side by side, each plan costs what it costs alone, to the bit: hits along the
    /// chase, the edge and the end terms included.
    #[test]
    fn rollouts_side_by_side_cost_what_each_costs_alone() {
        use rand::Rng;
        let expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let observation = Observation {
            state: State::START,
            target: Target::new(0.0, 0.15),
            upcoming: Upcoming::from_slice(&[Target::new(0.05, 0.3), Target::new(-0.4, 0.2)]),
        };
        let chase = Chase::new(&observation, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut plans: Vec<Vec<Knot>> = (0..ROLLOUT_LANES)
            .map(|_| {
                (0..10)
                    .map(|_| [rng.random_range(0.3..0.8), rng.random_range(0.3..0.8)])
                    .collect()
            })
            .collect();
        plans[0] = vec![[0.6, 0.6]; 10];
        plans[1] = vec![[1.0, 1.0]; 10];
        let alone: Vec<u64> = plans
            .iter()
            .map(|plan| expert.rollout(State::START, HOVER, &chase, plan).to_bits())
            .collect();
        let together = expert.rollouts(
            State::START,
            HOVER,
            &chase,
            std::array::from_fn::<_, ROLLOUT_LANES, _>(|lane| plans[lane].as_slice()),
        );
        assert_eq!(together.map(f64::to_bits).to_vec(), alone);
        // The climb hits the first target (its cost has the reward); full thrust leaves the
        // screen (its cost has the edge's).
        assert!(f64::from_bits(alone[0]) < f64::from_bits(alone[2]).min(0.0));
        assert!(f64::from_bits(alone[1]) > 1000.0 * 0.5);
    }

    #[test]
    fn the_cost_rewards_earlier_hits_and_punishes_the_edge() {
        let expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let observation = Observation::new(State::START, Target::new(0.0, 0.3));
        let chase = Chase::new(&observation, 0);
        let hover = vec![[0.5, 0.5]; 10];
        let climb = vec![[0.6, 0.6]; 10];
        // Climbing hits the target above; hovering under it never does.
        assert!(
            expert.rollout(State::START, HOVER, &chase, &climb)
                < expert.rollout(State::START, HOVER, &chase, &hover) - 50.0
        );
        // Full thrust leaves the screen: worse than hovering.
        let away = vec![[1.0, 1.0]; 10];
        let far = Chase::new(&Observation::new(State::START, Target::new(0.6, -0.3)), 0);
        assert!(
            expert.rollout(State::START, HOVER, &far, &away)
                > expert.rollout(State::START, HOVER, &far, &hover)
        );
    }
}
