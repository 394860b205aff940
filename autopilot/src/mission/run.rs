//! The run of the stored mission: which item is current, hits, holds, and what to aim at.

use policy::observation::Upcoming;
use vehicle_sim::{State, Target, World};

use super::{Mission, Waypoint};

/// Where a mission run stands (MAVLink's MISSION_STATE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    NoMission,
    NotStarted,
    Active,
    Paused,
    Complete,
}

/// What happened during a step of a mission run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEvent {
    /// A waypoint was reached (MISSION_ITEM_REACHED seq).
    Reached(u16),
    /// The current item changed (MISSION_CURRENT seq).
    Current(u16),
    /// The last item was done.
    Complete,
}

/// The run of the stored mission: which item is current, holds, and what to aim at.
#[derive(Debug, Clone)]
pub struct MissionRun {
    pub mission: Mission,
    pub current: usize,
    pub state: RunState,
    hold_until_secs: Option<f64>,
}

impl Default for MissionRun {
    fn default() -> Self {
        Self {
            mission: Mission::default(),
            current: 0,
            state: RunState::NoMission,
            hold_until_secs: None,
        }
    }
}

impl MissionRun {
    /// Replaces the mission. A running mission keeps running, from the new mission's first item.
    pub fn replace(&mut self, mission: Mission) {
        let was_running = self.state == RunState::Active;
        self.mission = mission;
        self.current = 0;
        self.hold_until_secs = None;
        self.state = match (self.mission.is_empty(), was_running) {
            (true, _) => RunState::NoMission,
            (false, true) => RunState::Active,
            (false, false) => RunState::NotStarted,
        };
    }

    /// Starts (or resumes) the mission at `first`. Returns false when there is nothing to fly.
    pub fn start(&mut self, first: Option<usize>) -> bool {
        if self.mission.is_empty() {
            return false;
        }
        if let Some(first) = first.filter(|&f| f < self.mission.len()) {
            self.current = first;
            self.hold_until_secs = None;
        }
        if self.state == RunState::Complete && first.is_none() {
            self.current = 0;
        }
        self.state = RunState::Active;
        true
    }

    /// Holds position (AUTO.LOITER, POSCTL): the run pauses where it is.
    pub fn pause(&mut self) {
        if self.state == RunState::Active {
            self.state = RunState::Paused;
        }
    }

    /// Sets the current item; false when out of range.
    pub fn set_current(&mut self, seq: usize) -> bool {
        if seq >= self.mission.len() {
            return false;
        }
        self.current = seq;
        self.hold_until_secs = None;
        if self.state == RunState::Complete {
            self.state = RunState::NotStarted;
        }
        true
    }

    /// The waypoint that `current` stands for: the current item if it flies, else the last
    /// flyable item before it.
    fn waypoint_at_or_before(&self, index: usize) -> Option<Waypoint> {
        let end = (index + 1).min(self.mission.len());
        self.mission.items[..end]
            .iter()
            .rev()
            .find_map(|i| i.waypoint)
    }

    /// The point to fly to: the current waypoint while active; where the run stands while
    /// paused or complete (hold there); home without a mission or before it starts.
    pub fn target(&self, hold_point: Target) -> Target {
        match self.state {
            RunState::NoMission | RunState::NotStarted => Target::ORIGIN,
            RunState::Active | RunState::Complete => self
                .waypoint_at_or_before(self.current)
                .map_or(hold_point, |w| w.target),
            RunState::Paused => hold_point,
        }
    }

    /// The waypoints after the current one while the run is active (non-waypoint items
    /// skipped), then the hold point after the last (the last waypoint, where a completed
    /// mission holds): what a policy with look-ahead sees. Nothing while holding or paused.
    pub fn upcoming(&self, look_ahead: usize) -> Upcoming {
        let mut upcoming = Upcoming::NONE;
        if self.state != RunState::Active {
            return upcoming;
        }
        let look_ahead = look_ahead.min(policy::MAX_LOOK_AHEAD);
        let mut last = None;
        for waypoint in self
            .mission
            .items
            .iter()
            .skip(self.current + 1)
            .filter_map(|i| i.waypoint)
        {
            if upcoming.len() == look_ahead {
                return upcoming;
            }
            upcoming.push(waypoint.target);
            last = Some(waypoint.target);
        }
        if upcoming.len() < look_ahead {
            // The mission ends within the look-ahead: it holds at its last waypoint.
            if let Some(hold) =
                last.or_else(|| self.waypoint_at_or_before(self.current).map(|w| w.target))
            {
                upcoming.push(hold);
            }
        }
        upcoming
    }

    /// Advances the run after a model step: skips non-waypoint items, tests the hit (distance
    /// strictly below the acceptance radius, like the seed; items without their own radius use
    /// `default_radius_m`), waits out holds.
    pub fn update(
        &mut self,
        state: &State,
        time_secs: f64,
        default_radius_m: f64,
    ) -> Vec<RunEvent> {
        let mut events = Vec::new();
        while self.state == RunState::Active {
            let Some(item) = self.mission.items.get(self.current) else {
                self.state = RunState::Complete;
                self.current = self.mission.len().saturating_sub(1);
                events.push(RunEvent::Complete);
                break;
            };
            let Some(waypoint) = item.waypoint else {
                self.advance(&mut events);
                continue;
            };
            if let Some(until) = self.hold_until_secs {
                if time_secs + 1e-9 >= until {
                    self.hold_until_secs = None;
                    self.advance(&mut events);
                    continue;
                }
                break;
            }
            if World::is_within(state, waypoint.target, waypoint.radius_m(default_radius_m)) {
                events.push(RunEvent::Reached(item.item.seq));
                if waypoint.hold_secs > 0.0 {
                    self.hold_until_secs = Some(time_secs + waypoint.hold_secs);
                    break;
                }
                self.advance(&mut events);
                // The seed consumes one target per step; so does the mission.
                break;
            }
            break;
        }
        events
    }

    fn advance(&mut self, events: &mut Vec<RunEvent>) {
        if self.current + 1 >= self.mission.len() {
            self.state = RunState::Complete;
            events.push(RunEvent::Complete);
        } else {
            self.current += 1;
            events.push(RunEvent::Current(self.current as u16));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::interpret;
    use crate::mission::test_support::local_item;
    use crate::mission::{DEFAULT_ACCEPTANCE_RADIUS_M, StoredItem};
    use sitl_link::frames::Home;

    fn mission(points: &[(f64, f64)]) -> Mission {
        let (home, world) = (Home::default(), World::default());
        Mission {
            items: points
                .iter()
                .enumerate()
                .map(|(i, &(x, y))| {
                    let item = local_item(i as u16, x, y);
                    let waypoint = interpret(&item, &home, &world).unwrap();
                    StoredItem { item, waypoint }
                })
                .collect(),
        }
    }

    #[test]
    fn run_reaches_waypoints_in_order_and_holds_at_the_last() {
        let mut run = MissionRun::default();
        run.replace(mission(&[(0.0, 0.0), (0.5, 0.0)]));
        assert_eq!(run.state, RunState::NotStarted);
        assert_eq!(run.target(Target::ORIGIN), Target::ORIGIN);
        assert!(run.start(None));
        assert_eq!(
            run.update(&State::START, 0.01, DEFAULT_ACCEPTANCE_RADIUS_M),
            vec![RunEvent::Reached(0), RunEvent::Current(1)]
        );
        assert!((run.target(Target::ORIGIN).x_m - 0.5).abs() < 1e-6);
        assert!(
            run.update(&State::START, 0.02, DEFAULT_ACCEPTANCE_RADIUS_M)
                .is_empty()
        );
        let there = State {
            x_m: 0.5,
            ..State::START
        };
        assert_eq!(
            run.update(&there, 0.03, DEFAULT_ACCEPTANCE_RADIUS_M),
            vec![RunEvent::Reached(1), RunEvent::Complete]
        );
        assert_eq!(run.state, RunState::Complete);
        assert!(
            (run.target(Target::ORIGIN).x_m - 0.5).abs() < 1e-6,
            "holds at the last"
        );
    }

    #[test]
    fn upcoming_waypoints_end_with_the_hold_at_the_last() {
        let mut run = MissionRun::default();
        run.replace(mission(&[(0.1, 0.0), (0.2, 0.0), (0.3, 0.0)]));
        assert!(run.upcoming(8).is_empty(), "not started: nothing ahead");
        assert!(run.start(None));
        let xs = |u: Upcoming| {
            u.as_slice()
                .iter()
                .map(|t| (t.x_m * 10.0).round() as i32)
                .collect::<Vec<_>>()
        };
        assert_eq!(xs(run.upcoming(1)), [2]);
        assert_eq!(xs(run.upcoming(8)), [2, 3, 3], "then the hold at the last");
        assert_eq!(xs(run.upcoming(0)), Vec::<i32>::new());
        run.set_current(2);
        assert_eq!(xs(run.upcoming(2)), [3]);
        run.pause();
        assert!(run.upcoming(8).is_empty(), "paused: holding");
    }

    #[test]
    fn holds_wait_and_set_current_checks_range() {
        let mut m = mission(&[(0.0, 0.0), (0.3, 0.0)]);
        m.items[0].waypoint.as_mut().unwrap().hold_secs = 1.0;
        let mut run = MissionRun::default();
        run.replace(m);
        run.start(None);
        assert_eq!(
            run.update(&State::START, 0.0, DEFAULT_ACCEPTANCE_RADIUS_M),
            vec![RunEvent::Reached(0)]
        );
        assert!(
            run.update(&State::START, 0.5, DEFAULT_ACCEPTANCE_RADIUS_M)
                .is_empty()
        );
        assert_eq!(
            run.update(&State::START, 1.0, DEFAULT_ACCEPTANCE_RADIUS_M),
            vec![RunEvent::Current(1)]
        );
        assert!(!run.set_current(7));
        assert!(run.set_current(0));
    }

    #[test]
    fn start_picks_the_item_and_resumes_or_restarts() {
        let mut run = MissionRun::default();
        run.replace(mission(&[(0.1, 0.0), (0.2, 0.0), (0.3, 0.0)]));
        assert!(run.start(Some(2)), "the last item is in range");
        assert_eq!((run.current, run.state), (2, RunState::Active));
        assert!(
            run.start(Some(3)),
            "one past the end: started where it stands"
        );
        assert_eq!(run.current, 2);
        run.pause();
        assert_eq!(run.state, RunState::Paused);
        let hold = Target::new(-0.1, 0.05);
        assert_eq!(run.target(hold), hold, "paused: holds where it paused");
        assert!(run.start(None));
        assert_eq!(
            (run.current, run.state),
            (2, RunState::Active),
            "a paused run resumes at its item"
        );
        assert!((run.target(hold).x_m - 0.3).abs() < 1e-6);
        let there = State {
            x_m: 0.3,
            ..State::START
        };
        run.update(&there, 0.0, DEFAULT_ACCEPTANCE_RADIUS_M);
        assert_eq!(run.state, RunState::Complete);
        assert!(run.start(Some(1)), "a complete run started at an item");
        assert_eq!((run.current, run.state), (1, RunState::Active));
        run.update(
            &State { x_m: 0.2, ..there },
            0.0,
            DEFAULT_ACCEPTANCE_RADIUS_M,
        );
        run.update(&there, 0.0, DEFAULT_ACCEPTANCE_RADIUS_M);
        assert_eq!(run.state, RunState::Complete);
        assert!(run.start(None));
        assert_eq!(
            run.current, 0,
            "a complete run started again begins at the first"
        );
    }

    #[test]
    fn pause_only_pauses_a_running_mission_and_set_current_reopens_a_complete_one() {
        let mut run = MissionRun::default();
        run.replace(mission(&[(0.0, 0.0), (0.2, 0.0)]));
        run.pause();
        assert_eq!(run.state, RunState::NotStarted, "nothing to pause");
        run.start(None);
        assert!(run.set_current(1));
        assert_eq!(
            (run.current, run.state),
            (1, RunState::Active),
            "an active run stays active on its new item"
        );
        run.update(
            &State {
                x_m: 0.2,
                ..State::START
            },
            0.0,
            DEFAULT_ACCEPTANCE_RADIUS_M,
        );
        assert_eq!(run.state, RunState::Complete);
        assert!(run.set_current(0));
        assert_eq!((run.current, run.state), (0, RunState::NotStarted));
        assert!(!run.set_current(2), "one past the end");
    }

    #[test]
    fn an_empty_mission_never_panics() {
        let mut run = MissionRun::default();
        run.replace(Mission::default());
        assert!(!run.start(None));
        assert!(!run.set_current(0));
        run.pause();
        assert!(
            run.update(&State::START, 0.0, DEFAULT_ACCEPTANCE_RADIUS_M)
                .is_empty()
        );
        let hold = Target::new(0.2, 0.1);
        assert_eq!(run.target(hold), Target::ORIGIN);
        // Even a run forced active on nothing completes instead of indexing out of range.
        run.state = RunState::Active;
        assert_eq!(run.target(hold), hold);
        assert_eq!(
            run.update(&State::START, 0.0, DEFAULT_ACCEPTANCE_RADIUS_M),
            vec![RunEvent::Complete]
        );
    }
}
