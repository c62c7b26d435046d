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
    let t = xc * LOG2_E;
    let n = (t + ROUND_MAGIC) - ROUND_MAGIC;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    // Taylor polynomial of e^r on |r| <= ln2 / 2, degree 7, Horner form.
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // n is in [-126, 127], so the biased exponent is in [1, 254].
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    let y = p * scale;
    if x < -87.3 {
        0.0
    } else if x.is_nan() {
        x
    } else {
        y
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
