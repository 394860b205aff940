//! The targets a rollout chases: the current one, the upcoming ones the planner sees, then
//! the origin.

use vehicle_sim::{State, Target};

use crate::observation::{MAX_LOOK_AHEAD, Observation, Upcoming};

/// The targets a rollout chases, in order, after the current one.
#[derive(Debug, Clone, Copy)]
pub(super) struct Chase {
    pub(super) targets: [Target; MAX_LOOK_AHEAD + 1],
    pub(super) len: usize,
}

impl Chase {
    pub(super) fn new(observation: &Observation, look_ahead: usize) -> Self {
        let mut chase = Chase {
            targets: [Target::ORIGIN; MAX_LOOK_AHEAD + 1],
            len: 1,
        };
        chase.targets[0] = observation.target;
        for target in observation.upcoming.as_slice().iter().take(look_ahead) {
            chase.targets[chase.len] = *target;
            chase.len += 1;
        }
        chase
    }

    /// The chased target after `hits` of them were hit; the origin once all are.
    #[inline]
    pub(super) fn at(&self, hits: usize) -> Target {
        if hits < self.len {
            self.targets[hits]
        } else {
            Target::ORIGIN
        }
    }

    /// What a guide sees at `state` after `hits` in the wind `wind_mps`: the chased target and
    /// the known ones after it.
    #[inline]
    pub(super) fn observation(&self, state: State, hits: usize, wind_mps: [f64; 2]) -> Observation {
        let after = (hits + 1).min(self.len);
        Observation {
            state,
            target: self.at(hits),
            upcoming: Upcoming::from_slice(&self.targets[after..self.len]),
            wind_mps,
            // The planner's imagined flight is exact.
            position_sigma_m: 0.0,
        }
    }

    /// The list after `hits`.
    pub(super) fn advanced(&self, hits: usize) -> Self {
        let mut next = Chase {
            targets: [Target::ORIGIN; MAX_LOOK_AHEAD + 1],
            len: 0,
        };
        for i in hits..self.len {
            next.targets[next.len] = self.targets[i];
            next.len += 1;
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chase_reads_its_targets_in_order_then_the_origin() {
        let targets: Vec<Target> = (0..=MAX_LOOK_AHEAD)
            .map(|i| Target::new(0.05 * i as f64, -0.1))
            .collect();
        let observation = Observation {
            state: State::START,
            target: targets[0],
            upcoming: Upcoming::from_slice(&targets[1..]),
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        // The longest chase: the current target and MAX_LOOK_AHEAD after it.
        let chase = Chase::new(&observation, MAX_LOOK_AHEAD);
        assert_eq!(chase.len, MAX_LOOK_AHEAD + 1);
        for (hits, target) in targets.iter().enumerate() {
            assert_eq!(chase.at(hits), *target);
            // A guide sees the chased target and the known ones after it, not the one hit.
            let seen = chase.observation(State::START, hits, [0.0; 2]);
            assert_eq!(seen.target, *target);
            assert_eq!(seen.upcoming.as_slice(), &targets[hits + 1..]);
            assert_eq!(chase.advanced(hits).at(0), *target);
        }
        let done = chase.observation(State::START, chase.len, [0.0; 2]);
        assert_eq!(
            (done.target, done.upcoming.as_slice()),
            (Target::ORIGIN, &[][..])
        );
        assert_eq!(chase.at(chase.len), Target::ORIGIN);
        // Chasing fewer than the observation carries.
        let short = Chase::new(&observation, 2);
        assert_eq!(short.len, 3);
        assert_eq!(short.at(3), Target::ORIGIN);
    }
}
