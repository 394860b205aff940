//! Q-learning as in the report (section II.C): a table over binned (dx, dy, velocity_x,
//! velocity_y), nine controller actions, one decision per 25 steps, epsilon-greedy exploration
//! decaying linearly, each episode on fresh training targets.

use policy::Observation;
use policy::PolicyFile;
use policy::policy_file::{Provenance, QTableFile};
use policy::qtable::{ACTION_COUNT, QTablePolicy, QTableSpec};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vehicle_sim::targets::{TargetArea, generate_with};
use vehicle_sim::{SimConfig, State};

use crate::curve::CurvePoint;
use crate::error::ConfigError;
use crate::flight::{DelayLine, Flight};
use crate::progress::Progress;
use crate::streams;

/// Rewards of one decision (0.25 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QRewards {
    /// Reward per target hit. Default 100 (the report's "large reward").
    pub hit: f64,
    /// Penalty when the drone passed its target: it was closing in at the start of the
    /// decision and is moving away at the end. Default 1 (the report's "small penalty").
    pub overshoot: f64,
    /// Penalty per metre of distance to the target at the end of a decision. Default 0.1 (the
    /// report's "smaller penalty proportional to distance").
    pub distance_per_m: f64,
    /// Penalty per decision ended off screen. Default 0 (not in the report).
    pub out_of_bounds: f64,
    /// Penalty per m/s of change in the commanded velocity from the previous decision's
    /// action (nominal speeds, before any fence): a price on what makes the propellers jump.
    /// Default 0 (not in the report).
    pub command_change_per_mps: f64,
    /// Penalty per metre from home at the end of each decision of the hold
    /// (`qlearn.hold_secs`): holding is staying put, so no hit is paid there. Default 10.
    pub hold_distance_per_m: f64,
}

impl Default for QRewards {
    fn default() -> Self {
        Self {
            hit: 100.0,
            overshoot: 1.0,
            distance_per_m: 0.1,
            out_of_bounds: 0.0,
            command_change_per_mps: 0.0,
            hold_distance_per_m: 10.0,
        }
    }
}

/// Every hyper-parameter of Q-learning; defaults are the report's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QLearnConfig {
    /// Seed of the training stream (targets and exploration). Default 1.
    pub seed: u64,
    /// Training episodes. Default 100,000.
    pub episodes: u64,
    /// Model steps per episode. Default 6,000 (60 s).
    pub episode_steps: u64,
    /// Learning rate at the first episode. Default 0.1.
    pub alpha: f64,
    /// Learning rate at the last episode (linear in between, like epsilon). Default 0.1: the
    /// report's constant rate.
    pub alpha_end: f64,
    /// Discount per decision. Default 0.9.
    pub gamma: f64,
    /// Exploration at the first episode. Default 0.9.
    pub epsilon_start: f64,
    /// Exploration at the last episode (linear in between). Default 0.
    pub epsilon_end: f64,
    /// Decisions of reward summed before bootstrapping from the table (n-step Q-learning).
    /// Default 1: the report's one-step update.
    pub n_step: usize,
    /// Each episode starts with a hold at home of up to this long, s (drawn per episode, before
    /// its `episode_steps`), the target the origin and staying (`rewards.hold_distance_per_m`).
    /// The autopilot holds at home with the policy before a mission, and a table never trained
    /// there (a hit moves the target away) does what its untrained rows say. Default 0: no
    /// hold (the report's).
    pub hold_secs: f64,
    /// The hold starts at home with a velocity drawn uniformly up to this in x and in y, m/s,
    /// as the drone arrives at a waypoint it is to hold at (the mission's last, a pause).
    /// Default 0: from rest, as before a mission.
    pub hold_start_speed_mps: f64,
    /// End an episode when the drone leaves the screen (no bootstrap from there). Default false.
    pub end_episode_out_of_bounds: bool,
    /// Training targets drawn per episode (more than an episode can hit). Default 100.
    pub targets_per_episode: usize,
    pub rewards: QRewards,
    /// State bins, decision period and action controllers.
    pub spec: QTableSpec,
}

impl Default for QLearnConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            episodes: 100_000,
            episode_steps: 6_000,
            alpha: 0.1,
            alpha_end: 0.1,
            gamma: 0.9,
            epsilon_start: 0.9,
            epsilon_end: 0.0,
            n_step: 1,
            hold_secs: 0.0,
            hold_start_speed_mps: 0.0,
            end_episode_out_of_bounds: false,
            targets_per_episode: 100,
            rewards: QRewards::default(),
            spec: QTableSpec::default(),
        }
    }
}

impl QLearnConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.spec.validate()?;
        ConfigError::at_least_one("qlearn.episodes", self.episodes)?;
        ConfigError::at_least_one("qlearn.episode_steps", self.episode_steps)?;
        ConfigError::at_least_one("qlearn.n_step", self.n_step as u64)?;
        for (field, value) in [
            ("qlearn.hold_secs", self.hold_secs),
            ("qlearn.hold_start_speed_mps", self.hold_start_speed_mps),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::Invalid(format!(
                    "field `{field}` = {value}: must be finite and >= 0"
                )));
            }
        }
        ConfigError::at_least_one(
            "qlearn.targets_per_episode",
            self.targets_per_episode as u64,
        )?;
        for (field, value) in [
            ("qlearn.alpha", self.alpha),
            ("qlearn.alpha_end", self.alpha_end),
            ("qlearn.gamma", self.gamma),
            ("qlearn.epsilon_start", self.epsilon_start),
            ("qlearn.epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(ConfigError::Invalid(format!(
                    "field `{field}` = {value}: must be in [0, 1]"
                )));
            }
        }
        Ok(())
    }
}

fn epsilon_greedy(q: &[f64], state: usize, epsilon: f64, rng: &mut ChaCha8Rng) -> usize {
    if rng.random::<f64>() < epsilon {
        rng.random_range(0..ACTION_COUNT)
    } else {
        QTablePolicy::greedy(q, state)
    }
}

/// Velocity component towards the target, m/s (positive: closing in).
fn closing_speed(state: &State, target: vehicle_sim::Target) -> f64 {
    let (dx, dy) = (target.x_m - state.x_m, target.y_m - state.y_m);
    let distance = (dx * dx + dy * dy).sqrt().max(1e-12);
    (state.velocity_x_mps * dx + state.velocity_y_mps * dy) / distance
}

/// Decisions not yet learnt from (n-step): (state, action, reward), oldest first.
type Pending = std::collections::VecDeque<(usize, usize, f64)>;

/// n-step updates of the pending decisions, oldest first: each gets its discounted rewards up to
/// the newest and then `future` (the table's value after the newest). All of them when
/// `flush`, else only the oldest.
fn update_n_step(
    q: &mut [f64],
    pending: &mut Pending,
    future: f64,
    gamma: f64,
    alpha: f64,
    flush: bool,
) {
    while let Some(&(s, a, _)) = pending.front() {
        let target = pending
            .iter()
            .rev()
            .fold(future, |value, &(_, _, reward)| reward + gamma * value);
        let cell = &mut q[s * ACTION_COUNT + a];
        *cell += alpha * (target - *cell);
        pending.pop_front();
        if !flush {
            break;
        }
    }
}

/// What training produced.
#[derive(Debug)]
pub struct QLearnOutcome {
    pub q_values: Vec<f64>,
    pub curve: Vec<CurvePoint>,
    pub steps: u64,
}

/// Runs Q-learning. Deterministic: the same config gives the same table, bit for bit.
pub fn train(
    config: &QLearnConfig,
    sim: &SimConfig,
    area: TargetArea,
    progress: &dyn Progress,
) -> QLearnOutcome {
    let mut learner = Learner::new(config, sim);
    let mut window = CurveWindow::new((config.episodes / 200).max(1));
    for episode in 0..config.episodes {
        let fraction = if config.episodes > 1 {
            episode as f64 / (config.episodes - 1) as f64
        } else {
            1.0
        };
        let schedule = Schedule {
            epsilon: config.epsilon_start + (config.epsilon_end - config.epsilon_start) * fraction,
            alpha: config.alpha + (config.alpha_end - config.alpha) * fraction,
        };
        let targets = generate_with(&mut learner.rng, config.targets_per_episode, area);
        let (hits, reward) = learner.episode(&targets, schedule);
        window.add(hits, reward);
        if window.is_full() || episode + 1 == config.episodes {
            let point = window.take(episode + 1, schedule.epsilon);
            progress.update(
                episode + 1,
                &format!(
                    "hits/episode {:.1}, epsilon {:.2}",
                    point.mean_hits, schedule.epsilon
                ),
            );
            window.curve.push(point);
        }
    }
    QLearnOutcome {
        q_values: learner.q,
        curve: window.curve,
        steps: learner.steps,
    }
}

/// One episode's exploration and learning rate: both move linearly over the episodes.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    epsilon: f64,
    alpha: f64,
}

/// The learning curve: a point per window of episodes, their mean hits and reward.
struct CurveWindow {
    size: u64,
    hits: u64,
    reward: f64,
    episodes: u64,
    curve: Vec<CurvePoint>,
}

impl CurveWindow {
    fn new(size: u64) -> Self {
        Self {
            size,
            hits: 0,
            reward: 0.0,
            episodes: 0,
            curve: Vec::new(),
        }
    }

    fn add(&mut self, hits: usize, reward: f64) {
        self.hits += hits as u64;
        self.reward += reward;
        self.episodes += 1;
    }

    fn is_full(&self) -> bool {
        self.episodes == self.size
    }

    /// The window's point, at `iteration`; the window starts over.
    fn take(&mut self, iteration: u64, exploration: f64) -> CurvePoint {
        let point = CurvePoint {
            iteration,
            mean_hits: self.hits as f64 / self.episodes as f64,
            mean_reward: self.reward / self.episodes as f64,
            exploration,
        };
        (self.hits, self.reward, self.episodes) = (0, 0.0, 0);
        point
    }
}

/// The decision in flight: the table's state, the action flown and the one flown before it.
#[derive(Debug, Clone, Copy)]
struct Decision {
    s: usize,
    a: usize,
    previous: usize,
}

/// The table being learnt and what its episodes draw from.
struct Learner<'a> {
    config: &'a QLearnConfig,
    sim: &'a SimConfig,
    q: Vec<f64>,
    rng: ChaCha8Rng,
    /// Decisions not yet learnt from (n-step).
    pending: Pending,
    decision_steps: u64,
    hold_steps_max: u64,
    /// Model steps flown so far.
    steps: u64,
}

impl<'a> Learner<'a> {
    fn new(config: &'a QLearnConfig, sim: &'a SimConfig) -> Self {
        let spec = &config.spec;
        Self {
            config,
            sim,
            q: vec![0.0f64; spec.state_count() * ACTION_COUNT],
            rng: streams::rng(config.seed, streams::TRAINING),
            pending: Pending::with_capacity(config.n_step),
            decision_steps: u64::from(spec.decision_steps),
            hold_steps_max: crate::eval::step_count(config.hold_secs, sim.model.dt_secs),
            steps: 0,
        }
    }

    fn choose(&mut self, s: usize, epsilon: f64) -> usize {
        epsilon_greedy(&self.q, s, epsilon, &mut self.rng)
    }

    /// An episode through `targets` after a hold at home of a drawn length: its hits and its
    /// summed reward.
    fn episode(&mut self, targets: &[vehicle_sim::Target], schedule: Schedule) -> (usize, f64) {
        let mut flight = Flight::new(self.sim, targets, 0);
        self.pending.clear();
        let mut episode_reward = 0.0;
        let hold = self.hold(schedule, &mut episode_reward);
        let mut previous = 0;
        if let Some((state, held)) = hold {
            // The mission starts where the hold left the drone, its first target now in view
            // (the hold's last decision bootstrapped from the home-target state, as a hit
            // bootstraps from the next target's).
            flight = flight.starting_from(state, DelayLine::new(0, state));
            previous = held;
        }
        let s = self.config.spec.state_index(&flight.observation());
        let a = self.choose(s, schedule.epsilon);
        if hold.is_none() {
            previous = a;
        }
        self.fly(
            &mut flight,
            Decision { s, a, previous },
            schedule,
            &mut episode_reward,
        );
        // The episode ended on time (or a non-finite state): the decisions still pending
        // bootstrap from where the drone is, with the returns they have.
        if !self.pending.is_empty() {
            let s_last = self.config.spec.state_index(&flight.observation());
            let future = value(&self.q, s_last);
            let (gamma, alpha) = (self.config.gamma, schedule.alpha);
            update_n_step(&mut self.q, &mut self.pending, future, gamma, alpha, true);
        }
        (flight.hits(), episode_reward)
    }

    /// The hold at home before an episode's targets, charged per metre from home: where it
    /// left the drone and the action it flew last, or `None` for a hold of no decisions.
    fn hold(&mut self, schedule: Schedule, episode_reward: &mut f64) -> Option<(State, usize)> {
        let (config, spec) = (self.config, &self.config.spec);
        let hold_decisions = if self.hold_steps_max > 0 {
            self.rng
                .random_range(0..=self.hold_steps_max)
                .div_ceil(self.decision_steps)
        } else {
            0
        };
        if hold_decisions == 0 {
            return None;
        }
        let mut state = State::START;
        let home = vehicle_sim::Target::ORIGIN;
        if config.hold_start_speed_mps > 0.0 {
            let v = config.hold_start_speed_mps;
            state.velocity_x_mps = self.rng.random_range(-v..=v);
            state.velocity_y_mps = self.rng.random_range(-v..=v);
        }
        let s = spec.state_index(&Observation::new(state, home));
        let a = self.choose(s, schedule.epsilon);
        let mut decision = Decision { s, a, previous: a };
        for _ in 0..hold_decisions {
            for _ in 0..self.decision_steps {
                let thrusts = spec
                    .actions
                    .thrusts(decision.a, &Observation::new(state, home));
                state = vehicle_sim::step(&self.sim.model, &state, thrusts);
            }
            self.steps += self.decision_steps;
            if !state.is_finite() {
                break;
            }
            let observation = Observation::new(state, home);
            let (dx, dy) = observation.offset_to_target_m();
            let reward = -config.rewards.hold_distance_per_m * dx.hypot(dy)
                - config.rewards.command_change_per_mps
                    * spec
                        .actions
                        .nominal_command_change_mps(decision.previous, decision.a);
            *episode_reward += reward;
            let s_next = spec.state_index(&observation);
            let future = value(&self.q, s_next);
            learn(
                config,
                &mut self.q,
                &mut self.pending,
                schedule.alpha,
                decision,
                (reward, future),
                false,
            );
            decision.s = s_next;
            decision.previous = decision.a;
            decision.a = self.choose(decision.s, schedule.epsilon);
        }
        Some((state, decision.previous))
    }

    /// The episode's decisions through its targets, each learnt from its reward. Kept out of
    /// line: inlined into the episode, the model's steps in it compiled to a third more
    /// instructions and training took a third longer.
    #[inline(never)]
    fn fly(
        &mut self,
        flight: &mut Flight,
        mut decision: Decision,
        schedule: Schedule,
        episode_reward: &mut f64,
    ) {
        let (config, spec) = (self.config, &self.config.spec);
        let decisions = config.episode_steps.div_ceil(self.decision_steps);
        let mut steps_left = config.episode_steps;
        let decision_steps = self.decision_steps;
        // The table, its pending decisions and the RNG as locals: the loop runs per decision.
        let Learner {
            q, rng, pending, ..
        } = self;
        let mut steps = 0;
        for _ in 0..decisions {
            let target_at_start = flight.target();
            let closing_at_start = closing_speed(&flight.state(), target_at_start);
            let mut hits = 0u32;
            let steps_now = decision_steps.min(steps_left);
            let mut in_bounds = true;
            let action = decision.a;
            for _ in 0..steps_now {
                let step = flight.step(|observation| spec.actions.thrusts(action, observation));
                hits += u32::from(step.hit);
                in_bounds = step.in_bounds;
            }
            steps_left -= steps_now;
            steps += steps_now;
            let state = flight.state();
            if !state.is_finite() {
                break;
            }
            let observation = flight.observation();
            let target = observation.target;
            let overshot = hits == 0
                && target == target_at_start
                && closing_at_start > 0.0
                && closing_speed(&state, target) < 0.0;
            let off_screen = !in_bounds;
            let reward = reward(config, &observation, hits, overshot, off_screen, decision);
            *episode_reward += reward;
            let s_next = spec.state_index(&observation);
            let terminal = off_screen && config.end_episode_out_of_bounds;
            let future = if terminal { 0.0 } else { value(q, s_next) };
            learn(
                config,
                q,
                pending,
                schedule.alpha,
                decision,
                (reward, future),
                terminal,
            );
            if terminal {
                break;
            }
            decision.s = s_next;
            decision.previous = decision.a;
            decision.a = epsilon_greedy(q, decision.s, schedule.epsilon, rng);
        }
        self.steps += steps;
    }
}

/// The table's value of state `s`: its greedy action's.
#[inline]
fn value(q: &[f64], s: usize) -> f64 {
    q[s * ACTION_COUNT + QTablePolicy::greedy(q, s)]
}

/// One decision learnt: at once (one-step, the report's) or once n_step rewards are in.
/// `(reward, future)`: the decision's reward and the table's value after it.
#[inline]
fn learn(
    config: &QLearnConfig,
    q: &mut [f64],
    pending: &mut Pending,
    alpha: f64,
    decision: Decision,
    (reward, future): (f64, f64),
    terminal: bool,
) {
    let (s, a) = (decision.s, decision.a);
    if config.n_step == 1 {
        let cell = &mut q[s * ACTION_COUNT + a];
        *cell += alpha * (reward + config.gamma * future - *cell);
    } else {
        pending.push_back((s, a, reward));
        if pending.len() == config.n_step || terminal {
            update_n_step(q, pending, future, config.gamma, alpha, terminal);
        }
    }
}

/// A decision's reward: its hits, less an overshoot, the distance left, the jump in the
/// commanded velocity and time off screen.
#[inline]
fn reward(
    config: &QLearnConfig,
    observation: &Observation,
    hits: u32,
    overshot: bool,
    off_screen: bool,
    decision: Decision,
) -> f64 {
    let rewards = &config.rewards;
    let (dx, dy) = observation.offset_to_target_m();
    let distance = (dx * dx + dy * dy).sqrt();
    rewards.hit * f64::from(hits)
        - if overshot { rewards.overshoot } else { 0.0 }
        - rewards.distance_per_m * distance
        - rewards.command_change_per_mps
            * config
                .spec
                .actions
                .nominal_command_change_mps(decision.previous, decision.a)
        - if off_screen {
            rewards.out_of_bounds
        } else {
            0.0
        }
}

/// The policy file for a trained table.
pub fn policy_file(
    config: &QLearnConfig,
    outcome: &QLearnOutcome,
    provenance: Provenance,
) -> PolicyFile {
    PolicyFile::QTable(QTableFile::new(
        config.spec.clone(),
        outcome.q_values.clone(),
        provenance,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    fn small() -> QLearnConfig {
        QLearnConfig {
            episodes: 200,
            episode_steps: 1_000,
            ..QLearnConfig::default()
        }
    }

    /// Trains `config` twice: the same table bit for bit (returned).
    fn trained_twice_alike(config: &QLearnConfig) -> QLearnOutcome {
        let sim = SimConfig::default();
        let a = train(config, &sim, TargetArea::default(), &Silent);
        let b = train(config, &sim, TargetArea::default(), &Silent);
        assert_eq!(
            a.q_values.iter().map(|q| q.to_bits()).collect::<Vec<_>>(),
            b.q_values.iter().map(|q| q.to_bits()).collect::<Vec<_>>()
        );
        a
    }

    #[test]
    fn training_is_deterministic() {
        let sim = SimConfig::default();
        let a = trained_twice_alike(&small());
        assert_eq!(a.steps, 200 * 1_000);
        let c = train(
            &QLearnConfig { seed: 2, ..small() },
            &sim,
            TargetArea::default(),
            &Silent,
        );
        assert_ne!(a.q_values, c.q_values);
    }

    #[test]
    fn an_n_step_update_sums_the_discounted_rewards_then_bootstraps() {
        let (gamma, future) = (0.5, 8.0);
        let mut q = vec![0.0; 3 * ACTION_COUNT];
        let mut pending = Pending::from([(0, 1, 1.0), (1, 2, 2.0), (2, 3, 4.0)]);
        // Not flushing: only the oldest decision, with all three rewards and then the table.
        update_n_step(&mut q, &mut pending, future, gamma, 1.0, false);
        assert_eq!(q[1], 1.0 + 0.5 * 2.0 + 0.25 * 4.0 + 0.125 * 8.0);
        assert_eq!(pending.len(), 2);
        // Flushing (an episode's end): each of the rest with the rewards it has; alpha 0.5 of
        // the way from the cell's value.
        update_n_step(&mut q, &mut pending, future, gamma, 0.5, true);
        assert!(pending.is_empty());
        assert_eq!(q[ACTION_COUNT + 2], 0.5 * (2.0 + 0.5 * 4.0 + 0.25 * 8.0));
        assert_eq!(q[2 * ACTION_COUNT + 3], 0.5 * (4.0 + 0.5 * 8.0));
    }

    #[test]
    fn n_step_and_the_command_change_price_train_other_tables_deterministically() {
        let sim = SimConfig::default();
        let one_step = train(&small(), &sim, TargetArea::default(), &Silent);
        let n_step = || QLearnConfig {
            n_step: 12,
            rewards: QRewards {
                command_change_per_mps: 5.0,
                ..QRewards::default()
            },
            ..small()
        };
        let a = trained_twice_alike(&n_step());
        assert_ne!(a.q_values, one_step.q_values);
        assert_eq!(a.steps, one_step.steps);
        let refused = QLearnConfig {
            n_step: 0,
            ..small()
        }
        .validate()
        .unwrap_err();
        assert!(refused.to_string().contains("qlearn.n_step"), "{refused}");
    }

    #[test]
    fn a_hold_before_each_episode_trains_another_table_and_bad_holds_are_refused() {
        let sim = SimConfig::default();
        let plain = train(&small(), &sim, TargetArea::default(), &Silent);
        let holding = || QLearnConfig {
            hold_secs: 3.0,
            hold_start_speed_mps: 0.2,
            ..small()
        };
        let a = trained_twice_alike(&holding());
        assert_ne!(a.q_values, plain.q_values);
        // The holds' steps come on top of the episodes' (0-3 s each, drawn).
        assert!(a.steps > plain.steps, "{} vs {}", a.steps, plain.steps);
        assert!(a.steps <= plain.steps + 200 * 300, "{}", a.steps);
        for (config, field) in [
            (
                QLearnConfig {
                    hold_secs: -1.0,
                    ..small()
                },
                "qlearn.hold_secs",
            ),
            (
                QLearnConfig {
                    hold_start_speed_mps: f64::NAN,
                    ..small()
                },
                "qlearn.hold_start_speed_mps",
            ),
        ] {
            let refused = config.validate().unwrap_err();
            assert!(refused.to_string().contains(field), "{refused}");
        }
    }

    #[test]
    fn learning_visits_and_updates_the_table() {
        let outcome = train(
            &small(),
            &SimConfig::default(),
            TargetArea::default(),
            &Silent,
        );
        let touched = outcome.q_values.iter().filter(|q| **q != 0.0).count();
        assert!(touched > 100, "only {touched} cells updated");
        assert!(!outcome.curve.is_empty());
        QTablePolicy::new(QTableSpec::default(), outcome.q_values).unwrap();
    }
}
