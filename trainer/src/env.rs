//! The reinforcement-learning environment the Python package wraps (`learning_to_fly`'s
//! `WaypointEnv` and `WaypointVectorEnv`): the seed's drone chasing targets, one
//! `vehicle_sim::step` per action, with the flight loop's order (act on the current state and
//! target, step, hit test, bounds).
//!
//! Pure and allocation-free per step; the Python side only hands buffers in.

use policy::Feature;
use policy::features::UnknownFeature;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vehicle_sim::estimator::Estimator;
use vehicle_sim::targets::{TargetArea, generate, generate_with};
use vehicle_sim::{Disturbance, SimConfig, State, Target, Thrusts, step};

use crate::benchmark::EVALUATION_SET_SIZE;
use crate::error::ConfigError;
use crate::eval::step_count;
use crate::streams;

/// Rewards of one step. Defaults are the neuroevolution fitness's (`[neuro.rewards]`), plus
/// the terms a gradient learner wants: progress and a divergence penalty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvRewards {
    /// Per target hit. Default 10.
    pub hit: f64,
    /// Per metre of distance to the target, per second (charged `dt` each step). Default 1.
    pub distance_per_m_s: f64,
    /// Per metre of distance to the target closed during the step (negative when moving
    /// away). Default 0.
    pub progress_per_m: f64,
    /// Per second off screen. Default 0.
    pub out_of_bounds_per_s: f64,
    /// Once, when the flight diverges (it then terminates). Default 100: more than the
    /// distance penalty an episode can collect, so ending it early never pays.
    pub divergence: f64,
}

impl Default for EnvRewards {
    fn default() -> Self {
        Self {
            hit: 10.0,
            distance_per_m_s: 1.0,
            progress_per_m: 0.0,
            out_of_bounds_per_s: 0.0,
            divergence: 100.0,
        }
    }
}

/// What an episode is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Episode {
    /// Fresh training targets per episode from the training stream of the seed
    /// (`streams::TRAINING`, never the evaluation sets'), `episode_steps` long.
    Training,
    /// The benchmark flight: evaluation set `benchmark_seed` (200 targets), 120 s.
    Benchmark,
}

/// Everything an environment is made from. Defaults: the trainer's (60 s episodes of 100
/// training targets, the report's eight network inputs, the seed's model and world).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Observation feature names, in order (`policy::Feature`). Default: the report network's
    /// eight inputs.
    pub observation: Vec<String>,
    pub episode: Episode,
    /// Steps per training episode. Default 6,000 (60 s, the trainer's).
    pub episode_steps: u64,
    /// Targets drawn per training episode. Default 100 (more than 60 s can hit).
    pub targets_per_episode: usize,
    /// The evaluation set of a benchmark episode. Default 101.
    pub benchmark_seed: u64,
    /// Farther than this from the origin, m, or not finite: diverged (terminates). Default 10.
    pub divergence_radius_m: f64,
    pub rewards: EnvRewards,
    /// Where training targets are drawn. Default the seed's.
    pub targets: TargetArea,
    /// Upcoming targets the observation may read (`next_dx_m`, ...), as `trainer eval`'s
    /// setting: default 8, what the autopilot feeds; 0: the current target only.
    pub look_ahead: usize,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            observation: policy::neural::INPUT_NAMES.map(String::from).to_vec(),
            episode: Episode::Training,
            episode_steps: 6_000,
            targets_per_episode: 100,
            benchmark_seed: crate::benchmark::EVALUATION_SEEDS[0],
            divergence_radius_m: 10.0,
            rewards: EnvRewards::default(),
            targets: TargetArea::default(),
            look_ahead: policy::MAX_LOOK_AHEAD,
        }
    }
}

/// Why an environment could not be made.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Observation(#[from] UnknownFeature),
    #[error(transparent)]
    Config(#[from] ConfigError),
}

impl EnvConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.observation.is_empty() {
            return Err(ConfigError::Invalid("field `observation` is empty".into()).into());
        }
        ConfigError::at_least_one("episode_steps", self.episode_steps)?;
        ConfigError::at_least_one("targets_per_episode", self.targets_per_episode as u64)?;
        ConfigError::positive("divergence_radius_m", self.divergence_radius_m)?;
        if self.look_ahead > policy::MAX_LOOK_AHEAD {
            return Err(ConfigError::Invalid(format!(
                "field `look_ahead` = {}: at most {}",
                self.look_ahead,
                policy::MAX_LOOK_AHEAD
            ))
            .into());
        }
        let r = &self.rewards;
        for (field, value) in [
            ("rewards.hit", r.hit),
            ("rewards.distance_per_m_s", r.distance_per_m_s),
            ("rewards.progress_per_m", r.progress_per_m),
            ("rewards.out_of_bounds_per_s", r.out_of_bounds_per_s),
            ("rewards.divergence", r.divergence),
        ] {
            if !value.is_finite() {
                return Err(ConfigError::Invalid(format!(
                    "field `{field}` = {value}: must be finite"
                ))
                .into());
            }
        }
        Feature::parse_list(&self.observation)?;
        Ok(())
    }

    /// The observation's features, by name.
    pub fn features(&self) -> Result<Vec<Feature>, UnknownFeature> {
        Feature::parse_list(&self.observation)
    }
}

/// An action outside the action space.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("action {index}: thrusts ({left}, {right}) must be numbers in [0, 1]")]
pub struct ActionError {
    /// Which environment's action (0 for a single one).
    pub index: usize,
    pub left: f32,
    pub right: f32,
}

/// What one step gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    pub reward: f64,
    /// Diverged.
    pub terminated: bool,
    /// The episode's length reached.
    pub truncated: bool,
    pub hit: bool,
}

/// One environment.
#[derive(Debug, Clone)]
pub struct WaypointEnv {
    config: EnvConfig,
    features: Vec<Feature>,
    sim: SimConfig,
    rng: ChaCha8Rng,
    targets: Vec<Target>,
    next_target: usize,
    state: State,
    last_thrusts: [f32; 2],
    steps: u64,
    episode_steps: u64,
    divergence_radius_sq: f64,
    /// This episode's disturbances; `None` when `sim.disturbances` is calm.
    disturbance: Option<Disturbance>,
    /// The seed episodes' disturbance seeds derive from ([`episode_disturbance_seed`]): the
    /// table's, or the last `reset`'s.
    disturbance_seed: u64,
    /// Episodes started since that seed.
    episodes: u64,
    /// With noisy sensors, the autopilot's filter: the observation is its estimate.
    estimator: Option<Estimator>,
}

/// The disturbance seed of episode `episode` after a reset with `seed`: `seed` itself for the
/// first, so episode 0 of `reset(seed=N)` flies what `trainer eval --disturbance-seed N`
/// flies; then a step of the golden ratio's 64-bit constant per episode.
pub fn episode_disturbance_seed(seed: u64, episode: u64) -> u64 {
    seed ^ episode.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

impl WaypointEnv {
    pub fn new(config: EnvConfig, sim: SimConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let features = config.features()?;
        sim.validate().map_err(ConfigError::from)?;
        let episode_steps = match config.episode {
            Episode::Training => config.episode_steps,
            Episode::Benchmark => step_count(120.0, sim.model.dt_secs),
        };
        let mut env = Self {
            divergence_radius_sq: config.divergence_radius_m * config.divergence_radius_m,
            features,
            sim,
            rng: streams::rng(0, streams::TRAINING),
            targets: Vec::new(),
            next_target: 0,
            state: State::START,
            last_thrusts: policy::MlpPolicy::INITIAL_OUTPUTS,
            steps: 0,
            episode_steps,
            disturbance: None,
            estimator: None,
            disturbance_seed: sim.disturbances.seed,
            episodes: 0,
            config,
        };
        env.start_episode();
        Ok(env)
    }

    /// Observation length.
    pub fn observation_len(&self) -> usize {
        self.features.len()
    }

    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    pub fn sim(&self) -> &SimConfig {
        &self.sim
    }

    /// The true state.
    pub fn state(&self) -> State {
        self.state
    }

    /// What the observation is made of, as `trainer::Flight::sensed`: the truth when calm,
    /// the reading under disturbances, the estimate when the sensors are noisy.
    #[inline]
    pub fn sensed(&self) -> State {
        vehicle_sim::estimator::believed(
            self.state,
            self.disturbance.as_ref(),
            self.estimator.as_ref(),
        )
    }

    /// This episode's disturbance process, when the world is not calm.
    pub fn disturbance(&self) -> Option<&Disturbance> {
        self.disturbance.as_ref()
    }

    /// The target being chased (the origin once the set is used up, as in the seed).
    pub fn target(&self) -> Target {
        self.targets
            .get(self.next_target)
            .copied()
            .unwrap_or(Target::ORIGIN)
    }

    /// The targets after the current one, for drawing.
    pub fn upcoming_targets(&self) -> &[Target] {
        self.targets.get(self.next_target + 1..).unwrap_or(&[])
    }

    pub fn hits(&self) -> usize {
        self.next_target
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn last_thrusts(&self) -> [f32; 2] {
        self.last_thrusts
    }

    /// Starts a new episode; with a seed, the training targets' generator starts over from it.
    pub fn reset(&mut self, seed: Option<u64>, observation: &mut [f32]) {
        if let Some(seed) = seed {
            self.rng = streams::rng(seed, streams::TRAINING);
            self.disturbance_seed = seed;
            self.episodes = 0;
        }
        self.start_episode();
        self.observe(observation);
    }

    fn start_episode(&mut self) {
        self.targets = match self.config.episode {
            Episode::Training => generate_with(
                &mut self.rng,
                self.config.targets_per_episode,
                self.config.targets,
            ),
            Episode::Benchmark => generate(
                self.config.benchmark_seed,
                EVALUATION_SET_SIZE,
                self.config.targets,
            ),
        };
        self.next_target = 0;
        self.state = State::START;
        self.last_thrusts = policy::MlpPolicy::INITIAL_OUTPUTS;
        self.steps = 0;
        let disturbances = self.sim.disturbances;
        self.disturbance = (!disturbances.is_calm()).then(|| {
            let seed = episode_disturbance_seed(self.disturbance_seed, self.episodes);
            Disturbance::new(&disturbances.with_seed(seed), &self.sim.model, State::START)
        });
        // As `Flight`: for noisy sensors, or for the wind alone when a feature reads it.
        let estimates = disturbances.senses_noisily() || Feature::reads_wind(&self.features);
        self.estimator = self
            .disturbance
            .as_ref()
            .filter(|_| estimates)
            .map(|d| Estimator::new(&self.sim.model, &disturbances.sensors, d.sensed()));
        self.episodes += 1;
    }

    /// Writes the observation now into `out` (`observation_len` values).
    #[inline]
    pub fn observe(&self, out: &mut [f32]) {
        let observation = policy::Observation {
            state: self.sensed(),
            target: self.target(),
            upcoming: policy::observation::upcoming_after(
                &self.targets,
                self.next_target,
                self.config.look_ahead,
                Target::ORIGIN,
            ),
            wind_mps: vehicle_sim::estimator::believed_wind(self.estimator.as_ref()),
            position_sigma_m: vehicle_sim::estimator::position_sigma_m(self.estimator.as_ref()),
        };
        Feature::fill(&self.features, &observation, self.last_thrusts, out);
    }

    /// Checks an action without stepping.
    #[inline]
    pub fn check_action(index: usize, action: [f32; 2]) -> Result<(), ActionError> {
        if action.iter().all(|u| (0.0..=1.0).contains(u)) {
            Ok(())
        } else {
            Err(ActionError {
                index,
                left: action[0],
                right: action[1],
            })
        }
    }

    /// One step with thrusts `action`; the observation after it goes to `observation`.
    #[inline]
    pub fn step(
        &mut self,
        action: [f32; 2],
        observation: &mut [f32],
    ) -> Result<StepOutcome, ActionError> {
        Self::check_action(0, action)?;
        let outcome = self.step_checked(action);
        self.observe(observation);
        Ok(outcome)
    }

    #[inline]
    fn step_checked(&mut self, action: [f32; 2]) -> StepOutcome {
        let rewards = &self.config.rewards;
        let dt_secs = self.sim.model.dt_secs;
        let target = self.target();
        let distance = |s: &State| {
            let (dx, dy) = (target.x_m - s.x_m, target.y_m - s.y_m);
            (dx * dx + dy * dy).sqrt()
        };
        let before_m = distance(&self.state);
        let thrusts = Thrusts::new(f64::from(action[0]), f64::from(action[1]));
        self.state = match &mut self.disturbance {
            None => step(&self.sim.model, &self.state, thrusts),
            Some(disturbance) => {
                let truth = disturbance.step(thrusts);
                if let Some(estimator) = &mut self.estimator {
                    estimator.step(thrusts, disturbance.sensed());
                }
                truth
            }
        };
        self.last_thrusts = action;
        self.steps += 1;
        // The shaping terms are on the truth; a hit is judged on what the autopilot believes,
        // as `trainer eval` and the autopilot judge it.
        let after_m = distance(&self.state);
        let seen = self.sensed();
        let hit = self
            .targets
            .get(self.next_target)
            .is_some_and(|&t| self.sim.world.is_hit(&seen, t));
        if hit {
            self.next_target += 1;
        }
        let mut reward = -rewards.distance_per_m_s * after_m * dt_secs
            + rewards.progress_per_m * (before_m - after_m);
        if hit {
            reward += rewards.hit;
        }
        if !self.sim.world.in_bounds(&self.state) {
            reward -= rewards.out_of_bounds_per_s * dt_secs;
        }
        let s = &self.state;
        let terminated =
            !s.is_finite() || s.x_m * s.x_m + s.y_m * s.y_m > self.divergence_radius_sq;
        if terminated {
            reward -= rewards.divergence;
        }
        StepOutcome {
            reward,
            terminated,
            truncated: !terminated && self.steps >= self.episode_steps,
            hit,
        }
    }
}

/// When a vector environment starts a finished sub-environment over (Gymnasium 1.x's
/// `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// The step after the one that ended it resets it and ignores its action (Gymnasium's
    /// default).
    NextStep,
    /// The ending step resets it at once; the last observation goes to `final_observation`.
    SameStep,
}

/// Where a vector step writes: one row per environment.
#[derive(Debug)]
pub struct VecBuffers<'a> {
    /// `n * observation_len`.
    pub observations: &'a mut [f32],
    pub rewards: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// `n * observation_len`; written for the environments that ended, in `SameStep` mode.
    pub final_observations: &'a mut [f32],
}

/// `n` environments stepped together.
#[derive(Debug, Clone)]
pub struct VecEnv {
    envs: Vec<WaypointEnv>,
    autoreset: Autoreset,
    ended: Vec<bool>,
}

impl VecEnv {
    pub fn new(
        n: usize,
        config: EnvConfig,
        sim: SimConfig,
        autoreset: Autoreset,
    ) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(ConfigError::Invalid("num_envs must be >= 1".into()).into());
        }
        let env = WaypointEnv::new(config, sim)?;
        Ok(Self {
            envs: vec![env; n],
            autoreset,
            ended: vec![false; n],
        })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn observation_len(&self) -> usize {
        self.envs[0].observation_len()
    }

    pub fn envs(&self) -> &[WaypointEnv] {
        &self.envs
    }

    /// Resets every environment; with a seed, environment `i` gets `seed + i` (as Gymnasium's
    /// vector environments seed theirs).
    pub fn reset(&mut self, seed: Option<u64>, observations: &mut [f32]) {
        let len = self.observation_len();
        for (i, (env, out)) in self
            .envs
            .iter_mut()
            .zip(observations.chunks_exact_mut(len))
            .enumerate()
        {
            env.reset(seed.map(|s| s.wrapping_add(i as u64)), out);
        }
        self.ended.iter_mut().for_each(|e| *e = false);
    }

    /// One step of every environment; `actions` is `n * 2` thrusts. Every action is checked
    /// before any environment moves.
    pub fn step(&mut self, actions: &[f32], out: VecBuffers<'_>) -> Result<(), ActionError> {
        for (index, action) in actions.chunks_exact(2).enumerate() {
            if !self.ended[index] {
                WaypointEnv::check_action(index, [action[0], action[1]])?;
            }
        }
        let len = self.observation_len();
        let rows = self
            .envs
            .iter_mut()
            .zip(&mut self.ended)
            .zip(actions.chunks_exact(2))
            .zip(out.observations.chunks_exact_mut(len))
            .zip(out.final_observations.chunks_exact_mut(len))
            .zip(out.rewards.iter_mut())
            .zip(out.terminated.iter_mut().zip(out.truncated.iter_mut()));
        for ((((((env, ended), action), obs), final_obs), reward), (terminated, truncated)) in rows
        {
            if *ended {
                // NextStep mode: this call only starts the environment over.
                env.reset(None, obs);
                (*reward, *terminated, *truncated, *ended) = (0.0, false, false, false);
                continue;
            }
            let outcome = env.step_checked([action[0], action[1]]);
            (*reward, *terminated, *truncated) =
                (outcome.reward, outcome.terminated, outcome.truncated);
            let done = outcome.terminated || outcome.truncated;
            match (done, self.autoreset) {
                (true, Autoreset::SameStep) => {
                    env.observe(final_obs);
                    env.reset(None, obs);
                }
                (true, Autoreset::NextStep) => {
                    env.observe(obs);
                    *ended = true;
                }
                (false, _) => env.observe(obs),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::Flight;

    /// The environment flies exactly the trainer's flight loop: same states, same hits.
    #[test]
    fn an_episode_is_the_flight_loop_bit_for_bit() {
        assert_episode_is_the_flight_loop(&SimConfig::default(), 5);
    }

    /// Disturbed, too: episode 0 after `reset(seed=3)` is `trainer eval --disturbance-seed 3`.
    #[test]
    fn a_disturbed_episode_is_the_disturbed_flight_loop_bit_for_bit() {
        let storm = vehicle_sim::Disturbances::preset("storm").unwrap();
        let sim = SimConfig {
            disturbances: storm.with_seed(3),
            ..SimConfig::default()
        };
        assert_episode_is_the_flight_loop(&sim, 1);
        // The next episode has its own draws, and a reset with the seed brings the first back.
        let mut env = WaypointEnv::new(EnvConfig::default(), sim).unwrap();
        let mut obs = vec![0.0; env.observation_len()];
        env.reset(Some(3), &mut obs);
        let first = *env.disturbance().unwrap().model();
        env.reset(None, &mut obs);
        assert_ne!(*env.disturbance().unwrap().model(), first);
        assert_eq!(
            env.disturbance().unwrap().settings().seed,
            episode_disturbance_seed(3, 1)
        );
        env.reset(Some(3), &mut obs);
        assert_eq!(*env.disturbance().unwrap().model(), first);
    }

    /// A benchmark episode after `reset(seed=3)` against `Flight` on `sim` (its disturbances
    /// at seed 3): every observation, state bit and hit; at least `min_hits` hits.
    fn assert_episode_is_the_flight_loop(sim: &SimConfig, min_hits: usize) {
        let config = EnvConfig {
            episode: Episode::Benchmark,
            ..EnvConfig::default()
        };
        let sim = SimConfig {
            disturbances: sim.disturbances.with_seed(3),
            ..*sim
        };
        let mut env = WaypointEnv::new(config, sim).unwrap();
        let mut obs = vec![0.0; env.observation_len()];
        env.reset(Some(3), &mut obs);
        let targets = generate(101, EVALUATION_SET_SIZE, TargetArea::default());
        let mut flight = Flight::new(&sim, &targets, 0);
        let mut heuristic = policy::Heuristic::default();
        let mut last = [0.5, 0.5];
        for k in 0..12_000 {
            let seen = flight.observation();
            let t = policy::Policy::act(&mut heuristic, &seen).clamped().0;
            let a = [t.left as f32, t.right as f32];
            let mut expected = vec![0.0; obs.len()];
            Feature::fill(env.features(), &seen, last, &mut expected);
            assert_eq!(obs, expected, "observation before step {k}");
            flight.step(|_| Thrusts::new(f64::from(a[0]), f64::from(a[1])));
            let outcome = env.step(a, &mut obs).unwrap();
            assert_eq!(
                env.state().to_array().map(f64::to_bits),
                flight.state().to_array().map(f64::to_bits)
            );
            assert_eq!(env.hits(), flight.hits());
            assert_eq!(outcome.truncated, k == 11_999);
            assert!(
                !outcome.terminated || !sim.disturbances.is_calm(),
                "a calm flight of the heuristic never diverges"
            );
            if outcome.terminated {
                break;
            }
            last = a;
        }
        assert!(
            env.hits() >= min_hits,
            "the heuristic hits targets: {}",
            env.hits()
        );
    }

    /// Every step's reward, term by term, against the definition written out again: hit,
    /// distance over time, progress, off screen, divergence; until the flight diverges.
    #[test]
    fn rewards_count_each_term() {
        let config = EnvConfig {
            rewards: EnvRewards {
                hit: 5.0,
                distance_per_m_s: 2.0,
                progress_per_m: 3.0,
                out_of_bounds_per_s: 7.0,
                divergence: 11.0,
            },
            divergence_radius_m: 0.8,
            ..EnvConfig::default()
        };
        let mut env = WaypointEnv::new(config, SimConfig::default()).unwrap();
        let mut obs = vec![0.0; 8];
        env.reset(Some(1), &mut obs);
        let mut seen = (false, false, false);
        let mut heuristic = policy::Heuristic::default();
        for k in 0..2_000 {
            // The heuristic through a few targets, then up and off the top of the screen.
            let action = if k < 600 {
                let seen_now = policy::Observation::new(env.state(), env.target());
                let t = policy::Policy::act(&mut heuristic, &seen_now).clamped().0;
                [t.left as f32, t.right as f32]
            } else {
                [0.9, 0.88]
            };
            let (target, before) = (env.target(), env.state());
            let outcome = env.step(action, &mut obs).unwrap();
            let after = env.state();
            let d = |s: State| ((target.x_m - s.x_m).powi(2) + (target.y_m - s.y_m).powi(2)).sqrt();
            let off = !(-0.75..=0.75).contains(&after.x_m) || !(-0.5..=0.5).contains(&after.y_m);
            let diverged = after.x_m.powi(2) + after.y_m.powi(2) > 0.8 * 0.8;
            let expected = -2.0 * d(after) * 0.01
                + 3.0 * (d(before) - d(after))
                + if outcome.hit { 5.0 } else { 0.0 }
                - if off { 7.0 * 0.01 } else { 0.0 }
                - if diverged { 11.0 } else { 0.0 };
            assert!(
                (outcome.reward - expected).abs() < 1e-12,
                "step {k}: {outcome:?} vs {expected}"
            );
            assert_eq!(outcome.hit, d(after) < 0.1, "step {k}");
            assert_eq!(outcome.terminated, diverged, "step {k}");
            seen = (seen.0 || outcome.hit, seen.1 || off, seen.2 || diverged);
            if outcome.terminated {
                assert!(!outcome.truncated);
                break;
            }
        }
        assert_eq!(seen, (true, true, true), "every term was exercised");
    }

    #[test]
    fn accessors_read_the_flight() {
        let config = EnvConfig {
            episode: Episode::Benchmark,
            ..EnvConfig::default()
        };
        let mut env = WaypointEnv::new(config.clone(), SimConfig::default()).unwrap();
        assert_eq!(env.config(), &config);
        assert_eq!(env.sim(), &SimConfig::default());
        let set = generate(101, EVALUATION_SET_SIZE, TargetArea::default());
        assert_eq!(env.upcoming_targets(), &set[1..]);
        let mut obs = vec![0.0; 8];
        env.step([0.25, 0.75], &mut obs).unwrap();
        assert_eq!((env.steps(), env.last_thrusts()), (1, [0.25, 0.75]));
        let v = VecEnv::new(
            3,
            EnvConfig::default(),
            SimConfig::default(),
            Autoreset::NextStep,
        )
        .unwrap();
        assert_eq!((v.len(), v.is_empty(), v.envs().len()), (3, false, 3));
        let too_far = EnvConfig {
            look_ahead: 9,
            ..EnvConfig::default()
        };
        let error = WaypointEnv::new(too_far, SimConfig::default()).unwrap_err();
        assert!(error.to_string().contains("look_ahead"), "{error}");
    }

    #[test]
    fn training_episodes_are_seeded_and_truncated() {
        let config = EnvConfig {
            episode_steps: 10,
            ..EnvConfig::default()
        };
        let mut a = WaypointEnv::new(config.clone(), SimConfig::default()).unwrap();
        let mut b = WaypointEnv::new(config, SimConfig::default()).unwrap();
        let (mut oa, mut ob) = (vec![0.0; 8], vec![0.0; 8]);
        a.reset(Some(9), &mut oa);
        b.reset(Some(9), &mut ob);
        assert_eq!(oa, ob);
        // Training targets are not the evaluation set of the same number.
        assert_ne!(a.target(), generate(9, 1, TargetArea::default())[0]);
        for k in 1..=10 {
            let outcome = a.step([0.5, 0.5], &mut oa).unwrap();
            assert_eq!(outcome.truncated, k == 10);
        }
        a.reset(None, &mut oa);
        b.reset(Some(10), &mut ob);
        assert_ne!(
            a.target(),
            b.target(),
            "an unseeded reset draws new targets"
        );
    }

    #[test]
    fn bad_actions_and_configs_are_named() {
        let mut env = WaypointEnv::new(EnvConfig::default(), SimConfig::default()).unwrap();
        let mut obs = vec![0.0; 8];
        for bad in [[f32::NAN, 0.5], [0.5, 1.01], [-0.1, 0.0]] {
            let error = env.step(bad, &mut obs).unwrap_err();
            assert!(error.to_string().contains("[0, 1]"), "{error}");
        }
        assert_eq!(env.steps(), 0, "a refused action does not step");
        let unknown = EnvConfig {
            observation: vec!["dx_m".into(), "wind".into()],
            ..EnvConfig::default()
        };
        let error = WaypointEnv::new(unknown, SimConfig::default()).unwrap_err();
        assert!(error.to_string().contains("\"wind\""), "{error}");
        let zero = EnvConfig {
            episode_steps: 0,
            ..EnvConfig::default()
        };
        let error = WaypointEnv::new(zero, SimConfig::default()).unwrap_err();
        assert!(error.to_string().contains("episode_steps"), "{error}");
    }

    /// Observations seen, and (reward, terminated, truncated) of environment 0 per step.
    type Run = (Vec<Vec<f32>>, Vec<(f64, bool, bool)>);

    fn vector_run(autoreset: Autoreset) -> Run {
        let config = EnvConfig {
            episode_steps: 3,
            ..EnvConfig::default()
        };
        let mut v = VecEnv::new(2, config, SimConfig::default(), autoreset).unwrap();
        let mut obs = vec![0.0; 16];
        v.reset(Some(4), &mut obs);
        let mut seen = vec![obs.clone()];
        let mut flags = Vec::new();
        let (mut rewards, mut term, mut trunc, mut fin) =
            (vec![0.0; 2], vec![false; 2], vec![false; 2], vec![0.0; 16]);
        for _ in 0..4 {
            v.step(
                &[0.5, 0.5, 0.6, 0.6],
                VecBuffers {
                    observations: &mut obs,
                    rewards: &mut rewards,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    final_observations: &mut fin,
                },
            )
            .unwrap();
            seen.push(obs.clone());
            flags.push((rewards[0], term[0], trunc[0]));
            if trunc[0] && autoreset == Autoreset::SameStep {
                seen.push(fin.clone());
            }
        }
        (seen, flags)
    }

    #[test]
    fn vector_autoreset_follows_gymnasium() {
        // NextStep: step 3 truncates, step 4 only resets (reward 0, the start state, new
        // targets from the environment's generator).
        let (next, flags) = vector_run(Autoreset::NextStep);
        assert!(flags[2].2 && !flags[3].2 && flags[3].0 == 0.0, "{flags:?}");
        assert_eq!(
            next[4][2..8],
            next[0][2..8],
            "at rest, hover thrust remembered"
        );
        assert_ne!(next[4][..2], next[0][..2], "new targets");
        // SameStep: step 3 already returns the reset observation, the last one aside; step 4
        // flies the new episode.
        let (same, flags) = vector_run(Autoreset::SameStep);
        assert!(flags[2].2 && !flags[3].2 && flags[3].0 != 0.0, "{flags:?}");
        assert_eq!(
            same[4], next[3],
            "the final observation is NextStep's last one"
        );
        assert_eq!(same[3], next[4], "the same reset in both modes");
        // Environment 1 is seeded seed + 1.
        let mut single = WaypointEnv::new(EnvConfig::default(), SimConfig::default()).unwrap();
        let mut obs = vec![0.0; 8];
        single.reset(Some(5), &mut obs);
        assert_eq!(obs, next[0][8..]);
    }
}
