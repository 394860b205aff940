//! The report's neural policy: inputs dx, dy, velocity_x, velocity_y, pitch, pitch_velocity and
//! the network's own last two outputs; one hidden layer (64 by default); two sigmoid outputs
//! that are the thrusts. Sigmoid hidden units as in the report, or `tanh` (a topology option).
//!
//! Arithmetic is `f32` with a branch-free `exp`, so the hidden layer vectorises on baseline
//! x86-64 (the trainer runs 6e8 of these steps) and gives the same bits on every machine.

use serde::{Deserialize, Serialize};
use vehicle_sim::Thrusts;

use crate::batch::activate_wide;
use crate::error::PolicyError;
use crate::observation::{Observation, Policy};

/// Inputs: six observed values and two fed-back outputs.
pub const INPUT_COUNT: usize = 8;
/// Outputs: left and right thrust.
pub const OUTPUT_COUNT: usize = 2;
/// The names of the inputs, in order.
pub const INPUT_NAMES: [&str; INPUT_COUNT] = [
    "dx_m",
    "dy_m",
    "velocity_x_mps",
    "velocity_y_mps",
    "pitch_rad",
    "pitch_velocity_radps",
    "last_thrust_left",
    "last_thrust_right",
];

/// The activation of the hidden layers (those of Stable-Baselines3's `activation_fn` choices
/// that are elementwise and cheap). In the report's one-hidden-layer form the outputs are
/// always sigmoid; [`Mlp`] takes an [`OutputActivation`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// The report's choice.
    #[default]
    Sigmoid,
    /// `tanh`, zero-centred (SB3's default for PPO and A2C).
    Tanh,
    /// `max(0, x)` (SB3's default for SAC, TD3, DQN).
    Relu,
    /// `x` for x >= 0, `0.01 x` below (PyTorch's default slope).
    LeakyRelu,
    /// `x` for x > 0, `e^x - 1` below (alpha 1, PyTorch's default).
    Elu,
    /// `x * sigmoid(x)` (SiLU / swish).
    Silu,
    /// No activation.
    Identity,
}

/// The network's topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Topology {
    pub inputs: usize,
    pub hidden: usize,
    pub outputs: usize,
    /// Default `sigmoid`.
    #[serde(default)]
    pub hidden_activation: Activation,
}

impl Topology {
    /// The report's 8-64-2.
    pub const REPORT: Topology = Topology {
        inputs: INPUT_COUNT,
        hidden: 64,
        outputs: OUTPUT_COUNT,
        hidden_activation: Activation::Sigmoid,
    };

    /// Number of parameters: `w1` (inputs x hidden), `b1`, `w2` (outputs x hidden), `b2`.
    pub fn parameter_count(&self) -> usize {
        self.inputs * self.hidden + self.hidden + self.outputs * self.hidden + self.outputs
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        if self.inputs != INPUT_COUNT || self.outputs != OUTPUT_COUNT || self.hidden == 0 {
            return Err(PolicyError::Shape {
                field: "topology",
                reason: format!(
                    "expected {INPUT_COUNT} inputs, >= 1 hidden and {OUTPUT_COUNT} outputs, found {}-{}-{}",
                    self.inputs, self.hidden, self.outputs
                ),
            });
        }
        Ok(())
    }
}

/// `e^x` for `f32`, branch-free (Cephes `expf`: split by ln 2, degree-5 polynomial, exponent
/// by bit assembly); relative error about 2e-7. Inputs are clamped to the finite range.
#[inline(always)]
fn exp_f32(x: f32) -> f32 {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const SHIFT: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer.
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2_E + SHIFT;
    let n = shifted - SHIFT;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.987_569_1e-4_f32;
    let p = p * r + 1.398_2e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5; // Cephes writes 5.0000001e-1, which is 0.5 in f32.
    let e_r = p * r * r + r + 1.0;
    // The integer n sits in the low mantissa bits of `shifted`; integer ops vectorise where a
    // float-to-int cast (saturating in Rust) would not.
    let n_bits = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    e_r * scale
}

/// The logistic function.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp_f32(-x))
}

/// `tanh` from the same `exp` (absolute error about 1e-7).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    2.0 / (1.0 + exp_f32(-2.0 * x)) - 1.0
}

// Inlined everywhere, with `for` loops rather than `for_each` closures (which may stay out of
// line), so the batched passes' AVX2 copies get AVX2 activations too.
#[inline(always)]
pub(crate) fn activate(values: &mut [f32], activation: Activation) {
    // One loop per activation, so each stays a straight vectorisable loop.
    match activation {
        Activation::Sigmoid => {
            for v in values {
                *v = sigmoid(*v);
            }
        }
        Activation::Tanh => {
            for v in values {
                *v = tanh(*v);
            }
        }
        Activation::Relu => {
            for v in values {
                *v = v.max(0.0);
            }
        }
        Activation::LeakyRelu => {
            for v in values {
                *v = if *v >= 0.0 { *v } else { 0.01 * *v };
            }
        }
        Activation::Elu => {
            for v in values {
                *v = if *v > 0.0 { *v } else { exp_f32(*v) - 1.0 };
            }
        }
        Activation::Silu => {
            for v in values {
                *v *= sigmoid(*v);
            }
        }
        Activation::Identity => {}
    }
}

/// A feed-forward network with one hidden layer and its parameters in one flat vector (the
/// genome neuroevolution mutates).
///
/// Layout of `parameters`: `w1[input][hidden]` (input-major, so the hidden layer is a sum of
/// scaled contiguous rows), `b1[hidden]`, `w2[output][hidden]`, `b2[output]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    topology: Topology,
    parameters: Vec<f32>,
    /// `parameters` with `w2` input-major too (`w2[hidden][output]`): the layout the batched
    /// pass reads ([`crate::batch`]).
    by_input: Vec<f32>,
}

impl Network {
    pub fn new(topology: Topology, parameters: Vec<f32>) -> Result<Self, PolicyError> {
        topology.validate()?;
        if parameters.len() != topology.parameter_count() {
            return Err(PolicyError::Shape {
                field: "parameters",
                reason: format!(
                    "topology {}-{}-{} needs {} parameters, found {}",
                    topology.inputs,
                    topology.hidden,
                    topology.outputs,
                    topology.parameter_count(),
                    parameters.len()
                ),
            });
        }
        check_finite(&parameters)?;
        let h = topology.hidden;
        let mut by_input = parameters.clone();
        let w2 = (INPUT_COUNT + 1) * h;
        for k in 0..OUTPUT_COUNT {
            for j in 0..h {
                by_input[w2 + j * OUTPUT_COUNT + k] = parameters[w2 + k * h + j];
            }
        }
        Ok(Self {
            topology,
            parameters,
            by_input,
        })
    }

    /// The parameters with every layer's weights input-major (`w1[input][hidden]`,
    /// `b1`, `w2[hidden][output]`, `b2`).
    pub fn parameters_by_input(&self) -> &[f32] {
        &self.by_input
    }

    pub fn topology(&self) -> Topology {
        self.topology
    }

    pub fn parameters(&self) -> &[f32] {
        &self.parameters
    }

    /// One forward pass. `hidden` is scratch space of `topology.hidden` values (kept by the
    /// caller so the hot loop does not allocate).
    #[inline]
    pub fn forward(&self, inputs: &[f32; INPUT_COUNT], hidden: &mut [f32]) -> [f32; OUTPUT_COUNT] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            let outputs = unsafe { self.forward_avx2(inputs, hidden) };
            return outputs;
        }
        self.forward_portable(inputs, hidden)
    }

    /// [`Network::forward`] compiled for AVX2: the same loops eight lanes wide, separate
    /// multiplies and adds (the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2(&self, inputs: &[f32; INPUT_COUNT], hidden: &mut [f32]) -> [f32; OUTPUT_COUNT] {
        self.forward_portable(inputs, hidden)
    }

    #[inline(always)]
    fn forward_portable(
        &self,
        inputs: &[f32; INPUT_COUNT],
        hidden: &mut [f32],
    ) -> [f32; OUTPUT_COUNT] {
        // The report's width gets a copy with every length known at compile time, which the
        // compiler unrolls and vectorises fully; other widths take the general loop. Both do
        // the same operations in the same order, so they give the same bits.
        match self.topology.hidden {
            64 => self.forward_sized::<64>(inputs),
            _ => self.forward_any(inputs, hidden),
        }
    }

    #[inline(always)]
    fn forward_sized<const H: usize>(&self, inputs: &[f32; INPUT_COUNT]) -> [f32; OUTPUT_COUNT] {
        let p = &self.parameters;
        let mut hidden = [0.0f32; H];
        hidden.copy_from_slice(&p[INPUT_COUNT * H..(INPUT_COUNT + 1) * H]);
        for (i, &input) in inputs.iter().enumerate() {
            let row: &[f32; H] = p[i * H..(i + 1) * H].try_into().expect("length H");
            for j in 0..H {
                hidden[j] += row[j] * input;
            }
        }
        activate_wide(&mut hidden, self.topology.hidden_activation);
        let w2 = &p[(INPUT_COUNT + 1) * H..];
        let mut outputs = [0.0f32; OUTPUT_COUNT];
        for (k, out) in outputs.iter_mut().enumerate() {
            let row: &[f32; H] = w2[k * H..(k + 1) * H].try_into().expect("length H");
            *out = sigmoid(w2[OUTPUT_COUNT * H + k] + dot(row, &hidden));
        }
        outputs
    }

    #[inline(always)]
    fn forward_any(&self, inputs: &[f32; INPUT_COUNT], hidden: &mut [f32]) -> [f32; OUTPUT_COUNT] {
        let h = self.topology.hidden;
        let (w1, rest) = self.parameters.split_at(INPUT_COUNT * h);
        let (b1, rest) = rest.split_at(h);
        let (w2, b2) = rest.split_at(OUTPUT_COUNT * h);
        let hidden = &mut hidden[..h];
        hidden.copy_from_slice(b1);
        for (row, &input) in w1.chunks_exact(h).zip(inputs) {
            for (acc, &w) in hidden.iter_mut().zip(row) {
                *acc += w * input;
            }
        }
        activate_wide(hidden, self.topology.hidden_activation);
        let mut outputs = [0.0f32; OUTPUT_COUNT];
        for ((out, row), &bias) in outputs.iter_mut().zip(w2.chunks_exact(h)).zip(b2) {
            *out = sigmoid(bias + dot(row, hidden));
        }
        outputs
    }
}

/// Refuses the first parameter that is not finite (a network's numbers, any form).
pub(crate) fn check_finite(parameters: &[f32]) -> Result<(), PolicyError> {
    match parameters.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(PolicyError::Shape {
            field: "parameters",
            reason: format!("parameter {index} is not finite"),
        }),
        None => Ok(()),
    }
}

/// Dot product with eight partial sums: vectorisable, and one fixed order of additions.
#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut partial = [0.0f32; 8];
    let chunks = a.chunks_exact(8).zip(b.chunks_exact(8));
    for (x, y) in chunks {
        for k in 0..8 {
            partial[k] += x[k] * y[k];
        }
    }
    let tail: f32 = a
        .chunks_exact(8)
        .remainder()
        .iter()
        .zip(b.chunks_exact(8).remainder())
        .map(|(x, y)| x * y)
        .sum();
    eight_and_remainder(|k| partial[k], tail)
}

/// [`dot`]'s order of additions: its eight partial sums in pairs, then the remainder.
#[inline(always)]
pub(crate) fn eight_and_remainder(p: impl Fn(usize) -> f32, remainder: f32) -> f32 {
    ((p(0) + p(4)) + (p(1) + p(5))) + ((p(2) + p(6)) + (p(3) + p(7))) + remainder
}

/// A network flying as a [`Policy`], feeding its last outputs back as inputs.
#[derive(Debug, Clone)]
pub struct NeuralPolicy {
    network: Network,
    last_outputs: [f32; OUTPUT_COUNT],
    hidden: Vec<f32>,
}

impl NeuralPolicy {
    /// What the fed-back inputs hold before the first step: hover thrust.
    pub const INITIAL_OUTPUTS: [f32; OUTPUT_COUNT] = [0.5, 0.5];

    pub fn new(network: Network) -> Self {
        let hidden = vec![0.0; network.topology().hidden];
        Self {
            network,
            last_outputs: Self::INITIAL_OUTPUTS,
            hidden,
        }
    }

    pub fn network(&self) -> &Network {
        &self.network
    }

    /// The network's inputs for an observation.
    #[inline]
    pub fn inputs(
        observation: &Observation,
        last_outputs: [f32; OUTPUT_COUNT],
    ) -> [f32; INPUT_COUNT] {
        let (dx, dy) = observation.offset_to_target_m();
        let s = &observation.state;
        [
            dx as f32,
            dy as f32,
            s.velocity_x_mps as f32,
            s.velocity_y_mps as f32,
            s.pitch_rad as f32,
            s.pitch_velocity_radps as f32,
            last_outputs[0],
            last_outputs[1],
        ]
    }
}

impl Policy for NeuralPolicy {
    fn name(&self) -> &str {
        "neural"
    }

    fn reset(&mut self) {
        self.last_outputs = Self::INITIAL_OUTPUTS;
    }

    fn batched(&self, lanes: usize) -> Option<Box<dyn crate::BatchPolicy>> {
        Some(Box::new(crate::NeuralBatch::shared(&self.network, lanes)))
    }

    #[inline]
    fn act(&mut self, observation: &Observation) -> Thrusts {
        let inputs = Self::inputs(observation, self.last_outputs);
        let outputs = self.network.forward(&inputs, &mut self.hidden);
        self.last_outputs = outputs;
        Thrusts::new(f64::from(outputs[0]), f64::from(outputs[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut x = -80.0f32;
        while x < 80.0 {
            let ours = exp_f32(x);
            let reference = x.exp();
            assert!(
                ((ours - reference) / reference).abs() < 5e-7,
                "exp({x}) = {ours}, std {reference}"
            );
            x += 0.0137;
        }
        assert!(exp_f32(-1000.0) >= 0.0 && exp_f32(-1000.0) < 1e-37);
        assert!(sigmoid(1000.0) == 1.0 && sigmoid(-1000.0) < 1e-37);
        assert_eq!(sigmoid(0.0), 0.5);
    }

    fn reference_activation(activation: Activation, v: f64) -> f64 {
        let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
        match activation {
            Activation::Sigmoid => sigmoid(v),
            Activation::Tanh => v.tanh(),
            Activation::Relu => v.max(0.0),
            Activation::LeakyRelu => {
                if v >= 0.0 {
                    v
                } else {
                    0.01 * v
                }
            }
            Activation::Elu => {
                if v > 0.0 {
                    v
                } else {
                    v.exp_m1()
                }
            }
            Activation::Silu => v * sigmoid(v),
            Activation::Identity => v,
        }
    }

    /// The network as its definition reads, in f64 with nalgebra: hidden = act(W1 x + b1),
    /// outputs = sigmoid(W2 hidden + b2). The reference the fast f32 kernel is checked against.
    fn reference_forward(network: &Network, inputs: &[f32; INPUT_COUNT]) -> [f64; OUTPUT_COUNT] {
        use nalgebra::{DMatrix, DVector};
        let h = network.topology().hidden;
        let p: Vec<f64> = network.parameters().iter().map(|&v| f64::from(v)).collect();
        // Stored input-major (`w1[input][hidden]`): column i of W1 is input i's row.
        let w1 = DMatrix::from_column_slice(h, INPUT_COUNT, &p[..INPUT_COUNT * h]);
        let b1 = DVector::from_column_slice(&p[INPUT_COUNT * h..(INPUT_COUNT + 1) * h]);
        let w2_start = (INPUT_COUNT + 1) * h;
        let w2 =
            DMatrix::from_row_slice(OUTPUT_COUNT, h, &p[w2_start..w2_start + OUTPUT_COUNT * h]);
        let b2 = DVector::from_column_slice(&p[w2_start + OUTPUT_COUNT * h..]);
        let x = DVector::from_iterator(INPUT_COUNT, inputs.iter().map(|&v| f64::from(v)));
        let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
        let hidden =
            (w1 * x + b1).map(|v| reference_activation(network.topology().hidden_activation, v));
        let outputs = (w2 * hidden + b2).map(sigmoid);
        [outputs[0], outputs[1]]
    }

    #[test]
    fn the_fast_kernel_matches_the_reference() {
        for (hidden, hidden_activation) in [
            (64, Activation::Sigmoid),
            (64, Activation::Tanh),
            (12, Activation::Tanh),
        ] {
            let topology = Topology {
                hidden,
                hidden_activation,
                ..Topology::REPORT
            };
            let parameters: Vec<f32> = (0..topology.parameter_count())
                .map(|i| ((i * 7919) % 200) as f32 / 100.0 - 1.0)
                .collect();
            let network = Network::new(topology, parameters).unwrap();
            for inputs in [
                [0.3, -0.2, 0.1, 0.05, -0.01, 0.2, 0.5, 0.4],
                [-0.7, 0.45, -1.2, 0.9, 0.6, -2.0, 0.0, 1.0],
            ] {
                let fast = network.forward(&inputs, &mut vec![0.0; hidden]);
                let reference = reference_forward(&network, &inputs);
                for (k, (fast, reference)) in fast.iter().zip(reference).enumerate() {
                    assert!(
                        (f64::from(*fast) - reference).abs() < 1e-5,
                        "{hidden} {hidden_activation:?} output {k}: {fast} vs {reference}"
                    );
                }
            }
        }
    }

    #[test]
    fn sized_and_general_paths_agree_bit_for_bit() {
        let topology = Topology::REPORT;
        let parameters: Vec<f32> = (0..topology.parameter_count())
            .map(|i| ((i * 104_729) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let network = Network::new(topology, parameters).unwrap();
        let inputs = [0.31, -0.2, 0.17, 0.05, -0.013, 0.2, 0.52, 0.4];
        let sized = network.forward_sized::<64>(&inputs);
        let general = network.forward_any(&inputs, &mut [0.0; 64]);
        assert_eq!(sized.map(f32::to_bits), general.map(f32::to_bits));
        // The AVX2 copy, where the CPU has it.
        let dispatched = network.forward(&inputs, &mut [0.0; 64]);
        assert_eq!(sized.map(f32::to_bits), dispatched.map(f32::to_bits));
    }

    #[test]
    fn shapes_are_checked() {
        let topology = Topology::REPORT;
        assert_eq!(topology.parameter_count(), 8 * 64 + 64 + 2 * 64 + 2);
        assert!(Network::new(topology, vec![0.0; 5]).is_err());
        let mut p = vec![0.0; topology.parameter_count()];
        p[3] = f32::NAN;
        assert!(Network::new(topology, p).is_err());
        // Each part of the shape on its own: 7 inputs, no hidden units, 3 outputs.
        for wrong in [
            Topology {
                inputs: 7,
                ..topology
            },
            Topology {
                hidden: 0,
                ..topology
            },
            Topology {
                outputs: 3,
                ..topology
            },
        ] {
            let err = wrong.validate().unwrap_err();
            assert!(err.to_string().contains("topology"), "{wrong:?}: {err}");
            assert!(Network::new(wrong, vec![0.0; wrong.parameter_count()]).is_err());
        }
        assert!(
            Topology {
                hidden: 12,
                ..topology
            }
            .validate()
            .is_ok()
        );
    }

    #[test]
    fn outputs_feed_back() {
        let topology = Topology::REPORT;
        let mut p = vec![0.0; topology.parameter_count()];
        // Output 0 depends only on input 6 (its own last value) through every hidden unit.
        for j in 0..64 {
            p[6 * 64 + j] = 4.0;
            p[9 * 64 + j] = 1.0 / 64.0;
        }
        let mut policy = NeuralPolicy::new(Network::new(topology, p).unwrap());
        let obs = Observation {
            state: vehicle_sim::State::START,
            target: vehicle_sim::Target::ORIGIN,
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        let first = policy.act(&obs);
        let second = policy.act(&obs);
        assert_ne!(first, second, "the fed-back output changes the next step");
        policy.reset();
        assert_eq!(policy.act(&obs), first);
    }
}
