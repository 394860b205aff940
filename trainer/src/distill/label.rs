//! A DAgger training flight: who flies it (the teacher, or per knot the student), and the
//! teacher's labels at every knot of the states it visits.

use policy::{Expert, Feature, MlpPolicy, Observation, Policy};
use rand::Rng;
use vehicle_sim::{SimConfig, Target};

use super::DistillConfig;
use crate::flight::{DelayLine, Flight, FlightWorld};

/// The labelled states of one training flight.
pub(super) struct Labelled {
    pub inputs: Vec<f32>,
    pub labels: Vec<f32>,
    pub steps: u64,
    pub teacher_steps: u64,
}

/// Who flies a training flight: the teacher alone (no student yet), or per knot the teacher
/// with probability `teacher_share`, else the student.
pub(super) struct Pilots {
    pub teacher: Expert,
    /// The teacher from the hold's end on, when it plans on the flight's motors
    /// (`teacher_knows_motors` in a world of lagged motors).
    pub flight_teacher: Option<Expert>,
    pub student: Option<MlpPolicy>,
    pub teacher_share: f64,
    pub mix: rand_chacha::ChaCha8Rng,
}

/// The labelling of one step's decision.
struct Labeller<'a> {
    pilots: Pilots,
    features: &'a [Feature],
    knot_steps: usize,
    teacher_flies: bool,
    label: vehicle_sim::Thrusts,
    last: [f32; 2],
    row: Vec<f32>,
    out: Labelled,
}

impl Labeller<'_> {
    /// The command of the step: at each knot the teacher answers from `truth` (the state the
    /// drone is in) and the student's features of `seen` are stored with its answer.
    /// `motors`: the thrusts the motors give, told to a teacher that knows them.
    fn decide(
        &mut self,
        truth: &Observation,
        seen: &Observation,
        motors: Option<[f64; 2]>,
    ) -> vehicle_sim::Thrusts {
        // `out.steps` counts the decisions so far: the hold's and the flight's.
        if (self.out.steps as usize).is_multiple_of(self.knot_steps) {
            if let Some([left, right]) = motors {
                self.pilots
                    .teacher
                    .set_motors(vehicle_sim::Thrusts::new(left, right));
            }
            self.label = self.pilots.teacher.decide_now(truth);
            self.out.teacher_steps += self.pilots.teacher.config().model_steps_per_plan() as u64;
            Feature::fill(self.features, seen, self.last, &mut self.row);
            self.out.inputs.extend_from_slice(&self.row);
            self.out
                .labels
                .extend([self.label.left as f32, self.label.right as f32]);
            self.teacher_flies = self.pilots.student.is_none()
                || self.pilots.mix.random::<f64>() < self.pilots.teacher_share;
        }
        let thrusts = match &mut self.pilots.student {
            Some(student) => {
                let own = student.act(seen);
                if self.teacher_flies { self.label } else { own }
            }
            None => self.label,
        };
        self.last = [thrusts.left as f32, thrusts.right as f32];
        self.out.steps += 1;
        thrusts
    }
}

/// One training flight: first a hold at home of a drawn length (the autopilot holds there
/// before a mission, the target home and nothing after it), then the targets, labelled at
/// every knot. The targets are flown in `world` from the hold's end (the hold itself in still
/// air: it only draws where the flight starts).
pub(super) fn label_flight(
    config: &DistillConfig,
    sim: &SimConfig,
    targets: &[vehicle_sim::Target],
    mut pilots: Pilots,
    features: &[Feature],
    flight_steps: u64,
    world: FlightWorld,
) -> Labelled {
    let delay_steps = if config.max_delay_steps > 0 {
        pilots.mix.random_range(0..=config.max_delay_steps)
    } else {
        0
    };
    let hold_steps = crate::eval::step_count(config.hold_secs, sim.model.dt_secs);
    let hold_steps = if hold_steps > 0 {
        pilots.mix.random_range(0..=hold_steps)
    } else {
        0
    };
    let mut labeller = Labeller {
        knot_steps: pilots.teacher.config().knot_steps,
        pilots,
        features,
        teacher_flies: true,
        label: vehicle_sim::Thrusts::HALF,
        last: MlpPolicy::INITIAL_OUTPUTS,
        row: vec![0.0; features.len()],
        out: Labelled {
            inputs: Vec::new(),
            labels: Vec::new(),
            steps: 0,
            teacher_steps: 0,
        },
    };
    let mut line = DelayLine::new(delay_steps, vehicle_sim::State::START);
    let mut state = vehicle_sim::State::START;
    for _ in 0..hold_steps {
        let home = Target::ORIGIN;
        let truth = Observation::new(state, home);
        let seen = Observation::new(line.push(state), home);
        let thrusts = labeller.decide(&truth, &seen, None);
        state = vehicle_sim::step(&sim.model, &state, thrusts);
        if sim.world.outside_by_m(&state) > config.abandon_outside_m {
            return labeller.out;
        }
    }
    let mut flight = Flight::new(sim, targets, delay_steps)
        .with_look_ahead(policy::MAX_LOOK_AHEAD)
        // The teacher plans in the wind the autopilot would estimate.
        .estimating_wind(true)
        .starting_from(state, line)
        .in_world(world);
    // The hold was flown on instant motors; the flight is on its world's.
    if let Some(teacher) = labeller.pilots.flight_teacher.take() {
        labeller.pilots.teacher = teacher;
    }
    let motors_known = config.teacher_knows_motors;
    for _ in 0..flight_steps {
        let truth = flight.observation();
        let motors = flight
            .disturbance()
            .filter(|_| motors_known)
            .map(|d| d.truth().motors);
        flight.step(|seen| labeller.decide(&truth, seen, motors));
        if sim.world.outside_by_m(&flight.state()) > config.abandon_outside_m {
            break;
        }
    }
    labeller.out
}
