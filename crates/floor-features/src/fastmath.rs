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
}
