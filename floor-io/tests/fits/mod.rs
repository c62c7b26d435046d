//! Correspondences of a known transform with outliers and noise, and the error of a fit: shared
//! by `tests/opencv.rs` and `examples/opencv_parity.rs`.

use floor_graph::random::unit_f64;
use floor_pose::Correspondence;

/// `n` pairs in an 800x600 image: a fraction `outliers` uniform, the rest `truth(p)` plus
/// Gaussian noise of 0.3 px per axis.
pub fn pairs(
    rng: &mut rand_pcg::Pcg64Mcg,
    truth: &dyn Fn([f64; 2]) -> [f64; 2],
    n: usize,
    outliers: f64,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut unit = || unit_f64(&mut *rng);
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let p = [unit() * 800.0, unit() * 600.0];
        let q = if unit() < outliers {
            [unit() * 800.0, unit() * 600.0]
        } else {
            let q = truth(p);
            let (a, b) = (unit() * std::f64::consts::TAU, unit().max(1e-12));
            let r = 0.3 * (-2.0 * b.ln()).sqrt();
            [q[0] + r * a.cos(), q[1] + r * a.sin()]
        };
        src.push(p);
        dst.push(q);
    }
    (src, dst)
}

/// Largest distance between two transforms over an 800x600 grid of 100 px, pixels.
pub fn grid_error(a: &dyn Fn([f64; 2]) -> [f64; 2], b: &dyn Fn([f64; 2]) -> [f64; 2]) -> f64 {
    let mut worst: f64 = 0.0;
    for y in (0..=600).step_by(100) {
        for x in (0..=800).step_by(100) {
            let p = [f64::from(x), f64::from(y)];
            let (u, v) = (a(p), b(p));
            worst = worst.max(((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2)).sqrt());
        }
    }
    worst
}

/// The pairs as floor-pose takes them.
pub fn correspondences(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Vec<Correspondence> {
    src.iter()
        .zip(dst)
        .map(|(&s, &d)| Correspondence::new(s, d))
        .collect()
}
