//! The one flight loop every offline flight uses (the benchmark, fitness flights, Q-learning
//! episodes, bench-sim, the stall-tolerance example): the controller sees a state and the
//! current target, the model steps, the hit test consumes the target, and the bounds are
//! checked, in the seed's order. [`Flights`] flies many of them in lockstep.

use policy::observation::{Upcoming, upcoming_after};
use policy::{BatchPolicy, Observation};
use vehicle_sim::disturbance::Truth;
use vehicle_sim::estimator::{Estimate, Estimator};
use vehicle_sim::{
    Disturbance, Drive, Kinematics, SimConfig, State, Target, TargetQueue, Thrusts, step,
};

/// The states a controller sees, `delay_steps` old: the start state until the flight is that
/// old. With no delay it is the current state.
#[derive(Debug, Clone)]
pub struct DelayLine {
    ring: Vec<State>,
    next: usize,
}

impl DelayLine {
    pub fn new(delay_steps: usize, start: State) -> Self {
        Self {
            ring: vec![start; delay_steps + 1],
            next: 0,
        }
    }

    /// Takes the current state and returns the one `delay_steps` older.
    #[inline]
    pub fn push(&mut self, state: State) -> State {
        if self.ring.len() == 1 {
            // No delay (every benchmark flight): nothing to remember.
            return state;
        }
        self.ring[self.next] = state;
        // A branch, not `%`: this runs every step of every flight.
        self.next = if self.next + 1 == self.ring.len() {
            0
        } else {
            self.next + 1
        };
        self.ring[self.next]
    }
}

/// The disturbances one training flight meets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlightWorld {
    /// The world's table as configured, its seed included.
    #[default]
    AsConfigured,
    /// The world's table with this flight's own seed (domain randomisation).
    Seeded(u64),
    /// Still air, perfect sensors and motors, whatever the world (a calm share).
    StillAir,
}

impl FlightWorld {
    /// A training flight's world drawn from `rng`: in a disturbed world its own seed, and with
    /// `calm_share` > 0 still air for that share of flights. A calm world draws nothing, and a
    /// calm share of 0 draws only the seed, so runs without them keep their streams.
    pub fn draw(
        disturbances: &vehicle_sim::Disturbances,
        calm_share: f64,
        rng: &mut impl rand::Rng,
    ) -> Self {
        if disturbances.is_calm() {
            return Self::AsConfigured;
        }
        let seed = rng.random::<u64>();
        if calm_share > 0.0 && rng.random::<f64>() < calm_share {
            Self::StillAir
        } else {
            Self::Seeded(seed)
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The command flown.
    pub thrusts: Thrusts,
    /// The target chased during the step.
    pub target: Target,
    /// The step hit (and consumed) the target.
    pub hit: bool,
    /// The state after the step is on screen.
    pub in_bounds: bool,
    /// The true state after the step (what [`Flight::state`] gives then), handed on from
    /// registers: read back at once from the flight, it waits for its stores to land.
    pub state: State,
}

/// A flight from the seed's start state through a target set.
#[derive(Debug, Clone)]
pub struct Flight<'a> {
    sim: &'a SimConfig,
    queue: TargetQueue<'a>,
    state: State,
    delay: DelayLine,
    look_ahead: usize,
    /// What the controller is shown, kept from step to step: its target and look-ahead change
    /// only on a hit, so they are looked up then, and the observation is not rebuilt (it is
    /// 200 bytes with a full look-ahead) every step.
    seen: Observation,
    /// The hit count `seen`'s targets are for; `usize::MAX` when they need a look-up.
    seen_hits: usize,
    /// The world's disturbances (`sim.disturbances`), `None` when calm: then every step is
    /// the seed's. Boxed: a calm flight stays small.
    disturbance: Option<Box<Disturbance>>,
    /// Hits whose true state was inside the radius too (disturbed flights judge hits on the
    /// reported state).
    truth_hits: usize,
    /// The autopilot's filter: with noisy sensors between the readings and the controller
    /// (and the hit test); with perfect ones, when the controller plans in the wind
    /// (`estimates_wind`), for the wind alone.
    estimator: Option<Box<Estimator>>,
    /// Whether the controller is given the estimated wind ([`Flight::estimating_wind`]).
    estimates_wind: bool,
    /// The world's disturbances (`sim.disturbances`, or reseeded by
    /// [`Flight::with_disturbance_seed`]).
    disturbances: vehicle_sim::Disturbances,
}

impl<'a> Flight<'a> {
    /// A flight whose controller sees states `delay_steps` old (0: the current state).
    pub fn new(sim: &'a SimConfig, targets: &'a [Target], delay_steps: usize) -> Self {
        Self {
            sim,
            queue: TargetQueue::new(targets),
            state: State::START,
            delay: DelayLine::new(delay_steps, State::START),
            look_ahead: 0,
            seen: Observation::new(State::START, Target::ORIGIN),
            seen_hits: usize::MAX,
            disturbance: None,
            truth_hits: 0,
            estimator: None,
            estimates_wind: false,
            disturbances: sim.disturbances,
        }
        .disturbed_from(0, Truth::at_rest(State::START), None)
    }

    /// The flight's disturbances joined at `step_index` with `truth` there, and its estimator
    /// from `estimate` (or from the first reading).
    fn disturbed_from(mut self, step_index: u64, truth: Truth, estimate: Option<Estimate>) -> Self {
        self.disturbance = Self::disturbance_for(self.sim, &self.disturbances, step_index, truth);
        self.start_estimator(estimate);
        self
    }

    /// The estimator, when the flight needs one (disturbed, and noisy sensors or a controller
    /// given the wind), from `estimate` or from the reading now.
    fn start_estimator(&mut self, estimate: Option<Estimate>) {
        let runs = self.disturbances.senses_noisily() || self.estimates_wind;
        let (sim, sensors) = (self.sim, &self.disturbances.sensors);
        self.estimator = self
            .disturbance
            .as_ref()
            .filter(|_| runs)
            .map(|disturbance| {
                let estimator = Estimator::new(&sim.model, sensors, disturbance.sensed());
                Box::new(match estimate {
                    Some(estimate) => estimator.with_estimate(estimate),
                    None => estimator,
                })
            });
    }

    fn disturbance_for(
        sim: &SimConfig,
        disturbances: &vehicle_sim::Disturbances,
        step_index: u64,
        truth: Truth,
    ) -> Option<Box<Disturbance>> {
        (!disturbances.is_calm()).then(|| {
            Box::new(Disturbance::at_step(
                disturbances,
                &sim.model,
                step_index,
                truth,
            ))
        })
    }

    /// The same flight giving its controller the estimator's wind (`Observation::wind_mps`),
    /// as the autopilot does for a policy that reads it (`Policy::reads_wind`): under
    /// disturbances the estimator then runs even when the sensors are perfect, the state given
    /// staying the reading. Nothing changes in a calm world (the wind given is still air).
    pub fn estimating_wind(mut self, on: bool) -> Self {
        self.estimates_wind = on;
        // A running filter goes on from where it is.
        let estimate = self.estimator.as_ref().map(|e| *e.estimate());
        self.start_estimator(estimate);
        self
    }

    /// The same flight with `look_ahead` upcoming targets in every observation (at most
    /// `policy::MAX_LOOK_AHEAD`; 0, the default, is the report's: the current target only).
    pub fn with_look_ahead(mut self, look_ahead: usize) -> Self {
        self.look_ahead = look_ahead.min(policy::MAX_LOOK_AHEAD);
        self.seen_hits = usize::MAX;
        self
    }

    /// The same flight holding at the set's last target once it is used up, as the autopilot
    /// holds at a mission's last waypoint (and feeds it as the look-ahead's end), instead of
    /// going to the origin as the seed does.
    pub fn holding_at_last(mut self) -> Self {
        if let Some(&last) = self.queue.targets().last() {
            self.queue = self.queue.ending_at(last);
        }
        self.seen_hits = usize::MAX;
        self
    }

    /// One step: `command` gets what the controller sees and returns the thrusts to fly.
    #[inline]
    pub fn step(&mut self, command: impl FnOnce(&Observation) -> Thrusts) -> Step {
        let thrusts = command(self.observe());
        self.advance(thrusts)
    }

    /// The first half of [`Flight::step`]: what the controller sees this step. Call
    /// [`Flight::advance`] with its command next (lockstep flights observe them all first).
    #[inline]
    pub fn observe(&mut self) -> &Observation {
        let hits = self.queue.hits();
        if hits != self.seen_hits {
            self.seen.target = self.queue.aim();
            self.seen.upcoming = self.upcoming();
            self.seen_hits = hits;
        }
        self.seen.state = self.delay.push(self.sensed());
        if self.estimates_wind {
            self.seen.wind_mps = self.wind_given();
        }
        if self.estimator.is_some() {
            self.seen.position_sigma_m =
                vehicle_sim::estimator::position_sigma_m(self.estimator.as_deref());
        }
        &self.seen
    }

    /// The second half of [`Flight::step`]: flies `thrusts` for one step, then the hit test
    /// and the bounds.
    #[inline]
    pub fn advance(&mut self, thrusts: Thrusts) -> Step {
        let target = self.seen.target;
        let hit = match &mut self.disturbance {
            None => {
                let next = step(&self.sim.model, &self.state, thrusts);
                return self.advance_calm_to(thrusts, next);
            }
            Some(disturbance) => {
                self.state = disturbance.step(thrusts);
                let reading = disturbance.sensed();
                if let Some(estimator) = &mut self.estimator {
                    estimator.step(thrusts, reading);
                }
                // Judged on what the autopilot believes, as it judges it.
                let believed = match &self.estimator {
                    Some(estimator) if estimator.filters_state() => estimator.state(),
                    _ => reading,
                };
                let hit = self.queue.update(&self.sim.world, &believed);
                if hit && self.sim.world.is_hit(&self.state, target) {
                    self.truth_hits += 1;
                }
                hit
            }
        };
        Step {
            thrusts,
            target,
            hit,
            in_bounds: self.sim.world.in_bounds(&self.state),
            state: self.state,
        }
    }

    /// [`Flight::advance`] of a calm flight (no disturbances) whose step under `thrusts`,
    /// `next`, was taken elsewhere: side by side with other flights' ([`Flights`]).
    #[inline]
    fn advance_calm_to(&mut self, thrusts: Thrusts, next: State) -> Step {
        debug_assert!(self.disturbance.is_none());
        let target = self.seen.target;
        self.state = next;
        // Tested on `next`, not read back from `self.state`: the state is stored a field at a
        // time, and reading two fields back at once waits for the stores to land.
        let hit = self.queue.update(&self.sim.world, &next);
        Step {
            thrusts,
            target,
            hit,
            in_bounds: self.sim.world.in_bounds(&next),
            state: next,
        }
    }

    /// The true state now.
    pub fn state(&self) -> State {
        self.state
    }

    /// What the controller is given now: the truth in a calm world, the reading under
    /// disturbances, the estimate when the sensors are noisy
    /// ([`vehicle_sim::estimator::believed`]).
    #[inline]
    pub fn sensed(&self) -> State {
        vehicle_sim::estimator::believed(
            self.state,
            self.disturbance.as_deref(),
            self.estimator.as_deref(),
        )
    }

    /// The wind the controller is given now: the estimator's when it plans in the wind
    /// ([`Flight::estimating_wind`]), else still air.
    #[inline]
    fn wind_given(&self) -> [f64; 2] {
        if self.estimates_wind {
            vehicle_sim::estimator::believed_wind(self.estimator.as_deref())
        } else {
            [0.0; 2]
        }
    }

    /// The same flight with its disturbances drawn from `seed` (from its start; nothing
    /// changes in a calm world).
    pub fn with_disturbance_seed(self, seed: u64) -> Self {
        let disturbances = self.disturbances.with_seed(seed);
        self.in_disturbances(disturbances)
    }

    /// The same flight in still air with perfect sensors and motors, whatever the world.
    pub fn in_still_air(self) -> Self {
        self.in_disturbances(vehicle_sim::Disturbances::CALM)
    }

    /// The same flight in `disturbances`, from its start.
    fn in_disturbances(mut self, disturbances: vehicle_sim::Disturbances) -> Self {
        self.disturbances = disturbances;
        let start = self.state;
        self.disturbed_from(0, Truth::at_rest(start), None)
    }

    /// The same flight in `world`.
    pub fn in_world(self, world: FlightWorld) -> Self {
        match world {
            FlightWorld::AsConfigured => self,
            FlightWorld::Seeded(seed) => self.with_disturbance_seed(seed),
            FlightWorld::StillAir => self.in_still_air(),
        }
    }

    /// The same flight flying the readings as they come (no estimator, whatever the
    /// sensors).
    pub fn without_estimator(mut self) -> Self {
        self.estimator = None;
        self
    }

    /// The estimator, when the sensors are noisy or the controller is given the wind.
    pub fn estimator(&self) -> Option<&Estimator> {
        self.estimator.as_deref()
    }

    /// The disturbance process, when the world is not calm.
    pub fn disturbance(&self) -> Option<&Disturbance> {
        self.disturbance.as_deref()
    }

    /// Of the hits, those whose true state was inside the radius too; `None` when calm (every
    /// hit is a true one then).
    pub fn truth_hits(&self) -> Option<usize> {
        self.disturbance.as_ref().map(|_| self.truth_hits)
    }

    /// The target now (the origin once the set is used up, as in the seed, unless holding at
    /// the last).
    pub fn target(&self) -> Target {
        self.queue.aim()
    }

    /// The current state and target (and the upcoming ones, as far as the look-ahead
    /// goes), as an undelayed controller would see them.
    pub fn observation(&self) -> Observation {
        Observation {
            state: self.sensed(),
            target: self.queue.aim(),
            upcoming: self.upcoming(),
            wind_mps: self.wind_given(),
            position_sigma_m: vehicle_sim::estimator::position_sigma_m(self.estimator.as_deref()),
        }
    }

    /// The targets after the current one, `look_ahead` of them, ending with where the drone
    /// goes once the set is used up (the origin, as the seed; or the last target, holding) if
    /// the set ends within them.
    #[inline]
    fn upcoming(&self) -> Upcoming {
        if self.look_ahead == 0 {
            // Every training flight: nothing to look up.
            return Upcoming::NONE;
        }
        upcoming_after(
            self.queue.targets(),
            self.queue.hits(),
            self.look_ahead,
            self.queue.end(),
        )
    }

    pub fn hits(&self) -> usize {
        self.queue.hits()
    }

    pub fn is_exhausted(&self) -> bool {
        self.queue.is_exhausted()
    }

    /// The same flight starting from `state` (a hold before it, say), its delay line as
    /// that hold left it.
    pub fn starting_from(mut self, state: State, delay: DelayLine) -> Self {
        self.state = state;
        self.delay = delay;
        self.disturbed_from(0, Truth::at_rest(state), None)
    }

    /// The same flight joining its disturbances at step `step_index` with the truth there
    /// (a SITL mission started after a hold: its disturbances had run since the sim's
    /// start), its estimator at `estimate` (what the autopilot's was there). Nothing changes
    /// in a calm world.
    pub fn joining_at(mut self, step_index: u64, truth: Truth, estimate: Option<Estimate>) -> Self {
        self.state = truth.state;
        self.disturbed_from(step_index, truth, estimate)
    }

    /// Puts the drone back at the start state; the targets go on where they were (and the
    /// disturbances, from the same step).
    pub fn restart_from_start(&mut self) {
        self.state = State::START;
        if let Some(disturbance) = &mut self.disturbance {
            disturbance.restart_from(State::START);
        }
    }
}

/// Calm flights whose model steps [`Flights`] takes side by side (`vehicle_sim::step_eight`).
const SIDE_BY_SIDE: usize = 8;

/// Many flights in lockstep under one [`BatchPolicy`], lane `l` flying flight `l`: each
/// step observes every flight still flying, decides for all in one batched pass, then
/// steps each; calm flights eight at a time, their model steps side by side. A flight
/// stopped by its caller stays where it stopped while the others go on, and each flight's
/// steps are those it flies alone.
#[derive(Debug, Clone)]
pub struct Flights<'a> {
    flights: Vec<Flight<'a>>,
    flying: Vec<bool>,
    thrusts: Vec<Thrusts>,
    /// Per group of eight from lane 0: all calm on one model, so stepped side by side.
    calm_groups: Vec<bool>,
}

impl<'a> Flights<'a> {
    pub fn new(flights: Vec<Flight<'a>>) -> Self {
        let lanes = flights.len();
        let calm_groups = flights
            .chunks_exact(SIDE_BY_SIDE)
            .map(|group| {
                let model = &group[0].sim.model;
                group
                    .iter()
                    .all(|flight| flight.disturbance.is_none() && flight.sim.model == *model)
            })
            .collect();
        Self {
            flights,
            flying: vec![true; lanes],
            thrusts: vec![Thrusts::HALF; lanes],
            calm_groups,
        }
    }

    /// One step of every flight still flying; `each(lane, flight, step)` sees each.
    #[inline]
    pub fn step<P: BatchPolicy + ?Sized>(
        &mut self,
        policy: &mut P,
        mut each: impl FnMut(usize, &Flight<'a>, Step),
    ) {
        debug_assert_eq!(policy.lanes(), self.flights.len(), "a lane per flight");
        for (lane, flight) in self.flights.iter_mut().enumerate() {
            if self.flying[lane] {
                policy.observe(lane, flight.observe());
            }
        }
        policy.act(&mut self.thrusts);
        let mut lane = 0;
        while lane < self.flights.len() {
            let calm_group = lane.is_multiple_of(SIDE_BY_SIDE)
                && self.calm_groups.get(lane / SIDE_BY_SIDE) == Some(&true);
            if calm_group && self.flying[lane..lane + SIDE_BY_SIDE].contains(&true) {
                self.advance_eight_calm(lane, &mut each);
                lane += SIDE_BY_SIDE;
                continue;
            }
            if self.flying[lane] {
                let flight = &mut self.flights[lane];
                let step = flight.advance(self.thrusts[lane]);
                each(lane, flight, step);
            }
            lane += 1;
        }
    }

    /// The flights `lane..lane + 8` stepped side by side (`vehicle_sim::step_eight`, each lane
    /// the bits of its step alone), then each flying one's hit test and bounds.
    #[inline]
    fn advance_eight_calm(&mut self, lane: usize, each: &mut impl FnMut(usize, &Flight<'a>, Step)) {
        let group = &self.flights[lane..lane + SIDE_BY_SIDE];
        let model = group[0].sim.model;
        let states = Kinematics::lanes(&std::array::from_fn(|l| group[l].state));
        let drives = Drive::lanes(&std::array::from_fn(|l| {
            Drive::new(&model, self.thrusts[lane + l])
        }));
        let stepped = vehicle_sim::step_eight(&model, &states, &drives);
        for l in 0..SIDE_BY_SIDE {
            if self.flying[lane + l] {
                let flight = &mut self.flights[lane + l];
                let step = flight.advance_calm_to(self.thrusts[lane + l], stepped.lane(l));
                each(lane + l, flight, step);
            }
        }
    }

    /// Flight `lane` flies no further.
    pub fn stop(&mut self, lane: usize) {
        self.flying[lane] = false;
    }

    pub fn is_flying(&self, lane: usize) -> bool {
        self.flying[lane]
    }

    /// Whether any flight is still flying.
    pub fn any_flying(&self) -> bool {
        self.flying.contains(&true)
    }

    pub fn flight(&self, lane: usize) -> &Flight<'a> {
        &self.flights[lane]
    }

    /// Puts flight `lane`'s drone back at the start state ([`Flight::restart_from_start`]).
    pub fn restart_from_start(&mut self, lane: usize) {
        self.flights[lane].restart_from_start();
    }

    pub fn len(&self) -> usize {
        self.flights.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flights.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use policy::{Heuristic, Policy};

    use super::*;

    #[test]
    fn a_delay_line_hands_back_states_that_old() {
        let state = |x| State {
            x_m: x,
            ..State::START
        };
        let mut line = DelayLine::new(2, State::START);
        let seen: Vec<f64> = (1..=5)
            .map(|i| line.push(state(f64::from(i))).x_m)
            .collect();
        assert_eq!(seen, [0.0, 0.0, 1.0, 2.0, 3.0]);
        let mut none = DelayLine::new(0, State::START);
        assert_eq!(none.push(state(7.0)).x_m, 7.0);
    }

    #[test]
    fn a_step_acts_then_steps_then_tests_the_hit() {
        let sim = SimConfig::default();
        let targets = [Target::new(0.0, 0.0), Target::new(0.5, 0.0)];
        let mut flight = Flight::new(&sim, &targets, 0);
        let mut seen = None;
        let first = flight.step(|observation| {
            seen = Some(*observation);
            Thrusts::HALF
        });
        assert_eq!(seen.map(|o| o.state), Some(State::START));
        assert_eq!(first.target, targets[0]);
        assert!(first.hit && first.in_bounds);
        assert_eq!(flight.hits(), 1);
        assert_eq!(flight.target(), targets[1]);
        let mut heuristic = Heuristic::default();
        let second = flight.step(|o| heuristic.act(o));
        assert_eq!(second.target, targets[1]);
        assert!(!second.hit);
        assert_eq!(
            flight.state(),
            step(
                &sim.model,
                &step(&sim.model, &State::START, Thrusts::HALF),
                second.thrusts
            )
        );
    }

    #[test]
    fn a_used_up_set_ends_at_the_origin_or_holds_at_its_last() {
        let sim = SimConfig::default();
        // Both within the hit radius of the start: hit in the first two steps.
        let targets = [Target::new(0.05, 0.0), Target::new(0.0, 0.05)];
        let upcoming = |flight: &Flight| flight.observation().upcoming.as_slice().to_vec();
        for (hold, end) in [(false, Target::ORIGIN), (true, targets[1])] {
            let mut flight = Flight::new(&sim, &targets, 0).with_look_ahead(3);
            if hold {
                flight = flight.holding_at_last();
            }
            assert_eq!(upcoming(&flight), [targets[1], end], "hold {hold}");
            flight.step(|_| Thrusts::HALF);
            flight.step(|_| Thrusts::HALF);
            assert!(flight.is_exhausted());
            assert_eq!(flight.target(), end, "hold {hold}");
            assert!(upcoming(&flight).is_empty(), "hold {hold}");
        }
    }

    /// Domain randomisation's seeds: a flight's own seed gives it its own wind, the same seed
    /// the same flight, and a calm world ignores it.
    #[test]
    fn a_disturbance_seed_gives_a_flight_its_own_draws() {
        let gusty = SimConfig {
            disturbances: vehicle_sim::Disturbances::preset("gusty").unwrap(),
            ..SimConfig::default()
        };
        let targets = [Target::new(0.3, 0.2)];
        let fly = |sim: &SimConfig, seed: Option<u64>| {
            let mut flight = Flight::new(sim, &targets, 0);
            if let Some(seed) = seed {
                flight = flight.with_disturbance_seed(seed);
            }
            for _ in 0..200 {
                flight.step(|_| Thrusts::HALF);
            }
            flight.state()
        };
        assert_eq!(fly(&gusty, Some(5)), fly(&gusty, Some(5)));
        assert_ne!(fly(&gusty, Some(5)), fly(&gusty, Some(6)));
        assert_eq!(
            fly(&gusty, Some(0)),
            fly(&gusty, None),
            "seed 0 is the table's"
        );
        let calm = SimConfig::default();
        assert_eq!(fly(&calm, Some(5)), fly(&calm, None));
    }

    /// A training flight's world: nothing drawn when calm, only the seed with no calm share,
    /// and a still-air flight in a stormy world the calm flight, bit for bit (the heuristic's
    /// commands, the reading and the truth alike).
    #[test]
    fn a_flight_world_draws_its_seed_and_its_calm_lot() {
        use rand::{Rng, SeedableRng};
        let storm = vehicle_sim::Disturbances::preset("storm").unwrap();
        let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut drawn = rng();
        let calm = FlightWorld::draw(&vehicle_sim::Disturbances::CALM, 0.5, &mut drawn);
        assert_eq!(calm, FlightWorld::AsConfigured);
        assert_eq!(
            drawn.random::<u64>(),
            rng().random::<u64>(),
            "nothing drawn"
        );
        let mut drawn = rng();
        let seeded = FlightWorld::draw(&storm, 0.0, &mut drawn);
        let mut expected = rng();
        assert_eq!(seeded, FlightWorld::Seeded(expected.random::<u64>()));
        assert_eq!(
            drawn.random::<u64>(),
            expected.random::<u64>(),
            "the seed alone"
        );
        let mut drawn = rng();
        let lots: Vec<FlightWorld> = (0..400)
            .map(|_| FlightWorld::draw(&storm, 0.25, &mut drawn))
            .collect();
        let still = lots.iter().filter(|w| **w == FlightWorld::StillAir).count();
        assert!((70..130).contains(&still), "{still} of 400 in still air");
        assert!(FlightWorld::draw(&storm, 1.0, &mut drawn) == FlightWorld::StillAir);

        let stormy = SimConfig {
            disturbances: storm,
            ..SimConfig::default()
        };
        let targets = [Target::new(0.3, 0.2), Target::new(-0.2, 0.1)];
        let fly = |sim: &SimConfig, world: FlightWorld| {
            let mut flight = Flight::new(sim, &targets, 0)
                .estimating_wind(true)
                .in_world(world);
            let mut heuristic = Heuristic::default();
            for _ in 0..300 {
                flight.step(|seen| heuristic.act(seen));
            }
            (
                flight.state(),
                flight.sensed(),
                flight.hits(),
                flight.truth_hits(),
            )
        };
        let still = fly(&stormy, FlightWorld::StillAir);
        assert_eq!(still, fly(&SimConfig::default(), FlightWorld::AsConfigured));
        assert_ne!(still, fly(&stormy, FlightWorld::Seeded(3)));
    }

    /// With noisy sensors a flight gives its controller the estimator's position sigma, the
    /// same in `observe` and `observation`; with perfect sensors (the wind estimated or not)
    /// and in still air it is 0.
    #[test]
    fn a_flight_gives_the_estimators_position_sigma() {
        let targets = [Target::new(0.3, 0.2), Target::new(-0.2, 0.1)];
        let sigma_after = |preset: &str, estimating: bool| {
            let sim = SimConfig {
                disturbances: vehicle_sim::Disturbances::preset(preset).unwrap(),
                ..SimConfig::default()
            };
            let mut flight = Flight::new(&sim, &targets, 0).estimating_wind(estimating);
            let mut heuristic = Heuristic::default();
            for _ in 0..500 {
                flight.step(|seen| heuristic.act(seen));
            }
            let given = flight.observe().position_sigma_m;
            assert_eq!(flight.observation().position_sigma_m, given);
            assert_eq!(
                given,
                vehicle_sim::estimator::position_sigma_m(flight.estimator())
            );
            given
        };
        assert!((0.001..0.05).contains(&sigma_after("noisy", false)));
        assert_eq!(sigma_after("breeze", true), 0.0);
        assert_eq!(sigma_after("calm", true), 0.0);
    }

    /// A controller that plans in the wind is given the estimator's wind; with perfect sensors
    /// its state and the hit test stay the reading's, and in still air nothing changes.
    #[test]
    fn a_flight_estimating_the_wind_gives_it_and_keeps_the_reading() {
        let breeze = SimConfig {
            disturbances: vehicle_sim::Disturbances::preset("breeze").unwrap(),
            ..SimConfig::default()
        };
        let calm = SimConfig::default();
        let targets = [Target::new(0.3, 0.2), Target::new(-0.2, 0.1)];
        // (states seen, winds given, hits)
        let fly = |sim: &SimConfig, estimating: bool| {
            let mut flight = Flight::new(sim, &targets, 0).estimating_wind(estimating);
            let mut heuristic = Heuristic::default();
            let mut seen = Vec::new();
            let mut winds = Vec::new();
            for _ in 0..1500 {
                flight.step(|observation| {
                    seen.push(observation.state);
                    winds.push(observation.wind_mps);
                    heuristic.act(observation)
                });
            }
            assert_eq!(flight.observation().wind_mps, *winds.last().unwrap());
            (seen, winds, flight.hits())
        };
        let (seen, winds, hits) = fly(&breeze, true);
        let (unaware_seen, unaware_winds, unaware_hits) = fly(&breeze, false);
        assert_eq!(
            seen, unaware_seen,
            "the state given is the reading either way"
        );
        assert_eq!(
            hits, unaware_hits,
            "the hit test judges the reading either way"
        );
        assert!(unaware_winds.iter().all(|w| *w == [0.0, 0.0]));
        let [x, y] = *winds.last().unwrap();
        assert!((x - 0.1).abs() < 0.01 && y.abs() < 0.01, "{x}, {y}");
        let (calm_seen, calm_winds, calm_hits) = fly(&calm, true);
        assert_eq!((calm_seen, calm_hits), {
            let (s, _, h) = fly(&calm, false);
            (s, h)
        });
        assert!(calm_winds.iter().all(|w| *w == [0.0, 0.0]));
    }
}
