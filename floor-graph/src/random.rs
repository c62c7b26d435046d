//! Uniform draws from a [`RngCore`] stream, the one formula each seeded generator of the
//! workspace (synthetic floors, paths, tests, benches) turns random bits into numbers with.
//!
//! Seeded outputs and golden files depend on these exact formulas: changing one changes every
//! stream drawn through it.

use rand_core::RngCore;

/// `2^-53`, the spacing of [`unit_f64`]'s values.
const UNIT_53: f64 = 1.0 / (1u64 << 53) as f64;

/// A uniform draw from `[0, 1)` with 53 random bits: the top 53 bits of one
/// [`RngCore::next_u64`] times `2^-53`, so every value is a multiple of `2^-53`.
pub fn unit_f64<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * UNIT_53
}

/// A uniform draw from `(0, 1]` with 53 random bits: (the top 53 bits of one
/// [`RngCore::next_u64`] plus one) times `2^-53`, never zero (a logarithm's argument).
pub fn unit_f64_nonzero<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 1.0) * UNIT_53
}

/// A uniform draw from `[lo, hi)`: `lo + (hi - lo) * u` with `u` from [`unit_f64`] (one
/// [`RngCore::next_u64`]).
pub fn uniform_f64<R: RngCore + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * unit_f64(rng)
}

/// A uniform draw from `[0, 1]` with 32 random bits: one [`RngCore::next_u32`] divided by
/// `u32::MAX`, so both ends can come out.
pub fn unit_f64_closed_u32<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    f64::from(rng.next_u32()) / f64::from(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Returns the same word forever.
    struct Constant(u64);

    impl RngCore for Constant {
        fn next_u32(&mut self) -> u32 {
            self.0 as u32
        }
        fn next_u64(&mut self) -> u64 {
            self.0
        }
        fn fill_bytes(&mut self, dst: &mut [u8]) {
            dst.fill(0);
        }
    }

    #[test]
    fn ends_of_the_ranges() {
        assert_eq!(unit_f64(&mut Constant(0)), 0.0);
        assert_eq!(unit_f64(&mut Constant(u64::MAX)), 1.0 - UNIT_53);
        assert_eq!(uniform_f64(&mut Constant(0), -2.0, 3.0), -2.0);
        assert!(uniform_f64(&mut Constant(u64::MAX), -2.0, 3.0) < 3.0);
        assert_eq!(unit_f64_nonzero(&mut Constant(0)), UNIT_53);
        assert_eq!(unit_f64_nonzero(&mut Constant(u64::MAX)), 1.0);
        assert_eq!(unit_f64_closed_u32(&mut Constant(0)), 0.0);
        assert_eq!(unit_f64_closed_u32(&mut Constant(u64::from(u32::MAX))), 1.0);
    }

    #[test]
    fn same_as_dividing_by_two_to_the_53() {
        let mut word = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..1000 {
            word = word.wrapping_mul(6364136223846793005).wrapping_add(1);
            let (lo, hi) = (-0.7, 12.5);
            let divided = lo + (hi - lo) * (word >> 11) as f64 / (1u64 << 53) as f64;
            assert_eq!(
                uniform_f64(&mut Constant(word), lo, hi).to_bits(),
                divided.to_bits()
            );
        }
    }
}
