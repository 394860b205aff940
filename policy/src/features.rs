//! Named observation features: what a network policy file's `observation` list may hold, and
//! what the Python environments hand an agent. One definition, so an agent trained in Python
//! is fed the same numbers by `trainer eval` and the autopilot.

use crate::observation::Observation;

/// One observed value. Positions and velocities in the sim plane (x right, y up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// Target minus drone, x, m.
    DxM,
    /// Target minus drone, y, m.
    DyM,
    /// The drone's position, m (an agent that sees it can tell how near the edge it is).
    XM,
    YM,
    /// The target's position, m.
    TargetXM,
    TargetYM,
    VelocityXMps,
    VelocityYMps,
    PitchRad,
    PitchVelocityRadps,
    /// Distance to the target, m.
    DistanceM,
    /// The target after the current one minus drone, m (look-ahead: the mission's next item,
    /// or the hold point after the last; without look-ahead the current target).
    NextDxM,
    NextDyM,
    /// The target two after the current one minus drone, m (the same end rule: past the end
    /// of the list the last target seen).
    Next2DxM,
    Next2DyM,
    /// The target three after the current one minus drone, m.
    Next3DxM,
    Next3DyM,
    /// The policy's own last command (hover, 0.5, before the first step).
    LastThrustLeft,
    LastThrustRight,
    /// The wind the autopilot's estimator believes in, m/s (`Observation::wind_mps`; still
    /// air where none runs). A policy reading it has the estimator run for it.
    WindXMps,
    WindYMps,
    /// The estimator's position standard deviation, m (0 with perfect sensors).
    PositionSigmaM,
}

impl Feature {
    /// Every feature, in the order of [`Feature::name`]'s table.
    pub const ALL: [Feature; 22] = [
        Feature::DxM,
        Feature::DyM,
        Feature::XM,
        Feature::YM,
        Feature::TargetXM,
        Feature::TargetYM,
        Feature::VelocityXMps,
        Feature::VelocityYMps,
        Feature::PitchRad,
        Feature::PitchVelocityRadps,
        Feature::DistanceM,
        Feature::NextDxM,
        Feature::NextDyM,
        Feature::Next2DxM,
        Feature::Next2DyM,
        Feature::Next3DxM,
        Feature::Next3DyM,
        Feature::LastThrustLeft,
        Feature::LastThrustRight,
        Feature::WindXMps,
        Feature::WindYMps,
        Feature::PositionSigmaM,
    ];

    /// The name in policy files and in Python.
    pub fn name(self) -> &'static str {
        match self {
            Feature::DxM => "dx_m",
            Feature::DyM => "dy_m",
            Feature::XM => "x_m",
            Feature::YM => "y_m",
            Feature::TargetXM => "target_x_m",
            Feature::TargetYM => "target_y_m",
            Feature::VelocityXMps => "velocity_x_mps",
            Feature::VelocityYMps => "velocity_y_mps",
            Feature::PitchRad => "pitch_rad",
            Feature::PitchVelocityRadps => "pitch_velocity_radps",
            Feature::DistanceM => "distance_m",
            Feature::NextDxM => "next_dx_m",
            Feature::NextDyM => "next_dy_m",
            Feature::Next2DxM => "next2_dx_m",
            Feature::Next2DyM => "next2_dy_m",
            Feature::Next3DxM => "next3_dx_m",
            Feature::Next3DyM => "next3_dy_m",
            Feature::LastThrustLeft => "last_thrust_left",
            Feature::LastThrustRight => "last_thrust_right",
            Feature::WindXMps => "wind_x_mps",
            Feature::WindYMps => "wind_y_mps",
            Feature::PositionSigmaM => "position_sigma_m",
        }
    }

    /// The feature of that name, if there is one.
    pub fn parse(name: &str) -> Option<Feature> {
        Feature::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Parses a whole list, naming the first unknown entry.
    pub fn parse_list<S: AsRef<str>>(names: &[S]) -> Result<Vec<Feature>, UnknownFeature> {
        names
            .iter()
            .map(|name| {
                Feature::parse(name.as_ref()).ok_or_else(|| UnknownFeature(name.as_ref().into()))
            })
            .collect()
    }

    /// How many upcoming targets it reads (0: the current one only).
    pub fn look_ahead(self) -> usize {
        match self {
            Feature::NextDxM | Feature::NextDyM => 1,
            Feature::Next2DxM | Feature::Next2DyM => 2,
            Feature::Next3DxM | Feature::Next3DyM => 3,
            _ => 0,
        }
    }

    /// How many upcoming targets a list of features reads: the most any of them reads.
    pub fn look_ahead_of(features: &[Feature]) -> usize {
        features
            .iter()
            .map(|feature| feature.look_ahead())
            .max()
            .unwrap_or(0)
    }

    /// Whether any of `features` reads the wind (then whoever flies it gives the estimate).
    pub fn reads_wind(features: &[Feature]) -> bool {
        features
            .iter()
            .any(|f| matches!(f, Feature::WindXMps | Feature::WindYMps))
    }

    /// The value seen in `observation` by a policy whose last command was `last_thrusts`.
    #[inline]
    pub fn value(self, observation: &Observation, last_thrusts: [f32; 2]) -> f64 {
        let s = &observation.state;
        let t = &observation.target;
        match self {
            Feature::DxM => t.x_m - s.x_m,
            Feature::DyM => t.y_m - s.y_m,
            Feature::XM => s.x_m,
            Feature::YM => s.y_m,
            Feature::TargetXM => t.x_m,
            Feature::TargetYM => t.y_m,
            Feature::VelocityXMps => s.velocity_x_mps,
            Feature::VelocityYMps => s.velocity_y_mps,
            Feature::PitchRad => s.pitch_rad,
            Feature::PitchVelocityRadps => s.pitch_velocity_radps,
            Feature::DistanceM => {
                let (dx, dy) = observation.offset_to_target_m();
                (dx * dx + dy * dy).sqrt()
            }
            Feature::NextDxM => observation.next_target().x_m - s.x_m,
            Feature::NextDyM => observation.next_target().y_m - s.y_m,
            Feature::Next2DxM => observation.upcoming_target(1).x_m - s.x_m,
            Feature::Next2DyM => observation.upcoming_target(1).y_m - s.y_m,
            Feature::Next3DxM => observation.upcoming_target(2).x_m - s.x_m,
            Feature::Next3DyM => observation.upcoming_target(2).y_m - s.y_m,
            Feature::LastThrustLeft => f64::from(last_thrusts[0]),
            Feature::LastThrustRight => f64::from(last_thrusts[1]),
            Feature::WindXMps => observation.wind_mps[0],
            Feature::WindYMps => observation.wind_mps[1],
            Feature::PositionSigmaM => observation.position_sigma_m,
        }
    }

    /// Writes the features of `observation` into `out` as the networks read them (`f32`).
    #[inline]
    pub fn fill(
        features: &[Feature],
        observation: &Observation,
        last_thrusts: [f32; 2],
        out: &mut [f32],
    ) {
        for (slot, feature) in out.iter_mut().zip(features) {
            *slot = feature.value(observation, last_thrusts) as f32;
        }
    }
}

/// A name that is not a [`Feature`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown observation name {0:?} (known: {known})", known = known_names())]
pub struct UnknownFeature(pub String);

fn known_names() -> String {
    Feature::ALL.map(Feature::name).join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_sim::{State, Target};

    #[test]
    fn names_parse_back_and_unknown_ones_are_named() {
        for feature in Feature::ALL {
            assert_eq!(Feature::parse(feature.name()), Some(feature));
        }
        let error = Feature::parse_list(&["dx_m", "altitude"]).unwrap_err();
        assert_eq!(error, UnknownFeature("altitude".into()));
        assert!(error.to_string().contains("\"altitude\""), "{error}");
        assert!(error.to_string().contains("pitch_rad"), "{error}");
    }

    #[test]
    fn each_feature_reads_its_own_value() {
        let observation = Observation {
            state: State {
                x_m: 0.1,
                y_m: -0.2,
                velocity_x_mps: 0.3,
                velocity_y_mps: -0.4,
                pitch_rad: 0.05,
                pitch_velocity_radps: -0.6,
            },
            target: Target::new(0.4, 0.2),
            upcoming: crate::observation::Upcoming::from_slice(&[
                Target::new(-0.5, 0.3),
                Target::new(0.6, -0.1),
            ]),
            wind_mps: [0.07, -0.02],
            position_sigma_m: 0.013,
        };
        let values = Feature::ALL.map(|f| f.value(&observation, [0.25, 0.75]));
        let expected = [
            0.4 - 0.1,
            0.2 - -0.2,
            0.1,
            -0.2,
            0.4,
            0.2,
            0.3,
            -0.4,
            0.05,
            -0.6,
            (0.3f64 * 0.3 + 0.4 * 0.4).sqrt(),
            -0.5 - 0.1,
            0.3 - -0.2,
            0.6 - 0.1,
            -0.1 - -0.2,
            0.6 - 0.1,
            -0.1 - -0.2,
            0.25,
            0.75,
            0.07,
            -0.02,
            0.013,
        ];
        assert_eq!(values, expected);
        assert!(Feature::reads_wind(&[Feature::DxM, Feature::WindYMps]));
        assert!(!Feature::reads_wind(&Feature::ALL[..19]));
        let mut out = [0.0f32; 2];
        Feature::fill(
            &[Feature::LastThrustRight, Feature::DyM],
            &observation,
            [0.25, 0.75],
            &mut out,
        );
        assert_eq!(out, [0.75, 0.4f32]);
    }
}
