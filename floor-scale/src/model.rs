//! The distributions the statistics are stored as and drawn from: empirical quantiles of a
//! scalar, a Gaussian mixture over the PCA codes, and a residual model (a fitted shape and
//! the measured distribution of its Mahalanobis radius, which keeps the heavy tail).

use rand_core::RngCore;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// A uniform draw from `[0, 1)` with 53 random bits.
pub fn unit(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A standard normal draw (Box-Muller, one value of the pair).
pub fn normal(rng: &mut Pcg64) -> f64 {
    let u = 1.0 - unit(rng);
    let v = unit(rng);
    (-2.0 * u.ln()).sqrt() * (core::f64::consts::TAU * v).cos()
}

/// A scalar distribution as its quantiles at `0, 1/(n-1), ..., 1`, drawn by inverse transform
/// with linear interpolation between them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quantiles(pub Vec<f64>);

/// Quantiles stored per scalar distribution.
const QUANTILES: usize = 101;

impl Quantiles {
    /// The quantiles of `values` (not finite ones dropped); empty for no values.
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Self(Vec::new());
        }
        v.sort_by(f64::total_cmp);
        let last = (v.len() - 1) as f64;
        Self(
            (0..QUANTILES)
                .map(|i| {
                    let at = last * i as f64 / (QUANTILES - 1) as f64;
                    let (lo, t) = (at.floor() as usize, at - at.floor());
                    let hi = (lo + 1).min(v.len() - 1);
                    v[lo] + t * (v[hi] - v[lo])
                })
                .collect(),
        )
    }

    /// Whether there is a distribution to draw from.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value at probability `p` in `[0, 1]`; 0 for an empty distribution.
    pub fn at(&self, p: f64) -> f64 {
        match self.0.len() {
            0 => 0.0,
            1 => self.0[0],
            n => {
                let at = p.clamp(0.0, 1.0) * (n - 1) as f64;
                let lo = (at.floor() as usize).min(n - 2);
                let t = at - lo as f64;
                self.0[lo] + t * (self.0[lo + 1] - self.0[lo])
            }
        }
    }

    /// One draw.
    pub fn draw(&self, rng: &mut Pcg64) -> f64 {
        self.at(unit(rng))
    }

    /// The median.
    pub fn median(&self) -> f64 {
        self.at(0.5)
    }
}

/// The lower-triangular Cholesky factor of the symmetric `n x n` matrix `a` (row-major),
/// with `ridge` added to the diagonal; `None` if it is not positive definite.
pub fn cholesky(a: &[f64], n: usize, ridge: f64) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j] + if i == j { ridge } else { 0.0 };
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solves `l y = b` for lower-triangular `l`: the whitened `b`.
fn forward(l: &[f64], n: usize, b: &[f64], y: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * y[k];
        }
        y[i] = s / l[i * n + i];
    }
}

/// `out = l z` for lower-triangular `l`.
fn multiply(l: &[f64], n: usize, z: &[f64], out: &mut [f64]) {
    for i in 0..n {
        out[i] = (0..=i).map(|k| l[i * n + k] * z[k]).sum();
    }
}

/// One Gaussian of a mixture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// Mixture weight.
    pub weight: f64,
    /// Mean, one value per dimension.
    pub mean: Vec<f64>,
    /// Lower-triangular Cholesky factor of the covariance, row-major.
    pub chol: Vec<f64>,
}

/// A Gaussian mixture with full covariances, fitted by EM.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gmm {
    /// Dimensions.
    pub dims: usize,
    /// Components, weights summing to 1.
    pub components: Vec<Component>,
}

/// Variance added to every covariance's diagonal (codes are integers: a quarter step).
const RIDGE: f64 = 0.25;

impl Gmm {
    /// Fits `k` components to `points` (`dims` values each) by `iterations` rounds of EM from
    /// `k` points drawn with `rng` (k-means++ seeding); `None` for fewer points than `2 k`.
    pub fn fit(
        points: &[f64],
        dims: usize,
        k: usize,
        iterations: usize,
        rng: &mut Pcg64,
    ) -> Option<Self> {
        let n = points.len() / dims.max(1);
        if dims == 0 || k == 0 || n < 2 * k {
            return None;
        }
        let point = |i: usize| &points[i * dims..(i + 1) * dims];
        let dist2 = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
        // k-means++ seeds.
        let mut means: Vec<Vec<f64>> = vec![point((unit(rng) * n as f64) as usize % n).to_vec()];
        let mut near: Vec<f64> = (0..n).map(|i| dist2(point(i), &means[0])).collect();
        while means.len() < k {
            let total: f64 = near.iter().sum();
            let mut r = unit(rng) * total;
            let mut pick = n - 1;
            for (i, &d) in near.iter().enumerate() {
                if r < d {
                    pick = i;
                    break;
                }
                r -= d;
            }
            means.push(point(pick).to_vec());
            for (i, d) in near.iter_mut().enumerate() {
                *d = d.min(dist2(point(i), &means[means.len() - 1]));
            }
        }
        let mut total_var = vec![0.0; dims * dims];
        let mut global = vec![0.0; dims];
        for i in 0..n {
            for (g, v) in global.iter_mut().zip(point(i)) {
                *g += v / n as f64;
            }
        }
        for i in 0..n {
            let p = point(i);
            for a in 0..dims {
                for b in 0..dims {
                    total_var[a * dims + b] += (p[a] - global[a]) * (p[b] - global[b]) / n as f64;
                }
            }
        }
        let start = cholesky(&total_var, dims, RIDGE)?;
        let mut gmm = Self {
            dims,
            components: means
                .into_iter()
                .map(|mean| Component {
                    weight: 1.0 / k as f64,
                    mean,
                    chol: start.clone(),
                })
                .collect(),
        };
        let mut resp = vec![0.0; n * k];
        let mut y = vec![0.0; dims];
        let mut diff = vec![0.0; dims];
        for _ in 0..iterations {
            // E step: log densities, normalised per point.
            let norms: Vec<f64> = gmm
                .components
                .iter()
                .map(|c| {
                    c.weight.max(1e-300).ln()
                        - (0..dims).map(|d| c.chol[d * dims + d].ln()).sum::<f64>()
                })
                .collect();
            for i in 0..n {
                let p = point(i);
                let r = &mut resp[i * k..(i + 1) * k];
                for (j, c) in gmm.components.iter().enumerate() {
                    for d in 0..dims {
                        diff[d] = p[d] - c.mean[d];
                    }
                    forward(&c.chol, dims, &diff, &mut y);
                    r[j] = norms[j] - 0.5 * y.iter().map(|v| v * v).sum::<f64>();
                }
                let max = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let mut sum = 0.0;
                for v in r.iter_mut() {
                    *v = (*v - max).exp();
                    sum += *v;
                }
                for v in r.iter_mut() {
                    *v /= sum;
                }
            }
            // M step.
            for (j, c) in gmm.components.iter_mut().enumerate() {
                let w: f64 = (0..n).map(|i| resp[i * k + j]).sum();
                if w < 1e-9 {
                    continue;
                }
                let mut mean = vec![0.0; dims];
                for i in 0..n {
                    let r = resp[i * k + j];
                    for (m, v) in mean.iter_mut().zip(point(i)) {
                        *m += r * v;
                    }
                }
                for m in &mut mean {
                    *m /= w;
                }
                let mut cov = vec![0.0; dims * dims];
                for i in 0..n {
                    let r = resp[i * k + j];
                    let p = point(i);
                    for a in 0..dims {
                        let da = p[a] - mean[a];
                        for b in 0..=a {
                            cov[a * dims + b] += r * da * (p[b] - mean[b]);
                        }
                    }
                }
                for a in 0..dims {
                    for b in 0..=a {
                        cov[a * dims + b] /= w;
                        cov[b * dims + a] = cov[a * dims + b];
                    }
                }
                if let Some(chol) = cholesky(&cov, dims, RIDGE) {
                    c.chol = chol;
                }
                c.mean = mean;
                c.weight = w / n as f64;
            }
        }
        Some(gmm)
    }

    /// Whether every component is well formed for `dims` (a file's model is checked before
    /// use).
    pub fn is_valid(&self) -> bool {
        let d = self.dims;
        d > 0
            && !self.components.is_empty()
            && self.components.iter().all(|c| {
                c.mean.len() == d
                    && c.chol.len() == d * d
                    && c.weight.is_finite()
                    && c.weight >= 0.0
                    && c.mean.iter().chain(&c.chol).all(|v| v.is_finite())
            })
            && self.components.iter().map(|c| c.weight).sum::<f64>() > 0.0
    }

    /// One draw into `out` (`dims` values; zeros from a mixture that is not
    /// [valid](Self::is_valid)).
    pub fn draw(&self, rng: &mut Pcg64, out: &mut [f64]) {
        let d = self.dims;
        let Some(mut pick) = self.components.last() else {
            out.fill(0.0);
            return;
        };
        if out.len() < d
            || self
                .components
                .iter()
                .any(|c| c.mean.len() != d || c.chol.len() != d * d)
        {
            out.fill(0.0);
            return;
        }
        let total: f64 = self.components.iter().map(|c| c.weight).sum();
        let mut r = unit(rng) * total;
        for c in &self.components {
            if r < c.weight {
                pick = c;
                break;
            }
            r -= c.weight;
        }
        let z: Vec<f64> = (0..self.dims).map(|_| normal(rng)).collect();
        multiply(&pick.chol, self.dims, &z, out);
        for (o, m) in out.iter_mut().zip(&pick.mean) {
            *o += m;
        }
    }
}

/// A residual vector model: a fitted covariance for its shape, and the measured quantiles of
/// its Mahalanobis radius under that covariance (a heavy tail survives, unlike in a single
/// Gaussian).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    /// Dimensions.
    pub dims: usize,
    /// Lower-triangular Cholesky factor of the covariance, row-major.
    pub chol: Vec<f64>,
    /// Quantiles of the Mahalanobis radius.
    pub radius: Quantiles,
}

impl Residual {
    /// Fits the model to `residuals` (`dims` values each); `None` for fewer than `2 dims`.
    pub fn fit(residuals: &[f64], dims: usize) -> Option<Self> {
        let n = residuals.len() / dims.max(1);
        if dims == 0 || n < 2 * dims {
            return None;
        }
        let mut cov = vec![0.0; dims * dims];
        for r in residuals.chunks_exact(dims) {
            for a in 0..dims {
                for b in 0..dims {
                    cov[a * dims + b] += r[a] * r[b] / n as f64;
                }
            }
        }
        let chol = cholesky(&cov, dims, 1e-6)?;
        let mut y = vec![0.0; dims];
        let radii: Vec<f64> = residuals
            .chunks_exact(dims)
            .map(|r| {
                forward(&chol, dims, r, &mut y);
                y.iter().map(|v| v * v).sum::<f64>().sqrt()
            })
            .collect();
        Some(Self {
            dims,
            chol,
            radius: Quantiles::of(&radii),
        })
    }

    /// Whether the model is well formed.
    pub fn is_valid(&self) -> bool {
        self.dims > 0
            && self.chol.len() == self.dims * self.dims
            && self.chol.iter().all(|v| v.is_finite())
            && !self.radius.is_empty()
    }

    /// One draw into `out` (`dims` values; zeros from a model that is not well formed): a
    /// uniform direction in the whitened space at a
    /// radius drawn from the measured ones, coloured by the covariance.
    pub fn draw(&self, rng: &mut Pcg64, out: &mut [f64]) {
        if out.len() < self.dims || self.chol.len() != self.dims * self.dims {
            out.fill(0.0);
            return;
        }
        let mut z: Vec<f64> = (0..self.dims).map(|_| normal(rng)).collect();
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
        let r = self.radius.draw(rng);
        for v in &mut z {
            *v *= r / norm;
        }
        multiply(&self.chol, self.dims, &z, out);
    }
}

#[cfg(test)]
mod tests {
    use rand_core::SeedableRng;

    use super::*;

    #[test]
    fn quantiles_draw_the_measured_distribution() {
        let values: Vec<f64> = (0..1000).map(f64::from).collect();
        let q = Quantiles::of(&values);
        assert_eq!(q.at(0.0), 0.0);
        assert_eq!(q.at(1.0), 999.0);
        assert!((q.median() - 499.5).abs() < 1e-9);
        assert_eq!(Quantiles::of(&[]).at(0.3), 0.0);
    }

    #[test]
    fn a_gmm_recovers_two_separated_clusters() {
        let mut rng = Pcg64::seed_from_u64(3);
        let mut points = Vec::new();
        for i in 0..2000 {
            let centre = if i % 4 == 0 { 100.0 } else { 0.0 };
            points.push(centre + 2.0 * normal(&mut rng));
            points.push(-centre + 1.0 * normal(&mut rng));
        }
        let gmm = Gmm::fit(&points, 2, 2, 30, &mut rng).unwrap();
        assert!(gmm.is_valid());
        let mut weights: Vec<f64> = gmm.components.iter().map(|c| c.weight).collect();
        weights.sort_by(f64::total_cmp);
        assert!((weights[0] - 0.25).abs() < 0.02, "{weights:?}");
        let mut out = [0.0; 2];
        let far = (0..4000)
            .filter(|_| {
                gmm.draw(&mut rng, &mut out);
                out[0] > 50.0
            })
            .count();
        assert!((far as f64 / 4000.0 - 0.25).abs() < 0.03, "{far}");
    }

    #[test]
    fn a_residual_keeps_its_covariance_and_radius() {
        let mut rng = Pcg64::seed_from_u64(4);
        let mut r = Vec::new();
        for _ in 0..5000 {
            r.push(3.0 * normal(&mut rng));
            r.push(0.5 * normal(&mut rng));
        }
        let model = Residual::fit(&r, 2).unwrap();
        let mut out = [0.0; 2];
        let (mut s0, mut s1) = (0.0, 0.0);
        for _ in 0..5000 {
            model.draw(&mut rng, &mut out);
            s0 += out[0] * out[0];
            s1 += out[1] * out[1];
        }
        assert!(((s0 / 5000.0).sqrt() - 3.0).abs() < 0.15);
        assert!(((s1 / 5000.0).sqrt() - 0.5).abs() < 0.03);
        assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2, 0.0).is_none());
    }
}
