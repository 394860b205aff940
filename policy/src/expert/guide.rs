//! The guide: a learned policy the planner flies with (module docs), and its closed-loop flight
//! rolled out on the model from a plan's start.

use vehicle_sim::{Thrusts, step_in_wind};

use super::Expert;
use super::cost::Tally;
use super::planning::Planning;
use crate::mlp::MlpPolicy;
use crate::observation::Policy;

/// A learned policy the planner flies with (module docs).
#[derive(Debug, Clone)]
pub(super) struct Guide {
    /// The one that flies (its fed-back outputs follow every call, flying or not).
    pub(super) flier: MlpPolicy,
    /// Rolled out on the model from a copy of the flier's feedback.
    pub(super) scratch: MlpPolicy,
    /// Cost units its flight may exceed the plan's best by and still fly the knot.
    pub(super) prefer_margin: f64,
    /// Calls from now it flies.
    pub(super) flying_steps: usize,
}

impl Expert {
    /// Rolls the guide's closed-loop flight from the plan's start over the horizon into
    /// `planning.guide_plan` (knot means) and `guide_cost` (its change cost counted per step,
    /// as it flies).
    pub(super) fn roll_guide(&mut self, planning: &mut Planning) {
        planning.guide_plan.clear();
        planning.guide_cost = f64::INFINITY;
        // Taken for the loop (it borrows `self` for the cost); its scratch holds the feedback
        // at the plan's start.
        let Some(mut guide) = self.guide.take() else {
            return;
        };
        let mut tally = Tally::<1>::new(self, &planning.chase);
        let mut state = planning.start;
        let mut before = planning.previous;
        let mut motors = planning.motors;
        let knot_steps = self.config.knot_steps as f64;
        for k in 0..self.config.horizon_knots {
            let mut sum = [0.0; 2];
            // It sees the wind the model flies in, as an estimate following it would.
            let wind_mps = self.knot_wind(planning.wind_mps, k);
            for _ in 0..self.config.knot_steps {
                let mut thrusts =
                    guide
                        .scratch
                        .act(&planning.chase.observation(state, tally.hits(0), wind_mps));
                let knot = [thrusts.left, thrusts.right];
                tally.thrust_change(0, before, knot);
                before = knot;
                sum[0] += knot[0];
                sum[1] += knot[1];
                if self.lags() {
                    motors = self.motors_after(motors, knot);
                    thrusts = Thrusts::new(motors[0], motors[1]);
                }
                state = step_in_wind(&self.model, &state, thrusts, wind_mps);
                tally.stepped_to(&state);
            }
            planning
                .guide_plan
                .push([sum[0] / knot_steps, sum[1] / knot_steps]);
        }
        planning.guide_cost = tally.finish_at(&state);
        self.guide = Some(guide);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expert::planning::Planning;
    use crate::expert::testing::*;

    #[test]
    fn a_guide_flies_the_prediction_when_it_flies_and_its_plan_costs_what_a_rollout_does() {
        let config = small();
        let guided = Expert::new(ModelParams::default(), World::default(), config)
            .unwrap()
            .with_guide(constant_guide(0.75, 0.25), 0.0)
            .unwrap();
        let moving = State {
            velocity_x_mps: 0.2,
            ..State::START
        };
        let observation = Observation::new(moving, Target::new(0.5, 0.3));
        // Not flying, the committed knot (hover on a fresh expert) is predicted; flying, the
        // guide's commands.
        for (flying_steps, knot) in [(0, HOVER), (5, [0.75, 0.25])] {
            let mut expert = guided.clone();
            expert.guide.as_mut().unwrap().flying_steps = flying_steps;
            expert.start_planning(&observation, Planning::empty());
            let planning = expert.planning.take().unwrap();
            assert_eq!(planning.start, flown(moving, knot, config.knot_steps));
            assert_eq!(planning.previous, knot);
            // The guide's flight over the horizon, as knot means, costs what a rollout of
            // those knots costs.
            assert_eq!(
                planning.guide_plan,
                vec![[0.75, 0.25]; config.horizon_knots]
            );
            let rolled = expert.rollout(
                planning.start,
                planning.previous,
                planning.motors,
                planning.wind_mps,
                &planning.chase,
                &planning.guide_plan,
            );
            assert_eq!(planning.guide_cost.to_bits(), rolled.to_bits());
        }
    }
}
