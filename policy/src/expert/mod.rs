//! A model-based expert: sampling model-predictive control by the cross-entropy method (CEM)
//! on the exact flight model, the ceiling the learners are measured against and their teacher.
//!
//! The plan is a list of thrust pairs held for `knot_steps` model steps each (0.2 s by
//! default) over `horizon_knots` knots. Every knot the drone switches to a new plan, which was
//! computed during the knot before, from the state the model predicts at the switch: in
//! lockstep that prediction is exact, so planning is part of the step and the flight is
//! deterministic. The work of one plan (`samples x iterations` rollouts of the whole horizon)
//! is spread evenly over the knot's steps, so every call does about the same work: no call
//! plans a whole horizon at once.
//!
//! Why CEM: the model is cheap (tens of millions of steps per second), the cost (hits, time,
//! the screen's edge) is not differentiable, and the optimum is bang-bang-like; a sampler
//! needs no gradient and is simple to make deterministic (ChaCha8 per plan, ties broken by
//! index).
//!
//! The model is flown in the wind the observation carries (`Observation::wind_mps`, the
//! autopilot's estimate), held steady over the horizon or dying away as a gust does
//! (`wind_decay_secs`): in still air that is the seed's step, bit for bit. Estimated from the
//! readings, the wind also takes in what else pushes the drone steadily off the plan (a
//! motor's gain, a heavier vehicle). With `motor_lag_secs` the plans' commands pass through
//! the motors' first-order lag (`vehicle_sim::disturbance::lag_toward`), from the thrusts the
//! expert's own commands have left: a lagged motor is then in the model, not in the wind.
//!
//! A rollout's cost: for each target hit, minus `hit` plus `hit_time_per_s` times its time in
//! the horizon; the distance to the target being chased, integrated; the distance to the first
//! target not hit at the end; time off screen (and, if weighted, the depth into a band along
//! the edges, integrated: a teacher that keeps clear of the edge leaves its student room for
//! its errors); and the end state's speed, pitch and pitch rate (a plan must not end in a
//! state nothing recovers from). The targets a rollout chases
//! are the current one and `look_ahead` of the upcoming ones the observation carries; after
//! the known ones it chases the origin (the middle of where targets appear, so the drone waits
//! where the next one is nearest on average).
//!
//! A guide (optional): a learned policy the planner flies with, as a planner refines a
//! learned policy's proposal (the network that learned from this expert, fine-tuned on hits,
//! reacts within one 10 ms step where a plan takes a knot to make). Its closed-loop flight
//! from each plan's start is rolled out on the model: its knot means compete as the plan's
//! second sample, and at each switch it flies the next knot itself when its flight costs no
//! more than the plan's best plus `prefer_margin`. After a hit (`replan_at_hit_steps`) it flies
//! the steps while the plan for the new target is made. Where it flies, the planner predicts
//! the switch state by flying it on the model, so lockstep stays exact. It reads the current
//! target and the `look_ahead` ones the planner sees, fed as the rollouts feed it.
//!
//! The parts, each in its module: `settings` ([`PlannerConfig`], [`CostWeights`]), `chase`
//! (the targets a rollout chases), `cost` (a rollout's cost), `planning` (the cross-entropy
//! loop), `guide` (the network it may fly with); this module is the [`Expert`] itself.

mod chase;
mod cost;
mod guide;
mod planning;
mod settings;
#[cfg(test)]
mod testing;
#[cfg(test)]
mod tests;

use vehicle_sim::disturbance::{lag_share, lag_toward};
use vehicle_sim::model::ModelParams;
use vehicle_sim::{Target, Thrusts, World};

use self::chase::Chase;
use self::guide::Guide;
use self::planning::Planning;
pub use self::settings::{CostWeights, PlannerConfig};
use crate::error::PolicyError;
use crate::mlp::MlpPolicy;
use crate::observation::{Observation, Policy};

/// Rollouts a plan scores side by side (`Expert::rollouts`): lanes of one model step
/// (`vehicle_sim::step_lanes`), two AVX2 vectors of four, whose independent chains keep a
/// core busy.
const ROLLOUT_LANES: usize = 8;

type Knot = [f64; 2];

/// Both motors at the hover command, where a flight's motors start.
const HOVER_KNOT: Knot = [0.5, 0.5];

/// The sampling planner; see the module docs.
#[derive(Debug, Clone)]
pub struct Expert {
    model: ModelParams,
    world: World,
    config: PlannerConfig,
    /// The plan being flown; knot 0 is this knot's command.
    committed: Vec<Knot>,
    step_in_knot: usize,
    /// Plans started since the reset (the RNG stream of the next one).
    plans: u64,
    planning: Option<Planning>,
    /// The target of the last call (a change mid-knot is a hit).
    seen_target: Option<Target>,
    /// Rollouts a call while a plan started at a hit is made; `None`: the knot's pace.
    hurried_rollouts: Option<usize>,
    guide: Option<Guide>,
    /// Share of the gap to its command a motor closes in a step (1: instant motors).
    motor_lag_share: f64,
    /// The thrusts the motors give now as the expert believes (its commands through the lag;
    /// with instant motors, unused).
    motors: Knot,
    /// Knot `k`'s factor on the estimated wind (empty: the wind held).
    wind_factors: Vec<f64>,
}

impl Expert {
    pub fn new(
        model: ModelParams,
        world: World,
        config: PlannerConfig,
    ) -> Result<Self, PolicyError> {
        config.validate()?;
        let knot_secs = config.knot_steps as f64 * model.dt_secs;
        let wind_factors = if config.wind_decay_secs > 0.0 {
            (0..config.horizon_knots)
                .map(|k| (-(k as f64 + 0.5) * knot_secs / config.wind_decay_secs).exp())
                .collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            motor_lag_share: lag_share(config.motor_lag_secs, model.dt_secs),
            motors: HOVER_KNOT,
            wind_factors,
            model,
            world,
            committed: vec![[0.5, 0.5]; config.horizon_knots],
            step_in_knot: 0,
            plans: 0,
            planning: None,
            seen_target: None,
            hurried_rollouts: None,
            guide: None,
            config,
        })
    }

    /// The planner flying with `guide` (module docs); it may read the current target and at
    /// most `planner.look_ahead` upcoming ones. `prefer_margin` >= 0, in cost units.
    pub fn with_guide(mut self, guide: MlpPolicy, prefer_margin: f64) -> Result<Self, PolicyError> {
        PolicyError::check_non_negative(&[("guide.prefer_margin", prefer_margin)])?;
        let reads = guide.look_ahead();
        if reads > self.config.look_ahead {
            return Err(PolicyError::Shape {
                field: "guide.network.observation",
                reason: format!(
                    "reads {reads} upcoming targets, the planner sees {} (planner.look_ahead)",
                    self.config.look_ahead
                ),
            });
        }
        self.guide = Some(Guide {
            scratch: guide.clone(),
            flier: guide,
            prefer_margin,
            flying_steps: 0,
        });
        Ok(self)
    }

    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// A copy whose next plans draw from RNG streams `branch` apart from this one's (branch 0
    /// is the same planner): for an offline search over what other samples would have flown
    /// (`trainer::ceiling`, `trainer ceiling`). As deterministic as the rest.
    pub fn branched(&self, branch: u64) -> Self {
        let mut other = self.clone();
        // Plans count up from 0 per flight; a branch's streams start 2^40 plans apart.
        other.plans = self.plans.wrapping_add(branch << 40);
        other
    }

    /// The teacher's answer at any state, for imitation learning (DAgger): a whole plan from
    /// `observation.state` now, warm-started from the last answer's plan a knot on, and its
    /// first knot. Meant to be asked once per knot along a flight someone else may be flying;
    /// it plans a whole horizon in one call, so it is not how the expert flies (`act`), and the
    /// two are not mixed without a `reset` between.
    pub fn decide_now(&mut self, observation: &Observation) -> Thrusts {
        let planning = self.planning.take().unwrap_or_else(Planning::empty);
        // The plan starts from the state given, not from a predicted one.
        self.step_in_knot = self.config.knot_steps;
        self.start_planning(observation, planning);
        self.step_in_knot = 0;
        self.plan_some(self.config.rollouts_per_plan());
        if let Some(finished) = &self.planning {
            self.committed.copy_from_slice(&finished.best);
        }
        let knot = self.committed[0];
        Thrusts::new(knot[0], knot[1])
    }

    /// The same planner (its guide too) flying motors of lag `motor_lag_secs`, fresh: for a
    /// teacher whose flights' airframes differ.
    pub fn with_motor_lag(self, motor_lag_secs: f64) -> Result<Self, PolicyError> {
        let config = PlannerConfig {
            motor_lag_secs,
            ..self.config
        };
        let mut expert = Self::new(self.model, self.world, config)?;
        expert.guide = self.guide;
        expert.reset();
        Ok(expert)
    }

    /// Tells the planner the thrusts its motors give now (each a fraction of full thrust),
    /// for a caller who knows them better than the expert's record of its own commands: one
    /// asking [`Expert::decide_now`] along a flight another flies. Without motor lag it
    /// changes nothing.
    pub fn set_motors(&mut self, thrusts: Thrusts) {
        self.motors = [thrusts.left, thrusts.right];
    }

    /// The motors' thrusts a step after `motors` under `command` (clamped, as a motor is).
    #[inline(always)]
    fn motors_after(&self, motors: Knot, command: Knot) -> Knot {
        let (command, _) = Thrusts::new(command[0], command[1]).clamped();
        [
            lag_toward(motors[0], command.left, self.motor_lag_share),
            lag_toward(motors[1], command.right, self.motor_lag_share),
        ]
    }

    /// Whether the plans fly the motors' lag.
    #[inline(always)]
    fn lags(&self) -> bool {
        self.motor_lag_share < 1.0
    }

    /// The wind knot `knot` of a plan is flown in, from the estimate at its start.
    #[inline(always)]
    fn knot_wind(&self, wind_mps: Knot, knot: usize) -> Knot {
        match self.wind_factors.get(knot) {
            Some(factor) => [wind_mps[0] * factor, wind_mps[1] * factor],
            None => wind_mps,
        }
    }

    /// Rollouts each call does: a plan's work spread over a knot's steps.
    fn rollouts_per_step(&self) -> usize {
        self.config
            .rollouts_per_plan()
            .div_ceil(self.config.knot_steps)
    }
}

impl Policy for Expert {
    fn name(&self) -> &str {
        "expert"
    }

    /// It plans in the wind its autopilot estimates.
    fn reads_wind(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.committed = vec![[0.5, 0.5]; self.config.horizon_knots];
        self.step_in_knot = 0;
        self.plans = 0;
        self.planning = None;
        self.seen_target = None;
        self.hurried_rollouts = None;
        self.motors = HOVER_KNOT;
        if let Some(guide) = &mut self.guide {
            guide.flier.reset();
            guide.flying_steps = 0;
        }
    }

    fn act(&mut self, observation: &Observation) -> Thrusts {
        let hit = self
            .seen_target
            .is_some_and(|seen| seen != observation.target);
        self.seen_target = Some(observation.target);
        let hurry = self.config.replan_at_hit_steps;
        if self.step_in_knot != 0 && hurry > 0 && hit {
            // The knot in flight ends `hurry` steps from now (sooner or later than planned),
            // and the plan for the next one starts over from what the drone sees now.
            let planning = self.planning.take().unwrap_or_else(Planning::empty);
            self.step_in_knot = self.config.knot_steps - hurry;
            if let Some(guide) = &mut self.guide {
                // It reacts to the new target at once; the plan takes over after.
                guide.flying_steps = hurry;
            }
            self.start_planning(observation, planning);
            self.hurried_rollouts = Some(self.config.rollouts_per_plan().div_ceil(hurry));
        } else if self.step_in_knot == 0 {
            self.hurried_rollouts = None;
            let planning = match self.planning.take() {
                Some(finished) => {
                    // Finished by now: its rollouts were spread over the knot that just ended.
                    self.committed.copy_from_slice(&finished.best);
                    if let Some(guide) = &mut self.guide {
                        let flies = finished.guide_cost <= finished.best_cost + guide.prefer_margin;
                        guide.flying_steps = if flies { self.config.knot_steps } else { 0 };
                    }
                    finished
                }
                None => Planning::empty(),
            };
            self.start_planning(observation, planning);
        }
        self.plan_some(
            self.hurried_rollouts
                .unwrap_or_else(|| self.rollouts_per_step()),
        );
        let knot = self.committed[0];
        let mut thrusts = Thrusts::new(knot[0], knot[1]);
        if let Some(guide) = &mut self.guide {
            // Asked every call, so its fed-back outputs are what it would have flown; it sees
            // what the rollouts feed it.
            let seen = Chase::new(observation, self.config.look_ahead);
            let guided =
                guide
                    .flier
                    .act(&seen.observation(observation.state, 0, observation.wind_mps));
            if guide.flying_steps > 0 {
                guide.flying_steps -= 1;
                thrusts = guided;
            }
        }
        self.step_in_knot += 1;
        if self.step_in_knot == self.config.knot_steps {
            self.step_in_knot = 0;
        }
        if self.lags() {
            self.motors = self.motors_after(self.motors, [thrusts.left, thrusts.right]);
        }
        thrusts
    }
}
