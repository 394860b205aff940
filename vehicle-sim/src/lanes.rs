//! The numbers the flight model computes with: one `f64`, or `N` of them side by side
//! ([`F64s`]), so that one step function serves a single flight and many flights stepped
//! together. Each lane does the operations one `f64` does, in the same order, so a flight
//! stepped in a lane has the bits it has alone.
//!
//! The lanes are plain arrays and loops: compiled inside a function with wider vector units
//! enabled (a planner's AVX2 rollouts), each operation becomes one vector instruction. Only
//! separate multiplies and adds are written, and Rust never fuses them, so a lane rounds as
//! the scalar does.

use std::ops::{Add, Mul, Neg, Sub};

/// What the model's arithmetic needs of a number: IEEE `+ - *`, `abs`, and [`crate::trig`]'s
/// `sin_cos`, each exactly as `f64` has them.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// `value` in every lane.
    fn splat(value: f64) -> Self;
    fn abs(self) -> Self;
    /// [`crate::trig::sin_cos`] of every lane.
    fn sin_cos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn splat(value: f64) -> Self {
        value
    }

    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }

    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        crate::trig::sin_cos(self)
    }
}

/// `N` values, one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64s<const N: usize>(pub [f64; N]);

impl<const N: usize> F64s<N> {
    /// Lane `lane`'s value.
    #[inline(always)]
    pub fn lane(&self, lane: usize) -> f64 {
        self.0[lane]
    }

    /// Each lane from `f` of its index.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut values = [0.0; N];
        // A loop, not `array::from_fn`: its closure may stay out of line, compiled without
        // the caller's vector units.
        for (lane, value) in values.iter_mut().enumerate() {
            *value = f(lane);
        }
        Self(values)
    }

    #[inline(always)]
    fn zip(self, other: Self, op: impl Fn(f64, f64) -> f64) -> Self {
        let mut values = self.0;
        for (value, other) in values.iter_mut().zip(other.0) {
            *value = op(*value, other);
        }
        Self(values)
    }

    /// Each lane's `op` of its value.
    #[inline(always)]
    pub fn map(self, op: impl Fn(f64) -> f64) -> Self {
        let mut values = self.0;
        for value in &mut values {
            *value = op(*value);
        }
        Self(values)
    }
}

impl<const N: usize> Add for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self.zip(other, |a, b| a + b)
    }
}

impl<const N: usize> Sub for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        self.zip(other, |a, b| a - b)
    }
}

impl<const N: usize> Mul for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, other: Self) -> Self {
        self.zip(other, |a, b| a * b)
    }
}

impl<const N: usize> Neg for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const N: usize> Real for F64s<N> {
    #[inline(always)]
    fn splat(value: f64) -> Self {
        Self([value; N])
    }

    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }

    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        crate::trig::sin_cos_lanes(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane's sin and cos are the scalar's bits, on the kernels' range and off it
    /// (reduction, std's huge angles, NaN, infinities), mixed in one vector.
    #[test]
    fn lanes_take_the_scalar_paths_bit_for_bit() {
        let angles = [
            0.0,
            -0.0,
            0.3,
            -0.785,
            std::f64::consts::FRAC_PI_4,
            1.0,
            -7.5,
            2e5,
            f64::NAN,
            f64::INFINITY,
            1e-310,
            -3.0e12,
        ];
        for window in angles.windows(4) {
            assert_lanes_are_scalar::<4>(window);
        }
        // Below the reduction limit every lane is reduced at once: angles of every quadrant,
        // both signs, the quadrants' edges and pi/4 itself, eight to a vector.
        let mut angles: Vec<f64> = (0..4000)
            .map(|i| (i as f64 - 2000.0) * 0.004_321 + (i % 7) as f64 * 1e-3)
            .collect();
        for k in -8..=8 {
            let edge = k as f64 * std::f64::consts::FRAC_PI_4;
            angles.extend([
                edge,
                edge.next_up(),
                edge.next_down(),
                -0.0,
                9.99e4,
                -9.99e4,
            ]);
        }
        for eight in angles.chunks_exact(8) {
            assert_lanes_are_scalar::<8>(eight);
        }
    }

    /// `angles` as `N` lanes: each lane's sin and cos the scalar's bits.
    fn assert_lanes_are_scalar<const N: usize>(angles: &[f64]) {
        let (sin, cos) = F64s::<N>(angles.try_into().expect("N angles")).sin_cos();
        for (lane, &x) in angles.iter().enumerate() {
            let (s, c) = crate::trig::sin_cos(x);
            assert_eq!(sin.lane(lane).to_bits(), s.to_bits(), "sin {x}");
            assert_eq!(cos.lane(lane).to_bits(), c.to_bits(), "cos {x}");
        }
    }
}
