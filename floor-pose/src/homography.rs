//! Homography by the normalised direct linear transform (Hartley), solved with nalgebra's SVD.

use nalgebra::SMatrix;

use crate::estimator::Estimator;
use crate::transform::{Correspondence, Homography};

/// A minimal sample is refused if, for any three of its points, `|cross(b - a, c - a)|` is
/// below this fraction of `|b - a| * |c - a|` (the sine of the angle at `a`).
pub const MIN_SAMPLE_SINE: f64 = 1e-2;

/// The refit is refused if the second-smallest singular value of the normalised `A^T A` is
/// below this fraction of the largest: the points leave a family of homographies open
/// (collinear points, fewer than four distinct points).
pub const MIN_SINGULAR_RATIO: f64 = 1e-12;

/// Normalised DLT homography estimator (8 DoF).
///
/// The minimal sample is 4 pairs, solved as an 8x8 linear system (LU); samples with three
/// nearly collinear points, or whose orientation differs between the images (a mirror), are
/// refused. The least-squares refit on inliers takes the right singular vector of the
/// smallest singular value of the normalised `A^T A` (nalgebra's SVD, iteration-capped). Fits whose matrix has a
/// non-positive determinant (orientation-reversing) are refused too: a floor seen from above
/// is never mirrored.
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
// `sqrtsd`, which in an AVX build (x86-64-v3) costs a state transition each time; the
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

/// The normalised DLT through `pairs`.
fn dlt<'a, I>(pairs: I) -> Option<Homography>
where
    I: Iterator<Item = &'a Correspondence> + Clone,
{
    let (ms, ks) = normaliser(pairs.clone(), |p| p.src)?;
    let (md, kd) = normaliser(pairs.clone(), |p| p.dst)?;
    let mut ata = [[0.0f64; 9]; 9];
    let mut n = 0usize;
    for p in pairs {
        n += 1;
        let (x, y) = ((p.src[0] - ms[0]) * ks, (p.src[1] - ms[1]) * ks);
        let (u, v) = ((p.dst[0] - md[0]) * kd, (p.dst[1] - md[1]) * kd);
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        let r2 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        for i in 0..9 {
            for j in i..9 {
                ata[i][j] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    if n < 4 {
        return None;
    }
    let m = SMatrix::<f64, 9, 9>::from_fn(|i, j| if i <= j { ata[i][j] } else { ata[j][i] });
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let svd = m.try_svd_unordered(false, true, f64::EPSILON, 10_000)?;
    let v_t = svd.v_t?;
    let sv = svd.singular_values;
    let (mut lo, mut hi) = (0usize, 0.0f64);
    for (i, &s) in sv.iter().enumerate() {
        if s < sv[lo] {
            lo = i;
        }
        hi = hi.max(s);
    }
    let second = sv
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != lo)
        .map(|(_, &s)| s)
        .fold(f64::INFINITY, f64::min);
    let unique = second > MIN_SINGULAR_RATIO * hi;
    if !unique {
        return None;
    }
    let hn = [
        [v_t[(lo, 0)], v_t[(lo, 1)], v_t[(lo, 2)]],
        [v_t[(lo, 3)], v_t[(lo, 4)], v_t[(lo, 5)]],
        [v_t[(lo, 6)], v_t[(lo, 7)], v_t[(lo, 8)]],
    ];
    denormalise(&hn, (ms, ks), (md, kd))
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
        dlt(pairs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transform::Transform2;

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
