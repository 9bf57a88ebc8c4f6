//! bfloat16 numbers (the upper half of an f32's bits): rounded to the nearest for the
//! predictor's optional reduced-precision weights, rounded stochastically for the optimizer's
//! optional bf16 moments.

/// A bfloat16 number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(transparent)]
pub struct Bf16(pub u16);

impl Bf16 {
    /// `v` rounded to the nearest bfloat16 (ties to even; weights are finite).
    #[must_use]
    pub fn of(v: f32) -> Self {
        let b = v.to_bits();
        let rounded = b.wrapping_add(0x7fff + ((b >> 16) & 1));
        Self((rounded >> 16) as u16)
    }

    /// `v` rounded up or down with a probability proportional to its distance from either
    /// neighbour (stochastic rounding, unbiased: the mean of many roundings is `v`), `dither`'s
    /// low 16 bits the random draw. Small steps a moving average takes, below half a
    /// bfloat16 step, survive on average instead of being rounded away. NaN stays NaN;
    /// values within a step of the largest float may round to infinity.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    #[must_use]
    pub fn dithered(v: f32, dither: u32) -> Self {
        let bits = v.to_bits().wrapping_add(dither & 0xffff);
        Self(if v.is_nan() {
            0x7fc0
        } else {
            (bits >> 16) as u16
        })
    }

    /// The value as an f32 (exact).
    #[allow(clippy::inline_always)]
    #[inline(always)]
    #[must_use]
    pub fn value(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }
}

/// 32 random-looking bits of `(seed, index)`: the draws of the stochastic rounding, a pure
/// function of where an element is and which step writes it, so results do not depend on
/// how the work is split over threads. One multiply (Fibonacci hashing) and one xor-shift
/// that folds the well-mixed high half into the low half: the optimizer makes a draw per
/// element and step, and a three-multiply finalizer (`MurmurHash3`'s) with 64-bit indices
/// cost the bf16 moments all they save (2,271 against f32's 2,275 samples/s on 2 threads of
/// an Ice Lake Xeon; this one: 2,206 against 2,074 in the same kind of interleaved runs).
#[allow(clippy::inline_always)]
#[inline(always)]
#[must_use]
pub fn mix(seed: u32, index: u32) -> u32 {
    let x = (index ^ seed).wrapping_mul(0x9e37_79b9);
    x ^ (x >> 15)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bf16_rounds_to_the_nearest_even() {
        let back = |v: f32| Bf16::of(v).value();
        assert_eq!(back(1.0), 1.0);
        assert_eq!(back(-0.15625), -0.15625);
        // 1 + 2^-8 lies half way between 1 and 1 + 2^-7: ties go to the even mantissa, 1.
        assert_eq!(back(1.0 + 2.0_f32.powi(-8)), 1.0);
        // 1 + 3 * 2^-8 lies half way between 1 + 2^-7 and 1 + 2^-6: the even one is 1 + 2^-6.
        assert_eq!(back(1.0 + 3.0 * 2.0_f32.powi(-8)), 1.0 + 2.0_f32.powi(-6));
        // Otherwise the nearest: 0.1 becomes 0.10009765625; no value moves by more than
        // half a step, 2^-8 of its power of two (1234.5 becomes 1232).
        assert_eq!(back(0.1), 0.100_097_656);
        assert_eq!(back(1234.5), 1232.0);
        for v in [0.1_f32, 3.3, -7.77e-3, 1234.5] {
            assert!((back(v) - v).abs() <= v.abs() * 2.0_f32.powi(-8), "{v}");
        }
    }

    #[test]
    fn stochastic_rounding_is_unbiased_and_stays_between_the_neighbours() {
        // 1 + 2^-9 lies a quarter of the way from 1 to the next bfloat16, 1 + 2^-7: it must
        // round up a quarter of the time, so the mean of the roundings is the value itself.
        for v in [
            1.0 + 2.0_f32.powi(-9),
            -3.0e-5 * (1.0 + 0.3 * 2.0_f32.powi(-7)),
        ] {
            let (down, up) = {
                let d = Bf16((v.to_bits() >> 16) as u16).value();
                (d, Bf16(((v.to_bits() >> 16) + 1) as u16).value())
            };
            // Both halves of the draws: the optimizer rounds m with the low, v with the high.
            for half in [0, 16] {
                let n = 100_000_u32;
                let mut sum = 0.0_f64;
                for i in 0..n {
                    let r = Bf16::dithered(v, mix(7, i) >> half).value();
                    assert!(r == down || r == up, "{v}: {r} is neither {down} nor {up}");
                    sum += f64::from(r);
                }
                let mean = sum / f64::from(n);
                // The mean of 100,000 draws: within 1 % of a step of the value (the standard
                // error is 0.14 % of a step at a quarter).
                let step = f64::from(up - down).abs();
                assert!(
                    (mean - f64::from(v)).abs() < 0.01 * step,
                    "{v}, bits from {half}: mean {mean}, step {step}"
                );
            }
        }
        assert!(Bf16::dithered(f32::NAN, 0xffff).value().is_nan());
        assert_eq!(
            Bf16::dithered(2.0, 0xffff).value(),
            2.0,
            "exact values stay exact"
        );
        assert_eq!(
            Bf16::dithered(-0.0, 0xffff).value().to_bits(),
            (-0.0_f32).to_bits()
        );
    }

    #[test]
    fn a_slow_moving_average_survives_in_bfloat16_only_with_stochastic_rounding() {
        // Adam's second moment: v <- 0.999 v + 0.001 g^2 from v = 1 toward g^2 = 2. Each step
        // moves v by 0.1 % of the gap, below half a bfloat16 step (0.39 % at 1): rounded to
        // the nearest, v never moves; rounded stochastically it follows the f32 average.
        let (b2, target) = (0.999_f32, 2.0_f32);
        let (mut exact, mut nearest, mut dithered) = (1.0_f32, Bf16::of(1.0), Bf16::of(1.0));
        for step in 0..3000_u32 {
            exact = b2 * exact + (1.0 - b2) * target;
            nearest = Bf16::of(b2 * nearest.value() + (1.0 - b2) * target);
            dithered = Bf16::dithered(b2 * dithered.value() + (1.0 - b2) * target, mix(step, 0));
        }
        // After 3,000 steps the f32 average is 2 - e^-3 = 1.950.
        assert!((exact - 1.950).abs() < 1e-3, "{exact}");
        assert_eq!(nearest.value(), 1.0);
        assert!(
            (dithered.value() - exact).abs() < 0.02,
            "{} against {exact}",
            dithered.value()
        );
    }
}
