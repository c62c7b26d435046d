//! Homography by the normalised direct linear transform (Hartley), solved with nalgebra's LU.

use nalgebra::SMatrix;

use crate::estimator::Estimator;
use crate::transform::{Correspondence, Homography};

/// A minimal sample is refused if, for any three of its points, `|cross(b - a, c - a)|` is
/// below this fraction of `|b - a| * |c - a|` (the sine of the angle at `a`).
pub const MIN_SAMPLE_SINE: f64 = 1e-2;

/// Normalised DLT homography estimator (8 DoF).
///
/// The minimal sample is 4 pairs, solved as an 8x8 linear system (LU); samples with three
/// nearly collinear points, or whose orientation differs between the images (a mirror), are
/// refused. The least-squares refit on inliers solves the normalised DLT with `h22 = 1` by
/// its 8x8 normal equations (LU). Fits whose matrix has a non-positive determinant
/// (orientation-reversing) are refused too: a floor seen from above is never mirrored.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HomographyEstimator;

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    dx * dx + dy * dy
}

// No square roots in the per-sample code: libm's `sqrt` is an inline-assembly legacy-SSE
// `sqrtsd`, which in AVX code (an x86-64-v3 build then) costs a state transition each time; the
// 4-point fit ran at less than half speed because of it.

/// Sign of the triangle's orientation, or `None` if it is (nearly) degenerate.
fn orientation(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<bool> {
    let area = cross(a, b, c);
    // |area| > sine |ab| |ac|, squared.
    let limit2 = MIN_SAMPLE_SINE * MIN_SAMPLE_SINE * dist2(a, b) * dist2(a, c);
    (area * area > limit2 && area.is_finite()).then_some(area > 0.0)
}

const TRIPLES: [[usize; 3]; 4] = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];

/// Translation and scale that move the points' centroid to the origin and their
/// root-mean-square distance from it to sqrt(2) (Hartley's normalisation, in its RMS form).
fn normaliser<'a, I>(points: I, pick: fn(&Correspondence) -> [f64; 2]) -> Option<([f64; 2], f64)>
where
    I: Iterator<Item = &'a Correspondence> + Clone,
{
    let (mut n, mut m) = (0usize, [0.0f64; 2]);
    for p in points.clone() {
        let q = pick(p);
        n += 1;
        m[0] += q[0];
        m[1] += q[1];
    }
    if n == 0 {
        return None;
    }
    let m = [m[0] / n as f64, m[1] / n as f64];
    let mean_square = points.map(|p| dist2(pick(p), m)).sum::<f64>() / n as f64;
    let scale = libm::sqrt(2.0 / mean_square);
    (mean_square > 1e-18 && scale.is_finite() && m[0].is_finite() && m[1].is_finite())
        .then_some((m, scale))
}

/// Undoes the normalisations: `H = Td^-1 Hn Ts`, scaled to `h22 = 1`, refused if not finite
/// or orientation-reversing.
fn denormalise(
    hn: &[[f64; 3]; 3],
    (ms, ks): ([f64; 2], f64),
    (md, kd): ([f64; 2], f64),
) -> Option<Homography> {
    // Ts = [[ks, 0, -ks ms], [0, ks, -ks ms], [0, 0, 1]].
    let ts = [
        [ks, 0.0, -ks * ms[0]],
        [0.0, ks, -ks * ms[1]],
        [0.0, 0.0, 1.0],
    ];
    let td_inv = [
        [1.0 / kd, 0.0, md[0]],
        [0.0, 1.0 / kd, md[1]],
        [0.0, 0.0, 1.0],
    ];
    let h = mul(&td_inv, &mul(hn, &ts));
    let w = h[2][2];
    let largest = h.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
    let affine_part_ok = w.abs() > 1e-12 * largest;
    if !affine_part_ok {
        return None;
    }
    let mut h = h;
    for x in h.iter_mut().flatten() {
        *x /= w;
    }
    (h.iter().flatten().all(|x| x.is_finite()) && det(&h) > 0.0).then_some(Homography { h })
}

/// The homography through exactly four pairs: with `h22 = 1` the normalised DLT is an 8x8
/// linear system, solved by LU, cheaper than the 9x9 SVD of the general fit.
fn four_point(sample: &[Correspondence]) -> Option<Homography> {
    let (ms, ks) = normaliser(sample.iter(), |p| p.src)?;
    let (md, kd) = normaliser(sample.iter(), |p| p.dst)?;
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SMatrix::<f64, 8, 1>::zeros();
    for (k, p) in sample.iter().enumerate().take(4) {
        let (x, y) = ((p.src[0] - ms[0]) * ks, (p.src[1] - ms[1]) * ks);
        let (u, v) = ((p.dst[0] - md[0]) * kd, (p.dst[1] - md[1]) * kd);
        let r = 2 * k;
        for (j, val) in [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]
            .into_iter()
            .enumerate()
        {
            a[(r, j)] = val;
        }
        for (j, val) in [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]
            .into_iter()
            .enumerate()
        {
            a[(r + 1, j)] = val;
        }
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    if !h.iter().all(|x| x.is_finite()) {
        return None;
    }
    let hn = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]];
    denormalise(&hn, (ms, ks), (md, kd))
}

/// The refit is refused if a pivot of its normal equations is below this fraction of the
/// largest: the points leave a family of homographies open (collinear points, fewer than four
/// distinct points).
pub const MIN_PIVOT_RATIO: f64 = 1e-12;

/// The least-squares homography through `pairs`: the normalised DLT with `h22 = 1`, solved by
/// its 8 x 8 normal equations (LU).
///
/// Fixing `h22` (instead of the unit norm of the SVD solution) loses only homographies that
/// carry the query's centroid to infinity, which a floor seen from above never needs; the
/// normal equations are well conditioned after Hartley's normalisation, and the solve is
/// cheaper than a 9 x 9 SVD and much smaller in code, which matters on a microcontroller.
/// `None` for fewer than four pairs, points that leave the fit open, or a mirrored or
/// non-finite result.
fn least_squares<'a, I>(pairs: I) -> Option<Homography>
where
    I: Iterator<Item = &'a Correspondence> + Clone,
{
    {
        let (ms, ks) = normaliser(pairs.clone(), |p| p.src)?;
        let (md, kd) = normaliser(pairs.clone(), |p| p.dst)?;
        let mut ata = SMatrix::<f64, 8, 8>::zeros();
        let mut atb = SMatrix::<f64, 8, 1>::zeros();
        let mut n = 0usize;
        for p in pairs {
            n += 1;
            let (x, y) = ((p.src[0] - ms[0]) * ks, (p.src[1] - ms[1]) * ks);
            let (u, v) = ((p.dst[0] - md[0]) * kd, (p.dst[1] - md[1]) * kd);
            let rows = [
                ([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y], u),
                ([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y], v),
            ];
            for (r, rhs) in rows {
                for i in 0..8 {
                    atb[i] += r[i] * rhs;
                    for j in 0..8 {
                        ata[(i, j)] += r[i] * r[j];
                    }
                }
            }
        }
        if n < 4 || !ata.iter().all(|x| x.is_finite()) {
            return None;
        }
        let lu = ata.lu();
        let u = lu.u();
        let (lo, hi) = (0..8).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
            let d = libm::fabs(u[(i, i)]);
            (lo.min(d), hi.max(d))
        });
        let determined = lo > MIN_PIVOT_RATIO * hi;
        if !determined {
            return None;
        }
        let h = lu.solve(&atb)?;
        if !h.iter().all(|x| x.is_finite()) {
            return None;
        }
        let hn = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]];
        denormalise(&hn, (ms, ks), (md, kd))
    }
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn det(h: &[[f64; 3]; 3]) -> f64 {
    h[0][0] * (h[1][1] * h[2][2] - h[1][2] * h[2][1])
        - h[0][1] * (h[1][0] * h[2][2] - h[1][2] * h[2][0])
        + h[0][2] * (h[1][0] * h[2][1] - h[1][1] * h[2][0])
}

impl Estimator for HomographyEstimator {
    type Model = Homography;
    const SAMPLE_SIZE: usize = 4;

    fn fit_sample(&self, sample: &[Correspondence]) -> Option<Homography> {
        if sample.len() != 4 {
            return self.fit(sample.iter());
        }
        for [i, j, k] in TRIPLES {
            let s = orientation(sample[i].src, sample[j].src, sample[k].src)?;
            let d = orientation(sample[i].dst, sample[j].dst, sample[k].dst)?;
            if s != d {
                return None;
            }
        }
        four_point(sample)
    }

    fn fit<'a, I>(&self, pairs: I) -> Option<Homography>
    where
        I: Iterator<Item = &'a Correspondence> + Clone,
    {
        least_squares(pairs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transform::Transform2;

    #[test]
    fn least_squares_recovers_exact_data_and_averages_noise() {
        let pairs = grid(8);
        let h = HomographyEstimator.fit(pairs.iter()).unwrap();
        for p in &pairs {
            assert!(h.residual_squared(p) < 1e-14);
        }
        let noisy: std::vec::Vec<_> = pairs
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let e = ((i * 37 % 11) as f64 - 5.0) * 0.05;
                Correspondence::new(p.src, [p.dst[0] + e, p.dst[1] - 0.7 * e])
            })
            .collect();
        let a = HomographyEstimator.fit(noisy.iter()).unwrap();
        for s in [[0.0, 0.0], [400.0, 300.0], [800.0, 600.0]] {
            let (pa, pb) = (a.apply(s).unwrap(), TRUTH.apply(s).unwrap());
            assert!((pa[0] - pb[0]).hypot(pa[1] - pb[1]) < 0.1, "{pa:?} {pb:?}");
        }
        // Collinear points leave it open; three points are too few.
        let line: std::vec::Vec<_> = (0..10)
            .map(|i| Correspondence::new([i as f64, 2.0 * i as f64], [i as f64, i as f64]))
            .collect();
        assert!(HomographyEstimator.fit(line.iter()).is_none());
        assert!(HomographyEstimator.fit(pairs[..3].iter()).is_none());
    }

    const TRUTH: Homography = Homography {
        h: [[0.9, -0.3, 40.0], [0.35, 1.05, -20.0], [1e-4, -5e-5, 1.0]],
    };

    fn grid(n: usize) -> std::vec::Vec<Correspondence> {
        let mut out = std::vec::Vec::new();
        for i in 0..n {
            for j in 0..n {
                let s = [
                    i as f64 * 800.0 / n as f64,
                    j as f64 * 600.0 / n as f64 + (i % 3) as f64,
                ];
                out.push(Correspondence::new(s, TRUTH.apply(s).unwrap()));
            }
        }
        out
    }

    #[test]
    fn recovers_exact_homography() {
        // Tolerance on matrix entries for noise-free data, relative to entry scale.
        const ENTRY_TOL: f64 = 1e-9;
        let pairs = grid(6);
        let h = HomographyEstimator.fit(pairs.iter()).unwrap();
        for (a, b) in h.h.iter().flatten().zip(TRUTH.h.iter().flatten()) {
            assert!((a - b).abs() <= ENTRY_TOL * b.abs().max(1.0), "{h:?}");
        }
        let corners = [grid(6)[0], grid(6)[5], grid(6)[30], grid(6)[35]];
        let m = HomographyEstimator.fit_sample(&corners).unwrap();
        for p in &pairs {
            assert!(m.residual_squared(p) < 1e-12);
        }
    }

    /// Independent reference: with h22 = 1, four exact pairs give an 8x8 linear system,
    /// solved here by Gaussian elimination with partial pivoting.
    fn solve_four(pairs: &[Correspondence]) -> [[f64; 3]; 3] {
        let mut a = [[0.0f64; 9]; 8];
        for (k, p) in pairs.iter().enumerate() {
            let ([x, y], [u, v]) = (p.src, p.dst);
            a[2 * k] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u];
            a[2 * k + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, v];
        }
        for c in 0..8 {
            let piv = (c..8)
                .max_by(|&i, &j| a[i][c].abs().partial_cmp(&a[j][c].abs()).unwrap())
                .unwrap();
            a.swap(c, piv);
            for r in 0..8 {
                if r != c {
                    let f = a[r][c] / a[c][c];
                    for k in c..9 {
                        a[r][k] -= f * a[c][k];
                    }
                }
            }
        }
        let h: std::vec::Vec<f64> = (0..8).map(|i| a[i][8] / a[i][i]).collect();
        [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]]
    }

    #[test]
    fn minimal_fit_matches_linear_solve() {
        let sample = [
            Correspondence::new([10.0, 20.0], [15.0, 18.0]),
            Correspondence::new([700.0, 40.0], [690.0, 70.0]),
            Correspondence::new([650.0, 580.0], [600.0, 560.0]),
            Correspondence::new([30.0, 500.0], [60.0, 530.0]),
        ];
        let ours = HomographyEstimator.fit_sample(&sample).unwrap();
        let reference = solve_four(&sample);
        for (a, b) in ours.h.iter().flatten().zip(reference.iter().flatten()) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{ours:?} vs {reference:?}"
            );
        }
    }

    #[test]
    fn four_point_solve_matches_the_svd() {
        let pairs = grid(6);
        let sample = [pairs[1], pairs[10], pairs[33], pairs[26]];
        let lu = HomographyEstimator.fit_sample(&sample).unwrap();
        let svd = HomographyEstimator.fit(sample.iter()).unwrap();
        for (a, b) in lu.h.iter().flatten().zip(svd.h.iter().flatten()) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{lu:?} vs {svd:?}"
            );
        }
    }

    #[test]
    fn degenerate_samples_are_refused() {
        let line: std::vec::Vec<Correspondence> = (0..4)
            .map(|i| {
                let s = [i as f64 * 100.0, i as f64 * 50.0];
                Correspondence::new(s, TRUTH.apply(s).unwrap())
            })
            .collect();
        assert!(HomographyEstimator.fit_sample(&line).is_none());
        // The least-squares fit refuses collinear point sets too, however many.
        let many: std::vec::Vec<Correspondence> = (0..20)
            .map(|i| {
                let s = [i as f64 * 30.0, 7.0 + i as f64 * 15.0];
                Correspondence::new(s, TRUTH.apply(s).unwrap())
            })
            .collect();
        assert!(HomographyEstimator.fit(many.iter()).is_none());
        // Duplicates.
        let p = grid(2);
        assert!(
            HomographyEstimator
                .fit_sample(&[p[0], p[0], p[1], p[2]])
                .is_none()
        );
        assert!(
            HomographyEstimator
                .fit([p[0], p[0], p[0], p[0], p[1]].iter())
                .is_none()
        );
        // A mirror image: orientation flips.
        let mirror: std::vec::Vec<Correspondence> = grid(2)
            .iter()
            .map(|c| Correspondence::new(c.src, [-c.src[0], c.src[1]]))
            .collect();
        assert!(HomographyEstimator.fit_sample(&mirror).is_none());
        assert!(HomographyEstimator.fit(mirror.iter()).is_none());
        // Non-finite and huge.
        let mut bad = grid(2);
        bad[1].src[0] = f64::NAN;
        assert!(HomographyEstimator.fit(bad.iter()).is_none());
        bad[1].src[0] = 1e300;
        assert!(HomographyEstimator.fit(bad.iter()).is_none());
        assert!(HomographyEstimator.fit_sample(&bad).is_none());
        assert!(HomographyEstimator.fit([].iter()).is_none());
    }
}
