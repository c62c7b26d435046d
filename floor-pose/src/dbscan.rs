//! DBSCAN over planar points with a fixed capacity.

use crate::{Parameter, PoseError};

/// The clusters DBSCAN found: one label per input point.
#[derive(Clone, Debug, PartialEq)]
pub struct Clustering<const N: usize> {
    labels: [u32; N],
    len: usize,
    clusters: usize,
}

const NOISE: u32 = u32::MAX;
const UNSEEN: u32 = u32::MAX - 1;

impl<const N: usize> Clustering<N> {
    /// Number of points clustered.
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Whether no point was given.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of clusters.
    pub const fn cluster_count(&self) -> usize {
        self.clusters
    }

    /// The cluster of point `i` (clusters are numbered from 0 in order of their first
    /// point), or `None` for noise and for `i` out of range.
    pub fn label(&self, i: usize) -> Option<usize> {
        match self.labels.get(..self.len)?.get(i) {
            Some(&l) if l < UNSEEN => Some(l as usize),
            _ => None,
        }
    }

    /// Number of points in cluster `c`.
    pub fn cluster_size(&self, c: usize) -> usize {
        (0..self.len).filter(|&i| self.label(i) == Some(c)).count()
    }
}

fn close(a: [f64; 2], b: [f64; 2], eps2: f64) -> bool {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    dx * dx + dy * dy <= eps2
}

/// Density-based clustering (Ester et al. 1996) of `points`.
///
/// Two points are neighbours if their distance is at most `eps` (metres, or whatever unit
/// the points are in). A point with at least `min_points` neighbours, itself included, is a
/// core point; clusters are the connected components of core points, each with the non-core
/// points within `eps` of one of its core points (a border point reachable from two
/// clusters joins the one found first, in input order). Everything else is noise.
/// `O(n^2)` distance tests, no allocation.
///
/// # Errors
///
/// [`PoseError::BadParameter`] for a negative or non-finite `eps` or `min_points == 0`;
/// [`PoseError::CapacityExceeded`] for more than `N` points; [`PoseError::NonFinite`] for a
/// point with a NaN or infinite coordinate.
pub fn dbscan<const N: usize>(
    points: &[[f64; 2]],
    eps: f64,
    min_points: usize,
) -> Result<Clustering<N>, PoseError> {
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(PoseError::BadParameter(Parameter::Eps));
    }
    if min_points == 0 {
        return Err(PoseError::BadParameter(Parameter::MinPoints));
    }
    if points.len() > N || u32::try_from(N).is_err() {
        return Err(PoseError::CapacityExceeded {
            found: points.len(),
            capacity: N,
        });
    }
    if let Some(index) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(PoseError::NonFinite { index });
    }
    let eps2 = eps * eps;
    let n = points.len();
    let mut core = [false; N];
    for (&p, c) in points.iter().zip(core.iter_mut()) {
        *c = points.iter().filter(|&&q| close(p, q, eps2)).count() >= min_points;
    }
    let mut labels = [UNSEEN; N];
    let mut queue = [0u32; N];
    let mut clusters = 0u32;
    for i in 0..n {
        if labels[i] != UNSEEN {
            continue;
        }
        if !core[i] {
            labels[i] = NOISE;
            continue;
        }
        let c = clusters;
        clusters += 1;
        labels[i] = c;
        let (mut head, mut tail) = (0usize, 1usize);
        queue[0] = i as u32;
        while head < tail {
            let j = queue[head] as usize;
            head += 1;
            for k in 0..n {
                if (labels[k] == UNSEEN || labels[k] == NOISE) && close(points[j], points[k], eps2)
                {
                    let was_unseen = labels[k] == UNSEEN;
                    labels[k] = c;
                    // Each point is queued at most once: when it first joins a cluster.
                    if core[k] && was_unseen && tail < N {
                        queue[tail] = k as u32;
                        tail += 1;
                    }
                }
            }
        }
    }
    Ok(Clustering {
        labels,
        len: n,
        clusters: clusters as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    /// Brute-force reference: core points from neighbour counts, clusters as the connected
    /// components of the core graph by transitive closure (Warshall).
    fn reference(
        points: &[[f64; 2]],
        eps: f64,
        min_points: usize,
    ) -> (std::vec::Vec<bool>, std::vec::Vec<std::vec::Vec<bool>>) {
        let n = points.len();
        let near = |i: usize, j: usize| {
            let (dx, dy) = (points[i][0] - points[j][0], points[i][1] - points[j][1]);
            (dx * dx + dy * dy).sqrt() <= eps
        };
        let core: std::vec::Vec<bool> = (0..n)
            .map(|i| (0..n).filter(|&j| near(i, j)).count() >= min_points)
            .collect();
        let mut reach = vec![vec![false; n]; n];
        for i in 0..n {
            for j in 0..n {
                reach[i][j] = core[i] && core[j] && near(i, j);
            }
        }
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    if reach[i][k] && reach[k][j] {
                        reach[i][j] = true;
                    }
                }
            }
        }
        (core, reach)
    }

    #[test]
    fn agrees_with_the_brute_force_reference() {
        let config = Config {
            cases: 300,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]));
        let strategy = (
            prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..40),
            0.0f64..0.3,
            1usize..5,
        );
        runner
            .run(&strategy, |(pts, eps, min_points)| {
                let points: std::vec::Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x, y]).collect();
                let ours = dbscan::<40>(&points, eps, min_points).unwrap();
                let (core, reach) = reference(&points, eps, min_points);
                let n = points.len();
                let near = |i: usize, j: usize| {
                    let (dx, dy) = (points[i][0] - points[j][0], points[i][1] - points[j][1]);
                    (dx * dx + dy * dy).sqrt() <= eps
                };
                for i in 0..n {
                    if core[i] {
                        prop_assert!(ours.label(i).is_some());
                        for j in 0..n {
                            if core[j] {
                                prop_assert_eq!(
                                    ours.label(i) == ours.label(j),
                                    reach[i][j],
                                    "core {} {}",
                                    i,
                                    j
                                );
                            }
                        }
                    } else {
                        // Border: in the cluster of some core neighbour. Noise: no core neighbour.
                        match ours.label(i) {
                            Some(c) => prop_assert!(
                                (0..n).any(|j| core[j] && near(i, j) && ours.label(j) == Some(c))
                            ),
                            None => prop_assert!(!(0..n).any(|j| core[j] && near(i, j))),
                        }
                    }
                }
                let components = (0..n)
                    .filter(|&i| core[i] && (0..i).all(|j| !(core[j] && reach[i][j])))
                    .count();
                prop_assert_eq!(ours.cluster_count(), components);
                Ok(())
            })
            .unwrap();
    }

    #[test]
    fn edge_cases() {
        let empty = dbscan::<4>(&[], 1.0, 1).unwrap();
        assert!(empty.is_empty() && empty.cluster_count() == 0 && empty.label(0).is_none());
        let pts = [[0.0, 0.0], [0.5, 0.0], [5.0, 5.0]];
        let c = dbscan::<4>(&pts, 1.0, 2).unwrap();
        assert_eq!(
            (c.label(0), c.label(1), c.label(2)),
            (Some(0), Some(0), None)
        );
        assert_eq!(c.cluster_size(0), 2);
        let c = dbscan::<4>(&pts, 0.0, 1).unwrap();
        assert_eq!(c.cluster_count(), 3);
        assert!(dbscan::<2>(&pts, 1.0, 1).is_err());
        assert!(dbscan::<4>(&pts, -1.0, 1).is_err());
        assert!(dbscan::<4>(&pts, f64::NAN, 1).is_err());
        assert!(dbscan::<4>(&pts, 1.0, 0).is_err());
        assert_eq!(
            dbscan::<4>(&[[0.0, f64::INFINITY]], 1.0, 1),
            Err(PoseError::NonFinite { index: 0 })
        );
        // Huge but finite values: distances overflow to infinity, every point is alone.
        let huge = [[1e308, -1e308], [-1e308, 1e308]];
        assert_eq!(dbscan::<2>(&huge, 1.0, 1).unwrap().cluster_count(), 2);
    }
}
