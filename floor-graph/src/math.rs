//! Small float kernels that vectorise, shared by the graph and the GCN crates.
//!
//! `libm` is exact to the last bit but is a function call per element, which stops the
//! compiler from vectorising the loops it sits in. These kernels are branch-free polynomials
//! in plain `f32` arithmetic, accurate to a few units in the last place over their documented
//! range, and are tested against `libm`.

const LOG2_E: f32 = core::f32::consts::LOG2_E;
// ln 2 split so that `n * LN2_HI` is exact for |n| < 2^8.
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
/// Adding and subtracting 1.5 * 2^23 rounds an `f32` of magnitude below 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `e^x`, within 2e-7 relative error for `x` in `[-87, 88]`; `0` below `-87.3`, and `x`
/// above 88 saturates at `e^88`. NaN propagates.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let xc = x.clamp(-87.0, 88.0);
    let t = xc * LOG2_E + ROUND_MAGIC;
    // The low mantissa bits of `t` now hold round(x log2 e) in two's complement.
    let n_bits = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
    let n = t - ROUND_MAGIC;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    // Taylor polynomial of e^r on |r| <= ln2 / 2, degree 7, Horner form.
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // n is in [-126, 127], so the biased exponent is in [1, 254].
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    let y = p * scale;
    if x < -87.3 {
        0.0
    } else if x.is_nan() {
        x
    } else {
        y
    }
}

/// [`exp`] for `x <= 0`, the Gaussian edge weights' case: the same value for every such `x`
/// (the same operations), without the upper clamp and the NaN test, which the adjacency's
/// inner loops paid for on every coefficient. A NaN argument gives a finite value here
/// (coordinates are checked finite before they get this far).
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f32) -> f32 {
    let xc = x.max(-87.0);
    let t = xc * LOG2_E + ROUND_MAGIC;
    let n_bits = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
    let n = t - ROUND_MAGIC;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    let y = p * scale;
    if x < -87.3 { 0.0 } else { y }
}

/// `sqrt(x)` for `x >= 0` (and `+inf`), within 2 units in the last place: a reciprocal square
/// root from the exponent bits refined by Newton steps. Unlike `libm::sqrtf` it is plain
/// arithmetic, so loops over it vectorise. Negative input gives NaN.
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
    // Subnormals are scaled into the normal range first: sqrt(x) = sqrt(x 2^64) 2^-32.
    let tiny = x < f32::MIN_POSITIVE;
    let xs = if tiny {
        x * 18_446_744_073_709_551_616.0
    } else {
        x
    };
    let y0 = f32::from_bits(0x5f37_5a86_u32.wrapping_sub(xs.to_bits() >> 1));
    let half = 0.5 * xs;
    let y1 = y0 * (1.5 - half * y0 * y0);
    let y2 = y1 * (1.5 - half * y1 * y1);
    let y3 = y2 * (1.5 - half * y2 * y2);
    // One Newton step on the square root itself removes the last bias of x * rsqrt(x).
    let s = xs * y3;
    let s = 0.5 * (s + xs / s);
    let s = if tiny { s * 2.328_306_4e-10 } else { s };
    if x == 0.0 || x == f32::INFINITY || x.is_nan() {
        x
    } else if x < 0.0 {
        f32::NAN
    } else {
        s
    }
}

/// `a * b + c`, fused into one rounding where the target has an FMA unit and `std` is linked
/// (feature `std`); two roundings otherwise. Results differ in the last bits between the two.
#[inline(always)]
pub fn mul_add(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(all(feature = "std", target_feature = "fma"))]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(all(feature = "std", target_feature = "fma")))]
    {
        a * b + c
    }
}

/// `tanh(x)` through [`exp`], within 1e-6 absolute error.
#[inline]
pub fn tanh(x: f32) -> f32 {
    // tanh(x) = sign(x) * (1 - e^{-2|x|}) / (1 + e^{-2|x|}), stable for large |x|.
    let e = exp(-2.0 * x.abs());
    let t = (1.0 - e) / (1.0 + e);
    if x < 0.0 { -t } else { t }
}

/// The logistic function `1 / (1 + e^-x)` through [`exp`], within 1e-6 absolute error.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + exp(-x))
    } else {
        let e = exp(x);
        e / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_nonpositive_is_exp() {
        let mut x = 0.0f32;
        while x >= -100.0 {
            assert_eq!(exp_nonpositive(x).to_bits(), exp(x).to_bits(), "{x}");
            x -= 0.000_73;
        }
        for x in [0.0, -0.0, -87.0, -87.3, -87.31, -1e30, f32::NEG_INFINITY] {
            assert_eq!(exp_nonpositive(x).to_bits(), exp(x).to_bits(), "{x}");
        }
    }

    #[test]
    fn exp_matches_libm_over_its_range() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x <= 88.0 {
            let ours = f64::from(exp(x));
            let reference = f64::from(libm::expf(x));
            worst = worst.max(((ours - reference) / reference).abs());
            x += 0.001_3;
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    #[test]
    fn sqrt_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = 1e-30f32;
        while x < 1e30 {
            let ours = f64::from(sqrt(x));
            let reference = f64::from(libm::sqrtf(x));
            worst = worst.max(((ours - reference) / reference).abs());
            x *= 1.000_37;
        }
        assert!(worst < 2.5e-7, "worst relative error {worst}");
        assert_eq!(sqrt(0.0), 0.0);
        assert_eq!(sqrt(4.0), 2.0);
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert!(sqrt(-1.0).is_nan());
        assert!(sqrt(f32::NAN).is_nan());
        // Subnormals.
        assert!((sqrt(1e-40) - libm::sqrtf(1e-40)).abs() < 1e-25);
    }

    #[test]
    fn exp_edges() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-100.0), 0.0);
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert!(exp(f32::NAN).is_nan());
        assert!(exp(1000.0).is_finite());
    }

    #[test]
    fn tanh_and_sigmoid_match_libm() {
        let mut x = -30.0f32;
        while x <= 30.0 {
            assert!((tanh(x) - libm::tanhf(x)).abs() < 1e-6, "tanh({x})");
            let s = 1.0 / (1.0 + libm::expf(-x));
            assert!((sigmoid(x) - s).abs() < 1e-6, "sigmoid({x})");
            x += 0.01;
        }
    }
}
