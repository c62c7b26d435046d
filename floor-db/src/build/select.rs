//! Which keypoints of each image the builder stores and indexes: the strongest by response,
//! or the most repeatable (detected again by overlapping map images).

use alloc::vec;
use alloc::vec::Vec;

use super::MapBuilder;
use super::options::REPEAT_DISTANCE;
use crate::section::keypoints::DESC_LEN;

impl MapBuilder {
    /// The indices (into the added keypoints) of image `i`'s `count` strongest keypoints,
    /// strongest first, ties to the earlier keypoint.
    pub(super) fn strongest(&self, i: usize, count: usize) -> Vec<usize> {
        let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
        let mut order: Vec<usize> = (lo..hi).collect();
        order.sort_by(|&a, &b| {
            self.responses[b]
                .total_cmp(&self.responses[a])
                .then(a.cmp(&b))
        });
        order.truncate(count);
        order
    }

    /// Image `i`'s `count` most repeatable keypoints (scores `repeats`), ties by response,
    /// then to the earlier keypoint.
    pub(super) fn most_repeatable(&self, i: usize, count: usize, repeats: &[u32]) -> Vec<usize> {
        let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
        let mut order: Vec<usize> = (lo..hi).collect();
        order.sort_by(|&a, &b| {
            repeats[b]
                .cmp(&repeats[a])
                .then(self.responses[b].total_cmp(&self.responses[a]))
                .then(a.cmp(&b))
        });
        order.truncate(count);
        order
    }

    /// Per added keypoint, the number of other images that detect it again (see
    /// [`Selection::Repeatable`](crate::Selection::Repeatable)).
    pub(super) fn repeatability(&self, radius: f32) -> Vec<u32> {
        let images = self.poses.len();
        let mut repeats = vec![0u32; self.positions.len()];
        let s = self.camera.metres_per_pixel;
        let (w, h) = (
            f64::from(self.camera.width - 1),
            f64::from(self.camera.height - 1),
        );
        let (cu, cv) = (w / 2.0, h / 2.0);
        // Images whose centres are farther apart than the footprint's diagonal do not overlap.
        let reach = s * libm::sqrt(w * w + h * h);
        let mut by_x: Vec<usize> = (0..images).collect();
        by_x.sort_by(|&a, &b| self.poses[a][0].total_cmp(&self.poses[b][0]));
        let r2 = f64::from(radius) * f64::from(radius);
        let limit = REPEAT_DISTANCE * REPEAT_DISTANCE;
        let trig: Vec<(f64, f64)> = self
            .poses
            .iter()
            .map(|p| (libm::sin(p[2]), libm::cos(p[2])))
            .collect();
        for (at, &i) in by_x.iter().enumerate() {
            let pi = self.poses[i];
            let (si, ci) = trig[i];
            let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            // World positions of image i's keypoints.
            let world: Vec<[f64; 2]> = (lo..hi)
                .map(|k| {
                    let [u, v] = self.positions[k];
                    let (a, b) = (s * (f64::from(u) - cu), -s * (f64::from(v) - cv));
                    [pi[0] + ci * a - si * b, pi[1] + si * a + ci * b]
                })
                .collect();
            let neighbours = by_x[at + 1..]
                .iter()
                .take_while(|&&j| self.poses[j][0] - pi[0] <= reach)
                .chain(
                    by_x[..at]
                        .iter()
                        .rev()
                        .take_while(|&&j| pi[0] - self.poses[j][0] <= reach),
                );
            for &j in neighbours {
                let pj = self.poses[j];
                if (pj[1] - pi[1]).abs() > reach {
                    continue;
                }
                let (sj, cj) = trig[j];
                let (jlo, jhi) = (self.offsets[j] as usize, self.offsets[j + 1] as usize);
                for (k, p) in (lo..hi).zip(&world) {
                    let (dx, dy) = (p[0] - pj[0], p[1] - pj[1]);
                    let (a, b) = ((cj * dx + sj * dy) / s, (-sj * dx + cj * dy) / s);
                    let (u, v) = (a + cu, cv - b);
                    if !(0.0..=w).contains(&u) || !(0.0..=h).contains(&v) {
                        continue;
                    }
                    let found = (jlo..jhi).any(|m| {
                        let [x, y] = self.positions[m];
                        let (eu, ev) = (f64::from(x) - u, f64::from(y) - v);
                        eu * eu + ev * ev <= r2
                            && distance2(&self.descriptors[k].0, &self.descriptors[m].0) < limit
                    });
                    if found {
                        repeats[k] += 1;
                    }
                }
            }
        }
        repeats
    }
}

/// Squared Euclidean distance between two descriptors.
fn distance2(a: &[u8; DESC_LEN], b: &[u8; DESC_LEN]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = u32::from(x.abs_diff(y));
            d * d
        })
        .sum()
}
