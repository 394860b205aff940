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
