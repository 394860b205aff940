//! The seed's heuristic controller (`heuristic_controller.py`): a proportional climb command
//! and a proportional pitch command, both clipped.

use serde::{Deserialize, Serialize};
use vehicle_sim::Thrusts;

use crate::error::PolicyError;
use crate::observation::{Observation, Policy};

/// Gains of the heuristic. Defaults are the seed's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeuristicGains {
    /// Thrust change per metre of height error, 1/m. Seed: 1.0.
    pub ky: f64,
    /// Target pitch per metre of horizontal error, rad/m. Seed: 0.5.
    pub kx: f64,
    /// Largest target pitch magnitude, rad. Seed: 0.1.
    pub abs_pitch_delta: f64,
    /// Largest thrust change from 0.5, fraction. Seed: 0.3.
    pub abs_thrust_delta: f64,
}

impl Default for HeuristicGains {
    fn default() -> Self {
        Self {
            ky: 1.0,
            kx: 0.5,
            abs_pitch_delta: 0.1,
            abs_thrust_delta: 0.3,
        }
    }
}

impl HeuristicGains {
    /// Gains must be finite and the limits non-negative (a negative limit has no meaning and
    /// would make the clipping ill-defined).
    pub fn validate(&self) -> Result<(), PolicyError> {
        let fields = [
            ("heuristic.ky", self.ky, true),
            ("heuristic.kx", self.kx, true),
            (
                "heuristic.abs_pitch_delta",
                self.abs_pitch_delta,
                self.abs_pitch_delta >= 0.0,
            ),
            (
                "heuristic.abs_thrust_delta",
                self.abs_thrust_delta,
                self.abs_thrust_delta >= 0.0,
            ),
        ];
        for (field, value, in_range) in fields {
            if !value.is_finite() || !in_range {
                return Err(PolicyError::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite, and limits >= 0",
                });
            }
        }
        Ok(())
    }
}

/// The seed's heuristic; memoryless.
#[derive(Debug, Clone, Default)]
pub struct Heuristic {
    pub gains: HeuristicGains,
}

impl Heuristic {
    /// A heuristic with checked gains.
    pub fn new(gains: HeuristicGains) -> Result<Self, PolicyError> {
        gains.validate()?;
        Ok(Self { gains })
    }

    /// The seed's formula, operation for operation (the golden test holds it to 1e-9).
    #[inline]
    pub fn thrusts(gains: &HeuristicGains, observation: &Observation) -> Thrusts {
        let (dx, dy) = observation.offset_to_target_m();
        let thrust_adj = (dy * gains.ky).clamp(-gains.abs_thrust_delta, gains.abs_thrust_delta);
        let target_pitch = (dx * gains.kx).clamp(-gains.abs_pitch_delta, gains.abs_pitch_delta);
        let delta_pitch = target_pitch - observation.state.pitch_rad;
        Thrusts::new(
            (0.5 + thrust_adj + delta_pitch).clamp(0.0, 1.0),
            (0.5 + thrust_adj - delta_pitch).clamp(0.0, 1.0),
        )
    }
}

impl Policy for Heuristic {
    fn name(&self) -> &str {
        "heuristic"
    }

    fn reset(&mut self) {}

    fn act(&mut self, observation: &Observation) -> Thrusts {
        Self::thrusts(&self.gains, observation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_sim::{State, Target};

    #[test]
    fn at_the_target_it_hovers() {
        let mut h = Heuristic::default();
        let obs = Observation {
            state: State::START,
            target: Target::ORIGIN,
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        assert_eq!(h.act(&obs), Thrusts::HALF);
    }

    #[test]
    fn bad_gains_are_refused_by_name() {
        let gains = HeuristicGains {
            abs_pitch_delta: -0.1,
            ..HeuristicGains::default()
        };
        let err = Heuristic::new(gains).unwrap_err();
        assert!(
            err.to_string().contains("heuristic.abs_pitch_delta"),
            "{err}"
        );
        // Each field on its own, from otherwise good gains: the refusal names that field.
        let good = HeuristicGains::default();
        for (name, bad) in [
            (
                "kx",
                HeuristicGains {
                    kx: f64::NAN,
                    ..good
                },
            ),
            (
                "ky",
                HeuristicGains {
                    ky: f64::INFINITY,
                    ..good
                },
            ),
            (
                "abs_pitch_delta",
                HeuristicGains {
                    abs_pitch_delta: f64::NAN,
                    ..good
                },
            ),
            (
                "abs_thrust_delta",
                HeuristicGains {
                    abs_thrust_delta: -0.3,
                    ..good
                },
            ),
        ] {
            let err = Heuristic::new(bad).unwrap_err();
            assert!(
                err.to_string().contains(&format!("heuristic.{name}")),
                "{name}: {err}"
            );
        }
        assert!(Heuristic::new(good).is_ok());
    }

    /// The formula with gains that tell `*` from `/` and signs apart: dx = 0.1, dy = 0.1,
    /// pitch 0.02: thrust 2.0 x 0.1 = 0.2, target pitch 0.5 x 0.1 = 0.05, delta 0.03.
    #[test]
    fn the_seed_formula_term_by_term() {
        let gains = HeuristicGains {
            ky: 2.0,
            kx: 0.5,
            abs_pitch_delta: 0.1,
            abs_thrust_delta: 0.3,
        };
        let obs = Observation {
            state: State {
                x_m: 0.1,
                y_m: -0.1,
                pitch_rad: 0.02,
                ..State::START
            },
            target: Target::new(0.2, 0.0),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        let t = Heuristic::thrusts(&gains, &obs);
        assert!((t.left - 0.73).abs() < 1e-12, "{t:?}");
        assert!((t.right - 0.67).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn far_targets_saturate_the_commands() {
        let mut h = Heuristic::default();
        let obs = Observation {
            state: State::START,
            target: Target::new(10.0, 10.0),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        // 0.5 + 0.3 (climb) +/- 0.1 (pitch towards +x).
        let t = h.act(&obs);
        assert!(
            (t.left - 0.9).abs() < 1e-12 && (t.right - 0.7).abs() < 1e-12,
            "{t:?}"
        );
    }
}
