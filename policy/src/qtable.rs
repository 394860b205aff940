//! The report's Q-table policy: four state dimensions (dx, dy, velocity_x, velocity_y) each cut
//! into bins (optionally also the drone's own x and y, so the table can see the screen's edge),
//! nine actions that are small velocity controllers (the eight compass directions and "drift";
//! optionally fenced at the screen's edge, [`EdgeFence`]), one decision every 25 steps (0.25 s)
//! held in between.

use serde::{Deserialize, Serialize};
use vehicle_sim::Thrusts;

use crate::error::PolicyError;
use crate::observation::{Observation, Policy};

/// Number of actions: eight directions and drift.
pub const ACTION_COUNT: usize = 9;

/// Names of the actions, in table order. Directions are in the sim plane: "up" is +y.
pub const ACTION_NAMES: [&str; ACTION_COUNT] = [
    "up",
    "up_right",
    "right",
    "down_right",
    "down",
    "down_left",
    "left",
    "up_left",
    "drift",
];

/// Unit direction of each action (drift: none).
const ACTION_DIRECTIONS: [(f64, f64); ACTION_COUNT] = {
    const D: f64 = std::f64::consts::FRAC_1_SQRT_2;
    [
        (0.0, 1.0),
        (D, D),
        (1.0, 0.0),
        (D, -D),
        (0.0, -1.0),
        (-D, -D),
        (-1.0, 0.0),
        (-D, D),
        (0.0, 0.0),
    ]
};

/// The action controllers: each action commands a velocity `speed_mps` in its direction (drift
/// commands zero: the drone levels out and bleeds speed) and this tracks it the way the seed's
/// heuristic tracks a position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActionController {
    /// Commanded speed of a direction action, m/s. Default 0.6.
    pub speed_mps: f64,
    /// Thrust change per m/s of vertical velocity error. Default 1.0.
    pub velocity_gain_y: f64,
    /// Target pitch per m/s of horizontal velocity error, rad/(m/s). Default 0.5.
    pub velocity_gain_x: f64,
    /// Largest target pitch magnitude, rad. Default 0.2.
    pub abs_pitch_limit_rad: f64,
    /// Largest thrust change from hover, fraction. Default 0.3.
    pub abs_thrust_delta: f64,
    /// Pitch-rate damping, thrust difference per rad/s. Default 0.6 (less lets the pitch oscillate
    /// and the drone leave the screen).
    pub pitch_rate_damping: f64,
    /// A fence at the screen's edge that limits the commanded velocity. Default none (the
    /// report's controllers); with one the table's file also reads `x_m` and `y_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fence: Option<EdgeFence>,
}

/// A velocity fence, as PX4's geofence and collision prevention limit a commanded velocity:
/// the command towards an edge is held to what braking at `brake_mps2` stops within
/// `margin_m` of it, so every action stays on screen without the table seeing the edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeFence {
    /// Deceleration the limit assumes, m/s². Default 0.25 (the shipped table's: what the
    /// action controllers brake at; at 1.0 the drone still overshoots the edge).
    pub brake_mps2: f64,
    /// Distance inside each edge where the commanded velocity towards it reaches zero, m.
    /// Default 0.125. It must leave every target reachable: the seed's targets lie 0.1 m
    /// inside the edge and are hit from 0.1 m away, so at 0.2 the corner ones are not.
    pub margin_m: f64,
    /// Left edge, m. Default the seed's screen, -0.75.
    pub x_min_m: f64,
    /// Right edge, m. Default 0.75.
    pub x_max_m: f64,
    /// Bottom edge, m. Default -0.5.
    pub y_min_m: f64,
    /// Top edge, m. Default 0.5.
    pub y_max_m: f64,
}

impl Default for EdgeFence {
    fn default() -> Self {
        Self {
            brake_mps2: 0.25,
            margin_m: 0.125,
            x_min_m: -0.75,
            x_max_m: 0.75,
            y_min_m: -0.5,
            y_max_m: 0.5,
        }
    }
}

impl EdgeFence {
    /// The largest speed from which braking at `brake_mps2` stops within `room_m`.
    #[inline]
    fn stoppable_mps(&self, room_m: f64) -> f64 {
        (2.0 * self.brake_mps2 * room_m.max(0.0)).sqrt()
    }

    /// The commanded velocity `(vx, vy)`, m/s, limited towards each edge from `(x, y)`, m.
    #[inline]
    pub fn limit(&self, x_m: f64, y_m: f64, vx_mps: f64, vy_mps: f64) -> (f64, f64) {
        let vx = vx_mps
            .min(self.stoppable_mps(self.x_max_m - self.margin_m - x_m))
            .max(-self.stoppable_mps(x_m - self.x_min_m - self.margin_m));
        let vy = vy_mps
            .min(self.stoppable_mps(self.y_max_m - self.margin_m - y_m))
            .max(-self.stoppable_mps(y_m - self.y_min_m - self.margin_m));
        (vx, vy)
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        PolicyError::check_non_negative(&[
            ("actions.fence.brake_mps2", self.brake_mps2),
            ("actions.fence.margin_m", self.margin_m),
        ])?;
        let inside_x = self.x_max_m - self.x_min_m - 2.0 * self.margin_m;
        let inside_y = self.y_max_m - self.y_min_m - 2.0 * self.margin_m;
        for (field, value) in [
            ("actions.fence.x_max_m", inside_x),
            ("actions.fence.y_max_m", inside_y),
        ] {
            // NaN edges fail this too.
            if value.is_nan() || value <= 0.0 {
                return Err(PolicyError::InvalidParameter {
                    field,
                    value,
                    reason: "the fence must leave room inside its margins",
                });
            }
        }
        Ok(())
    }
}

impl Default for ActionController {
    fn default() -> Self {
        Self {
            speed_mps: 0.6,
            velocity_gain_y: 1.0,
            velocity_gain_x: 0.5,
            abs_pitch_limit_rad: 0.2,
            abs_thrust_delta: 0.3,
            pitch_rate_damping: 0.6,
            fence: None,
        }
    }
}

impl ActionController {
    /// Thrusts that move the drone in `action`'s direction from the observed state.
    #[inline]
    pub fn thrusts(&self, action: usize, observation: &Observation) -> Thrusts {
        let (ux, uy) = ACTION_DIRECTIONS[action % ACTION_COUNT];
        let state = &observation.state;
        let (mut command_x, mut command_y) = (ux * self.speed_mps, uy * self.speed_mps);
        if let Some(fence) = &self.fence {
            (command_x, command_y) = fence.limit(state.x_m, state.y_m, command_x, command_y);
        }
        let error_x = command_x - state.velocity_x_mps;
        let error_y = command_y - state.velocity_y_mps;
        let thrust_adj =
            (error_y * self.velocity_gain_y).clamp(-self.abs_thrust_delta, self.abs_thrust_delta);
        let target_pitch = (error_x * self.velocity_gain_x)
            .clamp(-self.abs_pitch_limit_rad, self.abs_pitch_limit_rad);
        let delta_pitch =
            target_pitch - state.pitch_rad - self.pitch_rate_damping * state.pitch_velocity_radps;
        Thrusts::new(
            (0.5 + thrust_adj + delta_pitch).clamp(0.0, 1.0),
            (0.5 + thrust_adj - delta_pitch).clamp(0.0, 1.0),
        )
    }

    /// How far apart the velocities two actions command are, m/s (nominal: before the fence).
    pub fn nominal_command_change_mps(&self, from: usize, to: usize) -> f64 {
        let (ax, ay) = ACTION_DIRECTIONS[from % ACTION_COUNT];
        let (bx, by) = ACTION_DIRECTIONS[to % ACTION_COUNT];
        self.speed_mps * (bx - ax).hypot(by - ay)
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        PolicyError::check_non_negative(&[
            ("actions.speed_mps", self.speed_mps),
            ("actions.velocity_gain_y", self.velocity_gain_y),
            ("actions.velocity_gain_x", self.velocity_gain_x),
            ("actions.abs_pitch_limit_rad", self.abs_pitch_limit_rad),
            ("actions.abs_thrust_delta", self.abs_thrust_delta),
            ("actions.pitch_rate_damping", self.pitch_rate_damping),
        ])?;
        self.fence.as_ref().map_or(Ok(()), EdgeFence::validate)
    }
}

/// How observations become table rows: the bin edges of each dimension and the decision period.
/// `n` edges make `n + 1` bins; a value equal to an edge falls in the upper bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QTableSpec {
    /// Edges for dx = target x - x, m. Default 6 edges (7 bins).
    pub dx_edges_m: Vec<f64>,
    /// Edges for dy = target y - y, m. Default 6 edges (7 bins).
    pub dy_edges_m: Vec<f64>,
    /// Edges for velocity_x, m/s. Default 6 edges (7 bins).
    pub velocity_x_edges_mps: Vec<f64>,
    /// Edges for velocity_y, m/s. Default 6 edges (7 bins).
    pub velocity_y_edges_mps: Vec<f64>,
    /// Edges for the drone's own x, m, so the table can see the screen's edge. Default none
    /// (one bin: the report's four dimensions); with edges the file also reads `x_m`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub x_edges_m: Vec<f64>,
    /// Edges for the drone's own y, m (as `x_edges_m`; the file then reads `y_m`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub y_edges_m: Vec<f64>,
    /// Model steps between decisions. Default 25 (0.25 s at dt 0.01 s).
    pub decision_steps: u32,
    /// The action controllers.
    pub actions: ActionController,
}

impl Default for QTableSpec {
    fn default() -> Self {
        let position = vec![-0.4, -0.15, -0.04, 0.04, 0.15, 0.4];
        let velocity = vec![-0.5, -0.25, -0.08, 0.08, 0.25, 0.5];
        Self {
            dx_edges_m: position.clone(),
            dy_edges_m: position,
            velocity_x_edges_mps: velocity.clone(),
            velocity_y_edges_mps: velocity,
            x_edges_m: Vec::new(),
            y_edges_m: Vec::new(),
            decision_steps: 25,
            actions: ActionController::default(),
        }
    }
}

fn bin(edges: &[f64], value: f64) -> usize {
    // NaN compares false everywhere and lands in bin 0; the policy still flies.
    edges.partition_point(|&edge| edge <= value)
}

impl QTableSpec {
    fn dimensions(&self) -> [(&'static str, &[f64]); 4] {
        [
            ("dx_edges_m", &self.dx_edges_m),
            ("dy_edges_m", &self.dy_edges_m),
            ("velocity_x_edges_mps", &self.velocity_x_edges_mps),
            ("velocity_y_edges_mps", &self.velocity_y_edges_mps),
        ]
    }

    /// The optional dimensions: the drone's position (none by default).
    fn position_dimensions(&self) -> [(&'static str, &[f64]); 2] {
        [
            ("x_edges_m", &self.x_edges_m),
            ("y_edges_m", &self.y_edges_m),
        ]
    }

    /// Number of table rows: the product of the bin counts (7^4 = 2401 by default).
    pub fn state_count(&self) -> usize {
        self.dimensions()
            .iter()
            .chain(&self.position_dimensions())
            .map(|(_, e)| e.len() + 1)
            .product()
    }

    /// What the table reads, in the order of its index: dx, dy, the velocities, then the
    /// position dimensions it has edges for.
    pub fn observation_names(&self) -> Vec<&'static str> {
        let mut names = vec!["dx_m", "dy_m", "velocity_x_mps", "velocity_y_mps"];
        let fenced = self.actions.fence.is_some();
        if fenced || !self.x_edges_m.is_empty() {
            names.push("x_m");
        }
        if fenced || !self.y_edges_m.is_empty() {
            names.push("y_m");
        }
        names
    }

    /// The table row for an observation.
    #[inline]
    pub fn state_index(&self, observation: &Observation) -> usize {
        let (dx, dy) = observation.offset_to_target_m();
        let state = &observation.state;
        let mut index = bin(&self.dx_edges_m, dx);
        for (edges, value) in [
            (&self.dy_edges_m, dy),
            (&self.velocity_x_edges_mps, state.velocity_x_mps),
            (&self.velocity_y_edges_mps, state.velocity_y_mps),
            // Without edges these are one bin: the index is the report's.
            (&self.x_edges_m, state.x_m),
            (&self.y_edges_m, state.y_m),
        ] {
            index = index * (edges.len() + 1) + bin(edges, value);
        }
        index
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        for (name, edges) in self.dimensions() {
            let sorted = edges.windows(2).all(|w| w[0] < w[1]);
            if edges.is_empty() || !sorted || edges.iter().any(|e| !e.is_finite()) {
                return Err(PolicyError::Shape {
                    field: name,
                    reason: "bin edges must be finite, strictly increasing and not empty".into(),
                });
            }
        }
        for (name, edges) in self.position_dimensions() {
            let sorted = edges.windows(2).all(|w| w[0] < w[1]);
            if !sorted || edges.iter().any(|e| !e.is_finite()) {
                return Err(PolicyError::Shape {
                    field: name,
                    reason: "bin edges must be finite and strictly increasing".into(),
                });
            }
        }
        if self.decision_steps == 0 {
            return Err(PolicyError::Shape {
                field: "decision_steps",
                reason: "must be at least 1".into(),
            });
        }
        self.actions.validate()
    }
}

/// A trained table flying as a [`Policy`].
#[derive(Debug, Clone)]
pub struct QTablePolicy {
    spec: QTableSpec,
    /// Row-major: `q_values[state * ACTION_COUNT + action]`.
    q_values: Vec<f64>,
    held_action: usize,
    steps_until_decision: u32,
}

impl QTablePolicy {
    /// Checks the shape (rows x 9 finite values) and builds the policy.
    pub fn new(spec: QTableSpec, q_values: Vec<f64>) -> Result<Self, PolicyError> {
        spec.validate()?;
        let expected = spec.state_count() * ACTION_COUNT;
        if q_values.len() != expected {
            return Err(PolicyError::Shape {
                field: "q_values",
                reason: format!(
                    "expected {expected} values (states x 9 actions), found {}",
                    q_values.len()
                ),
            });
        }
        if let Some(index) = q_values.iter().position(|q| !q.is_finite()) {
            return Err(PolicyError::Shape {
                field: "q_values",
                reason: format!("value {index} is not finite"),
            });
        }
        Ok(Self {
            spec,
            q_values,
            held_action: ACTION_COUNT - 1,
            steps_until_decision: 0,
        })
    }

    pub fn spec(&self) -> &QTableSpec {
        &self.spec
    }

    pub fn q_values(&self) -> &[f64] {
        &self.q_values
    }

    /// The greedy action of a table row (ties: the lowest index).
    pub fn greedy(q_values: &[f64], state: usize) -> usize {
        let row = &q_values[state * ACTION_COUNT..(state + 1) * ACTION_COUNT];
        let mut best = 0;
        for (action, &q) in row.iter().enumerate() {
            if q > row[best] {
                best = action;
            }
        }
        best
    }
}

impl Policy for QTablePolicy {
    fn name(&self) -> &str {
        "qtable"
    }

    fn reset(&mut self) {
        self.held_action = ACTION_COUNT - 1;
        self.steps_until_decision = 0;
    }

    fn act(&mut self, observation: &Observation) -> Thrusts {
        if self.steps_until_decision == 0 {
            let state = self.spec.state_index(observation);
            self.held_action = Self::greedy(&self.q_values, state);
            self.steps_until_decision = self.spec.decision_steps;
        }
        self.steps_until_decision -= 1;
        self.spec.actions.thrusts(self.held_action, observation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle_sim::{State, Target};

    fn obs(dx: f64, dy: f64) -> Observation {
        Observation {
            state: State::START,
            target: Target::new(dx, dy),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        }
    }

    #[test]
    fn position_bins_see_the_edge_and_name_what_they_read() {
        let spec = QTableSpec {
            x_edges_m: vec![-0.6, 0.6],
            y_edges_m: vec![-0.35, 0.35],
            ..QTableSpec::default()
        };
        assert_eq!(spec.state_count(), 7usize.pow(4) * 9);
        assert_eq!(
            spec.observation_names(),
            [
                "dx_m",
                "dy_m",
                "velocity_x_mps",
                "velocity_y_mps",
                "x_m",
                "y_m"
            ]
        );
        let at = |x_m, y_m| Observation {
            state: State {
                x_m,
                y_m,
                ..State::START
            },
            target: Target::new(x_m, y_m),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        // Position is the fastest-moving part of the index: y, then x.
        let middle = spec.state_index(&at(0.0, 0.0));
        assert_eq!(spec.state_index(&at(0.0, 0.4)), middle + 1);
        assert_eq!(spec.state_index(&at(0.7, 0.0)), middle + 3);
        assert_eq!(spec.state_index(&at(-0.7, -0.4)), middle - 3 - 1);
        // Without edges the index is the report's.
        let report = QTableSpec::default();
        assert_eq!(report.observation_names().len(), 4);
        assert_eq!(
            report.state_index(&at(0.7, 0.4)),
            report.state_index(&at(0.0, 0.0))
        );
        let unsorted = QTableSpec {
            x_edges_m: vec![0.6, -0.6],
            ..QTableSpec::default()
        };
        assert!(
            unsorted
                .validate()
                .unwrap_err()
                .to_string()
                .contains("x_edges_m")
        );
    }

    #[test]
    fn default_spec_is_the_report_shape() {
        let spec = QTableSpec::default();
        assert_eq!(spec.state_count(), 2401);
        assert_eq!(spec.decision_steps, 25);
        spec.validate().unwrap();
    }

    #[test]
    fn state_index_covers_every_row_once() {
        let spec = QTableSpec::default();
        assert_eq!(spec.state_index(&obs(-10.0, -10.0)), 3 * 7 + 3);
        let top = spec.state_index(&Observation {
            state: State {
                velocity_x_mps: 9.0,
                velocity_y_mps: 9.0,
                ..State::START
            },
            target: Target::new(9.0, 9.0),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        });
        assert_eq!(top, 2400);
    }

    #[test]
    fn the_command_change_between_actions_is_the_distance_of_their_velocities() {
        let controller = ActionController {
            speed_mps: 0.8,
            ..ActionController::default()
        };
        let index = |name: &str| ACTION_NAMES.iter().position(|n| *n == name).unwrap();
        let change = |a: &str, b: &str| controller.nominal_command_change_mps(index(a), index(b));
        assert_eq!(change("up", "up"), 0.0);
        assert_eq!(change("up", "down"), 1.6);
        assert_eq!(change("drift", "right"), 0.8);
        assert!((change("up", "right") - 0.8 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(change("left", "up_left"), change("up_left", "left"));
    }

    #[test]
    fn actions_push_the_way_they_are_named() {
        let controller = ActionController::default();
        let o = obs(0.0, 0.0);
        let up = controller.thrusts(0, &o);
        assert!(up.left > 0.5 && up.right > 0.5 && up.left == up.right);
        let right = controller.thrusts(2, &o);
        assert!(right.left > right.right, "more left thrust pitches to +x");
        let drift = controller.thrusts(8, &o);
        assert_eq!(drift, Thrusts::HALF, "at rest, drift hovers");
    }

    /// At rest each action pushes its own way: up adds thrust on both, right puts more on the
    /// left (pitching to +x), the diagonals do both, drift neither.
    #[test]
    fn every_action_pushes_in_its_direction() {
        let controller = ActionController::default();
        let o = obs(0.0, 0.0);
        let sign = |v: f64| {
            if v.abs() < 1e-12 {
                0
            } else if v > 0.0 {
                1
            } else {
                -1
            }
        };
        // (vertical: sum - 1, horizontal: left - right) per action, in ACTION_NAMES order.
        let expected = [
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
            (0, -1),
            (1, -1),
            (0, 0),
        ];
        for (action, want) in expected.into_iter().enumerate() {
            let t = controller.thrusts(action, &o);
            let got = (sign(t.left + t.right - 1.0), sign(t.left - t.right));
            assert_eq!(got, want, "{}: {t:?}", ACTION_NAMES[action]);
        }
    }

    /// The controller term by term, off rest: action up_right at velocity (0.1, 0.1), pitch
    /// 0.05, pitch rate 0.1, speed 0.6 (0.4243 per axis), gains 0.5 / 0.5 (nothing saturates
    /// but the last left thrust), damping 0.6.
    #[test]
    fn the_action_controller_term_by_term() {
        let controller = ActionController {
            speed_mps: 0.6,
            velocity_gain_y: 0.5,
            velocity_gain_x: 0.5,
            abs_pitch_limit_rad: 0.2,
            abs_thrust_delta: 0.3,
            pitch_rate_damping: 0.6,
            fence: None,
        };
        let o = Observation {
            state: State {
                velocity_x_mps: 0.1,
                velocity_y_mps: 0.1,
                pitch_rad: 0.05,
                pitch_velocity_radps: 0.1,
                ..State::START
            },
            target: Target::ORIGIN,
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let thrust_adj = (d * 0.6 - 0.1) * 0.5;
        let target_pitch = (d * 0.6 - 0.1) * 0.5;
        let delta_pitch = target_pitch - 0.05 - 0.6 * 0.1;
        let t = controller.thrusts(1, &o);
        assert!(
            (t.left - (0.5 + thrust_adj + delta_pitch)).abs() < 1e-12,
            "{t:?}"
        );
        assert!(
            (t.right - (0.5 + thrust_adj - delta_pitch)).abs() < 1e-12,
            "{t:?}"
        );
        // Down-left at the same state: both errors change sign and size.
        let thrust_adj = (-d * 0.6 - 0.1) * 0.5;
        let target_pitch = ((-d * 0.6 - 0.1) * 0.5_f64).max(-0.2);
        let delta_pitch = target_pitch - 0.05 - 0.6 * 0.1;
        let t = controller.thrusts(5, &o);
        assert_eq!(t.left, 0.0, "saturated low");
        assert!(0.5 + thrust_adj + delta_pitch < 0.0);
        assert!(
            (t.right - (0.5 + thrust_adj - delta_pitch)).abs() < 1e-12,
            "{t:?}"
        );
    }

    #[test]
    fn the_fence_holds_the_command_to_what_can_stop_inside_the_margin() {
        let fence = EdgeFence {
            brake_mps2: 0.5,
            margin_m: 0.1,
            ..EdgeFence::default()
        };
        // 0.64 m from the right edge, 0.54 from the margin: at most sqrt(2 * 0.5 * 0.54).
        let (vx, vy) = fence.limit(0.11, 0.0, 2.0, 0.1);
        assert!((vx - 0.54_f64.sqrt()).abs() < 1e-12, "{vx}");
        assert_eq!(vy, 0.1);
        // Away from the edge nothing changes; past the margin nothing goes further out.
        assert_eq!(fence.limit(0.7, 0.0, -0.3, 0.0), (-0.3, 0.0));
        assert_eq!(fence.limit(0.7, 0.45, 0.3, 0.2), (0.0, 0.0));
        assert_eq!(fence.limit(-0.8, -0.6, -0.3, -0.2), (0.0, 0.0));

        // In the controller: "right" at the right margin commands no speed, so it brakes.
        let controller = ActionController {
            fence: Some(fence),
            ..ActionController::default()
        };
        let mut at_margin = obs(0.0, 0.0);
        at_margin.state.x_m = 0.65;
        at_margin.state.velocity_x_mps = 0.2;
        let right = 2;
        let fenced = controller.thrusts(right, &at_margin);
        assert!(fenced.left < fenced.right, "{fenced:?}");
        let unfenced = ActionController::default().thrusts(right, &at_margin);
        assert!(unfenced.left > unfenced.right, "{unfenced:?}");
    }

    #[test]
    fn a_fence_reads_the_position_and_is_checked_by_name() {
        let mut spec = QTableSpec::default();
        spec.actions.fence = Some(EdgeFence::default());
        assert_eq!(
            spec.observation_names(),
            [
                "dx_m",
                "dy_m",
                "velocity_x_mps",
                "velocity_y_mps",
                "x_m",
                "y_m"
            ]
        );
        assert!(spec.validate().is_ok());
        for (fence, field) in [
            (
                EdgeFence {
                    brake_mps2: f64::NAN,
                    ..EdgeFence::default()
                },
                "actions.fence.brake_mps2",
            ),
            (
                EdgeFence {
                    margin_m: -0.1,
                    ..EdgeFence::default()
                },
                "actions.fence.margin_m",
            ),
            (
                EdgeFence {
                    margin_m: 0.75,
                    ..EdgeFence::default()
                },
                "actions.fence.x_max_m",
            ),
            (
                EdgeFence {
                    y_max_m: f64::NAN,
                    ..EdgeFence::default()
                },
                "actions.fence.y_max_m",
            ),
        ] {
            spec.actions.fence = Some(fence);
            let error = spec.validate().unwrap_err();
            assert!(error.to_string().contains(field), "{field}: {error}");
        }
    }

    #[test]
    fn controller_gains_are_checked_by_name() {
        assert!(ActionController::default().validate().is_ok());
        let bad = ActionController {
            pitch_rate_damping: -0.1,
            ..ActionController::default()
        };
        let err = bad.validate().unwrap_err();
        assert!(
            err.to_string().contains("actions.pitch_rate_damping"),
            "{err}"
        );
        let nan = ActionController {
            speed_mps: f64::NAN,
            ..ActionController::default()
        };
        assert!(nan.validate().is_err());
        let infinite = ActionController {
            velocity_gain_x: f64::INFINITY,
            ..ActionController::default()
        };
        assert!(infinite.validate().is_err());
        let zero = ActionController {
            pitch_rate_damping: 0.0,
            ..ActionController::default()
        };
        assert!(zero.validate().is_ok(), "zero is a gain (off)");
    }

    #[test]
    fn greedy_reads_the_states_row_and_breaks_ties_low() {
        let mut q = vec![0.0; 5 * ACTION_COUNT];
        // Row 3: best is action 4; rows 1 and 4 (where a wrong index would read) say otherwise.
        q[3 * ACTION_COUNT + 4] = 2.0;
        q[3 * ACTION_COUNT + 6] = 1.0;
        q[ACTION_COUNT + 7] = 5.0;
        q[4 * ACTION_COUNT] = 5.0;
        assert_eq!(QTablePolicy::greedy(&q, 3), 4);
        q[3 * ACTION_COUNT + 6] = 2.0;
        assert_eq!(
            QTablePolicy::greedy(&q, 3),
            4,
            "a tie goes to the lowest action"
        );
        assert_eq!(QTablePolicy::greedy(&q, 2), 0, "all equal: the first");
    }

    #[test]
    fn reset_makes_the_next_step_decide_and_the_parts_read_back() {
        let spec = QTableSpec {
            decision_steps: 10,
            ..QTableSpec::default()
        };
        let mut q = vec![0.0; spec.state_count() * ACTION_COUNT];
        let here = spec.state_index(&obs(0.5, 0.5));
        let there = spec.state_index(&obs(-0.5, -0.5));
        q[here * ACTION_COUNT + 2] = 1.0; // right
        q[there * ACTION_COUNT + 6] = 1.0; // left
        let mut policy = QTablePolicy::new(spec.clone(), q.clone()).unwrap();
        assert_eq!(policy.spec(), &spec);
        assert_eq!(policy.q_values(), q.as_slice());
        let right = policy.act(&obs(0.5, 0.5));
        assert_eq!(policy.act(&obs(-0.5, -0.5)), right, "held");
        policy.reset();
        let left = policy.act(&obs(-0.5, -0.5));
        assert!(
            left.right > left.left,
            "decided anew after the reset: {left:?}"
        );
    }

    #[test]
    fn decisions_are_held_for_the_decision_period() {
        let spec = QTableSpec::default();
        let mut q = vec![0.0; spec.state_count() * ACTION_COUNT];
        let s = spec.state_index(&obs(0.5, 0.5));
        q[s * ACTION_COUNT + 1] = 1.0; // up_right
        let mut policy = QTablePolicy::new(spec.clone(), q).unwrap();
        let first = policy.act(&obs(0.5, 0.5));
        assert!(first.left > first.right);
        // For the rest of the 25 steps the held action ignores the (now different) row...
        let elsewhere = obs(-0.5, -0.5);
        for _ in 1..25 {
            assert_eq!(policy.act(&elsewhere), first);
        }
        // ...and the 26th decides again, from the row it sees (all zeros: action 0, up).
        let next = policy.act(&elsewhere);
        assert_ne!(next, first);
        assert_eq!(next, spec.actions.thrusts(0, &elsewhere));
    }

    #[test]
    fn wrong_shapes_are_refused() {
        let spec = QTableSpec::default();
        assert!(QTablePolicy::new(spec.clone(), vec![0.0; 10]).is_err());
        let mut q = vec![0.0; 2401 * 9];
        q[7] = f64::NAN;
        assert!(QTablePolicy::new(spec.clone(), q).is_err());
        let bad = QTableSpec {
            dx_edges_m: vec![0.1, 0.0],
            ..spec.clone()
        };
        assert!(bad.validate().is_err());
        let repeated = QTableSpec {
            dx_edges_m: vec![0.1, 0.1],
            ..spec
        };
        assert!(repeated.validate().is_err(), "edges strictly increase");
    }
}
