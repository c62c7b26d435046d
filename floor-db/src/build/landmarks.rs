//! The landmark map (section `lmrk`): the keypoints that different map images see of
//! the same floor point merged into one landmark in floor coordinates.
//!
//! Each keypoint added (the images' and the views' of [`MapBuilder::observe`]) is placed on
//! the floor through its image's pose. Two keypoints of different images are the same feature when they lie within `radius_px` of each other on
//! the floor, their orientations (in the map frame) differ by at most `max_angle`, and their
//! descriptors are closer than [`REPEAT_DISTANCE`]; the features are the connected groups of
//! that relation (union-find over a floor grid of `radius_px` cells). A group seen by at
//! least `min_seen` images and views becomes a landmark: the mean position, the circular mean
//! orientation, the mean size and the mean descriptor (as a PCA code).

use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::TAU;

use floor_graph::{Descriptor, Keypoint};

use super::MapBuilder;
use super::options::{LandmarkOptions, REPEAT_DISTANCE};
use crate::section::keypoints::DESC_LEN;
use crate::section::landmarks::Landmark;

/// Frames seen from known poses that are not stored as images ([`MapBuilder::observe`]):
/// their keypoints join the merge only.
#[derive(Clone, Debug)]
pub(crate) struct Views {
    poses: Vec<[f64; 3]>,
    /// Keypoint ranges, one more than views.
    offsets: Vec<u32>,
    positions: Vec<[f32; 2]>,
    angles: Vec<f32>,
    sizes: Vec<f32>,
    descriptors: Vec<Descriptor>,
}

impl Default for Views {
    fn default() -> Self {
        Self {
            poses: Vec::new(),
            offsets: vec![0],
            positions: Vec::new(),
            angles: Vec::new(),
            sizes: Vec::new(),
            descriptors: Vec::new(),
        }
    }
}

impl Views {
    pub(crate) fn len(&self) -> usize {
        self.poses.len()
    }

    /// Keypoints observed in all.
    pub(crate) fn keypoints(&self) -> usize {
        self.positions.len()
    }

    fn seen(&self) -> Seen<'_> {
        Seen {
            poses: &self.poses,
            offsets: &self.offsets,
            positions: &self.positions,
            angles: &self.angles,
            sizes: &self.sizes,
            descriptors: &self.descriptors,
        }
    }

    /// Adds one view, checked by the builder.
    pub(crate) fn push(
        &mut self,
        pose: [f64; 3],
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) {
        self.poses.push(pose);
        self.positions.extend(keypoints.iter().map(|k| [k.x, k.y]));
        self.angles.extend(keypoints.iter().map(|k| k.angle));
        self.sizes.extend(keypoints.iter().map(|k| k.size));
        self.descriptors.extend_from_slice(descriptors);
        self.offsets.push(self.positions.len() as u32);
    }
}

/// Keypoints seen from known poses, image by image (the builder's images or its views).
struct Seen<'a> {
    poses: &'a [[f64; 3]],
    /// Keypoint ranges, one more than poses.
    offsets: &'a [u32],
    positions: &'a [[f32; 2]],
    angles: &'a [f32],
    sizes: &'a [f32],
    descriptors: &'a [Descriptor],
}

/// One keypoint (of an image or a view) on the floor.
#[derive(Clone, Copy, Debug)]
struct Observation<'a> {
    world: [f64; 2],
    /// Orientation in the map frame, radians in `[0, 2 pi)`.
    orientation: f64,
    size: f32,
    descriptor: &'a Descriptor,
    /// The image or view that saw it: images first, then the views.
    seer: u32,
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
    /// The landmarks of every keypoint added (images and views), in the order of their first
    /// observation.
    pub(crate) fn merge_landmarks(&self, options: &LandmarkOptions) -> Vec<Merged> {
        let s = self.camera.metres_per_pixel;
        let (cu, cv) = (
            f64::from(self.camera.width - 1) / 2.0,
            f64::from(self.camera.height - 1) / 2.0,
        );
        let mut observations =
            Vec::with_capacity(self.positions.len() + self.views.positions.len());
        let sources = [
            Seen {
                poses: &self.poses,
                offsets: &self.offsets,
                positions: &self.positions,
                angles: &self.angles,
                sizes: &self.sizes,
                descriptors: &self.descriptors,
            },
            self.views.seen(),
        ];
        let mut seer = 0u32;
        for source in sources {
            for (i, pose) in source.poses.iter().enumerate() {
                let (sin, cos) = (libm::sin(pose[2]), libm::cos(pose[2]));
                for k in source.offsets[i] as usize..source.offsets[i + 1] as usize {
                    let [u, v] = source.positions[k];
                    let (a, b) = (s * (f64::from(u) - cu), -s * (f64::from(v) - cv));
                    observations.push(Observation {
                        world: [pose[0] + cos * a - sin * b, pose[1] + sin * a + cos * b],
                        orientation: floor_orientation(pose[2], source.angles[k]),
                        size: source.sizes[k],
                        descriptor: &source.descriptors[k],
                        seer,
                    });
                }
                seer += 1;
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
                        if j as usize <= k || p.seer == o.seer {
                            continue;
                        }
                        let (ex, ey) = (p.world[0] - o.world[0], p.world[1] - o.world[1]);
                        if ex * ex + ey * ey > radius * radius
                            || angle_between(p.orientation, o.orientation) > max_angle
                        {
                            continue;
                        }
                        let d = distance_squared(o.descriptor, p.descriptor);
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
            images.extend(group.iter().map(|&(_, k)| observations[k as usize].seer));
            images.sort_unstable();
            images.dedup();
            if images.len() < options.min_seen {
                continue;
            }
            merged.push(mean_of(
                group.iter().map(|&(_, k)| &observations[k as usize]),
                images.len(),
            ));
        }
        merged
    }
}

/// The landmark of the observations `members`, seen by `seen` images and views.
fn mean_of<'a>(members: impl Iterator<Item = &'a Observation<'a>> + Clone, seen: usize) -> Merged {
    let count = members.clone().count().max(1) as f64;
    let (mut x, mut y, mut sin, mut cos, mut size) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut sum = [0u32; DESC_LEN];
    for o in members {
        x += o.world[0];
        y += o.world[1];
        sin += libm::sin(o.orientation);
        cos += libm::cos(o.orientation);
        size += f64::from(o.size);
        for (s, &v) in sum.iter_mut().zip(&o.descriptor.0) {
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

fn distance_squared(a: &Descriptor, b: &Descriptor) -> u32 {
    a.0.iter()
        .zip(&b.0)
        .map(|(&x, &y)| {
            let d = i32::from(x) - i32::from(y);
            (d * d) as u32
        })
        .sum()
}
