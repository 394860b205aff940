//! Flight telemetry to rerun: a recording file (`.rrd`) or a live viewer.
//!
//! Every recording carries its layout ([`layout`], a rerun blueprint): the world large, the
//! thrusts, pitch and distance stacked beside it, the events below; a training recording adds
//! its learning curve. Entity paths:
//! - `world/bounds`: the screen (static); `world/drone`: the drone as a box rotated by its
//!   pitch, with `world/drone/thrust` its thrust vector; `world/trail`: the recent path;
//!   `world/waypoints`: the mission, reached green / current orange / ahead grey. From a
//!   disturbed sim, `world/truth`: the true drone in grey beside the believed one, and
//!   `world/truth/wind`: the wind as an arrow from it (0.5 m drawn per m/s).
//! - `plots/thrust/left`, `plots/thrust/right`, `plots/pitch_rad`, `plots/pitch_rate_radps`,
//!   `plots/distance_m` (to the current target).
//! - `events`: mission events and STATUSTEXTs; `policy`: the policy in use.
//! - `curve/hits`, `curve/reward`, `curve/exploration` (the trainer's learning curves, on the
//!   `iteration` timeline).
//!
//! Time: the `sim_time` timeline (seconds of sim time).
//!
//! The autopilot and the trainer record flights through [`FlightLog`]; whatever else a
//! program records (the trainer's learning curves) goes on the same [`FlightLog::stream`].

use std::collections::VecDeque;

use nalgebra::{Isometry2, Point2, Vector2};
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::{Color, RecordingStream, RecordingStreamBuilder};
use vehicle_sim::{State, Target, Thrusts, World};

pub use rerun::RecordingStreamError;

/// Half sizes of the drawn drone, m (the seed's sprite is about this wide).
const BODY_HALF_WIDTH_M: f32 = 0.06;
const BODY_HALF_HEIGHT_M: f32 = 0.012;
/// Trail length, logged positions.
const TRAIL_POINTS: usize = 400;
/// A trail point every this many steps.
const TRAIL_EVERY: u64 = 5;

/// The body frame in the sim plane: at the drone, rotated clockwise by the pitch, so its up
/// axis is the thrust direction (sin p, cos p).
fn sim_from_body(state: &State) -> Isometry2<f32> {
    Isometry2::new(
        Vector2::new(state.x_m as f32, state.y_m as f32),
        -(state.pitch_rad as f32),
    )
}

/// The drawn body's closed outline in the sim plane.
fn body_outline(sim_from_body: &Isometry2<f32>) -> [(f32, f32); 5] {
    [
        (-1.0, -1.0),
        (1.0, -1.0),
        (1.0, 1.0),
        (-1.0, 1.0),
        (-1.0, -1.0),
    ]
    .map(|(a, b)| {
        let p = sim_from_body * Point2::new(a * BODY_HALF_WIDTH_M, b * BODY_HALF_HEIGHT_M);
        (p.x, p.y)
    })
}

/// Where the telemetry goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// Write a `.rrd` recording.
    Save(std::path::PathBuf),
    /// Stream to a viewer (`rerun+http://HOST:PORT/proxy`).
    Connect(String),
}

/// The default address of a local viewer (`rerun` started without arguments).
pub const DEFAULT_VIEWER: &str = "rerun+http://127.0.0.1:9876/proxy";

/// What a recording shows besides the flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A flight (the autopilot, `trainer eval`).
    Flight,
    /// A flight and a learning curve (`trainer train`).
    Training,
}

/// The layout a recording opens with: the world view large (drone, trail, waypoints, bounds),
/// thrusts, pitch and distance to the target stacked beside it, mission events and the policy
/// below; with [`Layout::Training`] the learning curve beside the world.
pub fn layout(layout: Layout) -> Blueprint {
    let world: ContainerLike = Spatial2DView::new("world").with_origin("/world").into();
    let plots: ContainerLike = Vertical::new([
        TimeSeriesView::new("thrust")
            .with_origin("/plots/thrust")
            .into(),
        TimeSeriesView::new("distance to the target, m")
            .with_origin("/plots/distance_m")
            .into(),
        TimeSeriesView::new("pitch, rad and rad/s")
            .with_origin("/plots")
            .with_contents(["/plots/pitch_rad", "/plots/pitch_rate_radps"])
            .into(),
    ])
    .into();
    let mut top = vec![world, plots];
    let mut shares = vec![3.0, 2.0];
    if layout == Layout::Training {
        let curve = TimeSeriesView::new("learning curve").with_origin("/curve");
        top.push(curve.into());
        shares.push(2.0);
    }
    let log = TextLogView::new("events")
        .with_origin("/")
        .with_contents(["/events", "/policy"]);
    let root = Vertical::new([
        Horizontal::new(top).with_column_shares(shares).into(),
        log.into(),
    ])
    .with_row_shares([4.0, 1.0]);
    // The side panels collapsed, the time panel kept small: the views get the window.
    Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed))
}

/// Status of a waypoint for colouring.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaypointStatus {
    Reached,
    Current,
    Ahead,
}

/// Logs a flight, step by step.
#[derive(Debug)]
pub struct FlightLog {
    rec: RecordingStream,
    trail: VecDeque<(f32, f32)>,
    steps: u64,
}

fn color(status: WaypointStatus) -> Color {
    match status {
        WaypointStatus::Reached => Color::from_rgb(60, 180, 75),
        WaypointStatus::Current => Color::from_rgb(245, 130, 48),
        WaypointStatus::Ahead => Color::from_rgb(150, 150, 150),
    }
}

impl FlightLog {
    /// Opens the sink with the flight's layout; `application_id` names the recording
    /// ("learning_to_fly_autopilot").
    pub fn open(
        application_id: &'static str,
        sink: &Sink,
        world: &World,
    ) -> Result<Self, RecordingStreamError> {
        Self::open_with(application_id, sink, world, Layout::Flight)
    }

    /// [`FlightLog::open`] with another layout.
    pub fn open_with(
        application_id: &'static str,
        sink: &Sink,
        world: &World,
        layout: Layout,
    ) -> Result<Self, RecordingStreamError> {
        let builder =
            RecordingStreamBuilder::new(application_id).with_blueprint(self::layout(layout));
        let rec = match sink {
            Sink::Save(path) => builder.save(path)?,
            Sink::Connect(url) => builder.connect_grpc_opts(url.clone())?,
        };
        let (x0, x1, y0, y1) = (
            world.x_min_m as f32,
            world.x_max_m as f32,
            world.y_min_m as f32,
            world.y_max_m as f32,
        );
        let bounds = rerun::LineStrips2D::new([rerun::components::LineStrip2D::from_iter([
            (x0, y0),
            (x1, y0),
            (x1, y1),
            (x0, y1),
            (x0, y0),
        ])])
        .with_colors([Color::from_rgb(90, 90, 90)]);
        log_quietly(rec.log_static("world/bounds", &bounds));
        Ok(Self {
            rec,
            trail: VecDeque::with_capacity(TRAIL_POINTS),
            steps: 0,
        })
    }

    /// The state after a step, the thrusts that made it and the target chased.
    pub fn step(&mut self, time_secs: f64, state: &State, thrusts: Thrusts, target: Target) {
        self.rec.set_duration_secs("sim_time", time_secs);
        let (x, y) = (state.x_m as f32, state.y_m as f32);
        let sim_from_body = sim_from_body(state);
        let thrust_axis = sim_from_body * Vector2::y();
        let body = rerun::LineStrips2D::new([rerun::components::LineStrip2D::from_iter(
            body_outline(&sim_from_body),
        )])
        .with_colors([Color::from_rgb(30, 100, 220)]);
        log_quietly(self.rec.log("world/drone", &body));
        let total = (thrusts.left + thrusts.right) as f32 * 0.1;
        let arrow = rerun::Arrows2D::from_vectors([(thrust_axis.x * total, thrust_axis.y * total)])
            .with_origins([(x, y)])
            .with_colors([Color::from_rgb(220, 50, 50)]);
        log_quietly(self.rec.log("world/drone/thrust", &arrow));
        if self.steps.is_multiple_of(TRAIL_EVERY) {
            if self.trail.len() == TRAIL_POINTS {
                self.trail.pop_front();
            }
            self.trail.push_back((x, y));
            let trail = rerun::LineStrips2D::new([rerun::components::LineStrip2D::from_iter(
                self.trail.iter().copied(),
            )])
            .with_colors([Color::from_unmultiplied_rgba(30, 100, 220, 120)]);
            log_quietly(self.rec.log("world/trail", &trail));
        }
        self.steps += 1;
        let distance = ((target.x_m - state.x_m).powi(2) + (target.y_m - state.y_m).powi(2)).sqrt();
        for (path, value) in [
            ("plots/thrust/left", thrusts.left),
            ("plots/thrust/right", thrusts.right),
            ("plots/pitch_rad", state.pitch_rad),
            ("plots/pitch_rate_radps", state.pitch_velocity_radps),
            ("plots/distance_m", distance),
        ] {
            log_quietly(self.rec.log(path, &rerun::Scalars::single(value)));
        }
    }

    /// A disturbed sim's ground truth: the true drone (grey, beside `world/drone`, which is
    /// what the autopilot believes) and the wind.
    pub fn truth(&mut self, time_secs: f64, state: &State, wind_mps: [f64; 2]) {
        self.rec.set_duration_secs("sim_time", time_secs);
        let body = rerun::LineStrips2D::new([rerun::components::LineStrip2D::from_iter(
            body_outline(&sim_from_body(state)),
        )])
        .with_colors([Color::from_rgb(120, 120, 120)]);
        log_quietly(self.rec.log("world/truth", &body));
        let wind = rerun::Arrows2D::from_vectors([(
            (wind_mps[0] * 0.5) as f32,
            (wind_mps[1] * 0.5) as f32,
        )])
        .with_origins([(state.x_m as f32, state.y_m as f32)])
        .with_colors([Color::from_rgb(60, 170, 190)]);
        log_quietly(self.rec.log("world/truth/wind", &wind));
    }

    /// The mission's waypoints with their radii and status.
    pub fn waypoints(&self, time_secs: f64, waypoints: &[(Target, f64, WaypointStatus)]) {
        self.rec.set_duration_secs("sim_time", time_secs);
        let points = rerun::Points2D::new(
            waypoints
                .iter()
                .map(|(t, _, _)| (t.x_m as f32, t.y_m as f32)),
        )
        .with_radii(waypoints.iter().map(|(_, r, _)| *r as f32))
        .with_colors(waypoints.iter().map(|(_, _, s)| color(*s)))
        .with_labels((0..waypoints.len()).map(|i| i.to_string()));
        log_quietly(self.rec.log("world/waypoints", &points));
    }

    /// A mission event or status message.
    pub fn event(&self, time_secs: f64, level: &str, text: &str) {
        self.rec.set_duration_secs("sim_time", time_secs);
        log_quietly(
            self.rec
                .log("events", &rerun::TextLog::new(text).with_level(level)),
        );
    }

    /// The policy now flying.
    pub fn policy(&self, time_secs: f64, description: &str) {
        self.rec.set_duration_secs("sim_time", time_secs);
        log_quietly(self.rec.log("policy", &rerun::TextLog::new(description)));
    }

    /// The recording itself, for what else a program logs beside the flight.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Sends what is buffered (the file or the viewer has everything logged so far).
    pub fn flush(&self) {
        if let Err(error) = self.rec.flush_blocking() {
            tracing_warn(&format!("rerun flush failed: {error}"));
        }
    }
}

impl Drop for FlightLog {
    fn drop(&mut self) {
        self.flush();
    }
}

/// Telemetry must never stop a flight: a failed log call is reported and dropped.
pub fn log_quietly(result: Result<(), RecordingStreamError>) {
    if let Err(error) = result {
        tracing_warn(&format!("rerun log failed: {error}"));
    }
}

fn tracing_warn(text: &str) {
    tracing::warn!("{text}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_is_drawn_where_the_drone_is_and_tilted_with_the_thrust() {
        let level = State {
            x_m: 0.2,
            y_m: -0.1,
            ..State::START
        };
        let outline = body_outline(&sim_from_body(&level));
        assert!((outline[0].0 - (0.2 - BODY_HALF_WIDTH_M)).abs() < 1e-6);
        assert!((outline[2].1 - (-0.1 + BODY_HALF_HEIGHT_M)).abs() < 1e-6);
        assert_eq!(outline[0], outline[4], "closed");
        let tilted = State {
            pitch_rad: 0.5,
            ..State::START
        };
        let thrust = sim_from_body(&tilted) * Vector2::y();
        assert!((thrust.x - 0.5f32.sin()).abs() < 1e-6 && (thrust.y - 0.5f32.cos()).abs() < 1e-6);
    }
}
