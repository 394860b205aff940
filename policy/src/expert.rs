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

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use vehicle_sim::model::ModelParams;
use vehicle_sim::{Band, State, Target, Thrusts, World, step};

use crate::error::PolicyError;
use crate::mlp::MlpPolicy;
use crate::observation::{MAX_LOOK_AHEAD, Observation, Policy, Upcoming};

/// Rollouts a plan scores side by side (`Expert::rollouts`): enough independent chains of
/// model steps to keep a core busy.
const ROLLOUT_LANES: usize = 8;

/// The weights of a rollout's cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostWeights {
    /// Per target hit (a reward). Default 100.
    pub hit: f64,
    /// Per second into the horizon a hit comes (earlier hits cost less). Default 20.
    pub hit_time_per_s: f64,
    /// Per metre from the chased target, per second. Default 10.
    pub distance_per_m_s: f64,
    /// Per metre from the first target not hit, at the end of the horizon. Default 20.
    pub end_distance_per_m: f64,
    /// Per second off screen. Default 1000.
    pub off_screen_per_s: f64,
    /// Per (m/s)^2 of speed at the end. Default 2.
    pub end_speed: f64,
    /// Per rad^2 of pitch at the end. Default 10.
    pub end_pitch: f64,
    /// Per (rad/s)^2 of pitch rate at the end. Default 2.
    pub end_pitch_rate: f64,
    /// Per unit of thrust change from one knot to the next (each propeller, from the knot
    /// flown before the plan on): smoother commands. Default 0 (and then not written, so the
    /// files made before it stay byte for byte what they were).
    #[serde(skip_serializing_if = "is_zero")]
    pub thrust_change: f64,
    /// Per metre into a band `near_edge_band_m` wide inside the screen's edges (and on beyond
    /// them), per second: plans that keep clear of an edge, so a learner copying them has room
    /// for its errors. Default 0 (and then not written).
    #[serde(skip_serializing_if = "is_zero")]
    pub near_edge_per_m_s: f64,
    /// Width of that band, m; > 0 when `near_edge_per_m_s` is. Default 0 (not written).
    #[serde(skip_serializing_if = "is_zero")]
    pub near_edge_band_m: f64,
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

impl Default for CostWeights {
    fn default() -> Self {
        Self {
            hit: 100.0,
            hit_time_per_s: 20.0,
            distance_per_m_s: 10.0,
            end_distance_per_m: 20.0,
            off_screen_per_s: 1000.0,
            end_speed: 2.0,
            end_pitch: 10.0,
            end_pitch_rate: 2.0,
            thrust_change: 0.0,
            near_edge_per_m_s: 0.0,
            near_edge_band_m: 0.0,
        }
    }
}

/// The planner's settings. Defaults: 4 s horizon of 0.2 s knots, 256 samples x 4 iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Model steps a knot's thrusts are held, and the replanning period. Default 20 (0.2 s).
    pub knot_steps: usize,
    /// Knots in the horizon. Default 20 (4 s).
    pub horizon_knots: usize,
    /// Rollouts per CEM iteration. Default 256.
    pub samples: usize,
    /// CEM iterations per plan. Default 4.
    pub iterations: usize,
    /// Best rollouts the next iteration's distribution is fitted to. Default 24.
    pub elites: usize,
    /// Standard deviation of each knot's thrusts at a plan's first iteration. Default 0.3.
    pub initial_std: f64,
    /// Floor of the standard deviation. Default 0.02.
    pub min_std: f64,
    /// Upcoming targets the cost uses (0: the current one only). Default 5.
    pub look_ahead: usize,
    /// Seed of the samples (plan `k` of a flight draws from stream `k`). Default 1.
    pub seed: u64,
    pub weights: CostWeights,
    /// When the current target changes mid-knot (a hit: the list the plan in the making
    /// chases is gone, and a look-ahead sees a new one), start a plan over from there and
    /// switch to it this many steps later, its rollouts spread over them (`rollouts_per_plan /
    /// replan_at_hit_steps` a step). At most `knot_steps`. Default 0: plan on at the knot's
    /// pace (and then not written, so the files made before it keep their bytes).
    #[serde(default, skip_serializing_if = "is_zero_steps")]
    pub replan_at_hit_steps: usize,
}

fn is_zero_steps(value: &usize) -> bool {
    *value == 0
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            knot_steps: 20,
            horizon_knots: 20,
            samples: 256,
            iterations: 4,
            elites: 24,
            initial_std: 0.3,
            min_std: 0.02,
            look_ahead: 5,
            seed: 1,
            weights: CostWeights::default(),
            replan_at_hit_steps: 0,
        }
    }
}

impl PlannerConfig {
    pub fn validate(&self) -> Result<(), PolicyError> {
        let positive = |field: &'static str, value: usize| {
            if value == 0 {
                Err(PolicyError::Shape {
                    field,
                    reason: "must be >= 1".into(),
                })
            } else {
                Ok(())
            }
        };
        positive("planner.knot_steps", self.knot_steps)?;
        positive("planner.horizon_knots", self.horizon_knots)?;
        positive("planner.samples", self.samples)?;
        positive("planner.iterations", self.iterations)?;
        positive("planner.elites", self.elites)?;
        if self.elites > self.samples {
            return Err(PolicyError::Shape {
                field: "planner.elites",
                reason: format!("{} elites of {} samples", self.elites, self.samples),
            });
        }
        if self.replan_at_hit_steps > self.knot_steps {
            return Err(PolicyError::Shape {
                field: "planner.replan_at_hit_steps",
                reason: format!(
                    "at most knot_steps ({}), found {}",
                    self.knot_steps, self.replan_at_hit_steps
                ),
            });
        }
        if self.look_ahead > MAX_LOOK_AHEAD {
            return Err(PolicyError::Shape {
                field: "planner.look_ahead",
                reason: format!("at most {MAX_LOOK_AHEAD}, found {}", self.look_ahead),
            });
        }
        let w = &self.weights;
        PolicyError::check_non_negative(&[
            ("planner.initial_std", self.initial_std),
            ("planner.min_std", self.min_std),
            ("planner.weights.hit", w.hit),
            ("planner.weights.hit_time_per_s", w.hit_time_per_s),
            ("planner.weights.distance_per_m_s", w.distance_per_m_s),
            ("planner.weights.end_distance_per_m", w.end_distance_per_m),
            ("planner.weights.off_screen_per_s", w.off_screen_per_s),
            ("planner.weights.end_speed", w.end_speed),
            ("planner.weights.end_pitch", w.end_pitch),
            ("planner.weights.end_pitch_rate", w.end_pitch_rate),
            ("planner.weights.thrust_change", w.thrust_change),
            ("planner.weights.near_edge_per_m_s", w.near_edge_per_m_s),
            ("planner.weights.near_edge_band_m", w.near_edge_band_m),
        ])?;
        if w.near_edge_per_m_s > 0.0 && w.near_edge_band_m <= 0.0 {
            return Err(PolicyError::Shape {
                field: "planner.weights.near_edge_band_m",
                reason: format!(
                    "must be > 0 with near_edge_per_m_s = {}, found {}",
                    w.near_edge_per_m_s, w.near_edge_band_m
                ),
            });
        }
        Ok(())
    }

    /// Rollouts per plan.
    pub fn rollouts_per_plan(&self) -> usize {
        // The elites are carried into each later iteration, not rolled out again.
        self.samples + (self.iterations - 1) * (self.samples - self.elites)
    }

    /// Model steps simulated per plan (rollouts x horizon, plus the prediction).
    pub fn model_steps_per_plan(&self) -> usize {
        self.rollouts_per_plan() * self.horizon_knots * self.knot_steps + self.knot_steps
    }
}

type Knot = [f64; 2];

/// The targets a rollout chases, in order, after the current one.
#[derive(Debug, Clone, Copy)]
struct Chase {
    targets: [Target; MAX_LOOK_AHEAD + 1],
    len: usize,
}

impl Chase {
    fn new(observation: &Observation, look_ahead: usize) -> Self {
        let mut chase = Chase {
            targets: [Target::ORIGIN; MAX_LOOK_AHEAD + 1],
            len: 1,
        };
        chase.targets[0] = observation.target;
        for target in observation.upcoming.as_slice().iter().take(look_ahead) {
            chase.targets[chase.len] = *target;
            chase.len += 1;
        }
        chase
    }

    /// The chased target after `hits` of them were hit; the origin once all are.
    fn at(&self, hits: usize) -> Target {
        if hits < self.len {
            self.targets[hits]
        } else {
            Target::ORIGIN
        }
    }

    /// What a guide sees at `state` after `hits`: the chased target and the known ones after
    /// it.
    fn observation(&self, state: State, hits: usize) -> Observation {
        let after = (hits + 1).min(self.len);
        Observation {
            state,
            target: self.at(hits),
            upcoming: Upcoming::from_slice(&self.targets[after..self.len]),
        }
    }

    /// The list after `hits`.
    fn advanced(&self, hits: usize) -> Self {
        let mut next = Chase {
            targets: [Target::ORIGIN; MAX_LOOK_AHEAD + 1],
            len: 0,
        };
        for i in hits..self.len {
            next.targets[next.len] = self.targets[i];
            next.len += 1;
        }
        next
    }
}

/// The running cost of one rollout (the terms of the module docs), shared by the plans'
/// rollouts and the guide's.
struct Tally<'a> {
    weights: &'a CostWeights,
    world: &'a World,
    chase: &'a Chase,
    dt_secs: f64,
    /// The band along the edges (charged when its weight is > 0), made once per rollout.
    near_edge: Band,
    hits: usize,
    steps: usize,
    cost: f64,
}

impl<'a> Tally<'a> {
    fn new(expert: &'a Expert, chase: &'a Chase) -> Self {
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

    fn thrust_change(&mut self, before: Knot, after: Knot) {
        let w = self.weights.thrust_change;
        if w > 0.0 {
            self.cost += w * ((after[0] - before[0]).abs() + (after[1] - before[1]).abs());
        }
    }

    /// After each model step.
    fn stepped(&mut self, state: &State) {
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
    fn finish(self, state: &State) -> f64 {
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

/// A learned policy the planner flies with (module docs).
#[derive(Debug, Clone)]
struct Guide {
    /// The one that flies (its fed-back outputs follow every call, flying or not).
    flier: MlpPolicy,
    /// Rolled out on the model from a copy of the flier's feedback.
    scratch: MlpPolicy,
    /// Cost units its flight may exceed the plan's best by and still fly the knot.
    prefer_margin: f64,
    /// Calls from now it flies.
    flying_steps: usize,
}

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
}

/// One plan in the making. Its buffers are reused from plan to plan: no call allocates
/// once the first plan has run.
#[derive(Debug, Clone)]
struct Planning {
    start: State,
    /// The knot flown before the plan starts.
    previous: Knot,
    chase: Chase,
    mean: Vec<Knot>,
    std: Vec<Knot>,
    rng: ChaCha8Rng,
    iteration: usize,
    /// This iteration's samples, `horizon_knots` knots each, one after the other.
    samples: Vec<Knot>,
    costs: Vec<f64>,
    best_cost: f64,
    best: Vec<Knot>,
    /// The guide's flight from `start` as knot means (empty without a guide), and its cost.
    guide_plan: Vec<Knot>,
    guide_cost: f64,
    /// Scratch of the refit: the samples by cost, the elites carried over.
    order: Vec<usize>,
    kept: Vec<Knot>,
    kept_costs: Vec<f64>,
}

impl Planning {
    fn empty() -> Self {
        Self {
            start: State::START,
            previous: [0.5, 0.5],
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
    fn count(&self) -> usize {
        self.costs.len()
    }
}

impl Expert {
    pub fn new(
        model: ModelParams,
        world: World,
        config: PlannerConfig,
    ) -> Result<Self, PolicyError> {
        config.validate()?;
        Ok(Self {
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

    /// The cost of flying `plan` from `start` after `previous`, chasing `chase`.
    fn rollout(&self, start: State, previous: Knot, chase: &Chase, plan: &[Knot]) -> f64 {
        let [cost] = self.rollouts(start, previous, chase, [plan]);
        cost
    }

    /// The costs of `N` plans from the same start, rolled side by side: each is the same
    /// arithmetic as alone, but `N` independent chains of model steps let the core overlap
    /// them where one chain leaves it waiting on each step's latency.
    fn rollouts<const N: usize>(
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

    /// Rolls the guide's closed-loop flight from the plan's start over the horizon into
    /// `planning.guide_plan` (knot means) and `guide_cost` (its change cost counted per step,
    /// as it flies).
    fn roll_guide(&mut self, planning: &mut Planning) {
        planning.guide_plan.clear();
        planning.guide_cost = f64::INFINITY;
        // Taken for the loop (it borrows `self` for the cost); its scratch holds the feedback
        // at the plan's start.
        let Some(mut guide) = self.guide.take() else {
            return;
        };
        let mut tally = Tally::new(self, &planning.chase);
        let mut state = planning.start;
        let mut before = planning.previous;
        let knot_steps = self.config.knot_steps as f64;
        for _ in 0..self.config.horizon_knots {
            let mut sum = [0.0; 2];
            for _ in 0..self.config.knot_steps {
                let thrusts = guide
                    .scratch
                    .act(&planning.chase.observation(state, tally.hits));
                let knot = [thrusts.left, thrusts.right];
                tally.thrust_change(before, knot);
                before = knot;
                sum[0] += knot[0];
                sum[1] += knot[1];
                state = step(&self.model, &state, thrusts);
                tally.stepped(&state);
            }
            planning
                .guide_plan
                .push([sum[0] / knot_steps, sum[1] / knot_steps]);
        }
        planning.guide_cost = tally.finish(&state);
        self.guide = Some(guide);
    }

    /// Starts the plan for the next knot: predicts where the committed knot leaves the drone
    /// (and which targets it hits on the way), and warm-starts from the committed plan.
    fn start_planning(&mut self, observation: &Observation, mut planning: Planning) {
        let chase = Chase::new(observation, self.config.look_ahead);
        let mut flown = self.committed[0];
        let mut state = observation.state;
        let mut hits = 0;
        // The guide is asked along the way from a copy of its feedback, so its rollout starts
        // with the feedback it will have; when it flies, it is what flies.
        if let Some(guide) = &mut self.guide {
            guide.scratch.copy_feedback_from(&guide.flier);
        }
        for _ in 0..self.config.knot_steps - self.step_in_knot {
            if let Some(guide) = &mut self.guide {
                let thrusts = guide.scratch.act(&chase.observation(state, hits));
                if guide.flying_steps > 0 {
                    flown = [thrusts.left, thrusts.right];
                }
            }
            state = step(&self.model, &state, Thrusts::new(flown[0], flown[1]));
            if hits < chase.len && self.world.is_hit(&state, chase.at(hits)) {
                hits += 1;
            }
        }
        planning.start = state;
        planning.previous = flown;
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
    fn plan_some(&mut self, count: usize) {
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
                costs = self.rollouts(planning.start, planning.previous, &planning.chase, plans);
            } else {
                for (cost, plan) in costs.iter_mut().zip(plans.chunks_exact(h)) {
                    *cost = self.rollout(planning.start, planning.previous, &planning.chase, plan);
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
    fn refit(&self, planning: &mut Planning) {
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

    fn reset(&mut self) {
        self.committed = vec![[0.5, 0.5]; self.config.horizon_knots];
        self.step_in_knot = 0;
        self.plans = 0;
        self.planning = None;
        self.seen_target = None;
        self.hurried_rollouts = None;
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
            let guided = guide.flier.act(&seen.observation(observation.state, 0));
            if guide.flying_steps > 0 {
                guide.flying_steps -= 1;
                thrusts = guided;
            }
        }
        self.step_in_knot += 1;
        if self.step_in_knot == self.config.knot_steps {
            self.step_in_knot = 0;
        }
        thrusts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::Upcoming;

    fn small() -> PlannerConfig {
        PlannerConfig {
            samples: 32,
            iterations: 2,
            elites: 4,
            horizon_knots: 10,
            ..PlannerConfig::default()
        }
    }

    fn fly(expert: &mut Expert, steps: usize, targets: &[Target]) -> (Vec<Thrusts>, usize) {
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
            };
            let thrusts = expert.act(&observation);
            commands.push(thrusts);
            state = step(&model, &state, thrusts);
            if next < targets.len() && world.is_hit(&state, targets[next]) {
                next += 1;
            }
        }
        (commands, next)
    }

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

    /// `steps` steps of `knot` from `state`, on the default model.
    fn flown(mut state: State, knot: Knot, steps: usize) -> State {
        for _ in 0..steps {
            state = step(
                &ModelParams::default(),
                &state,
                Thrusts::new(knot[0], knot[1]),
            );
        }
        state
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
        };
        expert.act(&observation);
        let planning = expert.planning.as_ref().unwrap();
        assert_eq!(planning.start, flown(moving, HOVER, config.knot_steps));
        assert_eq!(planning.previous, HOVER);
        assert_eq!((planning.chase.len, planning.chase.at(0)), (1, next));
    }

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
                &planning.chase,
                &planning.guide_plan,
            );
            assert_eq!(planning.guide_cost.to_bits(), rolled.to_bits());
        }
    }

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

    /// A network that always answers `left`, `right` (no hidden layer: zero weights, the
    /// biases), reading the offset to the target.
    fn constant_guide(left: f32, right: f32) -> MlpPolicy {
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

    /// Flies `steps` from rest seeing `first` as the target until step `switch`, then
    /// `second` (a hit as the autopilot and `trainer eval` show it), and returns the commands.
    fn fly_through_a_switch(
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

    #[test]
    fn bad_settings_are_named() {
        for (config, field) in [
            (
                PlannerConfig {
                    samples: 0,
                    ..small()
                },
                "planner.samples",
            ),
            (
                PlannerConfig {
                    elites: 33,
                    ..small()
                },
                "planner.elites",
            ),
            (
                PlannerConfig {
                    look_ahead: 9,
                    ..small()
                },
                "planner.look_ahead",
            ),
            (
                PlannerConfig {
                    initial_std: f64::NAN,
                    ..small()
                },
                "planner.initial_std",
            ),
            (
                PlannerConfig {
                    replan_at_hit_steps: 21,
                    ..small()
                },
                "planner.replan_at_hit_steps",
            ),
        ] {
            let error = Expert::new(ModelParams::default(), World::default(), config).unwrap_err();
            assert!(error.to_string().contains(field), "{error}");
        }
        // The largest of each is allowed: every sample an elite, replanning a whole
        // knot after a hit, the longest look-ahead.
        let largest = PlannerConfig {
            elites: 32,
            replan_at_hit_steps: 20,
            look_ahead: MAX_LOOK_AHEAD,
            ..small()
        };
        assert_eq!((largest.samples, largest.knot_steps), (32, 20));
        Expert::new(ModelParams::default(), World::default(), largest).unwrap();
    }

    const HOVER: Knot = [0.5, 0.5];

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
    fn a_chase_reads_its_targets_in_order_then_the_origin() {
        let targets: Vec<Target> = (0..=MAX_LOOK_AHEAD)
            .map(|i| Target::new(0.05 * i as f64, -0.1))
            .collect();
        let observation = Observation {
            state: State::START,
            target: targets[0],
            upcoming: Upcoming::from_slice(&targets[1..]),
        };
        // The longest chase: the current target and MAX_LOOK_AHEAD after it.
        let chase = Chase::new(&observation, MAX_LOOK_AHEAD);
        assert_eq!(chase.len, MAX_LOOK_AHEAD + 1);
        for (hits, target) in targets.iter().enumerate() {
            assert_eq!(chase.at(hits), *target);
            // A guide sees the chased target and the known ones after it, not the one hit.
            let seen = chase.observation(State::START, hits);
            assert_eq!(seen.target, *target);
            assert_eq!(seen.upcoming.as_slice(), &targets[hits + 1..]);
            assert_eq!(chase.advanced(hits).at(0), *target);
        }
        let done = chase.observation(State::START, chase.len);
        assert_eq!(
            (done.target, done.upcoming.as_slice()),
            (Target::ORIGIN, &[][..])
        );
        assert_eq!(chase.at(chase.len), Target::ORIGIN);
        // Chasing fewer than the observation carries.
        let short = Chase::new(&observation, 2);
        assert_eq!(short.len, 3);
        assert_eq!(short.at(3), Target::ORIGIN);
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
