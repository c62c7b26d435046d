//! Branch-free float approximations for the gradient loops.

/// `atan2(y, x)` in degrees, `[0, 360)`, as OpenCV's `fastAtan2` measures it, with the
/// Abramowitz-Stegun 4.4.49 polynomial on `[0, 1]` (error below 1e-5 rad, 6e-4 degrees).
#[inline]
pub(crate) fn atan2_deg(y: f32, x: f32) -> f32 {
    const C1: f32 = 0.999_866;
    const C3: f32 = -0.330_299_5;
    const C5: f32 = 0.180_141;
    const C7: f32 = -0.085_133;
    const C9: f32 = 0.020_835_1;
    const DEG: f32 = 180.0 / core::f32::consts::PI;
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    let z = lo / (hi + f32::MIN_POSITIVE);
    let z2 = z * z;
    let mut a = z * (C1 + z2 * (C3 + z2 * (C5 + z2 * (C7 + z2 * C9)))) * DEG;
    if ay > ax {
        a = 90.0 - a;
    }
    if x < 0.0 {
        a = 180.0 - a;
    }
    if y < 0.0 {
        a = 360.0 - a;
    }
    if a >= 360.0 { 0.0 } else { a }
}

/// `sqrt(x)` for `x >= 0`, within 2 ulp: a bit-trick reciprocal square root refined by
/// three Newton steps. Plain arithmetic, so it inlines and vectorises; `libm::sqrtf` is an
/// `sqrtss` in inline assembly, which does neither and stalls AVX code on x86-64.
#[inline]
pub(crate) fn sqrt(x: f32) -> f32 {
    let h = 0.5 * x;
    let mut y = f32::from_bits(0x5f37_5a86u32.wrapping_sub(x.to_bits() >> 1));
    y *= 1.5 - h * y * y;
    y *= 1.5 - h * y * y;
    y *= 1.5 - h * y * y;
    x * y
}

/// `floor(x)` for `|x| < 2^22` in plain float arithmetic (adding and subtracting
/// `1.5 * 2^23` rounds to the nearest integer), so that it vectorises; NaN stays NaN.
#[inline(always)]
pub(crate) fn floor_small(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    let t = (x + MAGIC) - MAGIC;
    if t > x { t - 1.0 } else { t }
}

/// The integer value of a float that is an integer in `0..2^23`, by its bits (the integer
/// sits in the mantissa of `v + 2^23`): a conversion that vectorises, unlike `as`, which
/// saturates and compiles to scalar code. Other inputs give some other `u32`.
#[inline(always)]
pub(crate) fn small_int(v: f32) -> u32 {
    const TWO23: f32 = 8_388_608.0;
    (v + TWO23).to_bits().wrapping_sub(TWO23.to_bits())
}

/// `exp(-x)` for `x >= 0`: relative error below 6e-7 for `x <= 8` (the Gaussian windows
/// need `x <= 4.5`), growing to 6e-6 at `x = 87` (the rounding of `x log2(e)`), where
/// `exp(-x)` nears the smallest normal float; beyond, `2^-126`. Negative and NaN inputs
/// count as 0.
/// `2^-x log2(e)` split into `2^-n` (exponent bits) and `2^f`, `f` in `[0, 1)` (a
/// degree-5 polynomial, fitted to the relative error on `[0, 1]`). Plain arithmetic, so the
/// window loops vectorise; `libm::expf` is a call per sample.
#[inline]
pub(crate) fn exp_neg(x: f32) -> f32 {
    const P: [f32; 6] = [
        0.999_999_94,
        0.693_152_96,
        0.240_154_53,
        0.055_823_606,
        0.008_992_584,
        0.001_876_233,
    ];
    let x = if x > 0.0 { x } else { 0.0 };
    let t = x * core::f32::consts::LOG2_E;
    let t = if t < 126.0 { t } else { 126.0 };
    // -t = f - n with n = ceil(t), f in [0, 1).
    let n = -floor_small(-t);
    let f = n - t;
    let p = P[0] + f * (P[1] + f * (P[2] + f * (P[3] + f * (P[4] + f * P[5]))));
    p * f32::from_bits(small_int(127.0 - n) << 23)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sqrt_is_accurate() {
        assert_eq!(sqrt(0.0), 0.0);
        let mut worst = 0.0f64;
        let mut x = 1e-12f32;
        while x < 1e12 {
            let want = f64::from(x).sqrt();
            worst = worst.max((f64::from(sqrt(x)) - want).abs() / want);
            x *= 1.013;
        }
        assert!(worst < 3e-7, "relative error {worst}");
    }

    #[test]
    fn atan2_deg_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..3600 {
            let t = f64::from(i) * 0.1f64.to_radians() + 1e-3;
            for r in [1e-3f64, 1.0, 300.0] {
                let (x, y) = ((r * t.cos()) as f32, (r * t.sin()) as f32);
                let want = f64::from(y)
                    .atan2(f64::from(x))
                    .to_degrees()
                    .rem_euclid(360.0);
                let got = f64::from(atan2_deg(y, x));
                let mut d = (got - want).abs();
                if d > 180.0 {
                    d = 360.0 - d;
                }
                worst = worst.max(d);
            }
        }
        assert!(worst < 1e-3, "worst error {worst} degrees");
        assert_eq!(atan2_deg(0.0, 0.0), 0.0);
        assert!(atan2_deg(0.0, -1.0) == 180.0);
    }
    #[test]
    fn exp_neg_matches_libm() {
        let (mut worst, mut worst_tail) = (0.0f64, 0.0f64);
        let mut x = 0.0f32;
        while x < 87.0 {
            let want = (-f64::from(x)).exp();
            let err = (f64::from(exp_neg(x)) - want).abs() / want;
            if x <= 8.0 {
                worst = worst.max(err);
            } else {
                worst_tail = worst_tail.max(err);
            }
            x += 1.0 / 1024.0;
        }
        assert!(worst < 6e-7, "relative error {worst}");
        assert!(worst_tail < 6e-6, "relative error {worst_tail} past 8");
        assert_eq!(exp_neg(0.0), 0.999_999_94);
        assert_eq!(exp_neg(-3.0), exp_neg(0.0));
        assert_eq!(exp_neg(f32::NAN), exp_neg(0.0));
        assert!(exp_neg(1e30) < 1.2e-38 && exp_neg(f32::INFINITY) < 1.2e-38);
    }

    #[test]
    fn floor_and_int_helpers() {
        for i in -4000..4000 {
            let x = i as f32 * 0.37 + 0.013;
            assert_eq!(floor_small(x), libm::floorf(x), "{x}");
        }
        for x in [-2.0f32, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0] {
            assert_eq!(floor_small(x), libm::floorf(x), "{x}");
        }
        assert!(floor_small(f32::NAN).is_nan());
        for n in [0u32, 1, 2, 35, 127, 4096, (1 << 23) - 1] {
            assert_eq!(small_int(n as f32), n);
        }
    }
}
