//! The one interface between a controller and whatever flies it.

use vehicle_sim::{State, Target, Thrusts};

/// What a policy sees each step: the vehicle state, the target it chases, and the targets
/// after it that it is allowed to see (look-ahead), all in the sim plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub state: State,
    pub target: Target,
    /// The next targets, in order (none: the policy sees only the current one, the report's
    /// setting). Whoever feeds the policy ends the list with the hold point when the mission
    /// ends within it.
    pub upcoming: Upcoming,
    /// The wind the autopilot's estimator believes in (x, y), m/s: what a controller that
    /// plans on the model flies in. Zero where no estimator runs for it: in still air, and
    /// for policies that do not read it ([`Policy::reads_wind`]).
    pub wind_mps: [f64; 2],
    /// How far `state`'s position may be off, m: the estimator's position standard deviation
    /// when it filters noisy readings, 0 where the state is the reading
    /// (`vehicle_sim::estimator::position_sigma_m`).
    pub position_sigma_m: f64,
}

/// The columns of [`Observation::decision_text`].
pub const DECISION_COLUMNS: [&str; 10] = [
    "x_m",
    "y_m",
    "velocity_x_mps",
    "velocity_y_mps",
    "pitch_rad",
    "pitch_velocity_radps",
    "target_x_m",
    "target_y_m",
    "thrust_left",
    "thrust_right",
];

/// How many targets after the current one an observation can carry.
pub const MAX_LOOK_AHEAD: usize = 8;

/// Up to [`MAX_LOOK_AHEAD`] targets after the current one (fixed capacity, so an observation
/// stays `Copy` and the hot loops allocate nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Upcoming {
    targets: [Target; MAX_LOOK_AHEAD],
    len: usize,
}

impl Upcoming {
    /// No look-ahead.
    pub const NONE: Upcoming = Upcoming {
        targets: [Target::ORIGIN; MAX_LOOK_AHEAD],
        len: 0,
    };

    /// The first [`MAX_LOOK_AHEAD`] of `targets`.
    pub fn from_slice(targets: &[Target]) -> Self {
        let mut upcoming = Self::NONE;
        for target in targets.iter().take(MAX_LOOK_AHEAD) {
            upcoming.push(*target);
        }
        upcoming
    }

    /// Appends a target; beyond the capacity it is dropped.
    pub fn push(&mut self, target: Target) {
        if self.len < MAX_LOOK_AHEAD {
            self.targets[self.len] = target;
            self.len += 1;
        }
    }

    pub fn as_slice(&self) -> &[Target] {
        &self.targets[..self.len]
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The first `n` (or fewer).
    pub fn truncated(&self, n: usize) -> Self {
        Self {
            targets: self.targets,
            len: self.len.min(n),
        }
    }
}

/// The upcoming targets of a target list being flown: the `look_ahead` after `current`, then
/// `hold_point` if the list ends within them (where the drone goes once it is used up).
pub fn upcoming_after(
    targets: &[Target],
    current: usize,
    look_ahead: usize,
    hold_point: Target,
) -> Upcoming {
    let look_ahead = look_ahead.min(MAX_LOOK_AHEAD);
    let after = targets.get(current + 1..).unwrap_or(&[]);
    let mut upcoming = Upcoming::from_slice(&after[..after.len().min(look_ahead)]);
    if upcoming.len() < look_ahead && current < targets.len() {
        upcoming.push(hold_point);
    }
    upcoming
}

impl Observation {
    /// An observation without look-ahead.
    pub fn new(state: State, target: Target) -> Self {
        Self {
            state,
            target,
            upcoming: Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        }
    }

    /// The target after the current one: the first upcoming, or (without look-ahead) the
    /// current one itself.
    pub fn next_target(&self) -> Target {
        self.upcoming
            .as_slice()
            .first()
            .copied()
            .unwrap_or(self.target)
    }

    /// The `index`-th target after the current one (0: the next): that upcoming one, or the
    /// last one seen when the list ends before it (the drone stays at the end of the list),
    /// or (without look-ahead) the current one.
    pub fn upcoming_target(&self, index: usize) -> Target {
        let upcoming = self.upcoming.as_slice();
        upcoming
            .get(index)
            .or(upcoming.last())
            .copied()
            .unwrap_or(self.target)
    }

    /// This observation and the command answering it as one line of exact text (each `f64`
    /// as the shortest decimal that parses back to it), columns [`DECISION_COLUMNS`]: what
    /// `trainer eval --decisions-csv` writes and the autopilot traces, so a SITL flight and its
    /// replay can be compared decision by decision. The upcoming targets are not in it (they
    /// come from the mission, as the target does).
    pub fn decision_text(&self, thrusts: Thrusts) -> String {
        let rest = [
            self.target.x_m,
            self.target.y_m,
            thrusts.left,
            thrusts.right,
        ];
        let values: Vec<String> = self
            .state
            .to_array()
            .into_iter()
            .chain(rest)
            .map(|v| v.to_string())
            .collect();
        values.join(",")
    }

    /// Target minus position, m: the `dx`, `dy` every policy of the report starts from.
    pub fn offset_to_target_m(&self) -> (f64, f64) {
        (
            self.target.x_m - self.state.x_m,
            self.target.y_m - self.state.y_m,
        )
    }
}

/// A controller called once per model step (every `dt_secs`).
///
/// Policies may keep memory between calls (the Q-table's decision hold, the network's fed-back
/// outputs); `reset` clears it before a new flight.
pub trait Policy: Send {
    /// A short name for logs and telemetry ("heuristic", "qtable", "neural").
    fn name(&self) -> &str;
    /// Forgets everything remembered from earlier steps.
    fn reset(&mut self);
    /// The thrusts for this step, each in [0, 1].
    fn act(&mut self, observation: &Observation) -> Thrusts;
    /// Whether it reads [`Observation::wind_mps`]: whoever flies it then runs the estimator
    /// for the wind even when the sensors are perfect (its state is still the reading).
    fn reads_wind(&self) -> bool {
        false
    }
    /// The same policy flying `lanes` flights in lockstep with one batched pass a step, each
    /// flight's bits those it flies alone (the networks); `None` where there is no batched
    /// pass to gain from.
    fn batched(&self, _lanes: usize) -> Option<Box<dyn crate::BatchPolicy>> {
        None
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self) {
        (**self).reset()
    }
    fn act(&mut self, observation: &Observation) -> Thrusts {
        (**self).act(observation)
    }
    fn reads_wind(&self) -> bool {
        (**self).reads_wind()
    }
    fn batched(&self, lanes: usize) -> Option<Box<dyn crate::BatchPolicy>> {
        (**self).batched(lanes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decision_reads_back_exactly_in_its_columns() {
        let observation = Observation::new(
            State {
                x_m: 0.1 + 0.2,
                y_m: -1e-9,
                velocity_x_mps: std::f64::consts::PI,
                velocity_y_mps: -0.0,
                pitch_rad: 1.0 / 3.0,
                pitch_velocity_radps: 12.5,
            },
            Target::new(-0.4369, 0.229),
        );
        let text = observation.decision_text(Thrusts::new(0.999_999_9, 0.0));
        let values: Vec<f64> = text.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(values.len(), DECISION_COLUMNS.len());
        let mut expected = observation.state.to_array().to_vec();
        expected.extend([-0.4369, 0.229, 0.999_999_9, 0.0]);
        assert_eq!(
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{text}"
        );
    }

    #[test]
    fn upcoming_targets_end_with_the_hold_point() {
        let t = |x| Target::new(x, 0.0);
        let list = [t(0.1), t(0.2), t(0.3)];
        let hold = t(9.0);
        let xs = |u: Upcoming| u.as_slice().iter().map(|t| t.x_m).collect::<Vec<_>>();
        assert_eq!(xs(upcoming_after(&list, 0, 1, hold)), [0.2]);
        assert_eq!(xs(upcoming_after(&list, 0, 5, hold)), [0.2, 0.3, 9.0]);
        assert_eq!(xs(upcoming_after(&list, 2, 1, hold)), [9.0]);
        assert_eq!(xs(upcoming_after(&list, 0, 0, hold)), Vec::<f64>::new());
        assert_eq!(
            xs(upcoming_after(&list, 3, 2, hold)),
            Vec::<f64>::new(),
            "used up"
        );
        let many: Vec<Target> = (0..20).map(|i| t(f64::from(i))).collect();
        let u = upcoming_after(&many, 0, 50, hold);
        assert_eq!(u.len(), MAX_LOOK_AHEAD);
        assert_eq!(u.truncated(2).as_slice(), &many[1..3]);
        let o = Observation::new(State::START, t(0.4));
        assert_eq!(o.next_target(), t(0.4), "no look-ahead: the current target");
        let o = Observation {
            upcoming: Upcoming::from_slice(&[t(0.5)]),
            ..o
        };
        assert_eq!(o.next_target(), t(0.5));
        assert_eq!(o.upcoming_target(0), t(0.5));
        assert_eq!(o.upcoming_target(2), t(0.5), "past the end: the last one");
        let o = Observation {
            upcoming: Upcoming::from_slice(&[t(0.5), t(0.6), t(0.7)]),
            ..o
        };
        assert_eq!(o.upcoming_target(1), t(0.6));
        assert_eq!(o.upcoming_target(2), t(0.7));
        let o = Observation::new(State::START, t(0.4));
        assert_eq!(
            o.upcoming_target(1),
            t(0.4),
            "no look-ahead: the current target"
        );
    }

    #[test]
    fn the_offset_points_from_the_drone_to_the_target() {
        let o = Observation {
            state: State {
                x_m: 0.25,
                y_m: -0.5,
                ..State::START
            },
            target: Target::new(-0.25, 0.25),
            upcoming: Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        assert_eq!(o.offset_to_target_m(), (-0.5, 0.75));
    }

    /// A policy that counts what is asked of it.
    struct Counter {
        resets: u32,
        acts: u32,
    }

    impl Policy for Counter {
        fn name(&self) -> &str {
            "counter"
        }
        fn reset(&mut self) {
            self.resets += 1;
        }
        fn act(&mut self, _: &Observation) -> Thrusts {
            self.acts += 1;
            Thrusts::HALF
        }
    }

    fn drive<P: Policy>(policy: &mut P) -> &str {
        policy.reset();
        policy.act(&Observation {
            state: State::START,
            target: Target::ORIGIN,
            upcoming: Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        });
        policy.name()
    }

    #[test]
    fn a_boxed_policy_passes_every_call_through() {
        let mut boxed = Box::new(Counter { resets: 0, acts: 0 });
        assert_eq!(drive(&mut boxed), "counter");
        assert_eq!((boxed.resets, boxed.acts), (1, 1));
    }
}
