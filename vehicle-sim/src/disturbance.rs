//! Disturbances: wind, imperfect motors, imperfect sensors and a vehicle that is not quite
//! the nominal one, seeded and off by default.
//!
//! [`Disturbances`] is the `[disturbances]` table (and the named [`Disturbances::preset`]s);
//! [`Disturbance`] is one flight's disturbance process, which every offline flight and the
//! simulator service step the same way, so a disturbed flight replays bit for bit wherever it
//! is flown. With the default table (`calm`) nothing is built and a flight is the seed's.
//!
//! - wind: a mean velocity plus a gust per axis, a first-order Gauss-Markov process (the 1-D
//!   form of the Dryden model) of standard deviation `gust_sigma_mps` and correlation time
//!   `gust_tau_secs`; it enters through the drag as `drag * (velocity - wind)`.
//! - motors: each propeller's thrust follows its command with a first-order lag, times a gain
//!   drawn per flight, plus white noise; what is flown is clamped to [0, 1].
//! - sensors: the state the vehicle reports is the truth plus a bias (Gauss-Markov, drawn at
//!   the start from its stationary distribution) plus white noise, per variable. The truth
//!   stays in the simulator: hits are judged, as an autopilot judges them, on what it reports.
//! - vehicle: mass, linear drag and arm length (the turning constant) each scaled by a factor
//!   drawn per flight, uniform within `1 ± spread`.
//!
//! Every random number comes from a ChaCha8 stream of the table's `seed`, one stream per
//! family ([`STREAM_BASE`] + 0 wind, 1 motors, 2 sensors, 3 vehicle), so enabling one family
//! never moves another's draws, and each family draws the same numbers every step whatever
//! the flight does: the wind at step `k` is a function of the seed and `k` alone. A flight
//! that joins at step `k` (a SITL mission started after a hold) is replayed by
//! [`Disturbance::at_step`] from the true state and motor thrusts at `k`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::lanes::Real;
use crate::model::{ModelParams, State, Thrusts, step_in_wind};

/// The first ChaCha8 stream of the disturbance families: far above every stream the trainer
/// or the target sets use, so a disturbance seed equal to a training or set seed shares no
/// numbers with it.
pub const STREAM_BASE: u64 = 1 << 40;

/// Wind: a mean and a gust per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSettings {
    /// Mean wind along x (to the right, North), m/s. Default 0.
    pub mean_x_mps: f64,
    /// Mean wind along y (up), m/s. Default 0.
    pub mean_y_mps: f64,
    /// Standard deviation of the gust on each axis, m/s. Default 0 (no gusts).
    pub gust_sigma_mps: f64,
    /// Correlation time of the gusts, s (the Dryden model's length scale over airspeed).
    /// Default 1.
    pub gust_tau_secs: f64,
}

/// Motors: lag, gain error and noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorSettings {
    /// First-order time constant from command to thrust, s. Default 0 (instant).
    pub lag_tau_secs: f64,
    /// Each motor's gain is drawn per flight, uniform in `1 ± gain_spread`. Default 0.
    pub gain_spread: f64,
    /// White noise on each propeller's thrust, fraction of full thrust. Default 0.
    pub noise_sigma: f64,
}

/// Sensors: white noise and a wandering bias on each reported variable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSettings {
    /// Noise on x and y, m. Default 0.
    pub position_sigma_m: f64,
    /// Noise on each velocity component, m/s. Default 0.
    pub velocity_sigma_mps: f64,
    /// Noise on the pitch, rad. Default 0.
    pub pitch_sigma_rad: f64,
    /// Noise on the pitch rate, rad/s. Default 0.
    pub pitch_rate_sigma_radps: f64,
    /// Standard deviation of the position bias, m. Default 0 (no bias).
    pub position_bias_m: f64,
    /// Standard deviation of the velocity bias, m/s. Default 0.
    pub velocity_bias_mps: f64,
    /// Standard deviation of the pitch bias, rad. Default 0.
    pub pitch_bias_rad: f64,
    /// Standard deviation of the pitch-rate bias (a gyro's), rad/s. Default 0.
    pub pitch_rate_bias_radps: f64,
    /// Correlation time of every bias, s. Default 10.
    pub bias_tau_secs: f64,
}

/// Domain randomisation: the vehicle's parameters drawn per flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleSettings {
    /// Mass scaled by a factor uniform in `1 ± mass_spread`. Default 0.
    pub mass_spread: f64,
    /// Linear drag scaled by a factor uniform in `1 ± drag_spread`. Default 0.
    pub drag_spread: f64,
    /// Arm length (the turning constant) scaled by a factor uniform in `1 ± arm_spread`.
    /// Default 0.
    pub arm_spread: f64,
}

/// The `[disturbances]` table. The default is `calm`: the seed's world, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Disturbances {
    /// Seed of every draw. Default 0.
    pub seed: u64,
    pub wind: WindSettings,
    pub motors: MotorSettings,
    pub sensors: SensorSettings,
    pub vehicle: VehicleSettings,
}

impl Default for Disturbances {
    fn default() -> Self {
        Self::CALM
    }
}

impl Default for WindSettings {
    fn default() -> Self {
        Disturbances::CALM.wind
    }
}

impl Default for MotorSettings {
    fn default() -> Self {
        Disturbances::CALM.motors
    }
}

impl Default for SensorSettings {
    fn default() -> Self {
        Disturbances::CALM.sensors
    }
}

impl SensorSettings {
    /// True when the readings are the truth (no noise, no bias).
    pub fn are_perfect(&self) -> bool {
        *self == Disturbances::CALM.sensors
    }
}

impl Default for VehicleSettings {
    fn default() -> Self {
        Disturbances::CALM.vehicle
    }
}

/// The presets' names, calm to hard.
pub const PRESETS: [&str; 7] = [
    "calm", "breeze", "gusty", "noisy", "sluggish", "heavy", "storm",
];

impl Disturbances {
    /// No disturbance at all.
    pub const CALM: Disturbances = Disturbances {
        seed: 0,
        wind: WindSettings {
            mean_x_mps: 0.0,
            mean_y_mps: 0.0,
            gust_sigma_mps: 0.0,
            gust_tau_secs: 1.0,
        },
        motors: MotorSettings {
            lag_tau_secs: 0.0,
            gain_spread: 0.0,
            noise_sigma: 0.0,
        },
        sensors: SensorSettings {
            position_sigma_m: 0.0,
            velocity_sigma_mps: 0.0,
            pitch_sigma_rad: 0.0,
            pitch_rate_sigma_radps: 0.0,
            position_bias_m: 0.0,
            velocity_bias_mps: 0.0,
            pitch_bias_rad: 0.0,
            pitch_rate_bias_radps: 0.0,
            bias_tau_secs: 10.0,
        },
        vehicle: VehicleSettings {
            mass_spread: 0.0,
            drag_spread: 0.0,
            arm_spread: 0.0,
        },
    };

    /// A named preset ([`PRESETS`]); docs/disturbances.md says what each is and why.
    pub fn preset(name: &str) -> Option<Disturbances> {
        let calm = Self::CALM;
        // Magnitudes against the model's scale (docs/disturbances.md): hover is 0.5 of full
        // thrust per propeller, top speeds are 1-2 m/s, the hit radius is 0.1 m and the drag
        // 1/s, so a wind of w m/s pushes with w N against the 1 N of weight.
        let breeze = WindSettings {
            mean_x_mps: 0.1,
            ..calm.wind
        };
        let gusts = WindSettings {
            gust_sigma_mps: 0.15,
            gust_tau_secs: 1.0,
            ..calm.wind
        };
        let sensors = SensorSettings {
            position_sigma_m: 0.02,
            velocity_sigma_mps: 0.12,
            pitch_sigma_rad: 0.04,
            pitch_rate_sigma_radps: 0.25,
            position_bias_m: 0.01,
            velocity_bias_mps: 0.01,
            pitch_bias_rad: 0.01,
            pitch_rate_bias_radps: 0.01,
            bias_tau_secs: 10.0,
        };
        let motors = MotorSettings {
            lag_tau_secs: 0.08,
            gain_spread: 0.1,
            noise_sigma: 0.02,
        };
        let vehicle = VehicleSettings {
            mass_spread: 0.2,
            drag_spread: 0.2,
            arm_spread: 0.2,
        };
        Some(match name {
            "calm" => calm,
            "breeze" => Self {
                wind: breeze,
                ..calm
            },
            "gusty" => Self {
                wind: gusts,
                ..calm
            },
            "noisy" => Self { sensors, ..calm },
            "sluggish" => Self { motors, ..calm },
            "heavy" => Self { vehicle, ..calm },
            "storm" => Self {
                wind: WindSettings {
                    mean_x_mps: breeze.mean_x_mps,
                    ..gusts
                },
                motors,
                sensors,
                vehicle,
                ..calm
            },
            _ => return None,
        })
    }

    /// The same table with another seed.
    pub fn with_seed(self, seed: u64) -> Self {
        Self { seed, ..self }
    }

    /// True when the sensors report something other than the truth: then an autopilot needs
    /// its estimator.
    pub fn senses_noisily(&self) -> bool {
        !self.sensors.are_perfect()
    }

    /// True when nothing is disturbed (the seed does not matter then).
    pub fn is_calm(&self) -> bool {
        self.with_seed(0) == Self::CALM
    }
}

/// A family's ChaCha8 generator.
/// The share of the gap to its command that a motor of first-order lag `lag_tau_secs` closes
/// in a step of `dt_secs` (1 without lag). The motors' model, here and in a planner that
/// flies it (`policy::PlannerConfig::motor_lag_secs`).
#[inline]
pub fn lag_share(lag_tau_secs: f64, dt_secs: f64) -> f64 {
    if lag_tau_secs > 0.0 {
        1.0 - (-dt_secs / lag_tau_secs).exp()
    } else {
        1.0
    }
}

/// A lagged motor's thrust after one step toward `command` ([`lag_share`]'s `share`), in any
/// [`Real`]: one motor's, or lanes of several.
#[inline(always)]
pub fn lag_toward<R: Real>(lagged: R, command: R, share: R) -> R {
    lagged + share * (command - lagged)
}

fn family(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_BASE + index);
    rng
}

#[inline]
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// `1 + spread * u`, u uniform in [-1, 1).
fn factor(rng: &mut ChaCha8Rng, spread: f64) -> f64 {
    1.0 + spread * rng.random_range(-1.0..1.0)
}

/// A first-order Gauss-Markov process sampled every `dt`: `x' = a x + b n`, n standard
/// normal, stationary with standard deviation `sigma`.
#[derive(Debug, Clone, Copy)]
struct GaussMarkov {
    decay: f64,
    drive: f64,
}

impl GaussMarkov {
    fn new(sigma: f64, tau_secs: f64, dt_secs: f64) -> Self {
        let decay = if tau_secs > 0.0 {
            (-dt_secs / tau_secs).exp()
        } else {
            0.0
        };
        Self {
            decay,
            drive: sigma * (1.0 - decay * decay).sqrt(),
        }
    }

    #[inline]
    fn next(&self, value: f64, rng: &mut ChaCha8Rng) -> f64 {
        self.decay * value + self.drive * normal(rng)
    }
}

/// What the disturbance process holds about the vehicle that a replay from a later step
/// needs besides the seed: the true state and each motor's lagged command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    pub state: State,
    /// Each motor's lagged command, fraction of full thrust (the command itself without lag).
    pub motors: [f64; 2],
}

impl Truth {
    /// At `state` with the motors at the hover command, as a flight starts.
    pub fn at_rest(state: State) -> Self {
        Self {
            state,
            motors: [0.5, 0.5],
        }
    }
}

/// One flight's disturbance process (see the module docs).
#[derive(Debug, Clone)]
pub struct Disturbance {
    settings: Disturbances,
    /// The vehicle flown: the nominal model with this flight's draws.
    model: ModelParams,
    step_index: u64,
    wind_rng: ChaCha8Rng,
    motor_rng: ChaCha8Rng,
    sensor_rng: ChaCha8Rng,
    gust_process: GaussMarkov,
    bias_process: [GaussMarkov; 6],
    gust_mps: [f64; 2],
    gains: [f64; 2],
    /// Each motor's lagged command.
    motors: [f64; 2],
    /// Share of the gap to the command a motor closes in a step (1: no lag).
    motor_alpha: f64,
    bias: [f64; 6],
    noise: [f64; 6],
    noise_sigma: [f64; 6],
    /// Whether the sensors are disturbed at all (else the reports are the truth and the
    /// sensor stream is never drawn from).
    sensing: bool,
    truth: State,
    sensed: State,
    flown: Thrusts,
}

impl Disturbance {
    /// A flight's disturbances from step 0, the vehicle at `start` and its motors at the
    /// hover command (half thrust, as the simulator holds before the first command).
    pub fn new(settings: &Disturbances, nominal: &ModelParams, start: State) -> Self {
        Self::at_step(settings, nominal, 0, Truth::at_rest(start))
    }

    /// The same flight joined at step `step_index`, where the truth was `truth`: every
    /// stream advanced as `step_index` steps would have advanced it.
    pub fn at_step(
        settings: &Disturbances,
        nominal: &ModelParams,
        step_index: u64,
        truth: Truth,
    ) -> Self {
        let dt = nominal.dt_secs;
        let mut vehicle_rng = family(settings.seed, 3);
        let vehicle = settings.vehicle;
        let model = ModelParams {
            mass_kg: nominal.mass_kg * factor(&mut vehicle_rng, vehicle.mass_spread),
            linear_drag_per_s: nominal.linear_drag_per_s
                * factor(&mut vehicle_rng, vehicle.drag_spread),
            turning_constant_m: nominal.turning_constant_m
                * factor(&mut vehicle_rng, vehicle.arm_spread),
            ..*nominal
        };
        let mut motor_rng = family(settings.seed, 1);
        let gains = [
            factor(&mut motor_rng, settings.motors.gain_spread),
            factor(&mut motor_rng, settings.motors.gain_spread),
        ];
        let wind = settings.wind;
        let mut wind_rng = family(settings.seed, 0);
        let gust_sigma = wind.gust_sigma_mps;
        let gust_mps = [
            gust_sigma * normal(&mut wind_rng),
            gust_sigma * normal(&mut wind_rng),
        ];
        let s = settings.sensors;
        let bias_sigma = [
            s.position_bias_m,
            s.position_bias_m,
            s.velocity_bias_mps,
            s.velocity_bias_mps,
            s.pitch_bias_rad,
            s.pitch_rate_bias_radps,
        ];
        let noise_sigma = [
            s.position_sigma_m,
            s.position_sigma_m,
            s.velocity_sigma_mps,
            s.velocity_sigma_mps,
            s.pitch_sigma_rad,
            s.pitch_rate_sigma_radps,
        ];
        let mut sensor_rng = family(settings.seed, 2);
        let bias = bias_sigma.map(|sigma| sigma * normal(&mut sensor_rng));
        let lag = settings.motors.lag_tau_secs;
        let mut disturbance = Self {
            settings: *settings,
            model,
            step_index: 0,
            wind_rng,
            motor_rng,
            sensor_rng,
            gust_process: GaussMarkov::new(gust_sigma, wind.gust_tau_secs, dt),
            bias_process: bias_sigma.map(|sigma| GaussMarkov::new(sigma, s.bias_tau_secs, dt)),
            gust_mps,
            gains,
            motors: truth.motors,
            motor_alpha: lag_share(lag, dt),
            bias,
            noise: [0.0; 6],
            sensing: bias_sigma
                .iter()
                .chain(&noise_sigma)
                .any(|&sigma| sigma != 0.0),
            noise_sigma,
            truth: truth.state,
            sensed: truth.state,
            flown: Thrusts::HALF,
        };
        disturbance.draw_noise_and_read();
        for _ in 0..step_index {
            disturbance.advance_wind();
            disturbance.motor_noise();
            disturbance.sense();
        }
        // The draws are those of step `step_index`; the truth is the one given.
        disturbance.step_index = step_index;
        disturbance.truth = truth.state;
        disturbance.motors = truth.motors;
        disturbance.read();
        disturbance
    }

    /// One step under `command`: the wind moves on, the motors answer, the model steps and
    /// the sensors read the new state. Returns the true state after it.
    #[inline]
    pub fn step(&mut self, command: Thrusts) -> State {
        let wind = self.advance_wind();
        let noise = self.motor_noise();
        let (command, _) = command.clamped();
        let commands = [command.left, command.right];
        for (i, lagged) in self.motors.iter_mut().enumerate() {
            *lagged = lag_toward(*lagged, commands[i], self.motor_alpha);
        }
        let flown = |i: usize| self.gains[i] * self.motors[i] + noise[i];
        self.flown = Thrusts::new(flown(0), flown(1)).clamped().0;
        self.truth = step_in_wind(&self.model, &self.truth, self.flown, wind);
        self.step_index += 1;
        self.sense();
        self.truth
    }

    /// The wind at the coming step, m/s, and the gusts moved on to it.
    fn advance_wind(&mut self) -> [f64; 2] {
        let wind = self.wind_mps();
        if self.settings.wind.gust_sigma_mps == 0.0 {
            return wind;
        }
        for gust in &mut self.gust_mps {
            *gust = self.gust_process.next(*gust, &mut self.wind_rng);
        }
        wind
    }

    fn motor_noise(&mut self) -> [f64; 2] {
        let sigma = self.settings.motors.noise_sigma;
        if sigma == 0.0 {
            return [0.0; 2];
        }
        [
            sigma * normal(&mut self.motor_rng),
            sigma * normal(&mut self.motor_rng),
        ]
    }

    /// The bias moves on, then the truth is read with it and fresh noise.
    fn sense(&mut self) {
        if !self.sensing {
            self.sensed = self.truth;
            return;
        }
        for (bias, process) in self.bias.iter_mut().zip(&self.bias_process) {
            *bias = process.next(*bias, &mut self.sensor_rng);
        }
        self.draw_noise_and_read();
    }

    fn draw_noise_and_read(&mut self) {
        if self.sensing {
            for (noise, sigma) in self.noise.iter_mut().zip(self.noise_sigma) {
                *noise = sigma * normal(&mut self.sensor_rng);
            }
        }
        self.read();
    }

    /// The truth as the sensors read it with this step's bias and noise.
    fn read(&mut self) {
        if !self.sensing {
            self.sensed = self.truth;
            return;
        }
        let truth = self.truth.to_array();
        self.sensed = State::from_array(std::array::from_fn(|i| {
            truth[i] + self.bias[i] + self.noise[i]
        }));
    }

    /// The vehicle put at `state` (a restart); the wind, the motors and the sensors' streams go
    /// on, and the sensors read it with this step's bias and noise.
    pub fn restart_from(&mut self, state: State) {
        self.truth = state;
        self.read();
    }

    /// The state the vehicle reports.
    pub fn sensed(&self) -> State {
        self.sensed
    }

    /// The true state.
    pub fn truth(&self) -> Truth {
        Truth {
            state: self.truth,
            motors: self.motors,
        }
    }

    /// The wind the coming step flies in, m/s (x, y).
    pub fn wind_mps(&self) -> [f64; 2] {
        [
            self.settings.wind.mean_x_mps + self.gust_mps[0],
            self.settings.wind.mean_y_mps + self.gust_mps[1],
        ]
    }

    /// What the motors flew in the last step.
    pub fn flown(&self) -> Thrusts {
        self.flown
    }

    /// The vehicle this flight flies (the nominal model with its draws).
    pub fn model(&self) -> &ModelParams {
        &self.model
    }

    /// Each motor's gain.
    pub fn gains(&self) -> [f64; 2] {
        self.gains
    }

    /// Steps flown since step 0.
    pub fn step_index(&self) -> u64 {
        self.step_index
    }

    pub fn settings(&self) -> &Disturbances {
        &self.settings
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::step;

    fn preset(name: &str) -> Disturbances {
        Disturbances::preset(name).expect("a preset")
    }

    /// A flight of `steps` under a command that depends on the reported state, as a policy's
    /// does: (true, reported) states after each step.
    fn fly(disturbance: &mut Disturbance, steps: usize) -> Vec<(State, State)> {
        (0..steps)
            .map(|_| {
                let seen = disturbance.sensed();
                let command = Thrusts::new(0.5 - 0.3 * seen.pitch_rad, 0.5 + 0.3 * seen.pitch_rad);
                (disturbance.step(command), disturbance.sensed())
            })
            .collect()
    }

    #[test]
    fn calm_is_the_seed_step_bit_for_bit() {
        let model = ModelParams::default();
        let mut disturbance =
            Disturbance::new(&Disturbances::CALM.with_seed(9), &model, State::START);
        let mut state = State::START;
        for i in 0..500 {
            let command = Thrusts::new(0.5 + 0.001 * f64::from(i % 7), 0.5);
            state = step(&model, &state, command);
            assert_eq!(disturbance.step(command), state, "step {i}");
            assert_eq!(disturbance.sensed(), state);
        }
        assert!(Disturbances::CALM.with_seed(9).is_calm());
        assert!(!preset("breeze").is_calm());
    }

    #[test]
    fn a_seed_replays_and_another_seed_differs() {
        let model = ModelParams::default();
        let storm = preset("storm");
        let a = fly(&mut Disturbance::new(&storm, &model, State::START), 300);
        let b = fly(&mut Disturbance::new(&storm, &model, State::START), 300);
        assert_eq!(a, b);
        let c = fly(
            &mut Disturbance::new(&storm.with_seed(1), &model, State::START),
            300,
        );
        assert_ne!(a, c);
    }

    /// What a SITL replay relies on: joining at step k with the truth there flies on exactly
    /// as the flight from step 0 does.
    #[test]
    fn joining_at_a_step_flies_on_as_the_whole_flight() {
        let model = ModelParams::default();
        for name in PRESETS {
            let settings = preset(name).with_seed(5);
            let mut whole = Disturbance::new(&settings, &model, State::START);
            fly(&mut whole, 137);
            let mut joined = Disturbance::at_step(&settings, &model, 137, whole.truth());
            assert_eq!(joined.sensed(), whole.sensed(), "{name}");
            assert_eq!(joined.wind_mps(), whole.wind_mps(), "{name}");
            assert_eq!(fly(&mut joined, 200), fly(&mut whole, 200), "{name}");
            assert_eq!(joined.step_index(), 337);
        }
    }

    #[test]
    fn one_familys_draws_do_not_move_anothers() {
        let model = ModelParams::default();
        let gusty = preset("gusty");
        let both = Disturbances {
            sensors: preset("noisy").sensors,
            motors: preset("sluggish").motors,
            ..gusty
        };
        let mut alone = Disturbance::new(&gusty, &model, State::START);
        let mut together = Disturbance::new(&both, &model, State::START);
        for _ in 0..300 {
            assert_eq!(alone.wind_mps(), together.wind_mps());
            alone.step(Thrusts::HALF);
            together.step(Thrusts::HALF);
        }
    }

    #[test]
    fn gusts_have_the_set_spread_and_mean() {
        let model = ModelParams::default();
        let settings = Disturbances {
            wind: WindSettings {
                mean_x_mps: 0.3,
                gust_sigma_mps: 0.2,
                gust_tau_secs: 0.5,
                ..Disturbances::CALM.wind
            },
            ..Disturbances::CALM
        };
        let mut disturbance = Disturbance::new(&settings, &model, State::START);
        let samples: Vec<[f64; 2]> = (0..200_000)
            .map(|_| {
                disturbance.step(Thrusts::HALF);
                disturbance.wind_mps()
            })
            .collect();
        let n = samples.len() as f64;
        let mean_x = samples.iter().map(|w| w[0]).sum::<f64>() / n;
        let std_y = (samples.iter().map(|w| w[1] * w[1]).sum::<f64>() / n).sqrt();
        // 200,000 steps are 4,000 correlation times: the mean within ~0.02, the std within 5%.
        assert!((mean_x - 0.3).abs() < 0.02, "{mean_x}");
        assert!((std_y - 0.2).abs() < 0.01, "{std_y}");
    }

    #[test]
    fn a_lagged_motor_closes_63_percent_of_a_step_in_one_time_constant() {
        let model = ModelParams::default();
        let settings = Disturbances {
            motors: MotorSettings {
                lag_tau_secs: 0.1,
                ..Disturbances::CALM.motors
            },
            ..Disturbances::CALM
        };
        let mut disturbance = Disturbance::new(&settings, &model, State::START);
        // From the hover command 0.5 to 1.0: after 10 steps of 10 ms, 0.5 + 0.5 (1 - 1/e).
        for _ in 0..10 {
            disturbance.step(Thrusts::new(1.0, 0.5));
        }
        let expected = 0.5 + 0.5 * (1.0 - (-1.0f64).exp());
        assert!((disturbance.flown().left - expected).abs() < 1e-12);
        assert_eq!(disturbance.flown().right, 0.5);
    }

    #[test]
    fn the_vehicle_and_the_motor_gains_are_drawn_within_their_spreads() {
        let nominal = ModelParams::default();
        let settings = Disturbances {
            vehicle: preset("heavy").vehicle,
            motors: preset("sluggish").motors,
            ..Disturbances::CALM
        };
        for seed in 0..50 {
            let disturbance = Disturbance::new(&settings.with_seed(seed), &nominal, State::START);
            let model = disturbance.model();
            for (value, nominal, spread) in [
                (model.mass_kg, nominal.mass_kg, 0.2),
                (model.linear_drag_per_s, nominal.linear_drag_per_s, 0.2),
                (model.turning_constant_m, nominal.turning_constant_m, 0.2),
                (disturbance.gains()[0], 1.0, 0.1),
                (disturbance.gains()[1], 1.0, 0.1),
            ] {
                assert!(
                    (value / nominal - 1.0).abs() <= spread,
                    "seed {seed}: {value}"
                );
            }
            assert_eq!(model.dt_secs, nominal.dt_secs);
        }
    }

    /// The presets' magnitudes, as docs/disturbances.md gives them.
    #[test]
    fn the_presets_are_what_the_docs_say() {
        assert_eq!(preset("calm"), Disturbances::CALM);
        assert_eq!(preset("breeze").wind.mean_x_mps, 0.1);
        let gusty = preset("gusty").wind;
        assert_eq!((gusty.gust_sigma_mps, gusty.gust_tau_secs), (0.15, 1.0));
        let noisy = preset("noisy").sensors;
        assert_eq!(
            [
                noisy.position_sigma_m,
                noisy.velocity_sigma_mps,
                noisy.pitch_sigma_rad,
                noisy.pitch_rate_sigma_radps,
            ],
            [0.02, 0.12, 0.04, 0.25]
        );
        assert_eq!(
            [
                noisy.position_bias_m,
                noisy.velocity_bias_mps,
                noisy.pitch_bias_rad,
                noisy.pitch_rate_bias_radps,
                noisy.bias_tau_secs,
            ],
            [0.01, 0.01, 0.01, 0.01, 10.0]
        );
        let sluggish = preset("sluggish").motors;
        assert_eq!(
            [
                sluggish.lag_tau_secs,
                sluggish.gain_spread,
                sluggish.noise_sigma
            ],
            [0.08, 0.1, 0.02]
        );
        let heavy = preset("heavy").vehicle;
        assert_eq!(
            [heavy.mass_spread, heavy.drag_spread, heavy.arm_spread],
            [0.2; 3]
        );
        let storm = preset("storm");
        assert_eq!(
            storm,
            Disturbances {
                wind: WindSettings {
                    mean_x_mps: 0.1,
                    ..gusty
                },
                motors: sluggish,
                sensors: noisy,
                vehicle: heavy,
                seed: 0,
            }
        );
        for name in PRESETS {
            preset(name)
                .validate()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert_eq!(Disturbances::preset("hurricane"), None);
    }
}
