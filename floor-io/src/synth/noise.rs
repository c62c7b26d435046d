//! Deterministic hashing and gradient noise, functions of world position and a seed only, so
//! that any tile of a floor can be made in any order and the tiles join without seams.

use floor_graph::random::{uniform_f64, unit_f64};
use rand_core::RngCore;

/// SplitMix64 finaliser: a good 64-bit mix.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hash of a seed, a stream tag and a 2-D integer cell.
pub(crate) fn hash_cell(seed: u64, tag: u64, x: i64, y: i64) -> u64 {
    // Casting i64 to u64 keeps all bits; only mixing follows.
    let h = mix64(seed ^ mix64(tag));
    let h = mix64(h ^ (x as u64));
    mix64(h ^ (y as u64).rotate_left(32))
}

/// A small deterministic stream of numbers from one hash.
pub(crate) struct HashStream(u64);

impl HashStream {
    pub(crate) fn new(h: u64) -> Self {
        Self(h)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.0)
    }

    /// Uniform in `[0, 1)` ([`unit_f64`]: 53 bits of one `next_u64`).
    pub(crate) fn unit(&mut self) -> f64 {
        unit_f64(self)
    }

    /// Uniform in `[a, b)` ([`uniform_f64`]).
    pub(crate) fn range(&mut self, a: f64, b: f64) -> f64 {
        uniform_f64(self, a, b)
    }

    /// Poisson-distributed count with the given mean (inversion; means here are small).
    pub(crate) fn poisson(&mut self, mean: f64) -> u32 {
        let limit = (-mean).exp();
        let mut p = self.unit();
        let mut k = 0;
        while p > limit && k < 64 {
            p *= self.unit();
            k += 1;
        }
        k
    }
}

/// The stream as a `rand_core` generator, so floor-graph's draws apply to it; `next_u32` is
/// the low half of `next_u64`.
impl RngCore for HashStream {
    fn next_u32(&mut self) -> u32 {
        HashStream::next_u64(self) as u32
    }

    fn next_u64(&mut self) -> u64 {
        HashStream::next_u64(self)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand_core::impls::fill_bytes_via_next(self, dst);
    }
}

fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// 16 unit gradient directions, cos and sin of `k * 22.5` degrees.
const R2: f64 = core::f64::consts::FRAC_1_SQRT_2;
const GRADS: [(f64, f64); 16] = [
    (1.0, 0.0),
    (0.923_879_532_511_286_7, 0.382_683_432_365_089_8),
    (R2, R2),
    (0.382_683_432_365_089_8, 0.923_879_532_511_286_7),
    (0.0, 1.0),
    (-0.382_683_432_365_089_8, 0.923_879_532_511_286_7),
    (-R2, R2),
    (-0.923_879_532_511_286_7, 0.382_683_432_365_089_8),
    (-1.0, 0.0),
    (-0.923_879_532_511_286_7, -0.382_683_432_365_089_8),
    (-R2, -R2),
    (-0.382_683_432_365_089_8, -0.923_879_532_511_286_7),
    (0.0, -1.0),
    (0.382_683_432_365_089_8, -0.923_879_532_511_286_7),
    (R2, -R2),
    (0.923_879_532_511_286_7, -0.382_683_432_365_089_8),
];

fn grad(key: u64, ix: i64, iy: i64, dx: f64, dy: f64) -> f64 {
    let h = mix64(
        key ^ (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
    );
    let (c, s) = GRADS[(h >> 60) as usize];
    c * dx + s * dy
}

/// 2-D gradient noise at lattice coordinates `(x, y)`, roughly in `[-0.7, 0.7]`.
pub(crate) fn gradient_noise(seed: u64, tag: u64, x: f64, y: f64) -> f64 {
    let x0 = x.floor();
    let y0 = y.floor();
    let (fx, fy) = (x - x0, y - y0);
    let (ix, iy) = (x0 as i64, y0 as i64);
    let key = mix64(seed ^ mix64(tag));
    let n00 = grad(key, ix, iy, fx, fy);
    let n10 = grad(key, ix + 1, iy, fx - 1.0, fy);
    let n01 = grad(key, ix, iy + 1, fx, fy - 1.0);
    let n11 = grad(key, ix + 1, iy + 1, fx - 1.0, fy - 1.0);
    let (u, v) = (fade(fx), fade(fy));
    let a = n00 + u * (n10 - n00);
    let b = n01 + u * (n11 - n01);
    a + v * (b - a)
}

/// Fractal sum of gradient noise: `octaves` octaves from wavelength `lambda` (metres) down,
/// each half the wavelength and `gain` times the amplitude of the one before.
pub(crate) fn fbm(
    seed: u64,
    tag: u64,
    x: f64,
    y: f64,
    lambda: f64,
    octaves: u32,
    gain: f64,
) -> f64 {
    let mut sum = 0.0;
    let mut amp = 1.0;
    let mut norm = 0.0;
    let mut f = 1.0 / lambda;
    for o in 0..octaves {
        sum += amp * gradient_noise(seed, tag.wrapping_add(u64::from(o) * 7919), x * f, y * f);
        norm += amp;
        amp *= gain;
        f *= 2.0;
    }
    sum / norm
}
