//! The seed simulator's flight model (DroneControllerMLiS `drone.py`, after its drag fix).
//!
//! The integrator is the seed's "two half steps": accelerations at the start of the step move
//! velocity and position half a step; accelerations re-evaluated at the half-step pitch finish
//! it. Two details of the seed are kept on purpose because the golden trajectories depend on
//! them: the drag terms (linear and pitch) use the *start-of-step* velocities in both halves,
//! and the pitch drag is `pitch_drag * |pitch_velocity|` (it always pushes the pitch rate
//! negative, whatever its sign).

use serde::{Deserialize, Serialize};

use crate::lanes::{F64s, Real};

/// Parameters of the flight model. Defaults are the seed's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelParams {
    /// Vehicle mass, kg. Seed: 1.0. Divides thrust and torque (the seed uses mass as inertia).
    pub mass_kg: f64,
    /// Gravitational acceleration, m/s², pointing down (-y). Seed: 1.0 (it writes `g = -1/mass`,
    /// which is the same at mass 1).
    pub gravity_mps2: f64,
    /// Linear drag on each velocity component, 1/s: `a -= linear_drag * v`. Seed: 1.0.
    pub linear_drag_per_s: f64,
    /// Pitch drag constant, 1/s: `pitch_acc -= pitch_drag * |pitch_velocity|`. Seed: 0.3.
    pub pitch_drag_per_s: f64,
    /// Torque per unit of thrust difference, m: `torque = (left - right) * turning_constant`.
    /// Seed: 1.0.
    pub turning_constant_m: f64,
    /// Thrust of one propeller at command 1.0, N. Seed: 1.0.
    pub max_thrust_n: f64,
    /// Integration step, s. Seed: 0.01.
    pub dt_secs: f64,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self {
            mass_kg: 1.0,
            gravity_mps2: 1.0,
            linear_drag_per_s: 1.0,
            pitch_drag_per_s: 0.3,
            turning_constant_m: 1.0,
            max_thrust_n: 1.0,
            dt_secs: 0.01,
        }
    }
}

/// The vehicle's state in the sim plane.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Horizontal position, m (+x is local North in MAVLink terms).
    pub x_m: f64,
    /// Vertical position, m, up.
    pub y_m: f64,
    /// Horizontal velocity, m/s.
    pub velocity_x_mps: f64,
    /// Vertical velocity, m/s, up.
    pub velocity_y_mps: f64,
    /// Pitch, rad; positive tilts the thrust towards +x.
    pub pitch_rad: f64,
    /// Pitch rate, rad/s.
    pub pitch_velocity_radps: f64,
}

impl State {
    /// The seed's initial state: at the origin, at rest, level.
    pub const START: State = State {
        x_m: 0.0,
        y_m: 0.0,
        velocity_x_mps: 0.0,
        velocity_y_mps: 0.0,
        pitch_rad: 0.0,
        pitch_velocity_radps: 0.0,
    };

    /// All six variables, in the golden files' column order.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.x_m,
            self.y_m,
            self.velocity_x_mps,
            self.velocity_y_mps,
            self.pitch_rad,
            self.pitch_velocity_radps,
        ]
    }

    /// The state of six variables in [`State::to_array`]'s order.
    pub fn from_array(
        [
            x_m,
            y_m,
            velocity_x_mps,
            velocity_y_mps,
            pitch_rad,
            pitch_velocity_radps,
        ]: [f64; 6],
    ) -> Self {
        Self {
            x_m,
            y_m,
            velocity_x_mps,
            velocity_y_mps,
            pitch_rad,
            pitch_velocity_radps,
        }
    }

    /// True when every variable is a finite number.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// A thrust command: each propeller as a fraction of `max_thrust_n`, in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thrusts {
    pub left: f64,
    pub right: f64,
}

impl Thrusts {
    /// Both propellers at half thrust (hover for the seed's parameters).
    pub const HALF: Thrusts = Thrusts {
        left: 0.5,
        right: 0.5,
    };

    #[inline]
    pub fn new(left: f64, right: f64) -> Self {
        Self { left, right }
    }

    /// Each command clamped to [0, 1], NaN read as 0 (no thrust), and whether anything changed.
    #[inline]
    pub fn clamped(self) -> (Thrusts, bool) {
        let left = clamp_fraction(self.left);
        let right = clamp_fraction(self.right);
        let changed =
            left.to_bits() != self.left.to_bits() || right.to_bits() != self.right.to_bits();
        (Thrusts { left, right }, changed)
    }
}

#[inline]
fn clamp_fraction(value: f64) -> f64 {
    if value.is_nan() {
        0.0
    } else {
        value.clamp(0.0, 1.0)
    }
}

/// Advances `state` by one step of `params.dt_secs` under `thrusts`.
///
/// Commands outside [0, 1] (or NaN) are clamped first, so a bad command never produces a
/// non-finite state by itself.
#[inline(always)]
pub fn step(params: &ModelParams, state: &State, thrusts: Thrusts) -> State {
    // `v - 0.0` is `v` for every float, so still air is the seed's step, bit for bit (and the
    // compiler drops the subtraction).
    step_in_wind(params, state, thrusts, [0.0, 0.0])
}

/// [`step`] in a wind of `wind_mps` (x, y): the linear drag acts on the velocity relative to
/// the air, `drag * (velocity - wind)`.
#[inline(always)]
pub fn step_in_wind(
    params: &ModelParams,
    state: &State,
    thrusts: Thrusts,
    wind_mps: [f64; 2],
) -> State {
    let drive = Drive::new(params, thrusts);
    integrate(params, &Kinematics::from(*state), &drive, wind_mps).into()
}

/// [`step`] of `N` flights side by side, lane `l` flying `drives` lane `l` in still air: each
/// lane's state is the bits [`step`] gives it alone. Compiled where wide vector units are
/// enabled, the lanes share instructions.
#[inline(always)]
pub fn step_lanes<const N: usize>(
    params: &ModelParams,
    states: &Kinematics<F64s<N>>,
    drives: &Drive<F64s<N>>,
) -> Kinematics<F64s<N>> {
    integrate(params, states, drives, [F64s::splat(0.0); 2])
}

/// [`step_lanes`] of eight flights, compiled for AVX2 where the CPU has it (a cached check per
/// call): each lane's state is the bits [`step`] gives it alone. For loops that step many
/// flights one step at a time (`trainer::Flights`).
#[inline]
pub fn step_eight(
    params: &ModelParams,
    states: &Kinematics<F64s<8>>,
    drives: &Drive<F64s<8>>,
) -> Kinematics<F64s<8>> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        #[allow(unsafe_code)]
        let stepped = unsafe { step_eight_avx2(params, states, drives) };
        return stepped;
    }
    step_lanes(params, states, drives)
}

/// [`step_lanes`] compiled for AVX2: no fused multiply-adds (Rust never contracts `a * b + c`),
/// so each lane rounds as alone.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_eight_avx2(
    params: &ModelParams,
    states: &Kinematics<F64s<8>>,
    drives: &Drive<F64s<8>>,
) -> Kinematics<F64s<8>> {
    step_lanes(params, states, drives)
}

/// [`step_lanes`] in a wind of `wind_mps` (x, y), the same in every lane: each lane's state is
/// the bits [`step_in_wind`] gives it alone.
#[inline(always)]
pub fn step_lanes_in_wind<const N: usize>(
    params: &ModelParams,
    states: &Kinematics<F64s<N>>,
    drives: &Drive<F64s<N>>,
    wind_mps: [f64; 2],
) -> Kinematics<F64s<N>> {
    integrate(
        params,
        states,
        drives,
        [F64s::splat(wind_mps[0]), F64s::splat(wind_mps[1])],
    )
}

/// A [`State`]'s six variables in any [`Real`]: one flight's, or lanes of several.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics<R> {
    pub x_m: R,
    pub y_m: R,
    pub velocity_x_mps: R,
    pub velocity_y_mps: R,
    pub pitch_rad: R,
    pub pitch_velocity_radps: R,
}

impl From<State> for Kinematics<f64> {
    #[inline(always)]
    fn from(s: State) -> Self {
        Self {
            x_m: s.x_m,
            y_m: s.y_m,
            velocity_x_mps: s.velocity_x_mps,
            velocity_y_mps: s.velocity_y_mps,
            pitch_rad: s.pitch_rad,
            pitch_velocity_radps: s.pitch_velocity_radps,
        }
    }
}

impl From<Kinematics<f64>> for State {
    #[inline(always)]
    fn from(k: Kinematics<f64>) -> Self {
        Self {
            x_m: k.x_m,
            y_m: k.y_m,
            velocity_x_mps: k.velocity_x_mps,
            velocity_y_mps: k.velocity_y_mps,
            pitch_rad: k.pitch_rad,
            pitch_velocity_radps: k.pitch_velocity_radps,
        }
    }
}

impl<const N: usize> Kinematics<F64s<N>> {
    /// Every lane at `state`.
    #[inline(always)]
    pub fn splat(state: State) -> Self {
        Self {
            x_m: F64s::splat(state.x_m),
            y_m: F64s::splat(state.y_m),
            velocity_x_mps: F64s::splat(state.velocity_x_mps),
            velocity_y_mps: F64s::splat(state.velocity_y_mps),
            pitch_rad: F64s::splat(state.pitch_rad),
            pitch_velocity_radps: F64s::splat(state.pitch_velocity_radps),
        }
    }

    /// Lane `l` at `states[l]`.
    #[inline(always)]
    pub fn lanes(states: &[State; N]) -> Self {
        Self {
            x_m: F64s::from_fn(|l| states[l].x_m),
            y_m: F64s::from_fn(|l| states[l].y_m),
            velocity_x_mps: F64s::from_fn(|l| states[l].velocity_x_mps),
            velocity_y_mps: F64s::from_fn(|l| states[l].velocity_y_mps),
            pitch_rad: F64s::from_fn(|l| states[l].pitch_rad),
            pitch_velocity_radps: F64s::from_fn(|l| states[l].pitch_velocity_radps),
        }
    }

    /// Lane `lane`'s state.
    #[inline(always)]
    pub fn lane(&self, lane: usize) -> State {
        State {
            x_m: self.x_m.lane(lane),
            y_m: self.y_m.lane(lane),
            velocity_x_mps: self.velocity_x_mps.lane(lane),
            velocity_y_mps: self.velocity_y_mps.lane(lane),
            pitch_rad: self.pitch_rad.lane(lane),
            pitch_velocity_radps: self.pitch_velocity_radps.lane(lane),
        }
    }
}

/// What a command does, per unit mass: the thrust along the body axis and the torque, from
/// the clamped command. It stays the same while the command does (a planner's knot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive<R> {
    pub thrust_per_mass: R,
    pub torque_per_mass: R,
}

impl Drive<f64> {
    #[inline(always)]
    pub fn new(params: &ModelParams, thrusts: Thrusts) -> Self {
        let (thrusts, _) = thrusts.clamped();
        per_mass(
            params,
            thrusts.left * params.max_thrust_n,
            thrusts.right * params.max_thrust_n,
        )
    }
}

/// The drive of propeller thrusts `thrust_left_n`, `thrust_right_n` (clamped commands times
/// the maximum), in any [`Real`].
#[inline(always)]
fn per_mass<R: Real>(params: &ModelParams, thrust_left_n: R, thrust_right_n: R) -> Drive<R> {
    // Multiplying by 1/mass keeps the division off the step-to-step dependency chain (the
    // thrusts depend on the state through the policy). At the seed's mass of 1 this is
    // bit-identical to the seed's `(thrust * sin) / mass`; at other masses within an ulp.
    let inverse_mass = R::splat(1.0 / params.mass_kg);
    let torque = (thrust_left_n - thrust_right_n) * R::splat(params.turning_constant_m);
    Drive {
        thrust_per_mass: (thrust_left_n + thrust_right_n) * inverse_mass,
        torque_per_mass: torque * inverse_mass,
    }
}

impl<const N: usize> Drive<F64s<N>> {
    /// Lane `l` driven by thrusts `left[l]`, `right[l]` (fractions of full thrust): each
    /// lane the bits of [`Drive::new`] of its pair, the inverse mass computed once.
    #[inline(always)]
    pub fn from_thrusts(params: &ModelParams, left: F64s<N>, right: F64s<N>) -> Self {
        let max_thrust_n = F64s::splat(params.max_thrust_n);
        per_mass(
            params,
            left.map(clamp_fraction) * max_thrust_n,
            right.map(clamp_fraction) * max_thrust_n,
        )
    }

    /// Lane `l` driven by `drives[l]`.
    #[inline(always)]
    pub fn lanes(drives: &[Drive<f64>; N]) -> Self {
        Self {
            thrust_per_mass: F64s::from_fn(|l| drives[l].thrust_per_mass),
            torque_per_mass: F64s::from_fn(|l| drives[l].torque_per_mass),
        }
    }
}

/// The seed's two half steps (module docs), in any [`Real`].
#[inline(always)]
fn integrate<R: Real>(
    params: &ModelParams,
    state: &Kinematics<R>,
    drive: &Drive<R>,
    wind_mps: [R; 2],
) -> Kinematics<R> {
    let c = R::splat;
    let half_dt = c(params.dt_secs / 2.0);
    let thrust_per_mass = drive.thrust_per_mass;

    // Drag terms are evaluated once, from the start-of-step velocities (the seed's choice).
    let drag_x = c(params.linear_drag_per_s) * (state.velocity_x_mps - wind_mps[0]);
    let drag_y = c(params.linear_drag_per_s) * (state.velocity_y_mps - wind_mps[1]);
    let pitch_acc =
        drive.torque_per_mass - c(params.pitch_drag_per_s) * state.pitch_velocity_radps.abs();

    // First half step, thrust direction at the start-of-step pitch.
    let (sin_start, cos_start) = state.pitch_rad.sin_cos();
    let acc_x = thrust_per_mass * sin_start - drag_x;
    let acc_y = thrust_per_mass * cos_start - c(params.gravity_mps2) - drag_y;
    let velocity_x_half = state.velocity_x_mps + acc_x * half_dt;
    let velocity_y_half = state.velocity_y_mps + acc_y * half_dt;
    let pitch_velocity_half = state.pitch_velocity_radps + pitch_acc * half_dt;
    let x_half = state.x_m + velocity_x_half * half_dt;
    let y_half = state.y_m + velocity_y_half * half_dt;
    let pitch_half = state.pitch_rad + pitch_velocity_half * half_dt;

    // Second half step, thrust direction at the half-step pitch.
    let (sin_half, cos_half) = pitch_half.sin_cos();
    let acc_x = thrust_per_mass * sin_half - drag_x;
    let acc_y = thrust_per_mass * cos_half - c(params.gravity_mps2) - drag_y;
    let velocity_x_mps = velocity_x_half + acc_x * half_dt;
    let velocity_y_mps = velocity_y_half + acc_y * half_dt;
    let pitch_velocity_radps = pitch_velocity_half + pitch_acc * half_dt;

    Kinematics {
        x_m: x_half + velocity_x_mps * half_dt,
        y_m: y_half + velocity_y_mps * half_dt,
        velocity_x_mps,
        velocity_y_mps,
        pitch_rad: pitch_half + pitch_velocity_radps * half_dt,
        pitch_velocity_radps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drives_made_from_thrust_lanes_are_each_pairs_drive() {
        let params = ModelParams {
            mass_kg: 1.3,
            turning_constant_m: 0.7,
            ..ModelParams::default()
        };
        let left = [0.5, 0.0, 1.0, 0.3, -0.2, 1.4, f64::NAN, 0.123_456_789];
        let right = [0.5, 1.0, 0.0, 0.7, 0.4, 0.9, 0.2, 0.987_654_321];
        let lanes = Drive::from_thrusts(&params, F64s(left), F64s(right));
        for lane in 0..8 {
            let alone = Drive::new(&params, Thrusts::new(left[lane], right[lane]));
            assert_eq!(
                (
                    lanes.thrust_per_mass.lane(lane).to_bits(),
                    lanes.torque_per_mass.lane(lane).to_bits()
                ),
                (
                    alone.thrust_per_mass.to_bits(),
                    alone.torque_per_mass.to_bits()
                ),
                "lane {lane}"
            );
        }
    }

    #[test]
    fn hover_thrust_holds_the_start_state() {
        let params = ModelParams::default();
        let mut state = State::START;
        for _ in 0..1000 {
            state = step(&params, &state, Thrusts::HALF);
        }
        assert_eq!(state, State::START);
    }

    /// Thrust scales with `max_thrust_n`, torque with `turning_constant_m`, and accelerations
    /// with 1 / `mass_kg` (the seed's 1, 1 and 1 cannot tell `*` from `/`): 2 kg with 2 N
    /// propellers hovers at half thrust, and with 1 N ones falls at (1 N - 2 N) / 2 kg =
    /// -0.5 m/s^2 from rest (no drag yet).
    #[test]
    fn thrust_and_mass_scale_the_acceleration() {
        let heavy = ModelParams {
            mass_kg: 2.0,
            max_thrust_n: 2.0,
            gravity_mps2: 1.0,
            ..ModelParams::default()
        };
        assert_eq!(step(&heavy, &State::START, Thrusts::HALF), State::START);
        let weak = ModelParams {
            max_thrust_n: 1.0,
            ..heavy
        };
        let after = step(&weak, &State::START, Thrusts::HALF);
        assert!(
            (after.velocity_y_mps + 0.5 * weak.dt_secs).abs() < 1e-15,
            "{after:?}"
        );
        // Torque: (0.75 - 0.25) x 1 N x 0.5 m = 0.25, over 2 kg: 0.125 rad/s^2 from rest.
        let lever = ModelParams {
            turning_constant_m: 0.5,
            ..weak
        };
        let turned = step(&lever, &State::START, Thrusts::new(0.75, 0.25));
        assert!(
            (turned.pitch_velocity_radps - 0.125 * lever.dt_secs).abs() < 1e-15,
            "{turned:?}"
        );
    }

    #[test]
    fn no_thrust_falls_towards_terminal_velocity() {
        let params = ModelParams::default();
        let mut state = State::START;
        for _ in 0..2000 {
            state = step(&params, &state, Thrusts::new(0.0, 0.0));
        }
        // Terminal velocity is gravity / drag = 1 m/s downwards.
        assert!((state.velocity_y_mps + 1.0).abs() < 1e-6, "{state:?}");
        assert_eq!(state.x_m, 0.0);
    }

    #[test]
    fn more_left_thrust_pitches_positive_and_moves_right() {
        let params = ModelParams::default();
        let mut state = State::START;
        for _ in 0..50 {
            state = step(&params, &state, Thrusts::new(0.55, 0.5));
        }
        assert!(state.pitch_rad > 0.0);
        assert!(state.velocity_x_mps > 0.0);
    }

    #[test]
    fn bad_commands_are_clamped_not_propagated() {
        let params = ModelParams::default();
        let state = step(&params, &State::START, Thrusts::new(f64::NAN, 7.0));
        assert!(state.is_finite());
        assert_eq!(
            step(&params, &State::START, Thrusts::new(0.0, 1.0)),
            state,
            "NaN reads as 0 and 7 as 1"
        );
        let (clamped, changed) = Thrusts::new(-1.0, f64::INFINITY).clamped();
        assert!(changed);
        assert_eq!(clamped, Thrusts::new(0.0, 1.0));
        assert!(!Thrusts::HALF.clamped().1);
        // One side out of range is a change too.
        assert_eq!(
            Thrusts::new(0.5, 1.5).clamped(),
            (Thrusts::new(0.5, 1.0), true)
        );
        assert_eq!(
            Thrusts::new(-0.5, 0.5).clamped(),
            (Thrusts::new(0.0, 0.5), true)
        );
    }

    /// Flights stepped side by side have the bits each has alone: random states (pitches
    /// past pi/4 too, so some steps take the reduction in one lane only) and commands
    /// (outside [0, 1] and NaN too), at the seed's parameters and at others.
    #[test]
    fn lanes_step_as_each_flight_alone() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let odd = ModelParams {
            mass_kg: 1.3,
            linear_drag_per_s: 0.7,
            max_thrust_n: 1.1,
            ..ModelParams::default()
        };
        for params in [ModelParams::default(), odd] {
            for round in 0..2000 {
                let pitch_spread = if round % 2 == 0 { 0.5 } else { 3.0 };
                let states: [State; 8] = std::array::from_fn(|_| State {
                    x_m: rng.random_range(-1.0..1.0),
                    y_m: rng.random_range(-1.0..1.0),
                    velocity_x_mps: rng.random_range(-2.0..2.0),
                    velocity_y_mps: rng.random_range(-2.0..2.0),
                    pitch_rad: rng.random_range(-pitch_spread..pitch_spread),
                    pitch_velocity_radps: rng.random_range(-5.0..5.0),
                });
                let thrusts: [Thrusts; 8] = std::array::from_fn(|lane| match (round, lane) {
                    (7, 0) => Thrusts::new(f64::NAN, 1.5),
                    _ => Thrusts::new(rng.random_range(-0.1..1.1), rng.random_range(-0.1..1.1)),
                });
                let lanes = Kinematics::lanes(&states);
                let drives = Drive::lanes(&thrusts.map(|t| Drive::new(&params, t)));
                let stepped = step_lanes(&params, &lanes, &drives);
                let eight = step_eight(&params, &lanes, &drives);
                let wind = [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)];
                let in_wind = step_lanes_in_wind(&params, &lanes, &drives, wind);
                for lane in 0..8 {
                    let alone = step(&params, &states[lane], thrusts[lane]);
                    let alone_calm = alone.to_array().map(f64::to_bits);
                    assert_eq!(
                        stepped.lane(lane).to_array().map(f64::to_bits),
                        alone_calm,
                        "round {round} lane {lane}"
                    );
                    assert_eq!(
                        eight.lane(lane).to_array().map(f64::to_bits),
                        alone_calm,
                        "step_eight: round {round} lane {lane}"
                    );
                    let alone = step_in_wind(&params, &states[lane], thrusts[lane], wind);
                    assert_eq!(
                        in_wind.lane(lane).to_array().map(f64::to_bits),
                        alone.to_array().map(f64::to_bits),
                        "round {round} lane {lane} in wind {wind:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_state_as_six_numbers_in_its_documented_order() {
        let state = State {
            x_m: 1.0,
            y_m: 2.0,
            velocity_x_mps: 3.0,
            velocity_y_mps: 4.0,
            pitch_rad: 5.0,
            pitch_velocity_radps: 6.0,
        };
        assert_eq!(state.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(State::from_array(state.to_array()), state);
        assert!(state.is_finite());
        for i in 0..6 {
            let mut values = state.to_array();
            values[i] = f64::NAN;
            assert!(!State::from_array(values).is_finite(), "NaN at {i}");
            values[i] = f64::NEG_INFINITY;
            assert!(!State::from_array(values).is_finite(), "-inf at {i}");
        }
    }
}
