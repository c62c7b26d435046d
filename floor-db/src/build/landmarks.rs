//! The landmark map (section `lmrk`): the keypoints that different map images see of
//! the same floor point merged into one landmark in floor coordinates.
//!
//! Each stored keypoint is placed on the floor through its image's pose. Two keypoints of
//! different images are the same feature when they lie within `radius_px` of each other on
//! the floor, their orientations (in the map frame) differ by at most `max_angle`, and their
//! descriptors are closer than [`REPEAT_DISTANCE`]; the features are the connected groups of
//! that relation (union-find over a floor grid of `radius_px` cells). A group seen by at
//! least `min_seen` images becomes a landmark: the mean position, the circular mean
//! orientation, the mean size and the mean descriptor (as a PCA code).

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::TAU;

use floor_graph::Descriptor;

use super::MapBuilder;
use super::options::{LandmarkOptions, REPEAT_DISTANCE};
use crate::section::keypoints::DESC_LEN;
use crate::section::landmarks::Landmark;

/// One stored keypoint on the floor.
#[derive(Clone, Copy, Debug)]
struct Observation {
    world: [f64; 2],
    /// Orientation in the map frame, radians in `[0, 2 pi)`.
    orientation: f64,
    image: u32,
}

/// A merged landmark and its mean descriptor.
pub(crate) struct Merged {
    pub(crate) landmark: Landmark,
    pub(crate) descriptor: [u8; DESC_LEN],
}

/// The orientation in the map frame of a keypoint at `angle` in an image at `yaw`: the image's
/// rows grow downwards, so a keypoint angle turns the other way from the map's yaw.
pub(crate) fn floor_orientation(yaw: f64, angle: f32) -> f64 {
    let o = yaw - f64::from(angle);
    o - TAU * libm::floor(o / TAU)
}

/// The shortest angle between two orientations, radians in `[0, pi]`.
fn angle_between(a: f64, b: f64) -> f64 {
    let d = libm::fmod(libm::fabs(a - b), TAU);
    if d > TAU / 2.0 { TAU - d } else { d }
}

/// Union-find with path halving and union by size.
struct Sets {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl Sets {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }
    fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let grand = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = grand;
            a = grand;
        }
        a
    }
    fn union(&mut self, a: u32, b: u32) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a as usize] < self.size[b as usize] {
            core::mem::swap(&mut a, &mut b);
        }
        self.parent[b as usize] = a;
        self.size[a as usize] += self.size[b as usize];
    }
}

impl MapBuilder {
    /// The landmarks of every stored keypoint, in the order of their first observation.
    pub(crate) fn merge_landmarks(&self, options: &LandmarkOptions) -> Vec<Merged> {
        let s = self.camera.metres_per_pixel;
        let (cu, cv) = (
            f64::from(self.camera.width - 1) / 2.0,
            f64::from(self.camera.height - 1) / 2.0,
        );
        let mut observations = Vec::with_capacity(self.positions.len());
        for (i, pose) in self.poses.iter().enumerate() {
            let (sin, cos) = (libm::sin(pose[2]), libm::cos(pose[2]));
            for k in self.offsets[i] as usize..self.offsets[i + 1] as usize {
                let [u, v] = self.positions[k];
                let (a, b) = (s * (f64::from(u) - cu), -s * (f64::from(v) - cv));
                observations.push(Observation {
                    world: [pose[0] + cos * a - sin * b, pose[1] + sin * a + cos * b],
                    orientation: floor_orientation(pose[2], self.angles[k]),
                    image: i as u32,
                });
            }
        }
        let n = observations.len();
        let radius = f64::from(options.radius_px) * s;
        let cell = |p: [f64; 2]| {
            (
                libm::floor(p[0] / radius) as i64,
                libm::floor(p[1] / radius) as i64,
            )
        };
        let mut by_cell: Vec<((i64, i64), u32)> = observations
            .iter()
            .enumerate()
            .map(|(k, o)| (cell(o.world), k as u32))
            .collect();
        by_cell.sort_unstable();
        let limit = REPEAT_DISTANCE * REPEAT_DISTANCE;
        let max_angle = f64::from(options.max_angle);
        let mut sets = Sets::new(n);
        for (k, o) in observations.iter().enumerate() {
            let (cx, cy) = cell(o.world);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let key = (cx + dx, cy + dy);
                    let start = by_cell.partition_point(|e| e.0 < key);
                    for &(_, j) in by_cell[start..].iter().take_while(|e| e.0 == key) {
                        let p = &observations[j as usize];
                        if j as usize <= k || p.image == o.image {
                            continue;
                        }
                        let (ex, ey) = (p.world[0] - o.world[0], p.world[1] - o.world[1]);
                        if ex * ex + ey * ey > radius * radius
                            || angle_between(p.orientation, o.orientation) > max_angle
                        {
                            continue;
                        }
                        let d =
                            distance_squared(&self.descriptors[k], &self.descriptors[j as usize]);
                        if d < limit {
                            sets.union(k as u32, j);
                        }
                    }
                }
            }
        }
        // Group the observations by set, in the order of each set's first observation.
        let mut roots: Vec<(u32, u32)> = (0..n as u32).map(|k| (sets.find(k), k)).collect();
        roots.sort_unstable();
        let mut groups: Vec<&[(u32, u32)]> = roots.chunk_by(|a, b| a.0 == b.0).collect();
        groups.sort_unstable_by_key(|g| g[0].1);
        let mut merged = Vec::new();
        let mut images: Vec<u32> = Vec::new();
        for group in groups {
            images.clear();
            images.extend(group.iter().map(|&(_, k)| observations[k as usize].image));
            images.sort_unstable();
            images.dedup();
            if images.len() < options.min_seen {
                continue;
            }
            merged.push(self.mean_of(
                group.iter().map(|&(_, k)| k as usize),
                &observations,
                images.len(),
            ));
        }
        merged
    }

    /// The landmark of the observations `members`, seen by `seen` images.
    fn mean_of(
        &self,
        members: impl Iterator<Item = usize> + Clone,
        observations: &[Observation],
        seen: usize,
    ) -> Merged {
        let count = members.clone().count().max(1) as f64;
        let (mut x, mut y, mut sin, mut cos, mut size) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut sum = [0u32; DESC_LEN];
        for k in members {
            let o = &observations[k];
            x += o.world[0];
            y += o.world[1];
            sin += libm::sin(o.orientation);
            cos += libm::cos(o.orientation);
            size += f64::from(self.sizes[k]);
            for (s, &v) in sum.iter_mut().zip(&self.descriptors[k].0) {
                *s += u32::from(v);
            }
        }
        let orientation = libm::atan2(sin, cos);
        let half = (count as u32) / 2;
        let mut descriptor = [0u8; DESC_LEN];
        for (d, s) in descriptor.iter_mut().zip(sum) {
            *d = ((s + half) / count as u32).min(255) as u8;
        }
        Merged {
            landmark: Landmark {
                position: [x / count, y / count],
                orientation: orientation - TAU * libm::floor(orientation / TAU),
                size: (size / count) as f32,
                seen: seen.min(255) as u8,
            },
            descriptor,
        }
    }
}

fn distance_squared(a: &Descriptor, b: &Descriptor) -> u32 {
    a.0.iter()
        .zip(&b.0)
        .map(|(&x, &y)| {
            let d = i32::from(x) - i32::from(y);
            (d * d) as u32
        })
        .sum()
}
