//! Multi-layer perceptrons of any depth and width, as Python libraries write them: what
//! `learning_to_fly.export_mlp` stores from Stable-Baselines3 or PyTorch layers.
//!
//! Layout of `parameters`, layer by layer: `weight[out][in]` (row-major, PyTorch's
//! `nn.Linear.weight`), then `bias[out]`. Hidden layers share one activation; the output layer
//! turns into thrusts by its own [`OutputActivation`].

use serde::{Deserialize, Serialize};
use vehicle_sim::Thrusts;

use crate::batch::activate_wide;
use crate::error::PolicyError;
use crate::features::Feature;
use crate::neural::{Activation, check_finite, eight_and_remainder, sigmoid, tanh};
use crate::observation::{Observation, Policy};

/// How the last layer's two values become thrusts in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputActivation {
    /// The logistic function (the report's network).
    Sigmoid,
    /// Identity clipped to [0, 1]: what SB3's `predict` does with a Gaussian policy's mean on
    /// a `Box(0, 1)` action space (PPO, A2C).
    Clip,
    /// `(tanh(x) + 1) / 2`: a squashed policy's [-1, 1] rescaled to [0, 1] (SAC, TD3).
    ScaledTanh,
}

impl OutputActivation {
    pub const NAMES: [&'static str; 3] = ["sigmoid", "clip", "scaled_tanh"];

    pub fn name(self) -> &'static str {
        match self {
            OutputActivation::Sigmoid => "sigmoid",
            OutputActivation::Clip => "clip",
            OutputActivation::ScaledTanh => "scaled_tanh",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Self::Sigmoid, Self::Clip, Self::ScaledTanh]
            .into_iter()
            .find(|a| a.name() == name)
    }

    #[inline(always)]
    pub(crate) fn apply(self, x: f32) -> f32 {
        match self {
            OutputActivation::Sigmoid => sigmoid(x),
            // `clamp` keeps NaN; the parameters are finite, so an output is too.
            OutputActivation::Clip => x.clamp(0.0, 1.0),
            OutputActivation::ScaledTanh => 0.5 * (tanh(x) + 1.0),
        }
    }
}

/// Layer widths from the inputs to the two outputs, and the activations.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpTopology {
    /// Widths: inputs, each hidden layer, outputs (2). At least inputs and outputs.
    pub layers: Vec<usize>,
    pub hidden_activation: Activation,
}

impl MlpTopology {
    /// Number of parameters: per layer `out * in + out`.
    pub fn parameter_count(&self) -> usize {
        self.layers.windows(2).map(|w| w[1] * w[0] + w[1]).sum()
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        let shape = |reason: String| PolicyError::Shape {
            field: "topology.layers",
            reason,
        };
        if self.layers.len() < 2 {
            return Err(shape(format!(
                "needs at least the input and output widths, found {:?}",
                self.layers
            )));
        }
        if self.layers.contains(&0) {
            return Err(shape(format!("a layer of width 0 in {:?}", self.layers)));
        }
        if self.layers.last() != Some(&2) {
            return Err(shape(format!(
                "the last layer is the two thrusts, found {:?}",
                self.layers
            )));
        }
        Ok(())
    }
}

/// An MLP with checked shape and finite parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    topology: MlpTopology,
    output_activation: OutputActivation,
    parameters: Vec<f32>,
    /// `parameters` with each layer's weights input-major ([`weights_by_input`]), the layout
    /// [`Mlp::forward`] reads.
    by_input: Vec<f32>,
}

/// `parameters` of an MLP of widths `layers` with each layer's weights input-major
/// (`weight[in][out]`; the biases where they were), into `by_input`: a layer's outputs then
/// advance together, input by input, in contiguous memory.
pub fn weights_by_input(layers: &[usize], parameters: &[f32], by_input: &mut Vec<f32>) {
    by_input.clear();
    by_input.extend_from_slice(parameters);
    let mut offset = 0;
    for w in layers.windows(2) {
        let (n_in, n_out) = (w[0], w[1]);
        for o in 0..n_out {
            for i in 0..n_in {
                by_input[offset + i * n_out + o] = parameters[offset + o * n_in + i];
            }
        }
        offset += n_in * n_out + n_out;
    }
}

impl Mlp {
    pub fn new(
        topology: MlpTopology,
        output_activation: OutputActivation,
        parameters: Vec<f32>,
    ) -> Result<Self, PolicyError> {
        topology.validate()?;
        if parameters.len() != topology.parameter_count() {
            return Err(PolicyError::Shape {
                field: "parameters",
                reason: format!(
                    "layers {:?} need {} parameters, found {}",
                    topology.layers,
                    topology.parameter_count(),
                    parameters.len()
                ),
            });
        }
        check_finite(&parameters)?;
        let mut by_input = Vec::new();
        weights_by_input(&topology.layers, &parameters, &mut by_input);
        Ok(Self {
            topology,
            output_activation,
            parameters,
            by_input,
        })
    }

    pub fn topology(&self) -> &MlpTopology {
        &self.topology
    }

    pub fn output_activation(&self) -> OutputActivation {
        self.output_activation
    }

    pub fn parameters(&self) -> &[f32] {
        &self.parameters
    }

    /// The parameters with each layer's weights input-major ([`weights_by_input`]).
    pub fn parameters_by_input(&self) -> &[f32] {
        &self.by_input
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.topology.layers[0]
    }

    /// One forward pass; `a` and `b` are scratch of any size.
    ///
    /// Each output is `bias + dot(row, x)` added as [`crate::neural::dot`] adds it (eight
    /// partial sums, input `i` into sum `i % 8`, the remainder summed as `Iterator::sum`
    /// does), but all of a layer's outputs advance together, input by input, from the
    /// input-major weights: independent sums the core vectorises, where one output's chain of
    /// additions left it waiting (the same bits; a flight step with a 10-64-64-2 network in
    /// about three quarters of the time, `trainer bench-sim`).
    pub fn forward(&self, inputs: &[f32], a: &mut Vec<f32>, b: &mut Vec<f32>) -> [f32; 2] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            let outputs = unsafe { forward_avx2(self, inputs, a, b) };
            return outputs;
        }
        forward(self, inputs, a, b)
    }
}

/// [`Mlp::forward`] compiled for AVX2: the same loops eight lanes wide, separate multiplies
/// and adds (the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn forward_avx2(mlp: &Mlp, inputs: &[f32], a: &mut Vec<f32>, b: &mut Vec<f32>) -> [f32; 2] {
    forward(mlp, inputs, a, b)
}

#[inline(always)]
fn forward(mlp: &Mlp, inputs: &[f32], a: &mut Vec<f32>, b: &mut Vec<f32>) -> [f32; 2] {
    let layers = &mlp.topology.layers;
    let widest = layers.iter().copied().max().unwrap_or(0);
    a.resize(widest, 0.0);
    // `b`: a layer's outputs, then its eight partial sums per output.
    b.resize(9 * widest, 0.0);
    a[..inputs.len()].copy_from_slice(inputs);
    let mut offset = 0;
    let last = layers.len() - 2;
    for (index, widths) in layers.windows(2).enumerate() {
        let (n_in, n_out) = (widths[0], widths[1]);
        let columns = &mlp.by_input[offset..offset + n_in * n_out];
        let biases = &mlp.by_input[offset + n_in * n_out..offset + n_in * n_out + n_out];
        offset += n_in * n_out + n_out;
        let (out, partial) = b.split_at_mut(widest);
        let (x, out) = (&a[..n_in], &mut out[..n_out]);
        // The common widths with every length known at compile time (what the compiler
        // vectorises without checks); the same operations in the same order as the rest.
        match n_out {
            2 => layer_sized::<2>(columns, biases, x, out),
            64 => layer_sized::<64>(columns, biases, x, out),
            _ => layer_any(columns, biases, x, out, &mut partial[..8 * n_out]),
        }
        if index < last {
            activate_wide(out, mlp.topology.hidden_activation);
        }
        a[..n_out].copy_from_slice(out);
    }
    [
        mlp.output_activation.apply(a[0]),
        mlp.output_activation.apply(a[1]),
    ]
}

/// What `Iterator::sum` starts from (-0.0 in today's std, 0.0 in older ones): a dot
/// product's remainder starts there.
pub(crate) fn empty_sum() -> f32 {
    std::iter::empty::<f32>().sum()
}

/// One layer of `N` outputs from input-major `columns`: `out = biases + W x`.
#[inline(always)]
fn layer_sized<const N: usize>(columns: &[f32], biases: &[f32], x: &[f32], out: &mut [f32]) {
    let (columns, _) = columns.as_chunks::<N>();
    let biases: &[f32; N] = biases.try_into().expect("N biases");
    let out: &mut [f32; N] = out.try_into().expect("N outputs");
    let whole = x.len() / 8 * 8;
    let mut partial = [[0.0f32; N]; 8];
    for (columns, x) in columns[..whole].chunks_exact(8).zip(x.chunks_exact(8)) {
        for k in 0..8 {
            for o in 0..N {
                partial[k][o] += columns[k][o] * x[k];
            }
        }
    }
    let mut remainder = [empty_sum(); N];
    for (column, &xi) in columns[whole..].iter().zip(&x[whole..]) {
        for o in 0..N {
            remainder[o] += column[o] * xi;
        }
    }
    for o in 0..N {
        out[o] = biases[o] + eight_and_remainder(|k| partial[k][o], remainder[o]);
    }
}

/// [`layer_sized`] for any width; `partial` holds eight sums per output.
#[inline(always)]
fn layer_any(columns: &[f32], biases: &[f32], x: &[f32], out: &mut [f32], partial: &mut [f32]) {
    let n_out = out.len();
    let whole = x.len() / 8 * 8;
    partial.fill(0.0);
    out.fill(empty_sum());
    for (i, (column, &xi)) in columns.chunks_exact(n_out).zip(x).enumerate() {
        // The whole eights into their partial sums; the remainder into `out`.
        let sums = if i < whole {
            &mut partial[(i % 8) * n_out..(i % 8 + 1) * n_out]
        } else {
            &mut out[..]
        };
        for (sum, &w) in sums.iter_mut().zip(column) {
            *sum += w * xi;
        }
    }
    for (o, (out, &bias)) in out.iter_mut().zip(biases).enumerate() {
        *out = bias + eight_and_remainder(|k| partial[k * n_out + o], *out);
    }
}

/// An [`Mlp`] flying as a [`Policy`]: its inputs are named features, and `last_thrust_*`
/// features see its own last outputs (hover before the first step).
#[derive(Debug, Clone)]
pub struct MlpPolicy {
    mlp: Mlp,
    features: Vec<Feature>,
    last_outputs: [f32; 2],
    inputs: Vec<f32>,
    scratch: (Vec<f32>, Vec<f32>),
}

impl MlpPolicy {
    /// What the fed-back inputs hold before the first step: hover thrust.
    pub const INITIAL_OUTPUTS: [f32; 2] = [0.5, 0.5];

    pub fn new(mlp: Mlp, features: Vec<Feature>) -> Result<Self, PolicyError> {
        if features.len() != mlp.inputs() {
            return Err(PolicyError::Shape {
                field: "observation",
                reason: format!(
                    "{} names for a network of {} inputs",
                    features.len(),
                    mlp.inputs()
                ),
            });
        }
        Ok(Self {
            inputs: vec![0.0; features.len()],
            mlp,
            features,
            last_outputs: Self::INITIAL_OUTPUTS,
            scratch: (Vec::new(), Vec::new()),
        })
    }

    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }

    /// What each input reads.
    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// Takes `other`'s fed-back outputs (the `last_thrust_*` inputs), so a copy flown on a
    /// model continues where `other` is; allocates nothing.
    pub fn copy_feedback_from(&mut self, other: &MlpPolicy) {
        self.last_outputs = other.last_outputs;
    }

    /// How many upcoming targets its features read (0: the current one only).
    pub fn look_ahead(&self) -> usize {
        Feature::look_ahead_of(&self.features)
    }
}

impl Policy for MlpPolicy {
    fn name(&self) -> &str {
        "neural"
    }

    fn reset(&mut self) {
        self.last_outputs = Self::INITIAL_OUTPUTS;
    }

    fn reads_wind(&self) -> bool {
        Feature::reads_wind(&self.features)
    }

    fn batched(&self, lanes: usize) -> Option<Box<dyn crate::BatchPolicy>> {
        Some(Box::new(crate::MlpBatch::new(self, lanes)))
    }

    fn act(&mut self, observation: &Observation) -> Thrusts {
        Feature::fill(
            &self.features,
            observation,
            self.last_outputs,
            &mut self.inputs,
        );
        let (a, b) = &mut self.scratch;
        let outputs = self.mlp.forward(&self.inputs, a, b);
        self.last_outputs = outputs;
        Thrusts::new(f64::from(outputs[0]), f64::from(outputs[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neural::activate;
    use crate::neural::{Network, NeuralPolicy, Topology};

    fn mlp(layers: &[usize], hidden: Activation, output: OutputActivation) -> Mlp {
        let topology = MlpTopology {
            layers: layers.to_vec(),
            hidden_activation: hidden,
        };
        let parameters = (0..topology.parameter_count())
            .map(|i| ((i * 7919) % 200) as f32 / 100.0 - 1.0)
            .collect();
        Mlp::new(topology, output, parameters).unwrap()
    }

    /// The definition in f64: per layer `W x + b`, row-major weights.
    fn reference(mlp: &Mlp, inputs: &[f32]) -> [f64; 2] {
        let p: Vec<f64> = mlp.parameters().iter().map(|&v| f64::from(v)).collect();
        let mut x: Vec<f64> = inputs.iter().map(|&v| f64::from(v)).collect();
        let mut offset = 0;
        let layers = &mlp.topology().layers;
        for (index, w) in layers.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let mut y = vec![0.0; n_out];
            for (j, y) in y.iter_mut().enumerate() {
                *y = p[offset + n_out * n_in + j]
                    + (0..n_in)
                        .map(|i| p[offset + j * n_in + i] * x[i])
                        .sum::<f64>();
                if index + 2 < layers.len() {
                    *y = match mlp.topology().hidden_activation {
                        Activation::Tanh => y.tanh(),
                        Activation::Relu => y.max(0.0),
                        Activation::Elu if *y <= 0.0 => y.exp_m1(),
                        Activation::Identity | Activation::Elu => *y,
                        Activation::Silu => *y / (1.0 + (-*y).exp()),
                        Activation::LeakyRelu if *y < 0.0 => 0.01 * *y,
                        Activation::LeakyRelu => *y,
                        Activation::Sigmoid => 1.0 / (1.0 + (-*y).exp()),
                    };
                }
            }
            offset += n_out * n_in + n_out;
            x = y;
        }
        let out = |v: f64| match mlp.output_activation() {
            OutputActivation::Sigmoid => 1.0 / (1.0 + (-v).exp()),
            OutputActivation::Clip => v.clamp(0.0, 1.0),
            OutputActivation::ScaledTanh => 0.5 * (v.tanh() + 1.0),
        };
        [out(x[0]), out(x[1])]
    }

    #[test]
    fn any_depth_matches_the_definition() {
        let inputs = [0.3, -0.2, 0.1, 0.05, -0.01, 0.2, 0.5, 0.4];
        for (layers, hidden, output) in [
            (&[8, 2][..], Activation::Tanh, OutputActivation::Sigmoid),
            (&[8, 64, 64, 2], Activation::Tanh, OutputActivation::Clip),
            (
                &[8, 5, 3, 7, 2],
                Activation::Relu,
                OutputActivation::ScaledTanh,
            ),
            (&[8, 16, 2], Activation::LeakyRelu, OutputActivation::Clip),
            (&[8, 16, 2], Activation::Elu, OutputActivation::Sigmoid),
            (&[8, 16, 2], Activation::Silu, OutputActivation::Sigmoid),
            (
                &[8, 16, 2],
                Activation::Identity,
                OutputActivation::ScaledTanh,
            ),
            (&[8, 16, 2], Activation::Sigmoid, OutputActivation::Sigmoid),
        ] {
            let mlp = mlp(layers, hidden, output);
            let ours = mlp.forward(&inputs, &mut Vec::new(), &mut Vec::new());
            let reference = reference(&mlp, &inputs);
            for k in 0..2 {
                assert!(
                    (f64::from(ours[k]) - reference[k]).abs() < 1e-5,
                    "{layers:?} {hidden:?} {output:?}: {ours:?} vs {reference:?}"
                );
            }
        }
    }

    /// The forward pass as it was written first, one output's dot product after another
    /// from the row-major weights: the bits [`Mlp::forward`] must keep.
    fn forward_by_rows(mlp: &Mlp, inputs: &[f32]) -> [f32; 2] {
        let layers = &mlp.topology.layers;
        let mut x = inputs.to_vec();
        let mut offset = 0;
        for (index, widths) in layers.windows(2).enumerate() {
            let (n_in, n_out) = (widths[0], widths[1]);
            let weights = &mlp.parameters[offset..offset + n_out * n_in];
            let biases = &mlp.parameters[offset + n_out * n_in..offset + n_out * n_in + n_out];
            offset += n_out * n_in + n_out;
            let mut y: Vec<f32> = weights
                .chunks_exact(n_in)
                .zip(biases)
                .map(|(row, &bias)| bias + crate::neural::dot(row, &x))
                .collect();
            if index + 2 < layers.len() {
                activate(&mut y, mlp.topology.hidden_activation);
            }
            x = y;
        }
        [
            mlp.output_activation.apply(x[0]),
            mlp.output_activation.apply(x[1]),
        ]
    }

    #[test]
    fn the_forward_pass_keeps_the_bits_of_one_dot_product_per_output() {
        for (layers, hidden, output) in [
            (
                &[10, 64, 64, 2][..],
                Activation::Tanh,
                OutputActivation::Clip,
            ),
            (&[8, 64, 2], Activation::Sigmoid, OutputActivation::Sigmoid),
            (
                &[13, 5, 19, 2],
                Activation::Relu,
                OutputActivation::ScaledTanh,
            ),
            (&[3, 16, 2], Activation::Silu, OutputActivation::Sigmoid),
            (&[17, 2], Activation::Elu, OutputActivation::Clip),
        ] {
            let mlp = mlp(layers, hidden, output);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for case in 0..50 {
                // Inputs beyond the activations' linear range, negative zeros among them.
                let inputs: Vec<f32> = (0..layers[0])
                    .map(|i| match (i * 31 + case * 17) % 23 {
                        0 => -0.0,
                        v => v as f32 / 7.0 - 1.5,
                    })
                    .collect();
                let by_rows = forward_by_rows(&mlp, &inputs).map(f32::to_bits);
                assert_eq!(
                    mlp.forward(&inputs, &mut a, &mut b).map(f32::to_bits),
                    by_rows,
                    "{layers:?}, case {case}"
                );
                // The copy a CPU without AVX2 runs.
                assert_eq!(
                    forward(&mlp, &inputs, &mut a, &mut b).map(f32::to_bits),
                    by_rows,
                    "{layers:?} portable, case {case}"
                );
            }
        }
    }

    #[test]
    fn shapes_and_numbers_are_checked() {
        let topology = |layers: &[usize]| MlpTopology {
            layers: layers.to_vec(),
            hidden_activation: Activation::Tanh,
        };
        for bad in [&[2][..], &[8, 0, 2], &[8, 64, 3]] {
            let t = topology(bad);
            let err = Mlp::new(
                t.clone(),
                OutputActivation::Clip,
                vec![0.0; t.parameter_count()],
            )
            .unwrap_err();
            assert!(
                err.to_string().contains("topology.layers"),
                "{bad:?}: {err}"
            );
        }
        let t = topology(&[3, 4, 2]);
        assert_eq!(t.parameter_count(), 4 * 3 + 4 + 2 * 4 + 2);
        assert!(Mlp::new(t.clone(), OutputActivation::Clip, vec![0.0; 5]).is_err());
        let mut p = vec![0.0; t.parameter_count()];
        p[7] = f32::INFINITY;
        let err = Mlp::new(t.clone(), OutputActivation::Clip, p).unwrap_err();
        assert!(err.to_string().contains("parameter 7"), "{err}");
        let m = Mlp::new(t, OutputActivation::Clip, vec![0.0; 26]).unwrap();
        assert!(MlpPolicy::new(m, vec![Feature::DxM]).is_err());
    }

    /// The report's network written as a two-layer MLP flies the same commands (to rounding:
    /// the one-hidden-layer kernel sums its first layer in another order).
    #[test]
    fn the_report_network_as_an_mlp_flies_alike() {
        let topology = Topology {
            hidden_activation: Activation::Tanh,
            ..Topology::REPORT
        };
        let p: Vec<f32> = (0..topology.parameter_count())
            .map(|i| ((i * 104_729) % 1000) as f32 / 2000.0 - 0.25)
            .collect();
        // w1[input][hidden] -> weight[hidden][input]; w2[output][hidden] is already row-major.
        let (w1, rest) = p.split_at(8 * 64);
        let mut layered = Vec::new();
        for j in 0..64 {
            layered.extend((0..8).map(|i| w1[i * 64 + j]));
        }
        layered.extend_from_slice(rest);
        let mlp = Mlp::new(
            MlpTopology {
                layers: vec![8, 64, 2],
                hidden_activation: Activation::Tanh,
            },
            OutputActivation::Sigmoid,
            layered,
        )
        .unwrap();
        let features = crate::neural::INPUT_NAMES
            .map(|n| Feature::parse(n).unwrap())
            .to_vec();
        let mut ours = MlpPolicy::new(mlp, features).unwrap();
        let mut report = NeuralPolicy::new(Network::new(topology, p).unwrap());
        let mut observation = Observation {
            state: vehicle_sim::State::START,
            target: vehicle_sim::Target::new(0.3, -0.1),
            upcoming: crate::observation::Upcoming::NONE,
            wind_mps: [0.0; 2],
            position_sigma_m: 0.0,
        };
        for step in 0..50 {
            let (a, b) = (ours.act(&observation), report.act(&observation));
            assert!(
                (a.left - b.left).abs() < 1e-5 && (a.right - b.right).abs() < 1e-5,
                "step {step}: {a:?} vs {b:?}"
            );
            observation.state.x_m += 0.001;
        }
        ours.reset();
        assert_eq!(ours.last_outputs, MlpPolicy::INITIAL_OUTPUTS);
    }
}
