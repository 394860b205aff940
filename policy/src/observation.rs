//! The one interface between a controller and whatever flies it.

use vehicle_sim::{State, Target, Thrusts};

/// What a policy sees each step: the vehicle state and the target it chases, both in the sim
/// plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub state: State,
    pub target: Target,
}

impl Observation {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_offset_points_from_the_drone_to_the_target() {
        let o = Observation {
            state: State {
                x_m: 0.25,
                y_m: -0.5,
                ..State::START
            },
            target: Target::new(-0.25, 0.25),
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
