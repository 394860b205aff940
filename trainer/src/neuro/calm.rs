//! Fitness flights of report networks in still air, eight side by side with their states kept
//! as lanes from step to step. [`super::lockstep_fitness`] flies them through
//! [`Flights`](crate::flight::Flights), which gathers each flight's state into lanes for the
//! model step and scatters it back every step; here the group's states, delay lines, targets
//! and rewards stay lanes, and only a hit (a few times a minute) is handled lane by lane.
//!
//! Each lane does what its flight does alone in the flight loop ([`crate::flight::Flight`]:
//! observe, decide, step, hit test, bounds) and what its scorer does with the step, the same
//! operations in the same order, so its fitness is the bits [`super::policy_fitness`] gives
//! it. The tests below pin that against both.

use policy::NeuralPolicy;
use policy::batch::{BatchScratch, LANES, Lanes, NetworkLanes};
use vehicle_sim::lanes::{F64s, Real};
use vehicle_sim::{Band, Drive, HitTest, Kinematics, ModelParams, SimConfig, State, Target};

use super::config::NeuroRewards;
use super::fitness::{Fitness, FitnessFlight, StepWeights};

/// One `f64` per lane.
type Wide = F64s<LANES>;

/// Lane `l` of `yes` where `mask[l]`, else of `no`.
#[inline(always)]
fn select(mask: &[bool; LANES], yes: Wide, no: Wide) -> Wide {
    Wide::from_fn(|l| if mask[l] { yes.lane(l) } else { no.lane(l) })
}

/// Whether `flight` meets no disturbance (its world is still air), so it can fly here.
pub fn flies_calm(flight: &FitnessFlight, sim: &SimConfig) -> bool {
    flight.flight(sim).disturbance().is_none()
}

/// Lane `l` of `networks` flies `flights[l]` for up to `steps`, each flight in still air
/// ([`flies_calm`]): each fitness is what [`super::policy_fitness`] gives that network on
/// that flight alone, bit for bit.
pub fn calm_fitness(
    networks: &NetworkLanes,
    sim: &SimConfig,
    flights: &[&FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Vec<Fitness> {
    assert_eq!(flights.len(), networks.count(), "a network per flight");
    debug_assert!(flights.iter().all(|f| flies_calm(f, sim)));
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        #[allow(unsafe_code)]
        let flown = unsafe { fly_avx2(networks, sim, flights, steps, rewards) };
        return flown;
    }
    fly(networks, sim, flights, steps, rewards)
}

/// [`fly`] compiled for AVX2: each lane operation one vector instruction, no fused
/// multiply-adds (Rust never contracts `a * b + c`), so each lane rounds as alone.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fly_avx2(
    networks: &NetworkLanes,
    sim: &SimConfig,
    flights: &[&FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Vec<Fitness> {
    fly(networks, sim, flights, steps, rewards)
}

#[inline(always)]
fn fly(
    networks: &NetworkLanes,
    sim: &SimConfig,
    flights: &[&FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Vec<Fitness> {
    let mut group = Group::new(sim, flights, steps, rewards);
    let mut scratch = BatchScratch::default();
    while steps > 0 && group.flying.contains(&true) {
        group.step(networks, &mut scratch);
    }
    group.flown
}

/// Eight flights (lanes past the flights' count never fly).
struct Group<'a> {
    model: ModelParams,
    /// The screen, edges included (`World::in_bounds`, branch-free for lanes).
    screen: Band,
    weights: StepWeights,
    steps: u64,
    /// Steps taken (every flying lane has taken them all).
    taken: u64,
    state: Kinematics<Wide>,
    /// The last states, slot `t % len` holding step `t`'s (the start state before the
    /// flight is that old): a lane's delay line reads the slot of its delay.
    history: Vec<Kinematics<Wide>>,
    /// The slot this step's state goes to (`taken % history.len()`).
    slot: usize,
    delay_steps: [usize; LANES],
    /// Every lane sees states of the same age.
    delays_alike: bool,
    targets: [&'a [Target]; LANES],
    /// Each lane's hits so far (the index of its current target).
    hits: [usize; LANES],
    aim_x_m: Wide,
    aim_y_m: Wide,
    /// The hit test's bound on the squared distance; -inf once a lane's targets are used up
    /// (nothing left to hit, the seed aiming at the origin).
    below_m2: Wide,
    /// The network's last outputs, fed back as inputs.
    last: [Lanes; 2],
    reward: Wide,
    /// The distance to the chased target before the step, where there is one (progress).
    before_m: Wide,
    has_before: [bool; LANES],
    flying: [bool; LANES],
    /// Each flight's fitness, written when it stops.
    flown: Vec<Fitness>,
}

impl<'a> Group<'a> {
    fn new(
        sim: &SimConfig,
        flights: &[&'a FitnessFlight],
        steps: u64,
        rewards: &NeuroRewards,
    ) -> Self {
        let weights = StepWeights::new(sim, rewards);
        let lane_flight = |l: usize| flights.get(l).copied();
        // Lanes past the flights' count take the first flight's delay, so a part-filled group
        // of flights of one age reads one slot too.
        let delay_steps: [usize; LANES] = std::array::from_fn(|l| {
            lane_flight(l)
                .or(flights.first().copied())
                .map_or(0, |f| f.delay_steps)
        });
        let longest = delay_steps.iter().copied().max().unwrap_or(0);
        let targets: [&[Target]; LANES] =
            std::array::from_fn(|l| lane_flight(l).map_or(&[][..], |f| f.targets.as_slice()));
        let below_m2 = HitTest::new(sim.world.hit_radius_m).below_m2();
        let mut group = Self {
            model: sim.model,
            screen: sim.world.band(0.0),
            weights,
            steps,
            taken: 0,
            state: Kinematics::splat(State::START),
            history: vec![Kinematics::splat(State::START); longest + 1],
            slot: 0,
            delay_steps,
            delays_alike: delay_steps.iter().all(|&d| d == delay_steps[0]),
            targets,
            hits: [0; LANES],
            aim_x_m: Wide::splat(0.0),
            aim_y_m: Wide::splat(0.0),
            below_m2: Wide::splat(below_m2),
            last: NeuralPolicy::INITIAL_OUTPUTS.map(|v| [v; LANES]),
            reward: Wide::splat(0.0),
            before_m: Wide::splat(0.0),
            has_before: [false; LANES],
            flying: std::array::from_fn(|l| l < flights.len()),
            flown: vec![Fitness::ZERO; flights.len()],
        };
        for lane in 0..LANES {
            group.aim(lane);
        }
        group
    }

    /// Lane `lane` aims at its current target, or at the origin with nothing to hit once its
    /// targets are used up (the seed's `TargetQueue::aim`).
    fn aim(&mut self, lane: usize) {
        let target = match self.targets[lane].get(self.hits[lane]) {
            Some(&target) => target,
            None => {
                self.below_m2.0[lane] = f64::NEG_INFINITY;
                Target::ORIGIN
            }
        };
        self.aim_x_m.0[lane] = target.x_m;
        self.aim_y_m.0[lane] = target.y_m;
    }

    /// What each lane's controller sees: its state `delay_steps` old.
    #[inline(always)]
    fn seen(&mut self) -> Kinematics<Wide> {
        let len = self.history.len();
        let now = self.slot;
        self.slot = if now + 1 == len { 0 } else { now + 1 };
        self.history[now] = self.state;
        if len == 1 {
            return self.state;
        }
        // `(now - delay) mod len` without a division per lane.
        let back = |delay: usize| {
            let back = now + len - delay;
            if back >= len { back - len } else { back }
        };
        if self.delays_alike {
            // Every lane the same age (an ES generation's flight): one slot, whole.
            return self.history[back(self.delay_steps[0])];
        }
        let slot: [usize; LANES] = std::array::from_fn(|l| back(self.delay_steps[l]));
        let history = &self.history;
        let lanes = |field: fn(&Kinematics<Wide>) -> &Wide| {
            Wide::from_fn(|l| field(&history[slot[l]]).lane(l))
        };
        Kinematics {
            x_m: lanes(|k| &k.x_m),
            y_m: lanes(|k| &k.y_m),
            velocity_x_mps: lanes(|k| &k.velocity_x_mps),
            velocity_y_mps: lanes(|k| &k.velocity_y_mps),
            pitch_rad: lanes(|k| &k.pitch_rad),
            pitch_velocity_radps: lanes(|k| &k.pitch_velocity_radps),
        }
    }

    /// One step of every lane: observe, decide in one pass, step the model, then each flying
    /// lane's hit test, bounds and score.
    #[inline(always)]
    fn step(&mut self, networks: &NetworkLanes, scratch: &mut BatchScratch) {
        let seen = self.seen();
        // `NeuralPolicy::inputs`: target minus the seen position, then the seen velocities,
        // pitch and pitch rate, each rounded to f32, and the fed-back outputs.
        let narrow = |v: Wide| -> Lanes { std::array::from_fn(|l| v.lane(l) as f32) };
        let inputs = [
            narrow(self.aim_x_m - seen.x_m),
            narrow(self.aim_y_m - seen.y_m),
            narrow(seen.velocity_x_mps),
            narrow(seen.velocity_y_mps),
            narrow(seen.pitch_rad),
            narrow(seen.pitch_velocity_radps),
            self.last[0],
            self.last[1],
        ];
        let outputs = networks.forward(&inputs, scratch);
        self.last = outputs;
        let widen = |v: &Lanes| Wide::from_fn(|l| f64::from(v[l]));
        let drive = Drive::from_thrusts(&self.model, widen(&outputs[0]), widen(&outputs[1]));
        let next = vehicle_sim::step_lanes(&self.model, &self.state, &drive);
        // Stopped lanes rest at the start, so their states never take the model's slow path.
        let resting = Kinematics::<Wide>::splat(State::START);
        let keep = |next: Wide, rest: Wide| select(&self.flying, next, rest);
        self.state = Kinematics {
            x_m: keep(next.x_m, resting.x_m),
            y_m: keep(next.y_m, resting.y_m),
            velocity_x_mps: keep(next.velocity_x_mps, resting.velocity_x_mps),
            velocity_y_mps: keep(next.velocity_y_mps, resting.velocity_y_mps),
            pitch_rad: keep(next.pitch_rad, resting.pitch_rad),
            pitch_velocity_radps: keep(next.pitch_velocity_radps, resting.pitch_velocity_radps),
        };
        self.taken += 1;
        self.score(&next);
    }

    /// The hit test, the bounds and the score of the step to `next`, then the lanes whose
    /// flights end.
    #[inline(always)]
    fn score(&mut self, next: &Kinematics<Wide>) {
        let w = self.weights;
        // `World::squared_distance_m2` (the scorer's target-minus-state offsets are their
        // negations: the same squares).
        let dx = next.x_m - self.aim_x_m;
        let dy = next.y_m - self.aim_y_m;
        let squared_m2 = dx * dx + dy * dy;
        let hit: [bool; LANES] =
            std::array::from_fn(|l| self.flying[l] && squared_m2.lane(l) < self.below_m2.lane(l));
        let in_bounds: [bool; LANES] =
            std::array::from_fn(|l| self.screen.contains(next.x_m.lane(l), next.y_m.lane(l)));
        // The scorer's sums, term by term in its order.
        let mut reward = select(&hit, self.reward + Wide::splat(w.hit), self.reward);
        let distance_m = if w.root_free() {
            squared_m2
        } else {
            squared_m2.map(f64::sqrt)
        };
        reward = reward - Wide::splat(w.distance) * distance_m;
        if w.progress_per_m != 0.0 {
            let progressed = reward + Wide::splat(w.progress_per_m) * (self.before_m - distance_m);
            reward = select(&self.has_before, progressed, reward);
            self.has_before = std::array::from_fn(|l| !hit[l]);
            self.before_m = distance_m;
        }
        reward = select(&in_bounds, reward, reward - Wide::splat(w.out_of_bounds));
        // Stopped lanes keep the reward they stopped with.
        self.reward = select(&self.flying, reward, self.reward);
        // `State::is_finite` as one sum a lane: `v * 0` is 0 (or -0) for a finite value and
        // NaN for an infinite or NaN one, so the sum is 0 exactly when all six are finite.
        let zero = |v: Wide| v * Wide::splat(0.0);
        let probe = zero(next.x_m)
            + zero(next.y_m)
            + zero(next.velocity_x_mps)
            + zero(next.velocity_y_mps)
            + zero(next.pitch_rad)
            + zero(next.pitch_velocity_radps);
        let finite: [bool; LANES] = std::array::from_fn(|l| probe.lane(l) == 0.0);
        let mut ends = false;
        for l in 0..LANES {
            ends |=
                self.flying[l] & (hit[l] | !finite[l] | (self.reward.lane(l) < w.early_stop_below));
        }
        if ends || self.taken >= self.steps {
            for lane in 0..LANES {
                if self.flying[lane] {
                    self.end_of_step(lane, hit[lane], in_bounds[lane], finite[lane], distance_m);
                }
            }
        }
    }

    /// Lane `lane` after its step: its hit consumes the target, and a diverged or hopeless
    /// flight, or one out of steps, stops with its fitness.
    #[cold]
    fn end_of_step(
        &mut self,
        lane: usize,
        hit: bool,
        in_bounds: bool,
        finite: bool,
        distance_m: Wide,
    ) {
        if hit {
            self.hits[lane] += 1;
            self.aim(lane);
        }
        let w = self.weights;
        let reward = &mut self.reward.0[lane];
        let stops = if !finite {
            *reward = f64::NEG_INFINITY;
            true
        } else if *reward < w.early_stop_below {
            let last_step =
                -w.distance * distance_m.lane(lane) - if in_bounds { 0.0 } else { w.out_of_bounds };
            *reward += last_step * (self.steps - self.taken) as f64;
            true
        } else {
            self.taken >= self.steps
        };
        if stops {
            self.flying[lane] = false;
            self.flown[lane] = Fitness {
                reward: *reward,
                hits: self.hits[lane],
                steps: self.taken,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use policy::neural::Activation;
    use policy::{Network, NeuralBatch, NeuralPolicy, Topology};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use vehicle_sim::targets::{TargetArea, generate_with};

    use super::*;
    use crate::flight::FlightWorld;
    use crate::neuro::fitness::{lockstep_fitness, policy_fitness};

    fn bits(f: &Fitness) -> (u64, usize, u64) {
        (f.reward.to_bits(), f.hits, f.steps)
    }

    /// The shipped evolved network's parameters (`policies/neural.json`).
    fn shipped() -> Vec<f32> {
        let path = crate::test_support::repo_file("policies/neural.json");
        let text = std::fs::read_to_string(path).unwrap();
        let file: serde_json::Value = serde_json::from_str(&text).unwrap();
        file["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_f64().unwrap() as f32)
            .collect()
    }

    /// Every lane's fitness is its flight's alone and its lockstep one, bit for bit, for
    /// candidates around the shipped network (from near it, which hits targets for the whole
    /// flight, to far off, which falls or diverges): ragged groups (lanes ending at different
    /// steps by early stop, divergence or the step budget), used-up target lists, mixed
    /// delays, part-filled groups, and every scorer term on or off.
    #[test]
    fn calm_lanes_score_as_each_flight_alone() {
        let sim = SimConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let base = shipped();
        let reward_sets = [
            // `policies/neural.toml`'s.
            NeuroRewards {
                hit: 30.0,
                distance_per_m_s: 0.0,
                out_of_bounds_per_s: 5.0,
                ..NeuroRewards::default()
            },
            NeuroRewards::default(),
            NeuroRewards {
                progress_per_m: 20.0,
                early_stop_below: -5.0,
                ..NeuroRewards::default()
            },
        ];
        let (mut lengths, mut hits, mut used_up) = (std::collections::BTreeSet::new(), 0, 0);
        for (case, rewards) in reward_sets.iter().enumerate() {
            for &activation in &[Activation::Relu, Activation::Tanh] {
                let topology = Topology {
                    hidden_activation: activation,
                    ..Topology::REPORT
                };
                // (flights, targets each, steps, one delay for all: an ES generation's groups)
                for &(count, targets, steps, alike) in &[
                    (8, 100, 3000, false),
                    (8, 100, 3000, true),
                    (8, 4, 3000, false),
                    (5, 60, 2000, false),
                    (5, 60, 2000, true),
                    (8, 40, 0, false),
                    (1, 20, 500, false),
                ] {
                    let shared_delay = rng.random_range(1..=4);
                    let networks: Vec<Network> = (0..count)
                        .map(|lane| {
                            let sigma = [0.0, 0.02, 0.05, 0.1, 0.2, 0.4, 1.0, 3.0][lane];
                            let parameters = base
                                .iter()
                                .map(|p| p + rng.random_range(-sigma..=sigma))
                                .collect();
                            Network::new(topology, parameters).unwrap()
                        })
                        .collect();
                    let flights: Vec<FitnessFlight> = (0..count)
                        .map(|_| FitnessFlight {
                            targets: generate_with(&mut rng, targets, TargetArea::default()),
                            delay_steps: if alike {
                                shared_delay
                            } else {
                                rng.random_range(0..=4)
                            },
                            look_ahead: 0,
                            world: FlightWorld::AsConfigured,
                        })
                        .collect();
                    let flight_refs: Vec<&FitnessFlight> = flights.iter().collect();
                    let network_refs: Vec<&Network> = networks.iter().collect();
                    let lanes = NetworkLanes::new(&network_refs);
                    let side_by_side = calm_fitness(&lanes, &sim, &flight_refs, steps, rewards);
                    let mut batch = NeuralBatch::per_lane(&network_refs);
                    let lockstep = lockstep_fitness(&mut batch, &sim, &flight_refs, steps, rewards);
                    for (lane, (network, flight)) in networks.iter().zip(&flights).enumerate() {
                        let mut alone = NeuralPolicy::new(network.clone());
                        let alone = policy_fitness(&mut alone, &sim, flight, steps, rewards);
                        let at = format!("rewards {case}, {activation:?}, lane {lane} of {count}");
                        assert_eq!(bits(&side_by_side[lane]), bits(&alone), "{at}: {alone:?}");
                        assert_eq!(bits(&lockstep[lane]), bits(&alone), "{at}");
                        lengths.insert(alone.steps);
                        hits += alone.hits;
                        used_up += usize::from(alone.hits == targets && targets > 0);
                    }
                }
            }
        }
        // The cases above cover what they say.
        assert!(hits > 300, "{hits} hits");
        assert!(used_up > 0, "no flight used up its targets");
        assert!(lengths.len() > 10, "lanes end at few steps: {lengths:?}");
    }
}
