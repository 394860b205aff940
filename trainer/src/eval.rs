//! The benchmark: 120 s of flight (12,000 steps at the seed's dt), targets consumed in order,
//! score = targets hit.

use std::fmt::Write as _;

use policy::{BatchPolicy, Observation, Policy};
use serde::{Deserialize, Serialize};
use vehicle_sim::disturbance::Truth;
use vehicle_sim::estimator::Estimate;
use vehicle_sim::{Disturbances, SimConfig, State, Target};

use crate::flight::{DelayLine, Flight, Flights, Step};

/// How a benchmark flight is run. Defaults are the report's test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSettings {
    /// Flight length, s. Default 120 (the report's two minutes).
    pub duration_secs: f64,
    /// Farther than this from the origin, m, the flight counts as diverged. Default 10 (more
    /// than ten screen widths: nothing comes back from there with thrust in [0, 1]).
    pub divergence_radius_m: f64,
    /// Upcoming targets each observation carries besides the current one, as the autopilot
    /// feeds them from the mission (at most 8; a policy reads what its file asks for).
    /// Default 8, what the autopilot feeds; 0 is the report's setting (the current target only;
    /// a look-ahead feature then reads the current target).
    pub look_ahead: usize,
    /// The state the flight starts from. Default: none, the seed's start (at rest at home).
    /// Given, a flight replays a SITL mission exactly from the state the autopilot logged when
    /// it started it (`mission flown from ... --start-state X,Y,VX,VY,PITCH,PITCH_RATE`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_state: Option<State>,
    /// Once the set is used up, hold at its last target (as the autopilot holds at a
    /// mission's last waypoint, and feeds it as the end of the look-ahead) instead of going
    /// to the origin (the seed's rule). Default false; true replays a short SITL mission to
    /// its end.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub hold_at_last: bool,
    /// With disturbances, the sim step the flight joins them at (its wind, noise and bias
    /// streams as that many steps left them), and with it `start_state` is the true state.
    /// Default 0: the flight's start is the disturbances' start. The autopilot logs it with
    /// the mission's start (`--disturbance-step K`).
    #[serde(skip_serializing_if = "is_zero")]
    pub disturbance_step: u64,
    /// With motor lag, each motor's lagged command at the start (fraction of full thrust).
    /// Default: none, the hover command (0.5, 0.5). The autopilot logs it with the mission's
    /// start (`--start-motors L,R`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_motors: Option<[f64; 2]>,
    /// With noisy sensors, the estimator's mean and covariance at the start. Default: none,
    /// a fresh filter at the first reading. The autopilot logs it with the mission's start
    /// (`--start-estimate`, 44 numbers); not a config field.
    #[serde(skip)]
    pub start_estimate: Option<Estimate>,
    /// Fly noisy sensors' readings as they come, without the estimator (as an autopilot
    /// without `--sensors` does). Default false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub raw_readings: bool,
}

fn is_zero(value: &u64) -> bool {
    *value == 0
}

impl Default for EvalSettings {
    fn default() -> Self {
        Self {
            duration_secs: 120.0,
            divergence_radius_m: 10.0,
            look_ahead: policy::MAX_LOOK_AHEAD,
            start_state: None,
            hold_at_last: false,
            disturbance_step: 0,
            start_motors: None,
            start_estimate: None,
            raw_readings: false,
        }
    }
}

/// What one benchmark flight measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightReport {
    /// Targets hit: the score.
    pub hits: usize,
    /// Model steps flown.
    pub steps: u64,
    /// Flight length, s.
    pub duration_secs: f64,
    /// Time spent off the screen (outside the world bounds), s.
    pub out_of_bounds_secs: f64,
    /// Time of the last hit divided by the hits, s; `None` without hits.
    pub mean_secs_per_hit: Option<f64>,
    /// True when the drone went farther than `divergence_radius_m` or its state stopped being
    /// finite.
    pub diverged: bool,
    /// True when every target of the set was hit before the time ran out.
    pub targets_exhausted: bool,
    /// Step index (0-based) of each hit, in order.
    pub hit_steps: Vec<u64>,
    /// How much the commands move: the mean |change| of each propeller's command from one
    /// step to the next, as a fraction of full thrust (0: constant thrust; 1: full on/off
    /// every step).
    pub thrust_change_per_step: f64,
    /// Share of propeller-steps commanded at a limit: within [`SATURATION_MARGIN`] of 0 or of
    /// full thrust (a sigmoid output never reaches either exactly).
    pub saturated_share: f64,
    /// The state after the last step.
    pub final_state: State,
    /// With disturbances: of the hits (judged on the reported state, as an autopilot judges
    /// them), those whose true state was inside the radius too. `None` when calm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hits_in_truth: Option<usize>,
}

impl FlightReport {
    /// The JSON object `trainer eval --json` prints (and `learning_to_fly.evaluate` returns):
    /// what was flown (`policy` as given, its kind, the target set's label and size), then the
    /// report.
    pub fn to_json(
        &self,
        policy: &str,
        policy_kind: &str,
        targets: &str,
        target_count: usize,
    ) -> serde_json::Value {
        serde_json::json!({
            "policy": policy,
            "policy_kind": policy_kind,
            "targets": targets,
            "target_count": target_count,
            "hits": self.hits,
            "out_of_bounds_secs": self.out_of_bounds_secs,
            "mean_secs_per_hit": self.mean_secs_per_hit,
            "diverged": self.diverged,
            "targets_exhausted": self.targets_exhausted,
            "duration_secs": self.duration_secs,
            "steps": self.steps,
            "hit_steps": self.hit_steps,
            "thrust_change_per_step": self.thrust_change_per_step,
            "saturated_share": self.saturated_share,
            "final_state": self.final_state,
        })
        .tap_truth(self.hits_in_truth)
    }
}

/// Adds `hits_in_truth` to a report's JSON when there is one, so a calm flight's JSON is what
/// it always was.
trait TapTruth {
    fn tap_truth(self, hits_in_truth: Option<usize>) -> Self;
}

impl TapTruth for serde_json::Value {
    fn tap_truth(mut self, hits_in_truth: Option<usize>) -> Self {
        if let Some(hits) = hits_in_truth {
            self["hits_in_truth"] = hits.into();
        }
        self
    }
}

/// A flight's report with what was flown, as `trainer eval` prints it: [`Self::to_json`]
/// for `--json`, [`std::fmt::Display`] for text.
#[derive(Debug, Clone, Copy)]
pub struct EvalSummary<'a> {
    pub report: &'a FlightReport,
    /// The policy as given (`heuristic` or a path).
    pub policy: &'a str,
    /// The policy's kind, [`Policy::name`].
    pub policy_kind: &'a str,
    /// The target set's label (its path).
    pub targets: &'a str,
    pub target_count: usize,
    pub settings: &'a EvalSettings,
    /// The world's disturbances (printed unless calm).
    pub disturbances: &'a Disturbances,
}

impl EvalSummary<'_> {
    /// [`FlightReport::to_json`], and `start_state` and `hold_at_last` when they were given.
    pub fn to_json(&self) -> serde_json::Value {
        let mut out = self.report.to_json(
            self.policy,
            self.policy_kind,
            self.targets,
            self.target_count,
        );
        if let Some(start) = self.settings.start_state {
            out["start_state"] = serde_json::json!(start);
        }
        if self.settings.hold_at_last {
            out["hold_at_last"] = true.into();
        }
        if !self.disturbances.is_calm() {
            out["disturbances"] = serde_json::json!(self.disturbances);
            if self.settings.disturbance_step > 0 {
                out["disturbance_step"] = self.settings.disturbance_step.into();
            }
            if let Some(motors) = self.settings.start_motors {
                out["start_motors"] = serde_json::json!(motors);
            }
            if self.disturbances.senses_noisily() {
                out["estimator"] = (!self.settings.raw_readings).into();
            }
        }
        out
    }
}

impl std::fmt::Display for EvalSummary<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let report = self.report;
        writeln!(
            f,
            "policy:             {} ({})",
            self.policy, self.policy_kind
        )?;
        writeln!(
            f,
            "targets:            {} ({} targets)",
            self.targets, self.target_count
        )?;
        if let Some(start) = self.settings.start_state {
            let values = start.to_array().map(|v| v.to_string()).join(",");
            writeln!(
                f,
                "start state:        {values} (x, y m; velocity m/s; pitch rad, rad/s)"
            )?;
        }
        if self.settings.hold_at_last {
            writeln!(f, "after the last:     holds there (--hold-at-last)")?;
        }
        writeln!(
            f,
            "duration:           {:.2} s ({} steps)",
            report.duration_secs, report.steps
        )?;
        if !self.disturbances.is_calm() {
            writeln!(
                f,
                "disturbances:       seed {} (wind, motors, sensors, vehicle as --json prints)",
                self.disturbances.seed
            )?;
        }
        writeln!(f, "hits:               {}", report.hits)?;
        if let Some(truth) = report.hits_in_truth {
            writeln!(
                f,
                "hits in truth:      {truth} (the rest reported inside, truly not)"
            )?;
        }
        writeln!(f, "out of bounds:      {:.2} s", report.out_of_bounds_secs)?;
        match report.mean_secs_per_hit {
            Some(secs) => writeln!(f, "mean time per hit:  {secs:.2} s")?,
            None => writeln!(f, "mean time per hit:  - (no hits)")?,
        }
        writeln!(
            f,
            "diverged:           {}",
            if report.diverged { "yes" } else { "no" }
        )?;
        writeln!(
            f,
            "thrust activity:    {:.4} mean |change| per step, {:.1}% of commands at 0 or 1",
            report.thrust_change_per_step,
            report.saturated_share * 100.0
        )?;
        if report.targets_exhausted {
            writeln!(f, "note: every target of the set was hit; use a longer set")?;
        }
        Ok(())
    }
}

/// Number of model steps in `duration_secs` (12,000 for 120 s at dt 0.01).
pub fn step_count(duration_secs: f64, dt_secs: f64) -> u64 {
    (duration_secs / dt_secs).round().max(0.0) as u64
}

/// Flies `policy` from the seed's start state (or `settings.start_state`) through `targets`,
/// as the seed does: act on the current state and target, step, then test the hit. Once every
/// target is hit the policy aims at the origin, like the seed (or holds at the last target,
/// `settings.hold_at_last`).
pub fn fly<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    targets: &[Target],
    settings: &EvalSettings,
) -> FlightReport {
    fly_observed(policy, sim, targets, settings, |_| {})
}

/// [`fly`], and every decision as CSV: a `step` column (0-based) and
/// [`policy::observation::DECISION_COLUMNS`], one line per step, each number exact
/// ([`Observation::decision_text`]; the autopilot traces the same text per sim state).
pub fn fly_with_decisions<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    targets: &[Target],
    settings: &EvalSettings,
) -> (FlightReport, String) {
    let mut csv = format!("step,{}\n", policy::observation::DECISION_COLUMNS.join(","));
    let report = fly_observed(policy, sim, targets, settings, |record| {
        let seen = Observation::new(record.acted_on, record.target);
        // Writing to a String cannot fail.
        let _ = writeln!(
            csv,
            "{},{}",
            record.index,
            seen.decision_text(record.thrusts)
        );
    });
    (report, csv)
}

/// One step of a benchmark flight, for observers (telemetry, plots).
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    /// Step index (0-based); the state is after it.
    pub index: u64,
    /// The true state after the step.
    pub state: State,
    /// The state the policy acted on (before the step; what the vehicle reported).
    pub acted_on: State,
    pub thrusts: vehicle_sim::Thrusts,
    /// The target chased during the step.
    pub target: Target,
    /// Targets hit so far, this step's included.
    pub hits: usize,
}

/// The flight [`fly`] flies: its look-ahead, its end and its start from `settings`; the
/// estimated wind given when the policy `reads_wind`.
pub(crate) fn flight_for<'a>(
    sim: &'a SimConfig,
    targets: &'a [Target],
    settings: &EvalSettings,
    reads_wind: bool,
) -> Flight<'a> {
    let mut flight = Flight::new(sim, targets, 0)
        .with_look_ahead(settings.look_ahead)
        .estimating_wind(reads_wind);
    if settings.hold_at_last {
        flight = flight.holding_at_last();
    }
    if let Some(start) = settings.start_state {
        flight = flight.starting_from(start, DelayLine::new(0, start));
    }
    if settings.disturbance_step > 0
        || settings.start_motors.is_some()
        || settings.start_estimate.is_some()
    {
        let mut truth = Truth::at_rest(settings.start_state.unwrap_or(State::START));
        if let Some(motors) = settings.start_motors {
            truth.motors = motors;
        }
        flight = flight.joining_at(settings.disturbance_step, truth, settings.start_estimate);
    }
    if settings.raw_readings {
        flight = flight.without_estimator();
    }
    flight
}

/// [`fly`], calling `observe` after every step.
pub fn fly_observed<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    targets: &[Target],
    settings: &EvalSettings,
    mut observe: impl FnMut(&StepRecord),
) -> FlightReport {
    let mut scoring = Scoring::new(sim, settings);
    policy.reset();
    let mut flight = flight_for(sim, targets, settings, policy.reads_wind());
    for index in 0..scoring.steps {
        let seen = flight.observe();
        let acted_on = seen.state;
        let thrusts = policy.act(seen);
        let step = flight.advance(thrusts);
        let state = flight.state();
        let flying = scoring.record(index, &step, &state);
        observe(&StepRecord {
            index,
            state,
            acted_on,
            thrusts: step.thrusts,
            target: step.target,
            hits: flight.hits(),
        });
        if !flying {
            break;
        }
    }
    scoring.report(&flight)
}

/// [`fly`] of one policy through several target sets at once: the flights in lockstep, one
/// batched pass a step, where the policy has one ([`Policy::batched`]: the networks) and
/// there are at least [`LOCKSTEP_FROM`] sets; else one flight after another. Each report is
/// the one [`fly`] gives for that set, bit for bit, either way.
pub fn fly_sets<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    sets: &[&[Target]],
    settings: &EvalSettings,
) -> Vec<FlightReport> {
    let batch = (sets.len() >= LOCKSTEP_FROM)
        .then(|| policy.batched(sets.len()))
        .flatten();
    match batch {
        Some(mut batch) => fly_lockstep(batch.as_mut(), sim, sets, settings),
        None => sets
            .iter()
            .map(|targets| fly(policy, sim, targets, settings))
            .collect(),
    }
}

/// Sets from which [`fly_sets`] flies a network in lockstep: more than half a group of
/// [`policy::batch::LANES`]. A group's pass costs about four single passes (the activations
/// of all eight lanes are computed whatever fills them), so with fewer flights the single
/// passes one after another are as fast (`trainer eval` of `distilled.json` on 3, 4 and 12
/// sets).
pub const LOCKSTEP_FROM: usize = policy::batch::LANES / 2 + 1;

/// [`fly`] of `policy`'s lanes, lane `l` through `sets[l]`, in lockstep ([`Flights`]); a
/// flight whose state stops being finite stops there while the others fly on.
pub fn fly_lockstep<P: BatchPolicy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    sets: &[&[Target]],
    settings: &EvalSettings,
) -> Vec<FlightReport> {
    assert_eq!(policy.lanes(), sets.len(), "a lane per target set");
    policy.reset();
    let reads_wind = policy.reads_wind();
    let mut flights = Flights::new(
        sets.iter()
            .map(|targets| flight_for(sim, targets, settings, reads_wind))
            .collect(),
    );
    let mut scorings = vec![Scoring::new(sim, settings); sets.len()];
    let mut ended = Vec::new();
    for index in 0..scorings[0].steps {
        flights.step(policy, |lane, _, step| {
            if !scorings[lane].record(index, &step, &step.state) {
                ended.push(lane);
            }
        });
        for lane in ended.drain(..) {
            flights.stop(lane);
        }
        if !flights.any_flying() {
            break;
        }
    }
    scorings
        .into_iter()
        .enumerate()
        .map(|(lane, scoring)| scoring.report(flights.flight(lane)))
        .collect()
}

/// What a benchmark flight tallies step by step, for its [`FlightReport`].
#[derive(Debug, Clone)]
struct Scoring {
    /// Steps the flight lasts.
    steps: u64,
    dt_secs: f64,
    divergence_radius_sq: f64,
    out_of_bounds_steps: u64,
    diverged: bool,
    hit_steps: Vec<u64>,
    activity: ThrustActivity,
}

impl Scoring {
    fn new(sim: &SimConfig, settings: &EvalSettings) -> Self {
        let dt_secs = sim.model.dt_secs;
        Self {
            steps: step_count(settings.duration_secs, dt_secs),
            dt_secs,
            divergence_radius_sq: settings.divergence_radius_m * settings.divergence_radius_m,
            out_of_bounds_steps: 0,
            diverged: false,
            hit_steps: Vec::new(),
            activity: ThrustActivity::default(),
        }
    }

    /// Tallies step `index`, after which the drone is at `state`; false when nothing more
    /// can happen (the state is not finite: the rest of the flight counts as off screen).
    #[inline(always)]
    fn record(&mut self, index: u64, step: &Step, state: &State) -> bool {
        self.activity.add(step.thrusts);
        if step.hit {
            self.hit_steps.push(index);
        }
        if !step.in_bounds {
            self.out_of_bounds_steps += 1;
        }
        if !state.is_finite() {
            self.diverged = true;
            self.out_of_bounds_steps += self.steps - index - 1;
            return false;
        }
        self.diverged |= state.x_m * state.x_m + state.y_m * state.y_m > self.divergence_radius_sq;
        true
    }

    fn report(self, flight: &Flight) -> FlightReport {
        let hits = flight.hits();
        let dt_secs = self.dt_secs;
        FlightReport {
            hits,
            steps: self.steps,
            duration_secs: self.steps as f64 * dt_secs,
            out_of_bounds_secs: self.out_of_bounds_steps as f64 * dt_secs,
            mean_secs_per_hit: self
                .hit_steps
                .last()
                .map(|&last| (last + 1) as f64 * dt_secs / hits as f64),
            diverged: self.diverged,
            targets_exhausted: flight.is_exhausted(),
            hit_steps: self.hit_steps,
            thrust_change_per_step: self.activity.change_per_step(),
            saturated_share: self.activity.saturated_share(),
            final_state: flight.state(),
            hits_in_truth: flight.truth_hits(),
        }
    }
}

/// How close to 0 or to full thrust a command counts as saturated, fraction of full thrust.
pub const SATURATION_MARGIN: f64 = 0.01;

/// The thrust activity a policy may fly with: mean |change| of a propeller's command per
/// 10 ms step, fraction of full thrust. 0.01 is an average sweep of one full range per second;
/// a small propeller's motor (time constant about 50 ms, full range in about 3 of them) slews
/// six or more full ranges per second, so the mean leaves that much room for the bursts
/// around it. A policy above it asks for thrust changes a motor would smooth away.
pub const THRUST_CHANGE_BOUND: f64 = 0.01;

/// Running sums for [`FlightReport::thrust_change_per_step`] and
/// [`FlightReport::saturated_share`], over the commands as flown (clamped to [0, 1]).
#[derive(Debug, Default, Clone)]
pub(crate) struct ThrustActivity {
    last: Option<[f64; 2]>,
    change_sum: f64,
    changes: u64,
    saturated: u64,
    commands: u64,
}

impl ThrustActivity {
    #[inline]
    pub(crate) fn add(&mut self, thrusts: vehicle_sim::Thrusts) {
        let (flown, _) = thrusts.clamped();
        let now = [flown.left, flown.right];
        if let Some(last) = self.last {
            self.change_sum += (now[0] - last[0]).abs() + (now[1] - last[1]).abs();
            self.changes += 2;
        }
        self.saturated += now
            .iter()
            .filter(|&&u| u <= SATURATION_MARGIN || u >= 1.0 - SATURATION_MARGIN)
            .count() as u64;
        self.commands += 2;
        self.last = Some(now);
    }

    pub(crate) fn change_per_step(&self) -> f64 {
        if self.changes == 0 {
            0.0
        } else {
            self.change_sum / self.changes as f64
        }
    }

    pub(crate) fn saturated_share(&self) -> f64 {
        if self.commands == 0 {
            0.0
        } else {
            self.saturated as f64 / self.commands as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use policy::Heuristic;
    use vehicle_sim::targets::{TargetArea, generate};

    #[test]
    fn the_report_test_is_twelve_thousand_steps() {
        assert_eq!(step_count(120.0, 0.01), 12_000);
    }

    #[test]
    fn same_flight_twice_is_bit_identical() {
        let sim = SimConfig::default();
        let targets = generate(3, 100, TargetArea::default());
        let settings = EvalSettings::default();
        let a = fly(&mut Heuristic::default(), &sim, &targets, &settings);
        let b = fly(&mut Heuristic::default(), &sim, &targets, &settings);
        assert_eq!(a.hit_steps, b.hit_steps);
        assert_eq!(
            a.final_state.to_array().map(f64::to_bits),
            b.final_state.to_array().map(f64::to_bits)
        );
    }

    /// Lockstep flights whose state stops being finite (here a start no model step survives)
    /// stop there, counted as `fly` counts them: diverged, the rest of the flight off screen.
    /// (Flights stopping at different steps: `trainer/tests/batched.rs`.)
    #[test]
    fn lockstep_flights_that_break_down_end_as_alone() {
        let sim = SimConfig::default();
        // Nine sets: eight flights stepped side by side, and one alone.
        let sets: Vec<Vec<Target>> = (1..10)
            .map(|seed| generate(seed, 50, TargetArea::default()))
            .collect();
        let sets: Vec<&[Target]> = sets.iter().map(Vec::as_slice).collect();
        let settings = EvalSettings {
            duration_secs: 10.0,
            start_state: Some(State {
                pitch_rad: f64::NAN,
                ..State::START
            }),
            ..EvalSettings::default()
        };
        let pilots = vec![Heuristic::default(); sets.len()];
        let together = fly_lockstep(&mut policy::EachAlone::new(pilots), &sim, &sets, &settings);
        for (report, set) in together.iter().zip(&sets) {
            let alone = fly(&mut Heuristic::default(), &sim, set, &settings);
            assert_eq!(
                format!("{report:?}"),
                format!("{alone:?}"),
                "NaN is not equal to itself: compared as text"
            );
            assert!(report.diverged && !report.final_state.is_finite());
            assert_eq!(report.out_of_bounds_secs, alone.out_of_bounds_secs);
        }
    }

    #[test]
    fn targets_at_the_start_are_hit_on_the_first_step() {
        let sim = SimConfig::default();
        let targets = [Target::new(0.0, 0.0), Target::new(0.01, 0.0)];
        let settings = EvalSettings {
            duration_secs: 1.0,
            ..EvalSettings::default()
        };
        let report = fly(&mut Heuristic::default(), &sim, &targets, &settings);
        assert_eq!(report.hit_steps, vec![0, 1]);
        assert!(report.targets_exhausted);
        assert_eq!(report.out_of_bounds_secs, 0.0);
        assert!(!report.diverged);
    }

    /// What a disturbed SITL replay relies on offline: the flight joined at step k from the
    /// truth there (`disturbance_step`, `start_state`, `start_motors`) flies on as the whole
    /// flight does, for every preset; and a calm world's report has no truth count.
    #[test]
    fn a_disturbed_flight_joined_midway_flies_on_as_the_whole_flight() {
        let targets = generate(4, 100, TargetArea::default());
        let join_at = 1_234u64;
        for name in vehicle_sim::disturbance::PRESETS {
            let sim = SimConfig {
                disturbances: Disturbances::preset(name).unwrap().with_seed(3),
                ..SimConfig::default()
            };
            let whole = EvalSettings {
                duration_secs: 30.0,
                ..EvalSettings::default()
            };
            let mut truth_at_join = None;
            let mut motors_at_join = None;
            let mut estimate_at_join = None;
            let mut hits_before = 0;
            let mut policy = Heuristic::default();
            let report = {
                let mut flight = flight_for(&sim, &targets, &whole, false);
                let mut hit_steps = Vec::new();
                for index in 0..3_000u64 {
                    if index == join_at {
                        truth_at_join = Some(flight.state());
                        motors_at_join = flight.disturbance().map(|d| d.truth().motors);
                        estimate_at_join = flight.estimator().map(|e| *e.estimate());
                        hits_before = flight.hits();
                    }
                    let thrusts = policy.act(flight.observe());
                    if flight.advance(thrusts).hit && index >= join_at {
                        hit_steps.push(index - join_at);
                    }
                }
                hit_steps
            };
            // The joined flight chases the targets the whole one had left.
            let rest = &targets[hits_before..];
            let joined = fly(
                &mut Heuristic::default(),
                &sim,
                rest,
                &EvalSettings {
                    duration_secs: (3_000 - join_at) as f64 * 0.01,
                    start_state: truth_at_join,
                    disturbance_step: join_at,
                    start_motors: motors_at_join,
                    start_estimate: estimate_at_join,
                    ..EvalSettings::default()
                },
            );
            assert_eq!(joined.hit_steps, report, "{name}");
            assert_eq!(joined.hits_in_truth.is_some(), name != "calm", "{name}");
        }
    }

    #[test]
    fn thrust_activity_counts_changes_and_limits() {
        use vehicle_sim::Thrusts;
        let mut activity = ThrustActivity::default();
        assert_eq!(
            (activity.change_per_step(), activity.saturated_share()),
            (0.0, 0.0)
        );
        // Full on/off every step on the left, constant half on the right.
        for step in 0..4 {
            let left = if step % 2 == 0 { 1.0 } else { 0.0 };
            activity.add(Thrusts::new(left, 0.5));
        }
        // 3 changes of 1 on the left, 3 of 0 on the right: 3 / 6.
        assert_eq!(activity.change_per_step(), 0.5);
        assert_eq!(activity.saturated_share(), 0.5);
        // Commands are counted as flown: 7 is full thrust, NaN none; 0.995 is at the limit,
        // 0.98 is not.
        let mut clamped = ThrustActivity::default();
        clamped.add(Thrusts::new(7.0, f64::NAN));
        clamped.add(Thrusts::new(1.0, 0.0));
        assert_eq!(
            (clamped.change_per_step(), clamped.saturated_share()),
            (0.0, 1.0)
        );
        let mut near = ThrustActivity::default();
        near.add(Thrusts::new(0.995, 0.98));
        assert_eq!(near.saturated_share(), 0.5);
    }
}
