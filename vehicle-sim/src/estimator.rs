//! The state estimator an autopilot puts between its sensors and its controller: an extended
//! Kalman filter on the known (nominal) flight model and the commanded thrusts, with the wind
//! as two more states. Pure and sans-IO: the autopilot, `trainer eval` and the environments
//! run this one filter, so SITL and offline flights agree bit for bit.
//!
//! State: x, y, velocity x, velocity y, pitch, pitch rate, wind x, wind y. Each step predicts
//! with the model in the estimated wind under the command sent ([`crate::step_in_wind`]; its
//! Jacobian by forward differences), then updates with the six reported variables. The
//! measurement noise is the sensors' (noise and bias variances added, from the
//! `[disturbances.sensors]` table the autopilot is configured with, as EKF2 is with its
//! `EKF2_*_NOISE` parameters); the process noise covers what the model does not know (gusts,
//! motor lag and noise, the vehicle's spread), with the values of [`ProcessNoise::DEFAULT`].

use nalgebra::{SMatrix, SVector};

use crate::disturbance::SensorSettings;
use crate::model::{ModelParams, State, Thrusts, step_in_wind};

/// Estimated state: the six of [`State`], then the wind (x, y), m/s.
pub type Vector8 = SVector<f64, 8>;
pub type Matrix8 = SMatrix<f64, 8, 8>;
type Matrix6 = SMatrix<f64, 6, 6>;
type Matrix8x6 = SMatrix<f64, 8, 6>;

/// Standard deviations of what one step adds to each estimated variable, in its unit per
/// step (10 ms at the seed's dt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    pub position_m: f64,
    pub velocity_mps: f64,
    pub pitch_rad: f64,
    pub pitch_rate_radps: f64,
    pub wind_mps: f64,
}

impl ProcessNoise {
    /// Tuned on the `storm` preset's gusts, motors and vehicle spread (docs/disturbances.md):
    /// a gust of 0.15 m/s through a drag of 1/s and 2% thrust noise move the velocity by about
    /// 3 mm/s per step; the wind walks by 5 mm/s per step.
    pub const DEFAULT: ProcessNoise = ProcessNoise {
        position_m: 1e-4,
        velocity_mps: 3e-3,
        pitch_rad: 1e-4,
        pitch_rate_radps: 0.02,
        wind_mps: 5e-3,
    };
}

/// The filter for the wind alone (perfect sensors): what one step adds to each wind, and
/// what the model misses in a step's velocity besides the wind. The readings are exact, so
/// the wind shows in a step's velocity as `dt * drag * (wind - estimate)`; the rest of the
/// velocity's surprise is the motors' noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindNoise {
    /// A step's walk of the wind, m/s.
    pub walk_mps: f64,
    /// The velocity a step changes by that is not the wind, m/s.
    pub velocity_mps: f64,
}

impl WindNoise {
    /// `gusty`'s gusts (0.15 m/s over 1 s) walk 0.021 m/s a step (`sigma * sqrt(2 dt /
    /// tau)`); 2% thrust noise moves the velocity by 2e-4 m/s a step.
    pub const DEFAULT: WindNoise = WindNoise {
        walk_mps: 0.02,
        velocity_mps: 2e-4,
    };
}

/// The filter's mean and covariance: what a replay from a later step starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub mean: Vector8,
    pub covariance: Matrix8,
}

impl Estimate {
    /// The 44 numbers that make it up: the mean, then the covariance's upper triangle row by
    /// row (what the autopilot logs at a mission's start).
    pub fn to_values(&self) -> Vec<f64> {
        let mut values: Vec<f64> = self.mean.iter().copied().collect();
        for row in 0..8 {
            for column in row..8 {
                values.push(self.covariance[(row, column)]);
            }
        }
        values
    }

    /// [`Estimate::to_values`] read back; `None` unless there are 44.
    pub fn from_values(values: &[f64]) -> Option<Self> {
        if values.len() != 44 {
            return None;
        }
        let mean = Vector8::from_column_slice(&values[..8]);
        let mut covariance = Matrix8::zeros();
        let mut next = values[8..].iter();
        for row in 0..8 {
            for column in row..8 {
                let value = *next.next()?;
                covariance[(row, column)] = value;
                covariance[(column, row)] = value;
            }
        }
        Some(Self { mean, covariance })
    }
}

/// What a controller is given: the truth in a calm world, the reading under disturbances,
/// the estimate when an estimator filters the readings (noisy sensors; one that runs only for
/// the wind leaves the state the reading). The one rule `trainer::Flight`, the environment
/// and the autopilot share.
#[inline]
pub fn believed(
    truth: State,
    disturbance: Option<&crate::Disturbance>,
    estimator: Option<&Estimator>,
) -> State {
    match (disturbance, estimator) {
        (None, _) => truth,
        (Some(_), Some(estimator)) if estimator.filters_state() => estimator.state(),
        (Some(disturbance), _) => disturbance.sensed(),
    }
}

/// The wind a controller is given: the estimator's, or still air where none runs. A negative
/// zero becomes a positive one, so an estimate that never moved flies as still air does, bit
/// for bit (`v - -0.0` is not always `v - 0.0`).
#[inline]
pub fn believed_wind(estimator: Option<&Estimator>) -> [f64; 2] {
    estimator.map_or([0.0; 2], |estimator| estimator.wind_mps().map(|w| w + 0.0))
}

/// How far the position a controller is given may be off, m, as the estimator believes it:
/// its standard deviation of x and y (the root of their mean variance, what PX4 reports as
/// `eph`) when it filters noisy readings; 0 where the reading is the state (perfect sensors, or
/// no estimator). It takes the readings' slow bias for white noise, so it is a few times
/// smaller than the position's true error: a sign of noisy readings more than a measure.
#[inline]
pub fn position_sigma_m(estimator: Option<&Estimator>) -> f64 {
    match estimator {
        Some(estimator) if estimator.filters_state() => {
            let p = &estimator.estimate().covariance;
            (0.5 * (p[(0, 0)] + p[(1, 1)])).sqrt()
        }
        _ => 0.0,
    }
}

/// `(m + mᵀ) / 2`: symmetric bit for bit (the products above are not quite), so the upper
/// triangle is the whole matrix and a logged estimate replays exactly.
fn symmetric(m: Matrix8) -> Matrix8 {
    (m + m.transpose()) * 0.5
}

/// The filter.
#[derive(Debug, Clone)]
pub struct Estimator {
    model: ModelParams,
    process: Matrix8,
    measurement: Matrix6,
    estimate: Estimate,
    /// False with perfect sensors: the filter runs for the wind alone (a controller that plans
    /// in it), and the state given stays the reading.
    filters_state: bool,
}

impl Estimator {
    /// A filter for `sensors` on the nominal `model`, starting at the first reading `first`
    /// in still air, its uncertainty the sensors' and 0.2 m/s on the wind.
    pub fn new(model: &ModelParams, sensors: &SensorSettings, first: State) -> Self {
        let variance = |noise: f64, bias: f64| noise * noise + bias * bias;
        let s = sensors;
        let measured = [
            variance(s.position_sigma_m, s.position_bias_m),
            variance(s.position_sigma_m, s.position_bias_m),
            variance(s.velocity_sigma_mps, s.velocity_bias_mps),
            variance(s.velocity_sigma_mps, s.velocity_bias_mps),
            variance(s.pitch_sigma_rad, s.pitch_bias_rad),
            variance(s.pitch_rate_sigma_radps, s.pitch_rate_bias_radps),
        ];
        // A floor keeps the update defined for a variable the sensors report exactly.
        let measurement = Matrix6::from_diagonal(&SVector::from(measured.map(|v| v.max(1e-12))));
        let filters_state = !sensors.are_perfect();
        let q = ProcessNoise::DEFAULT;
        let process = Matrix8::from_diagonal(&Vector8::from([
            q.position_m.powi(2),
            q.position_m.powi(2),
            q.velocity_mps.powi(2),
            q.velocity_mps.powi(2),
            q.pitch_rad.powi(2),
            q.pitch_rate_radps.powi(2),
            q.wind_mps.powi(2),
            q.wind_mps.powi(2),
        ]));
        let mut initial = [0.0; 8];
        initial[..6].copy_from_slice(&measured);
        initial[6] = 0.04;
        initial[7] = 0.04;
        let mean = first.to_array();
        let estimate = Estimate {
            mean: Vector8::from([
                mean[0], mean[1], mean[2], mean[3], mean[4], mean[5], 0.0, 0.0,
            ]),
            covariance: Matrix8::from_diagonal(&Vector8::from(initial)),
        };
        Self {
            model: *model,
            process,
            measurement,
            estimate,
            filters_state,
        }
    }

    /// The same filter from `estimate` (a replay joining a flight midway).
    pub fn with_estimate(mut self, estimate: Estimate) -> Self {
        self.estimate = estimate;
        self
    }

    /// One step: predict under `command` (what was sent; the filter does not know what the
    /// motors made of it), then update with `reading`.
    pub fn step(&mut self, command: Thrusts, reading: State) {
        if self.filters_state {
            self.predict(command);
            self.update(reading);
        } else {
            self.update_wind(command, reading);
        }
    }

    /// With perfect sensors the state is the reading, and only the wind is unknown: the
    /// filter reduces to a scalar Kalman filter per axis on the velocity's surprise, which is
    /// linear in the wind (`dt * drag` per m/s: the drag acts in both half steps). Its mean
    /// keeps the reading and the wind, its covariance only the winds' variances, so it is
    /// logged and replayed as the full filter is. In still air the model's step is the
    /// reading, the surprise exactly zero and the wind stays still air, bit for bit.
    fn update_wind(&mut self, command: Thrusts, reading: State) {
        let mean = self.estimate.mean;
        let wind = [mean[6], mean[7]];
        let before = State::from_array([mean[0], mean[1], mean[2], mean[3], mean[4], mean[5]]);
        let predicted = step_in_wind(&self.model, &before, command, wind);
        let surprise = [
            reading.velocity_x_mps - predicted.velocity_x_mps,
            reading.velocity_y_mps - predicted.velocity_y_mps,
        ];
        let noise = WindNoise::DEFAULT;
        let h = self.model.dt_secs * self.model.linear_drag_per_s;
        let mut next = Vector8::from([
            reading.x_m,
            reading.y_m,
            reading.velocity_x_mps,
            reading.velocity_y_mps,
            reading.pitch_rad,
            reading.pitch_velocity_radps,
            wind[0],
            wind[1],
        ]);
        let mut covariance = Matrix8::zeros();
        for axis in 0..2 {
            let i = 6 + axis;
            let p = self.estimate.covariance[(i, i)] + noise.walk_mps * noise.walk_mps;
            let gain = p * h / (h * h * p + noise.velocity_mps * noise.velocity_mps);
            // A non-finite reading keeps the prediction, as the full filter does.
            if surprise[axis].is_finite() {
                next[i] = wind[axis] + gain * surprise[axis];
                covariance[(i, i)] = (1.0 - gain * h) * p;
            } else {
                covariance[(i, i)] = p;
            }
        }
        self.estimate = Estimate {
            mean: next,
            covariance,
        };
    }

    fn transition(&self, x: &Vector8, command: Thrusts) -> Vector8 {
        let state = State::from_array([x[0], x[1], x[2], x[3], x[4], x[5]]);
        let next = step_in_wind(&self.model, &state, command, [x[6], x[7]]).to_array();
        Vector8::from([
            next[0], next[1], next[2], next[3], next[4], next[5], x[6], x[7],
        ])
    }

    fn predict(&mut self, command: Thrusts) {
        let mean = self.estimate.mean;
        let predicted = self.transition(&mean, command);
        let mut jacobian = Matrix8::zeros();
        for column in 0..8 {
            let delta = 1e-6 * mean[column].abs().max(1.0);
            let mut nudged = mean;
            nudged[column] += delta;
            let moved = (self.transition(&nudged, command) - predicted) / delta;
            jacobian.set_column(column, &moved);
        }
        let covariance = jacobian * self.estimate.covariance * jacobian.transpose() + self.process;
        self.estimate = Estimate {
            mean: predicted,
            covariance: symmetric(covariance),
        };
    }

    fn update(&mut self, reading: State) {
        // The readings are the first six states (H = [I 0]), so H P is P's first six rows and
        // the innovation's covariance is P's top-left block plus R.
        let p = self.estimate.covariance;
        let p_rows = p.fixed_rows::<6>(0).into_owned();
        let z = SVector::<f64, 6>::from(reading.to_array());
        let innovation = z - self.estimate.mean.fixed_rows::<6>(0);
        let s = p.fixed_view::<6, 6>(0, 0) + self.measurement;
        let Some(cholesky) = s.cholesky() else {
            // Not positive definite (a non-finite reading): keep the prediction.
            return;
        };
        // K = P Hᵀ S⁻¹, solved rather than inverted: Kᵀ = S⁻¹ (H P).
        let gain: Matrix8x6 = cholesky.solve(&p_rows).transpose();
        let mean = self.estimate.mean + gain * innovation;
        let covariance = p - gain * p_rows;
        self.estimate = Estimate {
            mean,
            covariance: symmetric(covariance),
        };
    }

    /// The estimated vehicle state.
    pub fn state(&self) -> State {
        let m = &self.estimate.mean;
        State::from_array([m[0], m[1], m[2], m[3], m[4], m[5]])
    }

    /// Whether the state it gives replaces the reading (the sensors are noisy); with perfect
    /// sensors it runs for the wind alone.
    pub fn filters_state(&self) -> bool {
        self.filters_state
    }

    /// The estimated wind, m/s (x, y).
    pub fn wind_mps(&self) -> [f64; 2] {
        [self.estimate.mean[6], self.estimate.mean[7]]
    }

    /// The wind's variances, (m/s)^2 (x, y): what WIND_COV reports.
    pub fn wind_variance(&self) -> [f64; 2] {
        [
            self.estimate.covariance[(6, 6)],
            self.estimate.covariance[(7, 7)],
        ]
    }

    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::{Disturbance, Disturbances};

    fn rms(errors: &[f64]) -> f64 {
        (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
    }

    /// Under `noisy` the estimate is closer to the truth than the reading, on every variable
    /// a controller leans on; and under a breeze with noisy sensors it finds the wind.
    #[test]
    fn the_estimate_beats_the_reading_and_finds_the_wind() {
        let model = ModelParams::default();
        let noisy = Disturbances::preset("noisy").unwrap();
        let settings = Disturbances {
            wind: Disturbances::preset("breeze").unwrap().wind,
            ..noisy
        };
        let mut world = Disturbance::new(&settings, &model, State::START);
        let mut estimator = Estimator::new(&model, &settings.sensors, world.sensed());
        let (mut reading_errors, mut estimate_errors) = (vec![Vec::new(); 6], vec![Vec::new(); 6]);
        for k in 0..6000 {
            // A slow weave, commanded from the estimate as a controller would.
            let seen = estimator.state();
            let tilt = 0.1 * (f64::from(k) * 0.003).sin() - seen.pitch_rad;
            let lift = 0.5 - 0.5 * seen.velocity_y_mps - 0.5 * seen.y_m;
            let command = Thrusts::new(
                lift + 0.2 * tilt - 0.05 * seen.pitch_velocity_radps,
                lift - 0.2 * tilt + 0.05 * seen.pitch_velocity_radps,
            );
            let truth = world.step(command);
            estimator.step(command, world.sensed());
            if k > 1000 {
                let (t, r, e) = (
                    truth.to_array(),
                    world.sensed().to_array(),
                    estimator.state().to_array(),
                );
                for i in 0..6 {
                    reading_errors[i].push(r[i] - t[i]);
                    estimate_errors[i].push(e[i] - t[i]);
                }
            }
        }
        for i in 0..6 {
            let (reading, estimate) = (rms(&reading_errors[i]), rms(&estimate_errors[i]));
            assert!(
                estimate < reading,
                "variable {i}: estimate {estimate} vs reading {reading}"
            );
        }
        let wind = estimator.wind_mps();
        assert!(
            (wind[0] - 0.1).abs() < 0.03 && wind[1].abs() < 0.03,
            "{wind:?}"
        );
        // The position sigma it gives a controller is its belief, and an overconfident one:
        // it takes the readings' slow bias for white noise (4.5 mm against 15 mm rms here).
        let sigma = position_sigma_m(Some(&estimator));
        let error =
            (0.5 * (rms(&estimate_errors[0]).powi(2) + rms(&estimate_errors[1]).powi(2))).sqrt();
        assert!(
            sigma > error / 5.0 && sigma < error,
            "sigma {sigma} m against rms error {error} m"
        );
        assert_eq!(position_sigma_m(None), 0.0);
    }

    /// A weave commanded from `seen`, as a controller would fly it.
    fn weave(k: u32, seen: State) -> Thrusts {
        let tilt = 0.1 * (f64::from(k) * 0.003).sin() - seen.pitch_rad;
        let lift = 0.5 - 0.5 * seen.velocity_y_mps - 0.5 * seen.y_m;
        Thrusts::new(
            lift + 0.2 * tilt - 0.05 * seen.pitch_velocity_radps,
            lift - 0.2 * tilt + 0.05 * seen.pitch_velocity_radps,
        )
    }

    /// With perfect sensors in still air the model's step is the reading, so the filter's
    /// wind never moves: the wind it gives is still air, bit for bit, and a
    /// controller that plans in it flies as in a calm world (the autopilot runs it without
    /// knowing the world is calm).
    #[test]
    fn in_still_air_with_perfect_sensors_the_wind_stays_exactly_zero() {
        let model = ModelParams::default();
        let mut state = State::START;
        let mut estimator = Estimator::new(&model, &Disturbances::CALM.sensors, state);
        assert!(!estimator.filters_state());
        for k in 0..3000 {
            let command = weave(k, state);
            state = crate::step(&model, &state, command);
            estimator.step(command, state);
            assert_eq!(
                estimator.state().to_array().map(f64::to_bits),
                state.to_array().map(f64::to_bits),
                "step {k}"
            );
            assert_eq!(
                believed_wind(Some(&estimator)).map(f64::to_bits),
                [0.0f64.to_bits(); 2],
                "step {k}"
            );
            // The state is the reading: no position uncertainty to give.
            assert_eq!(
                position_sigma_m(Some(&estimator)).to_bits(),
                0.0f64.to_bits()
            );
        }
    }

    /// With perfect sensors the filter still finds a steady wind (through the drag it adds to
    /// the velocity) and follows gusts to within about the step's own walk (0.021 m/s): the
    /// reading shows a wind one step after it blew.
    #[test]
    fn with_perfect_sensors_it_finds_the_wind() {
        let model = ModelParams::default();
        for preset in ["breeze", "gusty"] {
            let settings = Disturbances::preset(preset).unwrap();
            let mut world = Disturbance::new(&settings, &model, State::START);
            let mut estimator = Estimator::new(&model, &settings.sensors, world.sensed());
            let mut errors = Vec::new();
            for k in 0..6000 {
                let command = weave(k, world.sensed());
                world.step(command);
                estimator.step(command, world.sensed());
                if k > 500 {
                    let (truth, estimate) = (world.wind_mps(), estimator.wind_mps());
                    errors.push(truth[0] - estimate[0]);
                    errors.push(truth[1] - estimate[1]);
                }
            }
            let error = rms(&errors);
            assert!(error < 0.025, "{preset}: wind error {error} m/s rms");
        }
    }

    #[test]
    fn an_estimate_round_trips_through_its_values() {
        let model = ModelParams::default();
        let sensors = Disturbances::preset("noisy").unwrap().sensors;
        let mut estimator = Estimator::new(&model, &sensors, State::START);
        for _ in 0..50 {
            estimator.step(Thrusts::new(0.52, 0.5), State::START);
        }
        let values = estimator.estimate().to_values();
        assert_eq!(values.len(), 44);
        assert_eq!(
            Estimate::from_values(&values).as_ref(),
            Some(estimator.estimate())
        );
        assert_eq!(Estimate::from_values(&values[1..]), None);
    }
}
