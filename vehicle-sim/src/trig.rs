//! `sin` and `cos` of one angle in one call, for the model's hot path.
//!
//! The model needs both functions of two angles every step; the platform's libm computes each
//! separately (four range reductions). This shares the reduction and uses the fdlibm kernels
//! (error below 1 ulp on [-pi/4, pi/4]), so results are within a few ulp of libm and, being
//! plain arithmetic, the same on every platform. Huge angles fall back to the standard library.

#![allow(
    clippy::excessive_precision,
    reason = "constants are written as fdlibm publishes them, to be checkable against it"
)]

use crate::lanes::{F64s, Real};

const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
// pi/2 split in two (fdlibm's pio2_1 / pio2_1t): n * PIO2_HI is exact for |n| < 2^20.
const PIO2_HI: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;
const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;
/// Above this the two-part reduction loses accuracy; std takes over.
const REDUCTION_LIMIT: f64 = 1.0e5;

/// fdlibm's `__kernel_sin` on [-pi/4, pi/4], in any [`Real`] (one angle or lanes of them).
#[inline(always)]
pub(crate) fn kernel_sin<R: Real>(x: R) -> R {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    // Estrin's scheme: the same polynomial with a shorter dependency chain than Horner's.
    let c = R::splat;
    let z = x * x;
    let z2 = z * z;
    let r = (c(S2) + z * c(S3)) + z2 * ((c(S4) + z * c(S5)) + z2 * c(S6));
    x + z * x * (c(S1) + z * r)
}

/// fdlibm's `__kernel_cos` on [-pi/4, pi/4], in any [`Real`].
#[inline(always)]
pub(crate) fn kernel_cos<R: Real>(x: R) -> R {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let c = R::splat;
    let z = x * x;
    let z2 = z * z;
    let r = z * ((c(C1) + z * c(C2)) + z2 * ((c(C3) + z * c(C4)) + z2 * (c(C5) + z * c(C6))));
    let half_z = c(0.5) * z;
    let w = c(1.0) - half_z;
    w + (((c(1.0) - w) - half_z) + z * r)
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        // A drone's usual pitch: no reduction needed (and none on the dependency chain).
        return (kernel_sin(x), kernel_cos(x));
    }
    if x.is_nan() || x.abs() >= REDUCTION_LIMIT {
        return x.sin_cos();
    }
    // Round to nearest with the 1.5 * 2^52 trick: `f64::round` is a libm call on baseline x86-64.
    let n = (x * FRAC_2_PI + ROUNDING_SHIFT) - ROUNDING_SHIFT;
    let r = (x - n * PIO2_HI) - n * PIO2_LO;
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`sin_cos`] of every lane, each lane's bits the scalar's. Every angle within pi/4: the
/// kernels alone. Every angle below the reduction limit: the reduction and both kernels in
/// every lane, each lane then keeping the kernels of its angle (within pi/4) or of its
/// reduced angle, turned to its quadrant, as the scalar path does; an attitude past pi/4 in
/// one lane of a planner's rollouts otherwise sent all of them down the scalar path, a branch
/// on each lane's quadrant. Otherwise (a huge angle, NaN) lane by lane.
#[inline(always)]
pub(crate) fn sin_cos_lanes<const N: usize>(x: F64s<N>) -> (F64s<N>, F64s<N>) {
    let mut within = true;
    let mut reducible = true;
    for v in x.0 {
        within &= v.abs() <= std::f64::consts::FRAC_PI_4;
        // False for NaN, as the scalar path's test is.
        reducible &= v.abs() < REDUCTION_LIMIT;
    }
    let (sin_x, cos_x) = (kernel_sin(x), kernel_cos(x));
    if within {
        return (sin_x, cos_x);
    }
    let mut sin = [0.0; N];
    let mut cos = [0.0; N];
    if !reducible {
        for ((s, c), x) in sin.iter_mut().zip(&mut cos).zip(x.0) {
            (*s, *c) = sin_cos(x);
        }
        return (F64s(sin), F64s(cos));
    }
    let c = F64s::<N>::splat;
    let shifted = x * c(FRAC_2_PI) + c(ROUNDING_SHIFT);
    let n = shifted - c(ROUNDING_SHIFT);
    let r = (x - n * c(PIO2_HI)) - n * c(PIO2_LO);
    let (sin_r, cos_r) = (kernel_sin(r), kernel_cos(r));
    for l in 0..N {
        // `(n as i64) & 3`: below the limit n sits in `shifted`'s low mantissa bits.
        let quadrant = shifted.0[l]
            .to_bits()
            .wrapping_sub(ROUNDING_SHIFT.to_bits())
            & 3;
        let (s, c) = if quadrant & 1 == 0 {
            (sin_r.0[l], cos_r.0[l])
        } else {
            (cos_r.0[l], sin_r.0[l])
        };
        // Quadrants 2 and 3 negate the sine, 1 and 2 the cosine.
        let s = if quadrant & 2 == 0 { s } else { -s };
        let c = if (quadrant + 1) & 2 == 0 { c } else { -c };
        let inside = x.0[l].abs() <= std::f64::consts::FRAC_PI_4;
        sin[l] = if inside { sin_x.0[l] } else { s };
        cos[l] = if inside { cos_x.0[l] } else { c };
    }
    (F64s(sin), F64s(cos))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: f64) {
        let (s, c) = sin_cos(x);
        let (s_ref, c_ref) = x.sin_cos();
        assert!(
            (s - s_ref).abs() <= 4e-16 * (1.0 + x.abs()),
            "sin({x}) = {s}, std {s_ref}"
        );
        assert!(
            (c - c_ref).abs() <= 4e-16 * (1.0 + x.abs()),
            "cos({x}) = {c}, std {c_ref}"
        );
    }

    #[test]
    fn matches_std_over_the_range_a_drone_sees() {
        let mut x = -50.0;
        while x < 50.0 {
            check(x);
            x += 0.000_731;
        }
        for x in [
            0.0,
            -0.0,
            1e-300,
            std::f64::consts::FRAC_PI_4,
            1e4,
            -99_999.9,
        ] {
            check(x);
        }
    }

    /// Where each path is taken: the kernels alone within pi/4, our reduction below
    /// REDUCTION_LIMIT (the same bits on every platform, not the platform's libm), std beyond.
    #[test]
    fn each_range_takes_its_path() {
        let bits = |(s, c): (f64, f64)| (s.to_bits(), c.to_bits());
        let x = 0.5;
        assert_eq!(bits(sin_cos(x)), bits((kernel_sin(x), kernel_cos(x))));
        for x in [10.0, -2.0, 99_999.0] {
            let n = (x * FRAC_2_PI + ROUNDING_SHIFT) - ROUNDING_SHIFT;
            let r = (x - n * PIO2_HI) - n * PIO2_LO;
            let (s, c) = (kernel_sin(r), kernel_cos(r));
            let reduced = match (n as i64) & 3 {
                0 => (s, c),
                1 => (c, -s),
                2 => (-s, -c),
                _ => (-c, s),
            };
            assert_eq!(bits(sin_cos(x)), bits(reduced), "{x}: our reduction");
        }
        for x in [REDUCTION_LIMIT, -3e12, 1e300] {
            assert_eq!(bits(sin_cos(x)), bits(x.sin_cos()), "{x}: std");
        }
    }

    #[test]
    fn huge_and_non_finite_angles_fall_back() {
        check(1e6);
        check(-3e12);
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert!(sin_cos(f64::INFINITY).1.is_nan());
    }
}
