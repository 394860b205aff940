//! What a rollout costs (the terms of the module docs): the running tally of rollouts, and a
//! plan's rollouts scored side by side.

use vehicle_sim::disturbance::lag_toward;
use vehicle_sim::lanes::F64s;
use vehicle_sim::{Band, Drive, Kinematics, State, Thrusts, World, step_lanes_in_wind};

use super::chase::Chase;
use super::settings::CostWeights;
use super::{Expert, Knot};

/// The running costs of `N` rollouts stepped side by side (the terms of the module docs),
/// shared by the plans' rollouts and (`N = 1`) the guide's. Each lane's sum is the one a
/// rollout alone adds, term by term in the same order. Its methods are inlined: the
/// rollouts call them after every model step.
pub(super) struct Tally<'a, const N: usize = 1> {
    weights: &'a CostWeights,
    world: &'a World,
    chase: &'a Chase,
    dt_secs: f64,
    /// The band along the edges (charged when its weight is > 0), made once per rollout.
    near_edge: Band,
    hits: [usize; N],
    /// Each lane's chased target.
    target_x_m: [f64; N],
    target_y_m: [f64; N],
    /// The hit radius while a lane has a chased target left, minus infinity once it heads for
    /// the origin (no distance is below it): the hit test is one comparison per lane.
    radius_m: [f64; N],
    steps: usize,
    cost: [f64; N],
}

impl<'a, const N: usize> Tally<'a, N> {
    #[inline(always)]
    pub(super) fn new(expert: &'a Expert, chase: &'a Chase) -> Self {
        let weights = &expert.config.weights;
        let mut tally = Self {
            weights,
            world: &expert.world,
            chase,
            dt_secs: expert.model.dt_secs,
            near_edge: expert.world.band(weights.near_edge_band_m),
            hits: [0; N],
            target_x_m: [0.0; N],
            target_y_m: [0.0; N],
            radius_m: [0.0; N],
            steps: 0,
            cost: [0.0; N],
        };
        for lane in 0..N {
            tally.aim(lane);
        }
        tally
    }

    /// Lane `lane`'s chased target after its hits so far.
    #[inline(always)]
    fn aim(&mut self, lane: usize) {
        let hits = self.hits[lane];
        let target = self.chase.at(hits);
        self.target_x_m[lane] = target.x_m;
        self.target_y_m[lane] = target.y_m;
        self.radius_m[lane] = if hits < self.chase.len {
            self.world.hit_radius_m
        } else {
            f64::NEG_INFINITY
        };
    }

    /// Lane `lane`'s hits so far.
    #[inline(always)]
    pub(super) fn hits(&self, lane: usize) -> usize {
        self.hits[lane]
    }

    #[inline(always)]
    pub(super) fn thrust_change(&mut self, lane: usize, before: Knot, after: Knot) {
        let w = self.weights.thrust_change;
        if w > 0.0 {
            self.cost[lane] += w * ((after[0] - before[0]).abs() + (after[1] - before[1]).abs());
        }
    }

    /// After each model step, lane `l` at `states` lane `l`.
    #[inline(always)]
    #[allow(
        clippy::needless_range_loop,
        reason = "one lane index into the state's and the tally's arrays"
    )]
    pub(super) fn stepped(&mut self, states: &Kinematics<F64s<N>>) {
        let w = self.weights;
        let dt = self.dt_secs;
        self.steps += 1;
        let (x, y) = (states.x_m.0, states.y_m.0);
        // The hit test's distance is the cost's too, unless the target is hit: one square
        // root (`World::distance_m`'s).
        let mut distance_m = [0.0; N];
        let mut any_hit = false;
        for l in 0..N {
            let dx = x[l] - self.target_x_m[l];
            let dy = y[l] - self.target_y_m[l];
            distance_m[l] = (dx * dx + dy * dy).sqrt();
            any_hit |= distance_m[l] < self.radius_m[l];
        }
        if any_hit {
            for l in 0..N {
                if distance_m[l] < self.radius_m[l] {
                    self.hits[l] += 1;
                    self.cost[l] += -w.hit + w.hit_time_per_s * self.steps as f64 * dt;
                    self.aim(l);
                    let dx = x[l] - self.target_x_m[l];
                    let dy = y[l] - self.target_y_m[l];
                    distance_m[l] = (dx * dx + dy * dy).sqrt();
                }
            }
        }
        for l in 0..N {
            self.cost[l] += w.distance_per_m_s * distance_m[l] * dt;
        }
        let off_screen = w.off_screen_per_s * dt;
        let screen = self.world;
        for l in 0..N {
            let on_screen = (screen.x_min_m <= x[l])
                & (x[l] <= screen.x_max_m)
                & (screen.y_min_m <= y[l])
                & (y[l] <= screen.y_max_m);
            // A select, not a branch, so the lanes stay side by side.
            let charged = self.cost[l] + off_screen;
            self.cost[l] = if on_screen { self.cost[l] } else { charged };
        }
        if w.near_edge_per_m_s > 0.0 {
            let mut all_inside = true;
            for l in 0..N {
                all_inside &= self.near_edge.contains(x[l], y[l]);
            }
            if !all_inside {
                for l in 0..N {
                    let depth_m = self.near_edge.depth_m(x[l], y[l]);
                    if depth_m > 0.0 {
                        self.cost[l] += w.near_edge_per_m_s * depth_m * dt;
                    }
                }
            }
        }
    }

    /// Each lane's total, with its end state's terms.
    #[inline(always)]
    pub(super) fn finish(self, states: &Kinematics<F64s<N>>) -> [f64; N] {
        let w = self.weights;
        let mut costs = [0.0; N];
        for (lane, cost) in costs.iter_mut().enumerate() {
            let state = states.lane(lane);
            *cost = if !state.is_finite() {
                f64::INFINITY
            } else {
                let speed_sq = state.velocity_x_mps.powi(2) + state.velocity_y_mps.powi(2);
                self.cost[lane]
                    + w.end_distance_per_m
                        * World::distance_m(&state, self.chase.at(self.hits[lane]))
                    + w.end_speed * speed_sq
                    + w.end_pitch * state.pitch_rad.powi(2)
                    + w.end_pitch_rate * state.pitch_velocity_radps.powi(2)
            };
        }
        costs
    }
}

impl Tally<'_, 1> {
    /// [`Tally::stepped`] of one rollout.
    #[inline(always)]
    pub(super) fn stepped_to(&mut self, state: &State) {
        self.stepped(&Kinematics::splat(*state));
    }

    /// [`Tally::finish`] of one rollout.
    #[inline(always)]
    pub(super) fn finish_at(self, state: &State) -> f64 {
        let [cost] = self.finish(&Kinematics::splat(*state));
        cost
    }
}

impl Expert {
    /// The cost of flying `plan` from `start` after `previous`, the motors giving `motors`
    /// (read only when the plans fly their lag), in the wind estimated as `wind_mps` at the
    /// start (held, or dying away: [`Expert::knot_wind`]), chasing `chase`.
    #[inline]
    pub(super) fn rollout(
        &self,
        start: State,
        previous: Knot,
        motors: Knot,
        wind_mps: Knot,
        chase: &Chase,
        plan: &[Knot],
    ) -> f64 {
        let [cost] = self.rolled_side_by_side(start, previous, motors, wind_mps, chase, [plan]);
        cost
    }

    /// The costs of `N` plans from the same start, rolled side by side: each is the same
    /// arithmetic as alone, but the lanes share vector instructions (AVX2, where the CPU has
    /// it) and their independent chains of model steps overlap.
    #[inline]
    pub(super) fn rollouts<const N: usize>(
        &self,
        start: State,
        previous: Knot,
        motors: Knot,
        wind_mps: Knot,
        chase: &Chase,
        plans: [&[Knot]; N],
    ) -> [f64; N] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            let costs =
                unsafe { self.rollouts_avx2(start, previous, motors, wind_mps, chase, plans) };
            return costs;
        }
        self.rolled_side_by_side(start, previous, motors, wind_mps, chase, plans)
    }

    /// [`Expert::rolled_side_by_side`] compiled for AVX2: four lanes to a vector. No fused
    /// multiply-adds (Rust never contracts `a * b + c`), so each lane rounds as alone.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rollouts_avx2<const N: usize>(
        &self,
        start: State,
        previous: Knot,
        motors: Knot,
        wind_mps: Knot,
        chase: &Chase,
        plans: [&[Knot]; N],
    ) -> [f64; N] {
        self.rolled_side_by_side(start, previous, motors, wind_mps, chase, plans)
    }

    #[inline(always)]
    #[allow(
        clippy::needless_range_loop,
        reason = "one knot index into all N plans"
    )]
    fn rolled_side_by_side<const N: usize>(
        &self,
        start: State,
        previous: Knot,
        motors: Knot,
        wind_mps: Knot,
        chase: &Chase,
        plans: [&[Knot]; N],
    ) -> [f64; N] {
        let mut tally = Tally::<N>::new(self, chase);
        let mut states = Kinematics::<F64s<N>>::splat(start);
        let mut before = [previous; N];
        // Each lane's motors (left, right), stepped as `Expert::motors_after` steps them.
        let mut motors = [
            F64s::<N>::from_fn(|_| motors[0]),
            F64s::from_fn(|_| motors[1]),
        ];
        let share = F64s::<N>::from_fn(|_| self.motor_lag_share);
        let knots = plans.iter().map(|plan| plan.len()).min().unwrap_or(0);
        debug_assert!(plans.iter().all(|plan| plan.len() == knots));
        for knot in 0..knots {
            let wind_mps = self.knot_wind(wind_mps, knot);
            for lane in 0..N {
                let after = plans[lane][knot];
                tally.thrust_change(lane, before[lane], after);
                before[lane] = after;
            }
            if self.lags() {
                // The motors move every step: each lane's drive is made from its thrusts.
                let clamped: [Thrusts; N] = std::array::from_fn(|lane| {
                    let [left, right] = plans[lane][knot];
                    Thrusts::new(left, right).clamped().0
                });
                let commands = [
                    F64s::from_fn(|lane| clamped[lane].left),
                    F64s::from_fn(|lane| clamped[lane].right),
                ];
                for _ in 0..self.config.knot_steps {
                    for (motor, command) in motors.iter_mut().zip(commands) {
                        *motor = lag_toward(*motor, command, share);
                    }
                    let drives = Drive::from_thrusts(&self.model, motors[0], motors[1]);
                    states = step_lanes_in_wind(&self.model, &states, &drives, wind_mps);
                    tally.stepped(&states);
                }
                continue;
            }
            // The command is the knot's for all its steps: clamped and scaled once.
            let drives = Drive::lanes(&std::array::from_fn(|lane| {
                let after = plans[lane][knot];
                Drive::new(&self.model, Thrusts::new(after[0], after[1]))
            }));
            for _ in 0..self.config.knot_steps {
                states = step_lanes_in_wind(&self.model, &states, &drives, wind_mps);
                tally.stepped(&states);
            }
        }
        tally.finish(&states)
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
        let cost = |e: &Expert| e.rollout(State::START, HOVER, HOVER, STILL_AIR, &chase, &zigzag);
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
                .rollout(start, HOVER, HOVER, STILL_AIR, chase, plan)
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
        let mut tally = Tally::<1>::new(&expert, &chase);
        // On the radius: the world's hit test is strict, and so is the planner's.
        let on_radius = State {
            x_m: 0.1,
            y_m: 0.3,
            ..State::START
        };
        assert_eq!(World::distance_m(&on_radius, target), 0.1);
        assert!(!World::default().is_hit(&on_radius, target));
        tally.stepped_to(&on_radius);
        assert_eq!(tally.hits(0), 0);
        tally.stepped_to(&State {
            x_m: 0.0,
            y_m: 0.3,
            ..State::START
        });
        assert_eq!(tally.hits(0), 1);
        // All chased targets hit, the rollout heads for the origin; reaching it is no hit.
        tally.stepped_to(&State::START);
        assert_eq!(tally.hits(0), 1);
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
        let cost = |e: &Expert| e.rollout(near_edge, HOVER, HOVER, STILL_AIR, &chase, &hover);
        let steps = 10 * small().knot_steps;
        let expected = 40.0 * 0.05 * ModelParams::default().dt_secs * steps as f64;
        assert!((cost(&banded) - cost(&plain) - expected).abs() < 1e-9);
        // Well inside, the band costs nothing.
        let centre = Chase::new(&Observation::new(State::START, Target::new(0.0, -0.3)), 0);
        assert_eq!(
            banded
                .rollout(State::START, HOVER, HOVER, STILL_AIR, &centre, &hover)
                .to_bits(),
            plain
                .rollout(State::START, HOVER, HOVER, STILL_AIR, &centre, &hover)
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

    /// Rolled side by side, each plan costs what it costs alone, to the bit, with the vector
    /// units (AVX2 where the CPU has it) and without: hits along the chase, the edge, the band
    /// along it, thrust changes, a spin past pi/4 (the model's range reduction in one lane)
    /// and the end terms included.
    /// With the motors' lag and a dying wind, a rollout is the flight of the plan through a
    /// first-order lag (`vehicle_sim`'s, from the motors given) in the wind of each knot,
    /// stepped by hand; side by side, each lane costs what it costs alone.
    #[test]
    fn lagged_motors_and_a_dying_wind_are_rolled_out_as_flown_by_hand() {
        use rand::Rng;
        use vehicle_sim::disturbance::{lag_share, lag_toward};
        let config = PlannerConfig {
            motor_lag_secs: 0.08,
            wind_decay_secs: 1.5,
            ..small()
        };
        let model = ModelParams::default();
        let expert = Expert::new(model, World::default(), config).unwrap();
        let chase = Chase::new(&Observation::new(State::START, Target::new(0.2, 0.15)), 0);
        let wind_mps = [0.12, -0.05];
        let motors = [0.55, 0.45];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let plans: Vec<Vec<Knot>> = (0..ROLLOUT_LANES)
            .map(|_| {
                (0..config.horizon_knots)
                    .map(|_| [rng.random_range(0.2..0.9), rng.random_range(0.2..0.9)])
                    .collect()
            })
            .collect();
        let by_hand = |plan: &[Knot]| {
            let share = lag_share(config.motor_lag_secs, model.dt_secs);
            let mut tally = Tally::<1>::new(&expert, &chase);
            let (mut state, mut flown) = (State::START, motors);
            for (k, knot) in plan.iter().enumerate() {
                let decay = (-(k as f64 + 0.5) * 0.2 / config.wind_decay_secs).exp();
                let wind = [wind_mps[0] * decay, wind_mps[1] * decay];
                for _ in 0..config.knot_steps {
                    flown = [0, 1].map(|m| lag_toward(flown[m], knot[m], share));
                    let thrusts = Thrusts::new(flown[0], flown[1]);
                    state = vehicle_sim::step_in_wind(&model, &state, thrusts, wind);
                    tally.stepped_to(&state);
                }
            }
            tally.finish_at(&state).to_bits()
        };
        let alone: Vec<u64> = plans
            .iter()
            .map(|plan| {
                let cost = expert.rollout(State::START, HOVER, motors, wind_mps, &chase, plan);
                cost.to_bits()
            })
            .collect();
        assert_eq!(
            alone,
            plans.iter().map(|plan| by_hand(plan)).collect::<Vec<_>>()
        );
        let lanes: [&[Knot]; ROLLOUT_LANES] = std::array::from_fn(|lane| plans[lane].as_slice());
        let together = expert.rollouts(State::START, HOVER, motors, wind_mps, &chase, lanes);
        assert_eq!(together.map(f64::to_bits).to_vec(), alone);
        // The motors and the wind are in it: instant motors in a held wind cost otherwise.
        let plain = Expert::new(model, World::default(), small()).unwrap();
        let unaware = plain.rollout(State::START, HOVER, motors, wind_mps, &chase, &plans[0]);
        assert_ne!(unaware.to_bits(), alone[0]);
    }

    #[test]
    fn rollouts_side_by_side_cost_what_each_costs_alone() {
        use rand::Rng;
        let config = PlannerConfig {
            weights: CostWeights {
                near_edge_per_m_s: 40.0,
                near_edge_band_m: 0.1,
                thrust_change: 0.5,
                ..CostWeights::default()
            },
            ..small()
        };
        let expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        let observation = Observation {
            state: State::START,
            target: Target::new(0.0, 0.15),
            upcoming: Upcoming::from_slice(&[Target::new(0.05, 0.3), Target::new(-0.4, 0.2)]),
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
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
        plans[3] = vec![[1.0, 0.0]; 10];
        let alone: Vec<u64> = plans
            .iter()
            .map(|plan| {
                expert
                    .rollout(State::START, HOVER, HOVER, STILL_AIR, &chase, plan)
                    .to_bits()
            })
            .collect();
        let lanes: [&[Knot]; ROLLOUT_LANES] = std::array::from_fn(|lane| plans[lane].as_slice());
        let together = expert.rollouts(State::START, HOVER, HOVER, STILL_AIR, &chase, lanes);
        assert_eq!(together.map(f64::to_bits).to_vec(), alone);
        let portable =
            expert.rolled_side_by_side(State::START, HOVER, HOVER, STILL_AIR, &chase, lanes);
        assert_eq!(portable.map(f64::to_bits).to_vec(), alone);
        // The climb hits the first target (its cost has the reward); full thrust leaves the
        // screen (its cost has the edge's); the spin ends past pi/4.
        assert!(f64::from_bits(alone[0]) < f64::from_bits(alone[2]).min(0.0));
        assert!(f64::from_bits(alone[1]) > 1000.0 * 0.5);
        let spun = plans[3].iter().fold(State::START, |state, knot| {
            flown(state, *knot, small().knot_steps)
        });
        assert!(
            spun.pitch_rad.abs() > std::f64::consts::FRAC_PI_4,
            "{spun:?}"
        );
    }

    /// One rollout costs what the model's own `step` and the cost terms written out give:
    /// the lanes' tally is the scalar one.
    #[test]
    fn a_rollout_is_the_scalar_steps_and_terms() {
        let expert = Expert::new(ModelParams::default(), World::default(), small()).unwrap();
        let target = Target::new(0.2, 0.1);
        let chase = Chase::new(&Observation::new(State::START, target), 0);
        let plan: Vec<Knot> = (0..10)
            .map(|knot| if knot < 4 { [0.56, 0.55] } else { [0.5, 0.5] })
            .collect();
        let w = CostWeights::default();
        let world = World::default();
        let dt = ModelParams::default().dt_secs;
        let (mut state, mut cost, mut hits, mut steps) = (State::START, 0.0, 0, 0);
        for knot in &plan {
            for _ in 0..small().knot_steps {
                state = vehicle_sim::step(
                    &ModelParams::default(),
                    &state,
                    Thrusts::new(knot[0], knot[1]),
                );
                steps += 1;
                let aim = if hits == 0 { target } else { Target::ORIGIN };
                let mut distance_m = World::distance_m(&state, aim);
                if hits == 0 && distance_m < world.hit_radius_m {
                    hits = 1;
                    cost += -w.hit + w.hit_time_per_s * steps as f64 * dt;
                    distance_m = World::distance_m(&state, Target::ORIGIN);
                }
                cost += w.distance_per_m_s * distance_m * dt;
                if !world.in_bounds(&state) {
                    cost += w.off_screen_per_s * dt;
                }
            }
        }
        let aim = if hits == 0 { target } else { Target::ORIGIN };
        let speed_sq = state.velocity_x_mps.powi(2) + state.velocity_y_mps.powi(2);
        let expected = cost
            + w.end_distance_per_m * World::distance_m(&state, aim)
            + w.end_speed * speed_sq
            + w.end_pitch * state.pitch_rad.powi(2)
            + w.end_pitch_rate * state.pitch_velocity_radps.powi(2);
        let rolled = expert.rollout(State::START, HOVER, HOVER, STILL_AIR, &chase, &plan);
        assert_eq!(
            rolled.to_bits(),
            expected.to_bits(),
            "{rolled} vs {expected}"
        );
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
            expert.rollout(State::START, HOVER, HOVER, STILL_AIR, &chase, &climb)
                < expert.rollout(State::START, HOVER, HOVER, STILL_AIR, &chase, &hover) - 50.0
        );
        // Full thrust leaves the screen: worse than hovering.
        let away = vec![[1.0, 1.0]; 10];
        let far = Chase::new(&Observation::new(State::START, Target::new(0.6, -0.3)), 0);
        assert!(
            expert.rollout(State::START, HOVER, HOVER, STILL_AIR, &far, &away)
                > expert.rollout(State::START, HOVER, HOVER, STILL_AIR, &far, &hover)
        );
    }
}
