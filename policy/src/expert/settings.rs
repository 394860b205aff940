//! The planner's settings and the weights of its cost, with their defaults and validation.

use serde::{Deserialize, Serialize};

use crate::error::PolicyError;
use crate::observation::MAX_LOOK_AHEAD;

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
    /// flown before the plan on): smoother commands. Default 0 (and then not written).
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
    /// pace (and then not written).
    #[serde(default, skip_serializing_if = "is_zero_steps")]
    pub replan_at_hit_steps: usize,
    /// The motors' first-order time constant the plans are flown with, s: the airframe's,
    /// known to its autopilot as a parameter. Each rollout, and the prediction of where the
    /// knot in flight ends, passes the commands through the lag from the thrusts the expert's
    /// own commands have left (`Expert::set_motors` where another flies). Default 0: instant
    /// motors, the seed's model (and then not written).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub motor_lag_secs: f64,
    /// Time constant over which the plans expect the estimated wind to die away, s (a gust's
    /// correlation time): knot `k` of a plan flies in the estimate times `exp(-(k + 1/2) *
    /// knot / wind_decay_secs)`. A steady wind is still met, by replanning. Default 0: the
    /// estimate held over the whole horizon (and then not written).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub wind_decay_secs: f64,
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
            motor_lag_secs: 0.0,
            wind_decay_secs: 0.0,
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
            ("planner.motor_lag_secs", self.motor_lag_secs),
            ("planner.wind_decay_secs", self.wind_decay_secs),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expert::testing::*;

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
            (
                PlannerConfig {
                    motor_lag_secs: -0.01,
                    ..small()
                },
                "planner.motor_lag_secs",
            ),
            (
                PlannerConfig {
                    wind_decay_secs: f64::INFINITY,
                    ..small()
                },
                "planner.wind_decay_secs",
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

    #[test]
    fn instant_motors_and_a_held_wind_are_not_written() {
        // So an expert file written before the two settings existed reads and writes the same.
        let written = serde_json::to_string(&PlannerConfig::default()).unwrap();
        assert!(!written.contains("motor_lag_secs") && !written.contains("wind_decay_secs"));
        let lagged = PlannerConfig {
            motor_lag_secs: 0.08,
            wind_decay_secs: 2.0,
            ..PlannerConfig::default()
        };
        let written = serde_json::to_string(&lagged).unwrap();
        let read: PlannerConfig = serde_json::from_str(&written).unwrap();
        assert_eq!(read, lagged);
    }
}
