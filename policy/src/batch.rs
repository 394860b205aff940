//! Forward passes for many states at once, and the policies that fly many flights with them.
//!
//! A batch is laid out in groups of [`LANES`] states, structure of arrays within a group
//! (`inputs[group * n_in + i][lane]`): one vector register holds one value of eight states, a
//! layer's weights are read once per group, and each weight multiplies eight states.
//!
//! Every state's arithmetic is what its pass alone does, in the same order (the same
//! partial sums, the same remainder, the same activation), so a batched flight has the bits
//! of that flight flown alone; the tests check it for every shipped shape. Where the CPU has
//! AVX2 (detected at run time) the same code is compiled for it: eight lanes in one register.
//! Only separate multiplies and adds are used, never fused multiply-adds, because a fused
//! one rounds once where the single pass rounds twice. Without AVX2 the portable copy does
//! the same operations on SSE2's four lanes, about half as fast.

use vehicle_sim::Thrusts;

use crate::features::Feature;
#[cfg(test)]
use crate::mlp::OutputActivation;
use crate::mlp::{Mlp, MlpPolicy, empty_sum};
use crate::neural::OUTPUT_COUNT;
use crate::neural::{Activation, INPUT_COUNT, Network, NeuralPolicy, activate, sigmoid};
use crate::observation::{Observation, Policy};

/// States in one group: the vector lanes (eight `f32` fill one AVX2 register).
pub const LANES: usize = 8;

/// One value for each state of a group.
pub type Lanes = [f32; LANES];

/// Groups of [`LANES`] that hold `states` states.
pub fn groups_for(states: usize) -> usize {
    states.div_ceil(LANES)
}

/// Where a layer's weights come from: one set for every lane, or one set per lane.
trait Weights {
    /// Parameters `start..start + N` for each lane (one bounds check for the block).
    fn block<const N: usize>(&self, start: usize) -> [Lanes; N];

    /// Parameters held.
    fn len(&self) -> usize;

    /// Parameter `index` for each lane, in a register.
    ///
    /// # Safety
    /// `index < self.len()`, and the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    unsafe fn lanes_avx2(&self, index: usize) -> std::arch::x86_64::__m256;
}

/// Every lane flies the same network (flights of one policy).
struct Shared<'a>(&'a [f32]);

impl Weights for Shared<'_> {
    #[inline(always)]
    fn block<const N: usize>(&self, start: usize) -> [Lanes; N] {
        let values: &[f32; N] = self.0[start..start + N].try_into().expect("N values");
        // Loops, not `array::map`, here and below: its closure may stay out of line, compiled
        // without AVX2.
        let mut block = [[0.0; LANES]; N];
        for (lanes, &v) in block.iter_mut().zip(values) {
            *lanes = [v; LANES];
        }
        block
    }

    fn len(&self) -> usize {
        self.0.len()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn lanes_avx2(&self, index: usize) -> std::arch::x86_64::__m256 {
        // SAFETY: `index` is in bounds (the caller's promise).
        #[allow(unsafe_code)]
        unsafe {
            std::arch::x86_64::_mm256_broadcast_ss(self.0.get_unchecked(index))
        }
    }
}

/// Each lane its own network (the candidates of an evolution strategy).
struct PerLane<'a>(&'a [Lanes]);

impl Weights for PerLane<'_> {
    #[inline(always)]
    fn block<const N: usize>(&self, start: usize) -> [Lanes; N] {
        *<&[Lanes; N]>::try_from(&self.0[start..start + N]).expect("N values")
    }

    fn len(&self) -> usize {
        self.0.len()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn lanes_avx2(&self, index: usize) -> std::arch::x86_64::__m256 {
        // SAFETY: `index` is in bounds (the caller's promise); `loadu` needs no alignment.
        #[allow(unsafe_code)]
        unsafe {
            std::arch::x86_64::_mm256_loadu_ps(self.0.get_unchecked(index).as_ptr())
        }
    }
}

/// `out[o] = bias[o] + dot(column o, x)` for one group, with input-major weights (`weights +
/// i * n_out + o`) and the biases at `biases + o`: the sum [`crate::neural::dot`] makes,
/// eight partial sums (input `i` into sum `i % 8`) then the remainder. `AVX2`: the
/// [`dense_avx2`] copy, only ever set in the `*_avx2` functions (which run where the CPU
/// has it).
#[inline(always)]
fn dot_layer<W: Weights, const AVX2: bool>(
    w: &W,
    weights: usize,
    biases: usize,
    x: &[Lanes],
    out: &mut [Lanes],
) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: `AVX2` is set only where the CPU has it.
        #[allow(unsafe_code)]
        unsafe {
            dense_avx2::layer(w, weights, biases, x, out)
        };
        return;
    }
    let n_out = out.len();
    let mut o = 0;
    // Eight outputs at a time: eight independent chains of additions keep both adders busy.
    while o + 8 <= n_out {
        dot_block::<W, 8>(w, weights, biases, o, x, out);
        o += 8;
    }
    while o < n_out {
        dot_one(w, weights, biases, o, x, out);
        o += 1;
    }
}

/// [`dot_block`] for one output (an output layer's two): its eight partial sums advance
/// together, input `i` into sum `i % 8` as before, so the additions are eight independent
/// chains instead of one or two waiting on each other.
#[inline(always)]
fn dot_one<W: Weights>(
    w: &W,
    weights: usize,
    biases: usize,
    o: usize,
    x: &[Lanes],
    out: &mut [Lanes],
) {
    let n_out = out.len();
    let whole = x.len() / 8 * 8;
    let mut partial = [[0.0f32; LANES]; 8];
    for (eight, x) in x[..whole].chunks_exact(8).enumerate() {
        for (k, (partial, xi)) in partial.iter_mut().zip(x).enumerate() {
            let [wv] = w.block::<1>(weights + (eight * 8 + k) * n_out + o);
            for l in 0..LANES {
                partial[l] += wv[l] * xi[l];
            }
        }
    }
    let mut remainder = [empty_sum(); LANES];
    for (i, xi) in x.iter().enumerate().skip(whole) {
        let [wv] = w.block::<1>(weights + i * n_out + o);
        for l in 0..LANES {
            remainder[l] += wv[l] * xi[l];
        }
    }
    let [bias] = w.block::<1>(biases + o);
    let p = |k: usize| partial[k];
    let low = add(add(p(0), p(4)), add(p(1), p(5)));
    let high = add(add(p(2), p(6)), add(p(3), p(7)));
    out[o] = add(bias, add(add(low, high), remainder));
}

#[inline(always)]
fn dot_block<W: Weights, const OB: usize>(
    w: &W,
    weights: usize,
    biases: usize,
    first: usize,
    x: &[Lanes],
    out: &mut [Lanes],
) {
    let n_in = x.len();
    let n_out = out.len();
    let whole = n_in / 8 * 8;
    // Partial sum k gathers inputs k, k + 8, ... in order; one at a time, so the block's
    // accumulators stay in registers.
    // (A loop, not `array::from_fn`: its closure is not inlined into the AVX2 copy.)
    let mut partial = [[[0.0f32; LANES]; OB]; 8];
    for (k, partial) in partial.iter_mut().enumerate() {
        let mut acc = [[0.0f32; LANES]; OB];
        for i in (k..whole).step_by(8) {
            let xi = x[i];
            let wv = w.block::<OB>(weights + i * n_out + first);
            for b in 0..OB {
                for l in 0..LANES {
                    acc[b][l] += wv[b][l] * xi[l];
                }
            }
        }
        *partial = acc;
    }
    let mut remainder = [[empty_sum(); LANES]; OB];
    for (i, xi) in x.iter().enumerate().skip(whole) {
        let wv = w.block::<OB>(weights + i * n_out + first);
        for b in 0..OB {
            for l in 0..LANES {
                remainder[b][l] += wv[b][l] * xi[l];
            }
        }
    }
    let bias = w.block::<OB>(biases + first);
    // `neural::eight_and_remainder`'s sum, one vector add at a time (written lane by lane, the
    // compiler left it scalar).
    for b in 0..OB {
        let p = |k: usize| partial[k][b];
        let low = add(add(p(0), p(4)), add(p(1), p(5)));
        let high = add(add(p(2), p(6)), add(p(3), p(7)));
        out[first + b] = add(bias[b], add(add(low, high), remainder[b]));
    }
}

/// [`dot_layer`] in AVX2 registers: the same partial sums in the same order, with every
/// bounds check made once per layer instead of once per weight. The portable loops, compiled
/// for AVX2, kept the output layer's partial sums on the stack lane by lane and checked the
/// weights' bounds twice per input (`trainer bench-sim`'s pass rows: the difference).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod dense_avx2 {
    use std::arch::x86_64::*;

    use super::{Lanes, Weights};
    use crate::mlp::empty_sum;

    /// [`super::dot_layer`], bit for bit.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn layer<W: Weights>(
        w: &W,
        weights: usize,
        biases: usize,
        x: &[Lanes],
        out: &mut [Lanes],
    ) {
        let (n_in, n_out) = (x.len(), out.len());
        assert!(
            weights + n_in * n_out <= w.len() && biases + n_out <= w.len(),
            "a layer's parameters within the network's"
        );
        let layer = Layer {
            w,
            weights,
            biases,
            n_out,
            x,
            whole: n_in / 8 * 8,
        };
        let mut o = 0;
        while o + 8 <= n_out {
            // SAFETY: outputs `o..o + 8` and every input are in bounds (checked above).
            let sums = unsafe { block(&layer, o) };
            for (b, sum) in sums.into_iter().enumerate() {
                store(&mut out[o + b], sum);
            }
            o += 8;
        }
        while o < n_out {
            // SAFETY: output `o` and every input are in bounds (checked above).
            let sum = unsafe { layer.one(o) };
            store(&mut out[o], sum);
            o += 1;
        }
    }

    /// One layer of `w`'s parameters applied to one group's inputs `x`.
    struct Layer<'a, W> {
        w: &'a W,
        /// Where the layer's input-major weights start (input `i`, output `o` at
        /// `weights + i * n_out + o`) and where its biases start.
        weights: usize,
        biases: usize,
        n_out: usize,
        x: &'a [Lanes],
        /// Inputs in whole eights: those go to the eight partial sums, the rest to the
        /// remainder.
        whole: usize,
    }

    impl<W: Weights> Layer<'_, W> {
        /// Input `i`'s lanes. Safety: `i < x.len()`.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn input(&self, i: usize) -> __m256 {
            // SAFETY: `i` is in bounds (the caller's promise); `loadu` needs no alignment.
            unsafe { _mm256_loadu_ps(self.x.get_unchecked(i).as_ptr()) }
        }

        /// The weight from input `i` to output `o`. Safety: both in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn weight(&self, i: usize, o: usize) -> __m256 {
            // SAFETY: within the layer's parameters, checked in `layer`.
            unsafe { self.w.lanes_avx2(self.weights + i * self.n_out + o) }
        }

        /// Partial sums `first_k..first_k + K` of outputs `first..first + OB`: sum `k` adds
        /// input `k`, `k + 8`, ... to 0.0, in that order. Safety: outputs in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn partials<const OB: usize, const K: usize>(
            &self,
            first: usize,
            first_k: usize,
        ) -> [[__m256; OB]; K] {
            let mut acc = [[_mm256_setzero_ps(); OB]; K];
            let mut eight = 0;
            while eight < self.whole {
                for (k, acc) in acc.iter_mut().enumerate() {
                    // SAFETY: `eight + first_k + k < whole <= n_in`; outputs the caller's
                    // promise.
                    unsafe { self.add_input(acc, eight + first_k + k, first) };
                }
                eight += 8;
            }
            acc
        }

        /// `acc[b] += weight(i, first + b) * input(i)` for each of the `OB` outputs.
        /// Safety: input `i` and the outputs in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn add_input<const OB: usize>(
            &self,
            acc: &mut [__m256; OB],
            i: usize,
            first: usize,
        ) {
            // SAFETY: the caller's promise.
            let xi = unsafe { self.input(i) };
            for (b, acc) in acc.iter_mut().enumerate() {
                let wv = unsafe { self.weight(i, first + b) };
                *acc = _mm256_add_ps(*acc, _mm256_mul_ps(wv, xi));
            }
        }

        /// The inputs past the whole eights, added to `empty_sum()` in order.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn remainder<const OB: usize>(&self, first: usize) -> [__m256; OB] {
            let mut acc = [_mm256_set1_ps(empty_sum()); OB];
            for i in self.whole..self.x.len() {
                // SAFETY: `i < n_in`; outputs the caller's promise.
                unsafe { self.add_input(&mut acc, i, first) };
            }
            acc
        }

        /// Output `o`'s bias. Safety: `o` in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn bias(&self, o: usize) -> __m256 {
            // SAFETY: within the layer's biases, checked in `layer`.
            unsafe { self.w.lanes_avx2(self.biases + o) }
        }

        /// Output `o` alone (an output layer's two): its eight partial sums advance together,
        /// eight independent chains. Safety: `o` in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn one(&self, o: usize) -> __m256 {
            let (p, [remainder], bias) = unsafe {
                (
                    self.partials::<1, 8>(o, 0),
                    self.remainder::<1>(o),
                    self.bias(o),
                )
            };
            let [[p0], [p1], [p2], [p3], [p4], [p5], [p6], [p7]] = p;
            let low = _mm256_add_ps(_mm256_add_ps(p0, p4), _mm256_add_ps(p1, p5));
            let high = _mm256_add_ps(_mm256_add_ps(p2, p6), _mm256_add_ps(p3, p7));
            _mm256_add_ps(bias, _mm256_add_ps(_mm256_add_ps(low, high), remainder))
        }
    }

    /// [`layer`] for two groups at once, bit for bit: each weight broadcast once for both
    /// groups' lanes (a block of four outputs keeps eight sums, four a group), so a shared
    /// weight's broadcast, a load that shares the vector pipes, feeds two multiply-adds.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn layer_pair<W: Weights>(
        w: &W,
        weights: usize,
        biases: usize,
        x: [&[Lanes]; 2],
        out: [&mut [Lanes]; 2],
    ) {
        let (n_in, n_out) = (x[0].len(), out[0].len());
        assert!(
            x[1].len() == n_in && out[1].len() == n_out,
            "two groups of one layer's width"
        );
        assert!(
            weights + n_in * n_out <= w.len() && biases + n_out <= w.len(),
            "a layer's parameters within the network's"
        );
        let layer = |x| Layer {
            w,
            weights,
            biases,
            n_out,
            x,
            whole: n_in / 8 * 8,
        };
        let pair = Pair([layer(x[0]), layer(x[1])]);
        let [out0, out1] = out;
        let mut o = 0;
        while o + 4 <= n_out {
            // SAFETY: outputs `o..o + 4` and every input are in bounds (checked above).
            let sums = unsafe { block(&pair, o) };
            for b in 0..4 {
                store(&mut out0[o + b], sums[b]);
                store(&mut out1[o + b], sums[4 + b]);
            }
            o += 4;
        }
        while o < n_out {
            // SAFETY: output `o` and every input are in bounds (checked above).
            let sums = unsafe { [pair.0[0].one(o), pair.0[1].one(o)] };
            store(&mut out0[o], sums[0]);
            store(&mut out1[o], sums[1]);
            o += 1;
        }
    }

    /// One layer applied to two groups; sum `4 * g + b` is group `g`'s output `first + b`.
    struct Pair<'a, W>([Layer<'a, W>; 2]);

    impl<W: Weights> Pair<'_, W> {
        /// Input `i` into both groups' sums of outputs `first..first + 4`, one broadcast of
        /// each weight for both. Safety: input `i` and the outputs in the layer.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn add_input(&self, acc: &mut [__m256; 8], i: usize, first: usize) {
            let [l0, l1] = &self.0;
            // SAFETY: the caller's promise.
            let (x0, x1) = unsafe { (l0.input(i), l1.input(i)) };
            for b in 0..4 {
                let wv = unsafe { l0.weight(i, first + b) };
                acc[b] = _mm256_add_ps(acc[b], _mm256_mul_ps(wv, x0));
                acc[4 + b] = _mm256_add_ps(acc[4 + b], _mm256_mul_ps(wv, x1));
            }
        }
    }

    /// Eight sums of a layer's block of outputs, their partial sums, remainder and biases;
    /// [`block`] combines them.
    trait Block {
        /// Partial sum `k` (inputs `k`, `k + 8`, ... added to 0.0 in order) of the eight.
        /// Safety: the outputs in the layer.
        unsafe fn partial(&self, first: usize, k: usize) -> [__m256; 8];
        /// The inputs past the whole eights, added to `empty_sum()` in order.
        unsafe fn remainder(&self, first: usize) -> [__m256; 8];
        /// Sum `m`'s bias.
        unsafe fn bias(&self, first: usize, m: usize) -> __m256;
    }

    /// Eight outputs `first..first + 8` of one group.
    impl<W: Weights> Block for Layer<'_, W> {
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn partial(&self, first: usize, k: usize) -> [__m256; 8] {
            // SAFETY: the caller's promise.
            let [sums] = unsafe { self.partials::<8, 1>(first, k) };
            sums
        }

        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn remainder(&self, first: usize) -> [__m256; 8] {
            // SAFETY: the caller's promise.
            unsafe { self.remainder::<8>(first) }
        }

        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn bias(&self, first: usize, m: usize) -> __m256 {
            // SAFETY: the caller's promise.
            unsafe { Layer::bias(self, first + m) }
        }
    }

    /// Outputs `first..first + 4` of both groups: sum `4 * g + b` is group `g`'s output
    /// `first + b`, each group's sums what [`Layer`]'s add.
    impl<W: Weights> Block for Pair<'_, W> {
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn partial(&self, first: usize, k: usize) -> [__m256; 8] {
            let mut acc = [_mm256_setzero_ps(); 8];
            let mut eight = 0;
            while eight < self.0[0].whole {
                // SAFETY: `eight + k < whole <= n_in`; outputs the caller's promise.
                unsafe { self.add_input(&mut acc, eight + k, first) };
                eight += 8;
            }
            acc
        }

        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn remainder(&self, first: usize) -> [__m256; 8] {
            let mut acc = [_mm256_set1_ps(empty_sum()); 8];
            for i in self.0[0].whole..self.0[0].x.len() {
                // SAFETY: `i < n_in`; outputs the caller's promise.
                unsafe { self.add_input(&mut acc, i, first) };
            }
            acc
        }

        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn bias(&self, first: usize, m: usize) -> __m256 {
            // SAFETY: the caller's promise.
            unsafe { self.0[0].bias(first + m % 4) }
        }
    }

    /// A block's eight sums: each partial sum one pass over its inputs with eight chains side
    /// by side, combined as `neural::eight_and_remainder` does, then the bias added.
    /// Safety: the block's outputs in the layer.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn block<B: Block>(sums: &B, first: usize) -> [__m256; 8] {
        // SAFETY: the outputs are the caller's promise.
        let (low, high, remainder) = unsafe {
            let s04 = add8(sums.partial(first, 0), sums.partial(first, 4));
            let s15 = add8(sums.partial(first, 1), sums.partial(first, 5));
            let low = add8(s04, s15);
            let s26 = add8(sums.partial(first, 2), sums.partial(first, 6));
            let s37 = add8(sums.partial(first, 3), sums.partial(first, 7));
            (low, add8(s26, s37), sums.remainder(first))
        };
        let sum = add8(add8(low, high), remainder);
        let mut out = sum;
        for (m, out) in out.iter_mut().enumerate() {
            let bias = unsafe { sums.bias(first, m) };
            *out = _mm256_add_ps(bias, sum[m]);
        }
        out
    }

    #[target_feature(enable = "avx2")]
    #[inline]
    fn add8(a: [__m256; 8], b: [__m256; 8]) -> [__m256; 8] {
        let mut sum = a;
        for (s, b) in sum.iter_mut().zip(b) {
            *s = _mm256_add_ps(*s, b);
        }
        sum
    }

    #[target_feature(enable = "avx2")]
    #[inline]
    fn store(out: &mut Lanes, value: __m256) {
        // SAFETY: `out` is eight writable `f32`s; `storeu` needs no alignment.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), value) };
    }
}

/// Lane-wise `a + b`.
#[inline(always)]
fn add(a: Lanes, b: Lanes) -> Lanes {
    let mut sum = a;
    for (s, b) in sum.iter_mut().zip(b) {
        *s += b;
    }
    sum
}

/// The report network's hidden layer for one group: each unit starts at its bias and adds
/// input after input (input-major weights at `weights + i * n_out + j`), as
/// [`Network::forward`] does.
#[inline(always)]
fn sequential_layer<W: Weights>(
    w: &W,
    weights: usize,
    biases: usize,
    x: &[Lanes],
    out: &mut [Lanes],
) {
    let n_out = out.len();
    let mut j = 0;
    while j + 8 <= n_out {
        sequential_block::<W, 8>(w, weights, biases, j, x, out);
        j += 8;
    }
    while j < n_out {
        sequential_block::<W, 1>(w, weights, biases, j, x, out);
        j += 1;
    }
}

#[inline(always)]
fn sequential_block<W: Weights, const OB: usize>(
    w: &W,
    weights: usize,
    biases: usize,
    first: usize,
    x: &[Lanes],
    out: &mut [Lanes],
) {
    let n_out = out.len();
    let mut acc = w.block::<OB>(biases + first);
    for (i, xi) in x.iter().enumerate() {
        let wv = w.block::<OB>(weights + i * n_out + first);
        for b in 0..OB {
            for l in 0..LANES {
                acc[b][l] += wv[b][l] * xi[l];
            }
        }
    }
    out[first..first + OB].copy_from_slice(&acc);
}

/// [`activate`] of one state's values, eight to a register where the CPU has AVX2 (sigmoid
/// and tanh; the same bits): one pass's units side by side, as a batch's lanes are.
#[inline(always)]
pub(crate) fn activate_wide(values: &mut [f32], activation: Activation) {
    let (eights, rest) = values.as_chunks_mut::<LANES>();
    activate_lanes(eights, activation);
    activate(rest, activation);
}

#[inline(always)]
fn activate_lanes(values: &mut [Lanes], activation: Activation) {
    #[cfg(target_arch = "x86_64")]
    if matches!(activation, Activation::Sigmoid | Activation::Tanh)
        && std::arch::is_x86_feature_detected!("avx2")
    {
        // SAFETY: the CPU has AVX2, checked just above.
        #[allow(unsafe_code)]
        unsafe {
            exp_avx2::activate(values, activation == Activation::Tanh)
        };
        return;
    }
    activate(values.as_flattened_mut(), activation);
}

/// `sigmoid` and `tanh` of whole groups in AVX2 registers, four groups' `exp` chains side by
/// side: one chain is some 70 cycles of dependent operations, and one after another the
/// scheduler sees only a couple of them at once. Written with intrinsics because the
/// compiler, given the same interleaving in plain code, shuffles lanes between registers.
/// The operations are [`crate::neural`]'s `exp_f32`, `sigmoid` and `tanh` one for one, so
/// the bits are theirs (`activations_are_the_scalar_ones_bit_for_bit`).
#[cfg(target_arch = "x86_64")]
mod exp_avx2 {
    use std::arch::x86_64::*;

    use super::Lanes;

    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const SHIFT: f32 = 12_582_912.0;
    const POLYNOMIAL: [f32; 6] = [
        1.987_569_1e-4,
        1.398_2e-3,
        8.333_452e-3,
        4.166_579_6e-2,
        1.666_666_5e-1,
        0.5,
    ];

    /// Each value `v` becomes `tanh(v)` (`tanh`) or `sigmoid(v)`.
    #[target_feature(enable = "avx2")]
    pub(super) fn activate(values: &mut [Lanes], tanh: bool) {
        let (quads, rest) = values.as_chunks_mut::<4>();
        for quad in quads {
            apply(quad, tanh);
        }
        for group in rest {
            apply(std::array::from_mut(group), tanh);
        }
    }

    #[target_feature(enable = "avx2")]
    #[inline]
    fn apply<const K: usize>(groups: &mut [Lanes; K], tanh: bool) {
        let mut x = [_mm256_setzero_ps(); K];
        for (x, group) in x.iter_mut().zip(groups.iter()) {
            // SAFETY: `group` is eight readable `f32`s; `loadu` needs no alignment.
            #[allow(unsafe_code)]
            let loaded = unsafe { _mm256_loadu_ps(group.as_ptr()) };
            *x = loaded;
        }
        let y = if tanh {
            // `2 / (1 + exp(-2 x)) - 1`
            let mut t = x;
            for t in &mut t {
                *t = _mm256_mul_ps(_mm256_set1_ps(-2.0), *t);
            }
            let mut e = exp(t);
            for e in &mut e {
                let sum = _mm256_add_ps(_mm256_set1_ps(1.0), *e);
                let quotient = _mm256_div_ps(_mm256_set1_ps(2.0), sum);
                *e = _mm256_sub_ps(quotient, _mm256_set1_ps(1.0));
            }
            e
        } else {
            // `1 / (1 + exp(-x))`, the negation a sign flip as `-x` is.
            let mut t = x;
            for t in &mut t {
                *t = _mm256_xor_ps(*t, _mm256_set1_ps(-0.0));
            }
            let mut e = exp(t);
            for e in &mut e {
                let sum = _mm256_add_ps(_mm256_set1_ps(1.0), *e);
                *e = _mm256_div_ps(_mm256_set1_ps(1.0), sum);
            }
            e
        };
        for (group, y) in groups.iter_mut().zip(y) {
            // SAFETY: `group` is eight writable `f32`s; `storeu` needs no alignment.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_ps(group.as_mut_ptr(), y)
            };
        }
    }

    /// `exp_f32` of each lane: the same operations in the same order.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn exp<const K: usize>(mut x: [__m256; K]) -> [__m256; K] {
        let mut shifted = x;
        let mut r = x;
        for k in 0..K {
            // `x.clamp(-87, 88)`: max(min, x) and min(max, x) keep x when it is NaN, as
            // `clamp` does.
            x[k] = _mm256_max_ps(_mm256_set1_ps(-87.0), x[k]);
            x[k] = _mm256_min_ps(_mm256_set1_ps(88.0), x[k]);
            shifted[k] = _mm256_add_ps(
                _mm256_mul_ps(x[k], _mm256_set1_ps(LOG2_E)),
                _mm256_set1_ps(SHIFT),
            );
        }
        for k in 0..K {
            let n = _mm256_sub_ps(shifted[k], _mm256_set1_ps(SHIFT));
            let high = _mm256_sub_ps(x[k], _mm256_mul_ps(n, _mm256_set1_ps(LN2_HI)));
            r[k] = _mm256_sub_ps(high, _mm256_mul_ps(n, _mm256_set1_ps(LN2_LO)));
        }
        let mut p = [_mm256_set1_ps(POLYNOMIAL[0]); K];
        for c in &POLYNOMIAL[1..] {
            for k in 0..K {
                p[k] = _mm256_add_ps(_mm256_mul_ps(p[k], r[k]), _mm256_set1_ps(*c));
            }
        }
        for k in 0..K {
            // `p * r * r + r + 1`, left to right.
            let prr = _mm256_mul_ps(_mm256_mul_ps(p[k], r[k]), r[k]);
            let e_r = _mm256_add_ps(_mm256_add_ps(prr, r[k]), _mm256_set1_ps(1.0));
            let n_bits = _mm256_sub_epi32(
                _mm256_castps_si256(shifted[k]),
                _mm256_set1_epi32(SHIFT.to_bits() as i32),
            );
            let scale = _mm256_slli_epi32::<23>(_mm256_add_epi32(n_bits, _mm256_set1_epi32(127)));
            x[k] = _mm256_mul_ps(e_r, _mm256_castsi256_ps(scale));
        }
        x
    }
}

/// Scratch for batched passes: two layers' worth of one group's values.
#[derive(Debug, Clone, Default)]
pub struct BatchScratch {
    a: Vec<Lanes>,
    b: Vec<Lanes>,
}

impl BatchScratch {
    fn sized(&mut self, widest: usize) -> (&mut [Lanes], &mut [Lanes]) {
        self.a.resize(widest, [0.0; LANES]);
        self.b.resize(widest, [0.0; LANES]);
        (&mut self.a[..], &mut self.b[..])
    }
}

impl Mlp {
    /// [`Mlp::forward`] for `outputs.len()` groups of states: `inputs[group * n_in + i]`
    /// holds input `i` of the group's lanes. The outputs are those of each state alone, bit
    /// for bit (a lane nobody filled gives a value nobody reads).
    pub fn forward_batch(
        &self,
        inputs: &[Lanes],
        outputs: &mut [[Lanes; 2]],
        scratch: &mut BatchScratch,
    ) {
        assert_eq!(
            inputs.len(),
            outputs.len() * self.inputs(),
            "inputs for every group"
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            unsafe {
                mlp_batch_avx2(self, inputs, outputs, scratch)
            };
            return;
        }
        mlp_batch::<false>(self, inputs, outputs, scratch);
    }
}

// Each `*_avx2` function is its portable twin compiled for AVX2: the same code (separate
// multiplies and adds only), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn mlp_batch_avx2(
    mlp: &Mlp,
    inputs: &[Lanes],
    outputs: &mut [[Lanes; 2]],
    scratch: &mut BatchScratch,
) {
    mlp_batch::<true>(mlp, inputs, outputs, scratch);
}

#[inline(always)]
fn mlp_batch<const AVX2: bool>(
    mlp: &Mlp,
    inputs: &[Lanes],
    outputs: &mut [[Lanes; 2]],
    scratch: &mut BatchScratch,
) {
    let layers = &mlp.topology().layers;
    let hidden_activation = mlp.topology().hidden_activation;
    let output_activation = mlp.output_activation();
    let widest = layers.iter().copied().max().unwrap_or(0);
    let w = Shared(mlp.parameters_by_input());
    let n_in = layers[0];
    let (a, b) = scratch.sized(2 * widest);
    let (a0, a1) = a.split_at_mut(widest);
    let (b0, b1) = b.split_at_mut(widest);
    let groups = outputs.len();
    let mut group = 0;
    while group < groups {
        // With AVX2, two groups at a time: each weight's broadcast feeds both.
        let pair = AVX2 && group + 1 < groups;
        a0[..n_in].copy_from_slice(&inputs[group * n_in..(group + 1) * n_in]);
        if pair {
            a1[..n_in].copy_from_slice(&inputs[(group + 1) * n_in..(group + 2) * n_in]);
        }
        let mut offset = 0;
        let last = layers.len() - 2;
        for (index, widths) in layers.windows(2).enumerate() {
            let (n_in, n_out) = (widths[0], widths[1]);
            let biases = offset + n_in * n_out;
            #[cfg(target_arch = "x86_64")]
            if pair {
                // SAFETY: `pair` holds only where `AVX2` does, which is set only where the
                // CPU has it.
                #[allow(unsafe_code)]
                unsafe {
                    dense_avx2::layer_pair(
                        &w,
                        offset,
                        biases,
                        [&a0[..n_in], &a1[..n_in]],
                        [&mut b0[..n_out], &mut b1[..n_out]],
                    )
                };
            } else {
                dot_layer::<_, AVX2>(&w, offset, biases, &a0[..n_in], &mut b0[..n_out]);
            }
            #[cfg(not(target_arch = "x86_64"))]
            dot_layer::<_, AVX2>(&w, offset, biases, &a0[..n_in], &mut b0[..n_out]);
            offset += n_in * n_out + n_out;
            if index < last {
                activate_lanes(&mut b0[..n_out], hidden_activation);
                if pair {
                    activate_lanes(&mut b1[..n_out], hidden_activation);
                }
            }
            a0[..n_out].copy_from_slice(&b0[..n_out]);
            if pair {
                a1[..n_out].copy_from_slice(&b1[..n_out]);
            }
        }
        for (a, out) in [&*a0, &*a1]
            .into_iter()
            .zip(&mut outputs[group..])
            .take(1 + usize::from(pair))
        {
            for (k, out) in out.iter_mut().enumerate() {
                for (out, &v) in out.iter_mut().zip(&a[k]) {
                    *out = output_activation.apply(v);
                }
            }
        }
        group += 1 + usize::from(pair);
    }
}

impl Network {
    /// [`Network::forward`] for `outputs.len()` groups of states: `inputs[group * 8 + i]`
    /// holds input `i` of the group's lanes; the same bits as each state alone.
    pub fn forward_batch(
        &self,
        inputs: &[Lanes],
        outputs: &mut [[Lanes; 2]],
        scratch: &mut BatchScratch,
    ) {
        assert_eq!(
            inputs.len(),
            outputs.len() * INPUT_COUNT,
            "inputs for every group"
        );
        let topology = self.topology();
        let w = Shared(self.parameters_by_input());
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            for (group, out) in outputs.iter_mut().enumerate() {
                let x = &inputs[group * INPUT_COUNT..(group + 1) * INPUT_COUNT];
                // SAFETY: the CPU has AVX2, checked just above.
                #[allow(unsafe_code)]
                let group = unsafe {
                    shared_network_avx2(&w, topology.hidden, topology.hidden_activation, x, scratch)
                };
                *out = group;
            }
            return;
        }
        for (group, out) in outputs.iter_mut().enumerate() {
            let x = &inputs[group * INPUT_COUNT..(group + 1) * INPUT_COUNT];
            *out = network_group::<_, false>(
                &w,
                topology.hidden,
                topology.hidden_activation,
                x,
                scratch,
            );
        }
    }
}

/// One group through the report's network: the hidden layer from its biases input by input,
/// then each output `sigmoid(bias + dot(row, hidden))`. Layout as [`Network`]'s parameters.
#[inline(always)]
fn network_group<W: Weights, const AVX2: bool>(
    w: &W,
    hidden: usize,
    activation: Activation,
    x: &[Lanes],
    scratch: &mut BatchScratch,
) -> [Lanes; 2] {
    let (h, _) = scratch.sized(hidden);
    let h = &mut h[..hidden];
    sequential_layer(w, 0, INPUT_COUNT * hidden, x, h);
    activate_lanes(h, activation);
    let w2 = (INPUT_COUNT + 1) * hidden;
    let mut outputs = [[0.0; LANES]; OUTPUT_COUNT];
    dot_layer::<_, AVX2>(w, w2, w2 + OUTPUT_COUNT * hidden, h, &mut outputs);
    for v in outputs.as_flattened_mut() {
        *v = sigmoid(*v);
    }
    outputs
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn shared_network_avx2(
    w: &Shared,
    hidden: usize,
    activation: Activation,
    x: &[Lanes],
    scratch: &mut BatchScratch,
) -> [Lanes; 2] {
    network_group::<_, true>(w, hidden, activation, x, scratch)
}

/// Up to [`LANES`] report networks of one topology, lane `l` flying network `l`: the
/// candidates of a generation in one pass, their input-major parameters interleaved
/// (`parameters[p][l]`): a lane's weights are one load, as a shared weight's broadcast is.
#[derive(Debug, Clone)]
pub struct NetworkLanes {
    hidden: usize,
    activation: Activation,
    count: usize,
    parameters: Vec<Lanes>,
}

impl NetworkLanes {
    /// Interleaves `networks` (1 to [`LANES`], one topology); missing lanes copy the first.
    pub fn new(networks: &[&Network]) -> Self {
        assert!(
            (1..=LANES).contains(&networks.len()),
            "1 to {LANES} networks, found {}",
            networks.len()
        );
        let topology = networks[0].topology();
        assert!(
            networks.iter().all(|n| n.topology() == topology),
            "one topology"
        );
        let parameters = (0..topology.parameter_count())
            .map(|p| {
                std::array::from_fn(|l| {
                    networks[l.min(networks.len() - 1)].parameters_by_input()[p]
                })
            })
            .collect();
        Self {
            hidden: topology.hidden,
            activation: topology.hidden_activation,
            count: networks.len(),
            parameters,
        }
    }

    /// How many networks (lanes in use).
    pub fn count(&self) -> usize {
        self.count
    }

    /// Each lane's [`Network::forward`] on its own inputs (`inputs[i][lane]`), the same bits.
    pub fn forward(&self, inputs: &[Lanes; INPUT_COUNT], scratch: &mut BatchScratch) -> [Lanes; 2] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            let outputs = unsafe { lanes_network_avx2(self, inputs, scratch) };
            return outputs;
        }
        lanes_network::<false>(self, inputs, scratch)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn lanes_network_avx2(
    lanes: &NetworkLanes,
    inputs: &[Lanes; INPUT_COUNT],
    scratch: &mut BatchScratch,
) -> [Lanes; 2] {
    lanes_network::<true>(lanes, inputs, scratch)
}

#[inline(always)]
fn lanes_network<const AVX2: bool>(
    lanes: &NetworkLanes,
    inputs: &[Lanes; INPUT_COUNT],
    scratch: &mut BatchScratch,
) -> [Lanes; 2] {
    network_group::<_, AVX2>(
        &PerLane(&lanes.parameters),
        lanes.hidden,
        lanes.activation,
        inputs,
        scratch,
    )
}

/// A policy flying many flights in lockstep: each step every flight still flying is
/// observed ([`BatchPolicy::observe`]), then one call decides for all
/// ([`BatchPolicy::act`]). Lanes not observed in a step get a command nobody reads.
pub trait BatchPolicy: Send {
    /// How many flights it flies.
    fn lanes(&self) -> usize;
    /// Forgets every lane's memory, as [`Policy::reset`].
    fn reset(&mut self);
    /// What lane `lane` sees this step.
    fn observe(&mut self, lane: usize, observation: &Observation);
    /// The thrusts of every lane (`thrusts.len() == lanes()`).
    fn act(&mut self, thrusts: &mut [Thrusts]);
    /// Whether its lanes read the wind, as [`Policy::reads_wind`].
    fn reads_wind(&self) -> bool {
        false
    }
}

/// Any [`Policy`], one copy per flight, each acting alone (the heuristic, Q-tables, the
/// expert): lockstep without a batched pass.
#[derive(Debug, Clone)]
pub struct EachAlone<P> {
    policies: Vec<P>,
    thrusts: Vec<Thrusts>,
}

impl<P: Policy> EachAlone<P> {
    /// Lane `l` flies `policies[l]`.
    pub fn new(policies: Vec<P>) -> Self {
        Self {
            thrusts: vec![Thrusts::HALF; policies.len()],
            policies,
        }
    }
}

impl<P: Policy> BatchPolicy for EachAlone<P> {
    fn reads_wind(&self) -> bool {
        self.policies.first().is_some_and(|p| p.reads_wind())
    }

    fn lanes(&self) -> usize {
        self.policies.len()
    }

    fn reset(&mut self) {
        self.policies.iter_mut().for_each(Policy::reset);
    }

    fn observe(&mut self, lane: usize, observation: &Observation) {
        self.thrusts[lane] = self.policies[lane].act(observation);
    }

    fn act(&mut self, thrusts: &mut [Thrusts]) {
        thrusts.copy_from_slice(&self.thrusts);
    }
}

/// Fed-back outputs and the batch's inputs and outputs, shared by the batched networks.
#[derive(Debug, Clone)]
struct Lockstep {
    lanes: usize,
    /// What the fed-back inputs hold before the first step (the single policy's).
    initial_outputs: [f32; 2],
    last_outputs: Vec<[f32; 2]>,
    inputs: Vec<Lanes>,
    outputs: Vec<[Lanes; 2]>,
    scratch: BatchScratch,
}

impl Lockstep {
    fn new(lanes: usize, n_in: usize, initial_outputs: [f32; 2]) -> Self {
        let groups = groups_for(lanes);
        Self {
            lanes,
            initial_outputs,
            last_outputs: vec![initial_outputs; lanes],
            inputs: vec![[0.0; LANES]; groups * n_in],
            outputs: vec![[[0.0; LANES]; 2]; groups],
            scratch: BatchScratch::default(),
        }
    }

    fn reset(&mut self) {
        self.last_outputs.fill(self.initial_outputs);
    }

    /// Writes one lane's inputs into its group.
    fn set_inputs(&mut self, lane: usize, values: &[f32]) {
        let n_in = values.len();
        for (i, &value) in values.iter().enumerate() {
            self.inputs[lane / LANES * n_in + i][lane % LANES] = value;
        }
    }

    /// Each lane's outputs, kept for feedback and written as thrusts.
    fn finish(&mut self, thrusts: &mut [Thrusts]) {
        for (lane, (last, thrust)) in self.last_outputs.iter_mut().zip(thrusts).enumerate() {
            let group = &self.outputs[lane / LANES];
            let outputs = [group[0][lane % LANES], group[1][lane % LANES]];
            *last = outputs;
            *thrust = Thrusts::new(f64::from(outputs[0]), f64::from(outputs[1]));
        }
    }
}

/// [`MlpPolicy`] for many flights: its features per lane, one batched pass.
#[derive(Debug, Clone)]
pub struct MlpBatch {
    mlp: Mlp,
    features: Vec<Feature>,
    /// One lane's inputs, before they go to their group.
    row: Vec<f32>,
    lockstep: Lockstep,
}

impl MlpBatch {
    pub fn new(policy: &MlpPolicy, lanes: usize) -> Self {
        let mlp = policy.mlp().clone();
        Self {
            lockstep: Lockstep::new(lanes, mlp.inputs(), MlpPolicy::INITIAL_OUTPUTS),
            features: policy.features().to_vec(),
            row: vec![0.0; mlp.inputs()],
            mlp,
        }
    }
}

impl BatchPolicy for MlpBatch {
    fn lanes(&self) -> usize {
        self.lockstep.lanes
    }

    fn reads_wind(&self) -> bool {
        Feature::reads_wind(&self.features)
    }

    fn reset(&mut self) {
        self.lockstep.reset();
    }

    #[inline]
    fn observe(&mut self, lane: usize, observation: &Observation) {
        let last = self.lockstep.last_outputs[lane];
        Feature::fill(&self.features, observation, last, &mut self.row);
        self.lockstep.set_inputs(lane, &self.row);
    }

    fn act(&mut self, thrusts: &mut [Thrusts]) {
        let lockstep = &mut self.lockstep;
        self.mlp.forward_batch(
            &lockstep.inputs,
            &mut lockstep.outputs,
            &mut lockstep.scratch,
        );
        lockstep.finish(thrusts);
    }
}

/// [`NeuralPolicy`] for many flights of one network, or of up to [`LANES`] networks, one per
/// lane (the candidates of a generation).
#[derive(Debug, Clone)]
pub struct NeuralBatch {
    networks: Networks,
    lockstep: Lockstep,
}

#[derive(Debug, Clone)]
enum Networks {
    Shared(Network),
    PerLane(NetworkLanes),
}

impl NeuralBatch {
    /// `lanes` flights of `network`.
    pub fn shared(network: &Network, lanes: usize) -> Self {
        Self {
            networks: Networks::Shared(network.clone()),
            lockstep: Lockstep::new(lanes, INPUT_COUNT, NeuralPolicy::INITIAL_OUTPUTS),
        }
    }

    /// One flight per network, lane `l` flying `networks[l]` (at most [`LANES`]).
    pub fn per_lane(networks: &[&Network]) -> Self {
        Self {
            networks: Networks::PerLane(NetworkLanes::new(networks)),
            lockstep: Lockstep::new(networks.len(), INPUT_COUNT, NeuralPolicy::INITIAL_OUTPUTS),
        }
    }
}

impl BatchPolicy for NeuralBatch {
    fn lanes(&self) -> usize {
        self.lockstep.lanes
    }

    fn reset(&mut self) {
        self.lockstep.reset();
    }

    #[inline]
    fn observe(&mut self, lane: usize, observation: &Observation) {
        let inputs = NeuralPolicy::inputs(observation, self.lockstep.last_outputs[lane]);
        self.lockstep.set_inputs(lane, &inputs);
    }

    fn act(&mut self, thrusts: &mut [Thrusts]) {
        let lockstep = &mut self.lockstep;
        match &self.networks {
            Networks::Shared(network) => network.forward_batch(
                &lockstep.inputs,
                &mut lockstep.outputs,
                &mut lockstep.scratch,
            ),
            Networks::PerLane(lanes) => {
                let inputs: &[Lanes; INPUT_COUNT] = lockstep.inputs[..INPUT_COUNT]
                    .try_into()
                    .expect("one group");
                lockstep.outputs[0] = lanes.forward(inputs, &mut lockstep.scratch);
            }
        }
        lockstep.finish(thrusts);
    }
}

/// The core's multiply-add ceiling for this code: `rounds` rounds of twelve independent
/// chains of `acc = acc * a + b` over [`LANES`] lanes (separate multiply and add, as the
/// passes do; twelve chains cover the latency of both), compiled as the passes are (AVX2
/// when present). Returns the multiply-adds done and a value to keep the work alive.
pub fn multiply_add_peak(rounds: u64) -> (u64, f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        #[allow(unsafe_code)]
        let value = unsafe { peak_avx2(rounds) };
        return (rounds * 12 * LANES as u64, value);
    }
    (rounds * 12 * LANES as u64, peak(rounds))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn peak_avx2(rounds: u64) -> f32 {
    peak(rounds)
}

#[inline(always)]
fn peak(rounds: u64) -> f32 {
    let mut acc = [[1.0f32; LANES]; 12];
    let (a, b) = std::hint::black_box((0.999_999_9f32, 1e-7f32));
    for _ in 0..rounds {
        for chain in &mut acc {
            for v in chain.iter_mut() {
                *v = *v * a + b;
            }
        }
    }
    acc.as_flattened().iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::MlpTopology;
    use crate::neural::Topology;

    fn parameters(count: usize, seed: usize) -> Vec<f32> {
        (0..count)
            .map(|i| ((i * 7919 + seed * 104_729) % 200) as f32 / 150.0 - 0.66)
            .collect()
    }

    /// Inputs of state `s`: beyond the activations' linear range, negative zeros among them.
    fn input(s: usize, i: usize) -> f32 {
        match (i * 31 + s * 17) % 23 {
            0 => -0.0,
            v => v as f32 / 7.0 - 1.5,
        }
    }

    /// Every `f32` class the activations meet: zeros of both signs, tiny, the clamp's edges
    /// and beyond, huge, infinities and NaN, and a sweep of ordinary values; seven groups
    /// (a quad and three single groups) of each.
    #[test]
    fn activations_are_the_scalar_ones_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            1e-45,
            -1e-45,
            1e-38,
            43.5,
            -43.5,
            44.0,
            -44.0,
            87.0,
            -87.0,
            88.0,
            -88.0,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
        ];
        let mut x = -50.0f32;
        while values.len() < 7 * LANES * 40 {
            values.push(x);
            x += 0.0917;
        }
        for activation in [Activation::Sigmoid, Activation::Tanh] {
            for chunk in values.chunks(7 * LANES) {
                let mut groups: Vec<Lanes> = chunk
                    .chunks(LANES)
                    .map(|c| std::array::from_fn(|l| c.get(l).copied().unwrap_or(0.5)))
                    .collect();
                let mut expected = groups.clone();
                activate(expected.as_flattened_mut(), activation);
                activate_lanes(&mut groups, activation);
                for (got, want) in groups.as_flattened().iter().zip(expected.as_flattened()) {
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{activation:?}: {got} against {want}"
                    );
                }
            }
        }
    }

    fn batch_inputs(states: usize, n_in: usize) -> Vec<Lanes> {
        let mut inputs = vec![[0.0; LANES]; groups_for(states) * n_in];
        for s in 0..states {
            for i in 0..n_in {
                inputs[s / LANES * n_in + i][s % LANES] = input(s, i);
            }
        }
        inputs
    }

    fn lane(outputs: &[[Lanes; 2]], s: usize) -> [u32; 2] {
        let group = &outputs[s / LANES];
        [group[0][s % LANES], group[1][s % LANES]].map(f32::to_bits)
    }

    /// Every shipped MLP shape (distilled: 10-64-64-64-2; distilled-current, PPO and the
    /// guide: 8-64-64-2) and odd ones, in batches that end in a part-filled group.
    #[test]
    fn a_batched_mlp_pass_has_each_states_bits_alone() {
        for (layers, hidden, output) in [
            (
                &[10, 64, 64, 64, 2][..],
                Activation::Tanh,
                OutputActivation::Clip,
            ),
            (&[8, 64, 64, 2], Activation::Tanh, OutputActivation::Clip),
            (
                &[13, 5, 19, 2],
                Activation::Relu,
                OutputActivation::ScaledTanh,
            ),
            (&[3, 16, 2], Activation::Silu, OutputActivation::Sigmoid),
            (&[17, 2], Activation::Elu, OutputActivation::Clip),
        ] {
            let topology = MlpTopology {
                layers: layers.to_vec(),
                hidden_activation: hidden,
            };
            let mlp = Mlp::new(
                topology.clone(),
                output,
                parameters(topology.parameter_count(), 1),
            )
            .unwrap();
            let n_in = layers[0];
            for states in [1, 8, 13, 21, 64] {
                let inputs = batch_inputs(states, n_in);
                let mut outputs = vec![[[0.0; LANES]; 2]; groups_for(states)];
                let mut portable = outputs.clone();
                let mut scratch = BatchScratch::default();
                mlp.forward_batch(&inputs, &mut outputs, &mut scratch);
                mlp_batch::<false>(&mlp, &inputs, &mut portable, &mut scratch);
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for s in 0..states {
                    let alone: Vec<f32> = (0..n_in).map(|i| input(s, i)).collect();
                    let alone = mlp.forward(&alone, &mut a, &mut b).map(f32::to_bits);
                    assert_eq!(
                        lane(&outputs, s),
                        alone,
                        "{layers:?}, state {s} of {states}"
                    );
                    assert_eq!(lane(&portable, s), alone, "{layers:?} portable, state {s}");
                }
            }
        }
    }

    /// The report's 8-64-2 (neural.json: tanh) and other widths, one network for all lanes
    /// and one per lane.
    #[test]
    fn a_batched_report_network_has_each_states_bits_alone() {
        for (hidden, activation) in [
            (64, Activation::Tanh),
            (64, Activation::Sigmoid),
            (12, Activation::Tanh),
            (5, Activation::Relu),
        ] {
            let topology = Topology {
                hidden,
                hidden_activation: activation,
                ..Topology::REPORT
            };
            let networks: Vec<Network> = (0..LANES)
                .map(|seed| {
                    Network::new(topology, parameters(topology.parameter_count(), seed)).unwrap()
                })
                .collect();
            let alone = |network: &Network, s: usize| {
                let x: [f32; INPUT_COUNT] = std::array::from_fn(|i| input(s, i));
                network
                    .forward(&x, &mut vec![0.0; hidden])
                    .map(f32::to_bits)
            };
            let mut scratch = BatchScratch::default();
            for states in [1, 8, 21] {
                let inputs = batch_inputs(states, INPUT_COUNT);
                let mut outputs = vec![[[0.0; LANES]; 2]; groups_for(states)];
                networks[0].forward_batch(&inputs, &mut outputs, &mut scratch);
                for s in 0..states {
                    assert_eq!(
                        lane(&outputs, s),
                        alone(&networks[0], s),
                        "{hidden} state {s}"
                    );
                }
            }
            for count in [1, 3, LANES] {
                let refs: Vec<&Network> = networks[..count].iter().collect();
                let lanes = NetworkLanes::new(&refs);
                let inputs = batch_inputs(LANES, INPUT_COUNT);
                let inputs: &[Lanes; INPUT_COUNT] = inputs[..].try_into().unwrap();
                let outputs = lanes.forward(inputs, &mut scratch);
                let portable = lanes_network::<false>(&lanes, inputs, &mut scratch);
                for (l, network) in refs.iter().enumerate() {
                    assert_eq!(lane(&[outputs], l), alone(network, l), "{hidden}, lane {l}");
                    assert_eq!(
                        lane(&[portable], l),
                        alone(network, l),
                        "{hidden}, lane {l}"
                    );
                }
            }
        }
    }

    /// The batched policies act as copies of the policy alone would, feedback included.
    #[test]
    fn batched_policies_fly_as_their_single_copies() {
        use vehicle_sim::{State, Target};
        let topology = MlpTopology {
            layers: vec![8, 64, 64, 2],
            hidden_activation: Activation::Tanh,
        };
        let mlp = Mlp::new(
            topology.clone(),
            OutputActivation::Clip,
            parameters(topology.parameter_count(), 3),
        )
        .unwrap();
        let features = crate::neural::INPUT_NAMES
            .map(|n| Feature::parse(n).unwrap())
            .to_vec();
        let single = MlpPolicy::new(mlp, features).unwrap();
        let network = Network::new(
            Topology::REPORT,
            parameters(Topology::REPORT.parameter_count(), 4),
        )
        .unwrap();
        let lanes = 11;
        let observation = |lane: usize, step: usize| {
            let mut observation = Observation::new(State::START, Target::new(0.3, -0.1));
            observation.state.x_m = 0.01 * lane as f64 - 0.002 * step as f64;
            observation.state.velocity_y_mps = 0.05 * step as f64;
            observation
        };
        // Each batched policy beside one single-state copy per lane.
        type BatchAndCopies = (Box<dyn BatchPolicy>, Vec<Box<dyn Policy>>);
        let mut batches: Vec<BatchAndCopies> = vec![
            (
                Box::new(MlpBatch::new(&single, lanes)),
                (0..lanes)
                    .map(|_| Box::new(single.clone()) as Box<dyn Policy>)
                    .collect(),
            ),
            (
                Box::new(NeuralBatch::shared(&network, lanes)),
                (0..lanes)
                    .map(|_| Box::new(NeuralPolicy::new(network.clone())) as Box<dyn Policy>)
                    .collect(),
            ),
            (
                Box::new(EachAlone::new(vec![crate::Heuristic::default(); lanes])),
                (0..lanes)
                    .map(|_| Box::new(crate::Heuristic::default()) as Box<dyn Policy>)
                    .collect(),
            ),
        ];
        for (batch, alone) in &mut batches {
            let mut thrusts = vec![Thrusts::HALF; lanes];
            for step in 0..5 {
                for lane in 0..lanes {
                    batch.observe(lane, &observation(lane, step));
                }
                batch.act(&mut thrusts);
                for (lane, policy) in alone.iter_mut().enumerate() {
                    assert_eq!(
                        thrusts[lane],
                        policy.act(&observation(lane, step)),
                        "step {step}"
                    );
                }
            }
            batch.reset();
            alone.iter_mut().for_each(|p| p.reset());
            for lane in 0..lanes {
                batch.observe(lane, &observation(lane, 0));
            }
            batch.act(&mut thrusts);
            assert_eq!(
                thrusts[lanes - 1],
                alone[lanes - 1].act(&observation(lanes - 1, 0))
            );
        }
    }
}
