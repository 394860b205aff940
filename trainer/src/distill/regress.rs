//! Supervised regression of an MLP onto thrust labels: mean squared error, minibatch Adam,
//! backpropagation by hand (the networks are small and the layout is [`policy::Mlp`]'s, so the
//! trained parameters drop into a policy file as they are).
//!
//! Inputs are standardised by a [`Normalizer`] fitted on the first data, and the standardisation
//! is folded into the first layer at the end, so the policy reads raw features. The output
//! layer is linear in training and clipped to [0, 1] in flight (`OutputActivation::Clip`): a
//! label at full or zero thrust is then reachable, which a sigmoid never is.

use policy::neural::Activation;
use policy::{Mlp, MlpTopology, OutputActivation};
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Per-feature mean and spread of the inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Normalizer {
    /// Fitted to `inputs` (`width` values per row); a constant feature keeps spread 1.
    pub fn fit(inputs: &[f32], width: usize) -> Self {
        let rows = (inputs.len() / width).max(1) as f64;
        let mut mean = vec![0.0; width];
        for row in inputs.chunks_exact(width) {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x) / rows;
            }
        }
        let mut var = vec![0.0; width];
        for row in inputs.chunks_exact(width) {
            for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (f64::from(x) - m).powi(2) / rows;
            }
        }
        let std = var
            .into_iter()
            .map(|v| if v > 1e-12 { v.sqrt() } else { 1.0 })
            .collect();
        Self { mean, std }
    }

    fn apply(&self, row: &[f32], out: &mut [f32]) {
        for (((o, &x), m), s) in out.iter_mut().zip(row).zip(&self.mean).zip(&self.std) {
            *o = ((f64::from(x) - m) / s) as f32;
        }
    }
}

/// Adam's moments.
#[derive(Debug, Clone)]
struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

/// A network being fitted.
#[derive(Debug, Clone)]
pub struct Regressor {
    layers: Vec<usize>,
    activation: Activation,
    /// `policy::Mlp`'s layout, on standardised inputs.
    parameters: Vec<f32>,
    normalizer: Normalizer,
    adam: Adam,
}

/// One layer row's gradient (output `o`'s weights and bias) over the minibatch's samples:
/// each term added from 0.0 in the samples' order; `x_at` is where the row's inputs start in
/// a sample, `d_at` where output `o`'s delta is. Compiled for AVX2 where the CPU has it (the
/// same bits, eight weights to a register).
fn gradient_row(
    samples: &[f32],
    stride: usize,
    x_at: usize,
    d_at: usize,
    row: &mut [f32],
    bias: &mut f32,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        #[allow(unsafe_code)]
        unsafe {
            gradient_row_avx2(samples, stride, x_at, d_at, row, bias)
        };
        return;
    }
    gradient_row_portable(samples, stride, x_at, d_at, row, bias);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gradient_row_avx2(
    samples: &[f32],
    stride: usize,
    x_at: usize,
    d_at: usize,
    row: &mut [f32],
    bias: &mut f32,
) {
    gradient_row_portable(samples, stride, x_at, d_at, row, bias);
}

#[inline(always)]
fn gradient_row_portable(
    samples: &[f32],
    stride: usize,
    x_at: usize,
    d_at: usize,
    row: &mut [f32],
    bias: &mut f32,
) {
    row.iter_mut().for_each(|g| *g = 0.0);
    *bias = 0.0;
    let n_in = row.len();
    for sample in samples.chunks_exact(stride) {
        let d = sample[d_at];
        for (g, &xi) in row.iter_mut().zip(&sample[x_at..x_at + n_in]) {
            *g += d * xi;
        }
        *bias += d;
    }
}

/// The activations this module can differentiate (from the activation's output alone).
pub const TRAINABLE: [Activation; 5] = [
    Activation::Tanh,
    Activation::Relu,
    Activation::LeakyRelu,
    Activation::Sigmoid,
    Activation::Identity,
];

#[inline(always)]
fn activate(activation: Activation, z: f32) -> f32 {
    match activation {
        Activation::Tanh => z.tanh(),
        Activation::Relu => z.max(0.0),
        Activation::LeakyRelu => {
            if z >= 0.0 {
                z
            } else {
                0.01 * z
            }
        }
        Activation::Sigmoid => 1.0 / (1.0 + (-z).exp()),
        Activation::Identity | Activation::Elu | Activation::Silu => z,
    }
}

/// d activation / dz from the activation's output `y`.
#[inline(always)]
fn derivative(activation: Activation, y: f32) -> f32 {
    match activation {
        Activation::Tanh => 1.0 - y * y,
        Activation::Relu => f32::from(u8::from(y > 0.0)),
        Activation::LeakyRelu => {
            if y >= 0.0 {
                1.0
            } else {
                0.01
            }
        }
        Activation::Sigmoid => y * (1.0 - y),
        Activation::Identity | Activation::Elu | Activation::Silu => 1.0,
    }
}

impl Regressor {
    /// A network of widths `layers` (inputs first, 2 last) with Glorot-uniform weights, zero
    /// hidden biases and output biases at hover (0.5).
    pub fn new(
        layers: Vec<usize>,
        activation: Activation,
        normalizer: Normalizer,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let mut parameters = Vec::new();
        let last = layers.len() - 2;
        for (index, w) in layers.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let limit = (6.0 / (n_in + n_out) as f64).sqrt();
            parameters.extend((0..n_in * n_out).map(|_| rng.random_range(-limit..=limit) as f32));
            let bias = if index == last { 0.5 } else { 0.0 };
            parameters.extend(std::iter::repeat_n(bias, n_out));
        }
        let count = parameters.len();
        Self {
            layers,
            activation,
            parameters,
            normalizer,
            adam: Adam {
                m: vec![0.0; count],
                v: vec![0.0; count],
                t: 0,
            },
        }
    }

    /// Where each layer's values lie in a sample's flat buffer of all layers' values (the
    /// input's first): `offsets[layer]..offsets[layer] + layers[layer]`.
    fn value_offsets(&self) -> Vec<usize> {
        self.layers
            .iter()
            .scan(0, |next, &n| {
                let at = *next;
                *next += n;
                Some(at)
            })
            .collect()
    }

    /// Forward pass keeping every layer's output (`outputs[0]` is the standardised input); the
    /// epochs lay the weights out once per minibatch and keep the values flat instead.
    #[cfg(test)]
    fn forward(&self, input: &[f32], outputs: &mut [Vec<f32>]) {
        let mut by_input = Vec::new();
        self.weights_by_input(&mut by_input);
        let offsets = self.value_offsets();
        let mut values = vec![0.0; self.layers.iter().sum()];
        self.forward_by_input(&by_input, &offsets, input, &mut values);
        for ((out, &at), &n) in outputs.iter_mut().zip(&offsets).zip(&self.layers) {
            out.copy_from_slice(&values[at..at + n]);
        }
    }

    /// The parameters with each layer's weights input-major (`[input][output]`; the biases
    /// where they were), for [`Self::forward_by_input`], into `by_input`.
    fn weights_by_input(&self, by_input: &mut Vec<f32>) {
        policy::mlp::weights_by_input(&self.layers, &self.parameters, by_input);
    }

    /// The forward pass into `values` (all layers' values, flat at `offsets`), with the weights
    /// as [`Self::weights_by_input`] gives them. Each output sums its row over the inputs in
    /// order from -0.0, as `Iterator::sum` does, but all of a layer's outputs advance
    /// together, input by input: independent sums the core vectorises where one chain per
    /// output was scalar (the same bits).
    #[inline(always)]
    fn forward_by_input(
        &self,
        by_input: &[f32],
        offsets: &[usize],
        input: &[f32],
        values: &mut [f32],
    ) {
        self.normalizer.apply(input, &mut values[..self.layers[0]]);
        let last = self.layers.len() - 2;
        let mut offset = 0;
        for (index, w) in self.layers.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let (before, after) = values.split_at_mut(offsets[index + 1]);
            let (x, y) = (&before[offsets[index]..], &mut after[..n_out]);
            let columns = &by_input[offset..offset + n_in * n_out];
            let biases = &by_input[offset + n_in * n_out..offset + n_in * n_out + n_out];
            y.iter_mut().for_each(|v| *v = -0.0);
            for (column, &xi) in columns.chunks_exact(n_out).zip(x.iter()) {
                for (sum, &w) in y.iter_mut().zip(column) {
                    *sum += w * xi;
                }
            }
            for (out, &b) in y.iter_mut().zip(biases) {
                let z = b + *out;
                *out = if index < last {
                    activate(self.activation, z)
                } else {
                    z
                };
            }
            offset += n_in * n_out + n_out;
        }
    }

    /// One pass over `inputs` (`width` per row) and `labels` (2 per row) in a seeded order, in
    /// minibatches of `batch`; returns the mean squared error per output seen during the pass.
    ///
    /// A minibatch is spread over the rayon pool with the bits of one sample after another:
    /// the weights are fixed within it, so each sample's forward pass and deltas are its own
    /// (one task per sample), and each parameter's gradient adds the samples' terms in
    /// their order (one task per layer row). The thread count changes nothing.
    pub fn epoch(
        &mut self,
        inputs: &[f32],
        labels: &[f32],
        batch: usize,
        learning_rate: f32,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let width = self.layers[0];
        let rows = inputs.len() / width;
        let mut order: Vec<usize> = (0..rows).collect();
        order.shuffle(rng);
        let offsets = self.value_offsets();
        // Per sample: every layer's values, then every layer's deltas (the same layout).
        let values_len: usize = self.layers.iter().sum();
        let stride = 2 * values_len;
        let mut work = vec![0.0f32; batch.min(rows) * stride];
        let mut errors = Vec::with_capacity(batch);
        let mut by_input = Vec::new();
        let mut gradient = vec![0.0f32; self.parameters.len()];
        let mut squared_error = 0.0f64;
        for chunk in order.chunks(batch) {
            // The weights change once per minibatch: laid out for the forward pass once too.
            self.weights_by_input(&mut by_input);
            let samples = &mut work[..chunk.len() * stride];
            samples
                .par_chunks_mut(stride)
                .zip(chunk.par_iter())
                .map(|(sample, &row)| {
                    let (values, deltas) = sample.split_at_mut(values_len);
                    let input = &inputs[row * width..(row + 1) * width];
                    let label = &labels[row * 2..row * 2 + 2];
                    self.sample(&by_input, &offsets, input, label, values, deltas)
                })
                .collect_into_vec(&mut errors);
            // Added one by one, as the samples came.
            for error in &errors {
                squared_error += error;
            }
            self.accumulate(&offsets, samples, stride, &mut gradient);
            let scale = 1.0 / chunk.len() as f32;
            gradient.iter_mut().for_each(|g| *g *= scale);
            self.adam_step(&gradient, learning_rate);
        }
        squared_error / (2 * rows.max(1)) as f64
    }

    /// One sample's forward pass into `values` and its deltas into `deltas`; returns its
    /// squared error. Compiled for AVX2 where the CPU has it: the loops run eight outputs to a
    /// register instead of four, each output's sum in the same order (the same bits).
    fn sample(
        &self,
        by_input: &[f32],
        offsets: &[usize],
        input: &[f32],
        label: &[f32],
        values: &mut [f32],
        deltas: &mut [f32],
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            let error =
                unsafe { self.sample_avx2(by_input, offsets, input, label, values, deltas) };
            return error;
        }
        self.forward_by_input(by_input, offsets, input, values);
        self.deltas(offsets, values, label, deltas)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn sample_avx2(
        &self,
        by_input: &[f32],
        offsets: &[usize],
        input: &[f32],
        label: &[f32],
        values: &mut [f32],
        deltas: &mut [f32],
    ) -> f64 {
        self.forward_by_input(by_input, offsets, input, values);
        self.deltas(offsets, values, label, deltas)
    }

    /// One sample's deltas of 1/2 squared error (d loss / d pre-activation) into `deltas`
    /// (laid out as `values`); returns its squared error.
    #[inline(always)]
    fn deltas(&self, offsets: &[usize], values: &[f32], label: &[f32], deltas: &mut [f32]) -> f64 {
        let depth = self.layers.len() - 1;
        let mut error = 0.0f64;
        for k in 0..2 {
            let d = values[offsets[depth] + k] - label[k];
            deltas[offsets[depth] + k] = d;
            error += f64::from(d * d);
        }
        let mut base = self.parameters.len();
        for index in (1..depth).rev() {
            let (n_in, n_out) = (self.layers[index], self.layers[index + 1]);
            base -= n_in * n_out + n_out;
            let weights = &self.parameters[base..base + n_in * n_out];
            let (lower, upper) = deltas.split_at_mut(offsets[index + 1]);
            let delta = &upper[..n_out];
            let below = &mut lower[offsets[index]..];
            below.iter_mut().for_each(|v| *v = 0.0);
            for (row, &d) in weights.chunks_exact(n_in).zip(delta.iter()) {
                for (b, &w) in below.iter_mut().zip(row) {
                    *b += w * d;
                }
            }
            let x = &values[offsets[index]..offsets[index] + n_in];
            for (b, &y) in below.iter_mut().zip(x) {
                *b *= derivative(self.activation, y);
            }
        }
        error
    }

    /// The minibatch's gradient (summed, not yet averaged) into `gradient`: each parameter adds
    /// the samples' terms from 0.0 in the samples' order, one layer row per task.
    fn accumulate(&self, offsets: &[usize], samples: &[f32], stride: usize, gradient: &mut [f32]) {
        let values_len = stride / 2;
        let mut rows: Vec<(usize, usize, &mut [f32], &mut f32)> = Vec::new();
        let mut rest = gradient;
        for (index, w) in self.layers.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let (layer, tail) = std::mem::take(&mut rest).split_at_mut(n_in * n_out + n_out);
            rest = tail;
            let (weights, biases) = layer.split_at_mut(n_in * n_out);
            for (o, (row, bias)) in weights.chunks_exact_mut(n_in).zip(biases).enumerate() {
                rows.push((index, o, row, bias));
            }
        }
        rows.into_par_iter().for_each(|(index, o, row, bias)| {
            let (x_at, d_at) = (offsets[index], values_len + offsets[index + 1] + o);
            gradient_row(samples, stride, x_at, d_at, row, bias);
        });
    }

    /// Adds one sample's gradient of 1/2 squared error to `gradient` and returns its squared
    /// error: [`Self::deltas`], then each term added as the epochs did one sample after
    /// another (their reference in tests).
    #[cfg(test)]
    fn backward(&self, outputs: &[Vec<f32>], label: &[f32], gradient: &mut [f32]) -> f64 {
        let offsets = self.value_offsets();
        let values: Vec<f32> = outputs.concat();
        let mut deltas = vec![0.0; values.len()];
        let error = self.deltas(&offsets, &values, label, &mut deltas);
        let mut base = 0;
        for (index, w) in self.layers.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let x = &values[offsets[index]..offsets[index] + n_in];
            for o in 0..n_out {
                let d = deltas[offsets[index + 1] + o];
                let row = &mut gradient[base + o * n_in..base + (o + 1) * n_in];
                for (g, &xi) in row.iter_mut().zip(x) {
                    *g += d * xi;
                }
                gradient[base + n_in * n_out + o] += d;
            }
            base += n_in * n_out + n_out;
        }
        error
    }

    fn adam_step(&mut self, gradient: &[f32], learning_rate: f32) {
        const BETA1: f32 = 0.9;
        const BETA2: f32 = 0.999;
        let adam = &mut self.adam;
        adam.t += 1;
        let c1 = 1.0 - BETA1.powi(adam.t);
        let c2 = 1.0 - BETA2.powi(adam.t);
        for (((p, &g), m), v) in self
            .parameters
            .iter_mut()
            .zip(gradient)
            .zip(adam.m.iter_mut())
            .zip(adam.v.iter_mut())
        {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *p -= learning_rate * (*m / c1) / ((*v / c2).sqrt() + 1e-8);
        }
    }

    /// The parameters being fitted (on standardised inputs).
    pub fn parameters(&self) -> &[f32] {
        &self.parameters
    }

    /// The network as a policy reads it: the standardisation folded into the first layer,
    /// outputs clipped to [0, 1]. `None` if training made a parameter non-finite.
    pub fn to_mlp(&self) -> Option<Mlp> {
        self.mlp_with(&self.parameters)
    }

    /// [`Regressor::to_mlp`] of other parameters of the same shape (standardised inputs), as
    /// the evolution strategy perturbs them.
    pub fn mlp_with(&self, parameters: &[f32]) -> Option<Mlp> {
        let (n_in, n_out) = (self.layers[0], self.layers[1]);
        let mut parameters = parameters.to_vec();
        let (weights, rest) = parameters.split_at_mut(n_in * n_out);
        for (o, row) in weights.chunks_exact_mut(n_in).enumerate() {
            let mut shift = 0.0f64;
            for ((w, m), s) in row
                .iter_mut()
                .zip(&self.normalizer.mean)
                .zip(&self.normalizer.std)
            {
                let folded = f64::from(*w) / s;
                shift += folded * m;
                *w = folded as f32;
            }
            rest[o] = (f64::from(rest[o]) - shift) as f32;
        }
        let topology = MlpTopology {
            layers: self.layers.clone(),
            hidden_activation: self.activation,
        };
        Mlp::new(topology, OutputActivation::Clip, parameters).ok()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn data(rows: usize) -> (Vec<f32>, Vec<f32>) {
        // Two thrusts that depend smoothly on three inputs of different scales.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut inputs = Vec::new();
        let mut labels = Vec::new();
        for _ in 0..rows {
            let x = [
                rng.random_range(-0.5..0.5f32),
                rng.random_range(-3.0..3.0f32),
                rng.random_range(10.0..11.0f32),
            ];
            inputs.extend_from_slice(&x);
            labels.push(0.5 + 0.4 * (2.0 * x[0]).tanh());
            labels.push(0.5 + 0.1 * x[1] * (x[2] - 10.5));
        }
        (inputs, labels)
    }

    #[test]
    fn fitting_lowers_the_error_and_the_folded_network_flies_the_same_function() {
        let (inputs, labels) = data(2_000);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let normalizer = Normalizer::fit(&inputs, 3);
        let mut net = Regressor::new(vec![3, 16, 2], Activation::Tanh, normalizer, &mut rng);
        let first = net.epoch(&inputs, &labels, 32, 1e-2, &mut rng);
        let mut last = first;
        for _ in 0..30 {
            last = net.epoch(&inputs, &labels, 32, 1e-2, &mut rng);
        }
        assert!(last < first / 10.0, "{first} -> {last}");
        assert!(last < 1e-3, "{last}");
        // The folded MLP reads raw inputs and gives the trained outputs, clipped.
        let mlp = net.to_mlp().unwrap();
        let mut outputs: Vec<Vec<f32>> = [3, 16, 2].iter().map(|&n| vec![0.0; n]).collect();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for row in inputs.chunks_exact(3).take(50) {
            net.forward(row, &mut outputs);
            let flown = mlp.forward(row, &mut a, &mut b);
            for k in 0..2 {
                let expected = outputs[2][k].clamp(0.0, 1.0);
                assert!((flown[k] - expected).abs() < 1e-4, "{flown:?} {expected}");
            }
        }
    }

    #[test]
    fn a_normalizer_is_each_feature_s_mean_and_spread_and_1_for_a_constant() {
        let inputs = [1.0, 5.0, 3.0, 5.0, 5.0, 5.0, 7.0, 5.0];
        let normalizer = Normalizer::fit(&inputs, 2);
        // The population spread: the mean square of (-3, -1, 1, 3) is 5.
        assert_eq!(normalizer.mean, vec![4.0, 5.0]);
        assert!(
            (normalizer.std[0] - 5f64.sqrt()).abs() < 1e-12,
            "{normalizer:?}"
        );
        assert_eq!(normalizer.std[1], 1.0);
        let mut out = [0.0; 2];
        normalizer.apply(&inputs[..2], &mut out);
        assert!(
            (out[0] - (-3.0 / 5f64.sqrt()) as f32).abs() < 1e-6,
            "{out:?}"
        );
        assert_eq!(out[1], 0.0);
    }

    #[test]
    fn the_activations_are_their_formulas_and_their_slopes() {
        for activation in TRAINABLE {
            for z in [-3.0f32, -0.5, 0.25, 0.7, 2.0] {
                let z64 = f64::from(z);
                let expected = match activation {
                    Activation::Tanh => z64.tanh(),
                    Activation::Relu => z64.max(0.0),
                    Activation::LeakyRelu => z64.max(0.01 * z64),
                    Activation::Sigmoid => 1.0 / (1.0 + (-z64).exp()),
                    _ => z64,
                };
                let y = activate(activation, z);
                assert!(
                    (f64::from(y) - expected).abs() < 1e-6,
                    "{activation:?}({z}) = {y}"
                );
                // The slope from the output alone, against a central difference.
                let h = 1e-3f32;
                let numeric =
                    (activate(activation, z + h) - activate(activation, z - h)) / (2.0 * h);
                let slope = derivative(activation, y);
                assert!(
                    (slope - numeric).abs() < 1e-3,
                    "{activation:?}'({z}): {slope} vs {numeric}"
                );
            }
        }
    }

    /// Adam with bias correction (Kingma and Ba, algorithm 1; beta 0.9 / 0.999, epsilon 1e-8)
    /// over three steps, a gradient small enough for epsilon to matter among them.
    #[test]
    fn adam_steps_are_the_bias_corrected_moments() {
        let normalizer = Normalizer {
            mean: vec![0.0],
            std: vec![1.0],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut net = Regressor::new(vec![1, 1, 2], Activation::Identity, normalizer, &mut rng);
        let gradients = [
            [0.5f32, -2.0, 1e-7, 0.0, 3.0, -0.01],
            [0.1, -2.5, 1e-7, 0.2, -3.0, 0.02],
            [0.4, 1.0, 2e-7, 0.0, 3.0, -0.03],
        ];
        let (beta1, beta2) = (f64::from(0.9f32), f64::from(0.999f32));
        let mut p: Vec<f64> = net.parameters.iter().map(|&p| f64::from(p)).collect();
        let mut m = vec![0.0f64; p.len()];
        let mut v = vec![0.0f64; p.len()];
        for (t, gradient) in gradients.iter().enumerate() {
            net.adam_step(gradient, 1.0);
            let t = t as i32 + 1;
            for i in 0..p.len() {
                let g = f64::from(gradient[i]);
                m[i] = beta1 * m[i] + (1.0 - beta1) * g;
                v[i] = beta2 * v[i] + (1.0 - beta2) * g * g;
                let m_hat = m[i] / (1.0 - beta1.powi(t));
                let v_hat = v[i] / (1.0 - beta2.powi(t));
                p[i] -= m_hat / (v_hat.sqrt() + 1e-8);
            }
            for (i, (&fitted, &expected)) in net.parameters.iter().zip(&p).enumerate() {
                assert!(
                    (f64::from(fitted) - expected).abs() < 1e-5,
                    "step {t}, parameter {i}: {fitted} vs {expected}"
                );
            }
        }
    }

    /// The forward pass is each layer's `b + row . x` summed over the inputs in order by
    /// `Iterator::sum`, to the bit: what the shipped networks were trained with.
    #[test]
    fn the_forward_pass_sums_each_row_in_order_to_the_bit() {
        for layers in [vec![10, 64, 64, 2], vec![10, 8, 8, 8, 2]] {
            forward_pass_sums_each_row_in_order_to_the_bit(layers);
        }
    }

    fn forward_pass_sums_each_row_in_order_to_the_bit(layers: Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let rows: Vec<f32> = (0..10 * 20)
            .map(|_| rng.random_range(-2.0..2.0f32))
            .collect();
        let net = Regressor::new(
            layers.clone(),
            Activation::Tanh,
            Normalizer::fit(&rows, 10),
            &mut rng,
        );
        let mut outputs: Vec<Vec<f32>> = layers.iter().map(|&n| vec![0.0; n]).collect();
        for row in rows.chunks_exact(10) {
            net.forward(row, &mut outputs);
            let mut x = vec![0.0; 10];
            net.normalizer.apply(row, &mut x);
            let mut offset = 0;
            for (index, w) in layers.windows(2).enumerate() {
                let (n_in, n_out) = (w[0], w[1]);
                let weights = &net.parameters[offset..offset + n_in * n_out];
                let biases = &net.parameters[offset + n_in * n_out..offset + n_in * n_out + n_out];
                x = weights
                    .chunks_exact(n_in)
                    .zip(biases)
                    .map(|(row, &b)| {
                        let z = b + row.iter().zip(&x).map(|(w, x)| w * x).sum::<f32>();
                        if index < layers.len() - 2 {
                            activate(net.activation, z)
                        } else {
                            z
                        }
                    })
                    .collect();
                offset += n_in * n_out + n_out;
                let bits = |v: &[f32]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&outputs[index + 1]), bits(&x), "layer {index}");
            }
        }
    }

    /// The old epoch: one sample after another, each adding its gradient to the minibatch's.
    fn epoch_one_by_one(
        net: &mut Regressor,
        inputs: &[f32],
        labels: &[f32],
        batch: usize,
        learning_rate: f32,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let width = net.layers[0];
        let rows = inputs.len() / width;
        let mut order: Vec<usize> = (0..rows).collect();
        order.shuffle(rng);
        let mut outputs: Vec<Vec<f32>> = net.layers.iter().map(|&n| vec![0.0; n]).collect();
        let mut gradient = vec![0.0f32; net.parameters.len()];
        let mut squared_error = 0.0f64;
        for chunk in order.chunks(batch) {
            gradient.iter_mut().for_each(|g| *g = 0.0);
            for &row in chunk {
                net.forward(&inputs[row * width..(row + 1) * width], &mut outputs);
                squared_error +=
                    net.backward(&outputs, &labels[row * 2..row * 2 + 2], &mut gradient);
            }
            let scale = 1.0 / chunk.len() as f32;
            gradient.iter_mut().for_each(|g| *g *= scale);
            net.adam_step(&gradient, learning_rate);
        }
        squared_error / (2 * rows.max(1)) as f64
    }

    /// Spreading a minibatch over threads keeps the bits of one sample after another, on any
    /// thread count (a last minibatch shorter than the rest included).
    #[test]
    fn epochs_on_threads_fit_the_bits_of_one_sample_after_another() {
        let (inputs, labels) = data(333);
        let fit = |threads: Option<usize>| {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let normalizer = Normalizer::fit(&inputs, 3);
            let mut net =
                Regressor::new(vec![3, 24, 16, 2], Activation::Tanh, normalizer, &mut rng);
            let mut errors = Vec::new();
            for _ in 0..3 {
                errors.push(match threads {
                    None => epoch_one_by_one(&mut net, &inputs, &labels, 64, 1e-2, &mut rng),
                    Some(threads) => rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap()
                        .install(|| net.epoch(&inputs, &labels, 64, 1e-2, &mut rng)),
                });
            }
            let bits: Vec<u32> = net.parameters.iter().map(|p| p.to_bits()).collect();
            (bits, errors.iter().map(|e| e.to_bits()).collect::<Vec<_>>())
        };
        let reference = fit(None);
        assert_eq!(fit(Some(1)), reference);
        assert_eq!(fit(Some(3)), reference);
    }

    #[test]
    fn the_gradient_is_the_error_s_slope() {
        let (inputs, labels) = data(1);
        for activation in TRAINABLE {
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            let normalizer = Normalizer {
                mean: vec![0.0; 3],
                std: vec![1.0; 3],
            };
            let mut net = Regressor::new(vec![3, 5, 4, 2], activation, normalizer, &mut rng);
            let mut outputs: Vec<Vec<f32>> = [3, 5, 4, 2].iter().map(|&n| vec![0.0; n]).collect();
            let mut gradient = vec![0.0; net.parameters.len()];
            net.forward(&inputs, &mut outputs);
            net.backward(&outputs, &labels, &mut gradient);
            let mut loss = |net: &Regressor| {
                net.forward(&inputs, &mut outputs);
                (0..2)
                    .map(|k| 0.5 * f64::from(outputs[3][k] - labels[k]).powi(2))
                    .sum::<f64>()
            };
            for i in (0..net.parameters.len()).step_by(3) {
                let h = 1e-2f32;
                let saved = net.parameters[i];
                net.parameters[i] = saved + h;
                let up = loss(&net);
                net.parameters[i] = saved - h;
                let down = loss(&net);
                net.parameters[i] = saved;
                let numeric = (up - down) / (2.0 * f64::from(h));
                let analytic = f64::from(gradient[i]);
                assert!(
                    (numeric - analytic).abs() < 2e-3 + 0.05 * analytic.abs(),
                    "{activation:?} parameter {i}: {numeric} vs {analytic}"
                );
            }
        }
    }
}
