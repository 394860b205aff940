//! The cross-entropy planning loop: a plan started from the predicted switch state and warm
//! started from the committed one, its samples drawn and rolled out a share per call, and the
//! distribution refitted to the elites after each iteration.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vehicle_sim::{State, Target, Thrusts, step_in_wind};

use super::chase::Chase;
use super::{Expert, Knot, ROLLOUT_LANES};
use crate::observation::{MAX_LOOK_AHEAD, Observation, Policy};

/// One plan in the making. Its buffers are reused from plan to plan: no call allocates
/// once the first plan has run.
#[derive(Debug, Clone)]
pub(super) struct Planning {
    pub(super) start: State,
    /// The knot flown before the plan starts.
    pub(super) previous: Knot,
    /// The motors' thrusts at the plan's start (with instant motors, `previous`).
    pub(super) motors: Knot,
    /// The wind the plan is made in (the observation's at its start; steady over the
    /// horizon), m/s.
    pub(super) wind_mps: Knot,
    pub(super) chase: Chase,
    pub(super) mean: Vec<Knot>,
    pub(super) std: Vec<Knot>,
    pub(super) rng: ChaCha8Rng,
    pub(super) iteration: usize,
    /// This iteration's samples, `horizon_knots` knots each, one after the other.
    pub(super) samples: Vec<Knot>,
    pub(super) costs: Vec<f64>,
    pub(super) best_cost: f64,
    pub(super) best: Vec<Knot>,
    /// The guide's flight from `start` as knot means (empty without a guide), and its cost.
    pub(super) guide_plan: Vec<Knot>,
    pub(super) guide_cost: f64,
    /// Scratch of the refit: the samples by cost, the elites carried over.
    pub(super) order: Vec<usize>,
    pub(super) kept: Vec<Knot>,
    pub(super) kept_costs: Vec<f64>,
}

impl Planning {
    pub(super) fn empty() -> Self {
        Self {
            start: State::START,
            previous: [0.5, 0.5],
            motors: [0.5, 0.5],
            wind_mps: [0.0, 0.0],
            chase: Chase {
                targets: [Target::ORIGIN; MAX_LOOK_AHEAD + 1],
                len: 0,
            },
            mean: Vec::new(),
            std: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            iteration: 0,
            samples: Vec::new(),
            costs: Vec::new(),
            best_cost: f64::INFINITY,
            best: Vec::new(),
            guide_plan: Vec::new(),
            guide_cost: f64::INFINITY,
            order: Vec::new(),
            kept: Vec::new(),
            kept_costs: Vec::new(),
        }
    }

    /// Samples drawn (or carried over) in this iteration.
    pub(super) fn count(&self) -> usize {
        self.costs.len()
    }
}

impl Expert {
    /// Starts the plan for the next knot: predicts where the committed knot leaves the drone
    /// (and which targets it hits on the way) in the wind observed, and warm-starts from the
    /// committed plan.
    pub(super) fn start_planning(&mut self, observation: &Observation, mut planning: Planning) {
        let chase = Chase::new(observation, self.config.look_ahead);
        let mut flown = self.committed[0];
        let mut motors = self.motors;
        let mut state = observation.state;
        let mut hits = 0;
        // The guide is asked along the way from a copy of its feedback, so its rollout starts
        // with the feedback it will have; when it flies, it is what flies.
        if let Some(guide) = &mut self.guide {
            guide.scratch.copy_feedback_from(&guide.flier);
        }
        for _ in 0..self.config.knot_steps - self.step_in_knot {
            if let Some(guide) = &mut self.guide {
                let thrusts =
                    guide
                        .scratch
                        .act(&chase.observation(state, hits, observation.wind_mps));
                if guide.flying_steps > 0 {
                    flown = [thrusts.left, thrusts.right];
                }
            }
            let mut thrusts = Thrusts::new(flown[0], flown[1]);
            if self.lags() {
                motors = self.motors_after(motors, flown);
                thrusts = Thrusts::new(motors[0], motors[1]);
            }
            state = step_in_wind(&self.model, &state, thrusts, observation.wind_mps);
            if hits < chase.len && self.world.is_hit(&state, chase.at(hits)) {
                hits += 1;
            }
        }
        planning.start = state;
        planning.previous = flown;
        planning.motors = if self.lags() { motors } else { flown };
        planning.wind_mps = observation.wind_mps;
        planning.chase = chase.advanced(hits);
        planning.mean.clear();
        planning.mean.extend_from_slice(&self.committed[1..]);
        planning
            .mean
            .push(*self.committed.last().unwrap_or(&[0.5, 0.5]));
        planning.std.clear();
        planning
            .std
            .resize(self.config.horizon_knots, [self.config.initial_std; 2]);
        planning.rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        planning.rng.set_stream(self.plans);
        self.plans += 1;
        planning.iteration = 0;
        planning.samples.clear();
        planning.costs.clear();
        planning.best_cost = f64::INFINITY;
        planning.best.clear();
        planning.best.extend_from_slice(&planning.mean);
        self.roll_guide(&mut planning);
        self.planning = Some(planning);
    }

    /// Runs `count` rollouts of the plan in the making (fitting the distribution after each
    /// full iteration), [`ROLLOUT_LANES`] at a time where the iteration and `count` leave room:
    /// samples are drawn and scored in the same order as one by one, so the plan is too.
    pub(super) fn plan_some(&mut self, count: usize) {
        let Some(mut planning) = self.planning.take() else {
            return;
        };
        let h = self.config.horizon_knots;
        let mut done = 0;
        while done < count && planning.iteration < self.config.iterations {
            let batch = ROLLOUT_LANES
                .min(count - done)
                .min(self.config.samples - planning.count());
            let at = planning.samples.len();
            for index in planning.count()..planning.count() + batch {
                Self::draw(&mut planning, index);
            }
            let plans = &planning.samples[at..at + batch * h];
            let mut costs = [0.0; ROLLOUT_LANES];
            if batch == ROLLOUT_LANES {
                let plans: [&[Knot]; ROLLOUT_LANES] =
                    std::array::from_fn(|lane| &plans[lane * h..(lane + 1) * h]);
                costs = self.rollouts(
                    planning.start,
                    planning.previous,
                    planning.motors,
                    planning.wind_mps,
                    &planning.chase,
                    plans,
                );
            } else {
                for (cost, plan) in costs.iter_mut().zip(plans.chunks_exact(h)) {
                    *cost = self.rollout(
                        planning.start,
                        planning.previous,
                        planning.motors,
                        planning.wind_mps,
                        &planning.chase,
                        plan,
                    );
                }
            }
            for (lane, &cost) in costs[..batch].iter().enumerate() {
                if cost < planning.best_cost {
                    planning.best_cost = cost;
                    let from = at + lane * h;
                    let Planning { samples, best, .. } = &mut planning;
                    best.copy_from_slice(&samples[from..from + h]);
                }
                planning.costs.push(cost);
            }
            done += batch;
            if planning.count() == self.config.samples {
                self.refit(&mut planning);
            }
        }
        self.planning = Some(planning);
    }

    /// Appends the iteration's sample `index`: the warm start first, then the guide's flight
    /// (with a guide), then draws from the distribution.
    fn draw(planning: &mut Planning, index: usize) {
        let Planning {
            samples,
            mean,
            std,
            rng,
            guide_plan,
            iteration,
            ..
        } = planning;
        if *iteration == 0 && index == 0 {
            samples.extend_from_slice(mean);
        } else if *iteration == 0 && index == 1 && !guide_plan.is_empty() {
            samples.extend_from_slice(guide_plan);
        } else {
            for (m, s) in mean.iter().zip(std.iter()) {
                let mut knot = [0.0; 2];
                for k in 0..2 {
                    let z: f64 = StandardNormal.sample(rng);
                    knot[k] = (m[k] + s[k] * z).clamp(0.0, 1.0);
                }
                samples.push(knot);
            }
        }
    }

    /// Fits mean and spread to the elites; ties are broken by sample index.
    pub(super) fn refit(&self, planning: &mut Planning) {
        let h = self.config.horizon_knots;
        let Planning {
            samples,
            costs,
            mean,
            std,
            order,
            kept,
            kept_costs,
            iteration,
            ..
        } = planning;
        order.clear();
        order.extend(0..costs.len());
        order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
        let elites = &order[..self.config.elites];
        let n = elites.len() as f64;
        for knot in 0..h {
            for k in 0..2 {
                let value = |e: usize| samples[e * h + knot][k];
                let m = elites.iter().map(|&e| value(e)).sum::<f64>() / n;
                let var = elites.iter().map(|&e| (value(e) - m).powi(2)).sum::<f64>() / n;
                mean[knot][k] = m;
                std[knot][k] = var.sqrt().max(self.config.min_std);
            }
        }
        // The elites stay in the next iteration's population (as in iCEM): a good plan found
        // early is not lost to an unlucky draw.
        kept.clear();
        kept_costs.clear();
        for &e in elites {
            kept.extend_from_slice(&samples[e * h..(e + 1) * h]);
            kept_costs.push(costs[e]);
        }
        std::mem::swap(samples, kept);
        std::mem::swap(costs, kept_costs);
        *iteration += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expert::testing::*;

    #[test]
    fn a_whole_plan_refits_once_per_iteration_and_keeps_the_elites() {
        let config = small();
        let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        assert_eq!(expert.config(), &config);
        expert.decide_now(&Observation::new(State::START, Target::new(0.2, 0.2)));
        let planning = expert.planning.as_ref().unwrap();
        assert_eq!(planning.iteration, config.iterations);
        // The last refit carried its elites over, the best of them the plan's best.
        assert_eq!(planning.costs.len(), config.elites);
        assert_eq!(planning.samples.len(), config.elites * config.horizon_knots);
        let best_kept = planning.costs.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(planning.best_cost.to_bits(), best_kept.to_bits());
        // The plan kept is the one that cost that.
        let best = expert.rollout(
            planning.start,
            planning.previous,
            planning.motors,
            planning.wind_mps,
            &planning.chase,
            &planning.best,
        );
        assert_eq!(best.to_bits(), planning.best_cost.to_bits());
    }

    #[test]
    fn a_refit_takes_the_elites_mean_and_spread_and_carries_them_over() {
        let config = PlannerConfig {
            samples: 4,
            elites: 2,
            horizon_knots: 2,
            ..small()
        };
        let expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        let mut planning = Planning::empty();
        planning.mean = vec![HOVER; 2];
        planning.std = vec![[0.3; 2]; 2];
        let plans = [
            [[0.1, 0.2], [0.3, 0.4]],
            [[0.2, 0.6], [0.5, 0.5]],
            [[0.9, 0.9], [0.9, 0.9]],
            [[0.4, 0.2], [0.5, 0.5]],
        ];
        planning.samples = plans.iter().flatten().copied().collect();
        // Plans 1 and 3 tie for the best: ties go by index.
        planning.costs = vec![3.0, 1.0, 2.0, 1.0];
        expert.refit(&mut planning);
        assert_eq!(planning.iteration, 1);
        let close = |a: &[Knot], b: &[Knot]| {
            a.iter()
                .flatten()
                .zip(b.iter().flatten())
                .all(|(x, y)| (x - y).abs() < 1e-12)
        };
        assert!(
            close(&planning.mean, &[[0.3, 0.4], [0.5, 0.5]]),
            "{:?}",
            planning.mean
        );
        // The elites' spread, no less than min_std (0.02) where they agree.
        assert!(
            close(&planning.std, &[[0.1, 0.2], [0.02, 0.02]]),
            "{:?}",
            planning.std
        );
        let kept: Vec<Knot> = [plans[1], plans[3]].iter().flatten().copied().collect();
        assert_eq!(planning.samples, kept);
        assert_eq!(planning.costs, vec![1.0, 1.0]);
    }

    #[test]
    fn the_first_iteration_draws_the_warm_start_the_guide_then_the_spread() {
        let config = PlannerConfig {
            samples: 200,
            elites: 10,
            ..small()
        };
        let h = config.horizon_knots;
        let observation = Observation::new(State::START, Target::new(0.2, 0.2));
        let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        expert.start_planning(&observation, Planning::empty());
        // All but the last sample of the iteration (that one refits).
        expert.plan_some(config.samples - 1);
        let planning = expert.planning.as_ref().unwrap();
        assert_eq!(planning.iteration, 0);
        // First the warm start: the committed plan a knot on, hover on a fresh expert.
        assert_eq!(planning.mean, vec![HOVER; h]);
        assert_eq!(&planning.samples[..h], &planning.mean[..]);
        // Then draws around it with the initial spread (a little less where the clamp to
        // [0, 1] cuts its tails): 3,960 values.
        let draws: Vec<f64> = planning.samples[h..].iter().flatten().copied().collect();
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let std = (draws.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
        assert!((0.24..0.3).contains(&std), "std {std}");
        // Exactly: the mean plus the spread times the plan's seeded stream of normals, in order
        // (the shipped experts' figures are these draws).
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(0);
        for draw in &draws {
            let z: f64 = StandardNormal.sample(&mut rng);
            let expected = (0.5 + config.initial_std * z).clamp(0.0, 1.0);
            assert_eq!(draw.to_bits(), expected.to_bits());
        }
        // With a guide, its flight is the second sample.
        let mut guided = Expert::new(ModelParams::default(), World::default(), config)
            .unwrap()
            .with_guide(constant_guide(0.75, 0.25), 0.0)
            .unwrap();
        guided.start_planning(&observation, Planning::empty());
        guided.plan_some(3);
        let planning = guided.planning.as_ref().unwrap();
        assert_eq!(&planning.samples[..h], &planning.mean[..]);
        assert_eq!(&planning.samples[h..2 * h], &planning.guide_plan[..]);
        assert_ne!(&planning.samples[2 * h..], &planning.guide_plan[..]);
    }

    #[test]
    fn when_no_plan_is_finite_the_warm_start_is_kept() {
        // A lost state (NaN) makes every rollout cost infinity: the plan stays the warm start
        // (hover on a fresh expert), not the last of the draws.
        let config = small();
        let mut expert = Expert::new(ModelParams::default(), World::default(), config).unwrap();
        let lost = State {
            velocity_x_mps: f64::NAN,
            ..State::START
        };
        expert.start_planning(
            &Observation::new(lost, Target::new(0.2, 0.2)),
            Planning::empty(),
        );
        expert.plan_some(config.rollouts_per_plan());
        let planning = expert.planning.as_ref().unwrap();
        assert_eq!(planning.iteration, config.iterations);
        assert_eq!(planning.best_cost, f64::INFINITY);
        assert_eq!(planning.best, vec![HOVER; config.horizon_knots]);
    }
}
