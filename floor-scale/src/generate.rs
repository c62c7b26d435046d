//! A synthetic landmark floor of any area drawn from [`Stats`], written directly as a
//! landmark map, and query frames of it at known random poses.

use core::f64::consts::TAU;

use floor_db::{DirectLandmarkMap, Landmark, Landmarks, MapError, write_landmark_map};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

use crate::model::unit;
use crate::stats::{CalibrationError, Stats, in_view, step_size};

/// Codes per kd-tree leaf (the builder's default).
pub const LEAF: usize = 8;
/// Side of the landmark cells, metres (the builder's default).
pub const CELL_SIDE: f64 = 0.02;

/// The camera of the statistics.
pub fn camera(stats: &Stats) -> Camera {
    let (w, h, s) = stats.camera;
    Camera::ideal(w, h, s)
}

/// Landmarks of a square floor of `side` metres (corner at the origin), drawn from `stats`
/// with `seed`: Poisson-free (the expected count, uniform positions), uniform orientations,
/// `(size, views)` from the measured histogram, codes from the fitted mixture (new codes,
/// none copied from the calibration map). Returns the landmarks and their codes.
///
/// # Errors
/// Statistics that are not [valid](Stats::validate), or a side that is not finite and
/// positive.
pub fn landmarks(
    stats: &Stats,
    side: f64,
    seed: u64,
) -> Result<(Vec<Landmark>, Vec<u8>), CalibrationError> {
    stats.validate()?;
    if !(side.is_finite() && side > 0.0) {
        return Err(CalibrationError(
            "the floor's side must be finite and positive".into(),
        ));
    }
    let mut rng = Pcg64::seed_from_u64(seed);
    let count = (stats.density_per_m2 * side * side).round().max(0.0) as usize;
    let dims = stats.dims;
    let total: u64 = stats.size_views.iter().map(|e| e.2).sum();
    let mut cumulative = Vec::with_capacity(stats.size_views.len());
    let mut acc = 0u64;
    for e in &stats.size_views {
        acc += e.2;
        cumulative.push(acc);
    }
    let mut out = Vec::with_capacity(count);
    let mut codes = Vec::with_capacity(count * dims);
    let mut code = vec![0.0; dims];
    for _ in 0..count {
        let position = [unit(&mut rng) * side, unit(&mut rng) * side];
        let orientation = unit(&mut rng) * TAU;
        let pick = (unit(&mut rng) * total as f64) as u64;
        let at = cumulative
            .partition_point(|&c| c <= pick)
            .min(cumulative.len() - 1);
        let (step, seen, _) = stats.size_views[at];
        stats.codes.draw(&mut rng, &mut code);
        codes.extend(code.iter().map(|v| v.round().clamp(0.0, 255.0) as u8));
        out.push(Landmark {
            position,
            orientation,
            size: step_size(step),
            seen,
        });
    }
    Ok((out, codes))
}

/// The landmark map file of a square floor of `side` metres drawn from `stats` with `seed`
/// (no map images: a landmark map is localized through its landmarks only).
///
/// # Errors
/// As [`landmarks`], and as [`write_landmark_map`]: a grid of more than 2^24 cells (about
/// 6 700 m^2 at 2 cm) or a file past 4 GiB.
pub fn map_file(stats: &Stats, side: f64, seed: u64) -> Result<Vec<u8>, ScaleError> {
    let (landmarks, codes) = landmarks(stats, side, seed)?;
    Ok(write(stats, &landmarks, &codes)?)
}

/// Why a floor could not be generated.
#[derive(Debug)]
#[non_exhaustive]
pub enum ScaleError {
    /// The statistics or a parameter.
    Stats(CalibrationError),
    /// The map writer refused the floor.
    Map(MapError),
}

impl core::fmt::Display for ScaleError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Stats(e) => e.fmt(f),
            Self::Map(e) => write!(f, "writing the map: {e}"),
        }
    }
}

impl std::error::Error for ScaleError {}

impl From<CalibrationError> for ScaleError {
    fn from(e: CalibrationError) -> Self {
        Self::Stats(e)
    }
}

impl From<MapError> for ScaleError {
    fn from(e: MapError) -> Self {
        Self::Map(e)
    }
}

/// Writes `landmarks` and `codes` as a landmark map in the statistics' camera and PCA (which
/// [`Stats::validate`] checks).
///
/// # Errors
/// As [`write_landmark_map`].
pub fn write(stats: &Stats, landmarks: &[Landmark], codes: &[u8]) -> Result<Vec<u8>, MapError> {
    let mut mean = [0.0f32; 128];
    for (m, v) in mean.iter_mut().zip(&stats.pca.mean) {
        *m = *v;
    }
    let basis: Vec<[f32; 128]> = stats
        .pca
        .basis
        .iter()
        .map(|r| {
            let mut row = [0.0f32; 128];
            for (o, v) in row.iter_mut().zip(r) {
                *o = *v;
            }
            row
        })
        .collect();
    write_landmark_map(&DirectLandmarkMap {
        camera: camera(stats),
        mount: Pose2::IDENTITY,
        model: 0,
        nodes: u16::try_from(stats.query.max_keypoints).unwrap_or(u16::MAX),
        dim: 1,
        poses: &[],
        embeddings: &[],
        pca_mean: &mean,
        pca_basis: &basis,
        pca_scale: stats.pca.scale,
        landmarks,
        codes,
        dims: stats.dims,
        leaf: LEAF,
        cell_side: CELL_SIDE,
    })
}

/// A query frame with its truth.
#[derive(Clone, Debug)]
pub struct Query {
    /// The true camera pose.
    pub pose: Pose2,
    /// Keypoints, strongest first.
    pub keypoints: Vec<Keypoint>,
    /// Their descriptors (128 bytes whose PCA codes are the drawn ones).
    pub descriptors: Vec<Descriptor>,
    /// The landmark (map index) each keypoint shows, `None` for a distractor.
    pub truth: Vec<Option<u32>>,
}

/// Draws query frames of a map from the statistics' query model.
pub struct QueryModel<'s> {
    stats: &'s Stats,
    camera: Camera,
    /// Components pre-scaled to descriptor units per code step.
    basis: Vec<[f64; 128]>,
    mean: [f64; 128],
    difficulty: f64,
}

impl<'s> QueryModel<'s> {
    /// The model of `stats`.
    ///
    /// # Errors
    /// Statistics that are not [valid](Stats::validate).
    pub fn new(stats: &'s Stats) -> Result<Self, CalibrationError> {
        stats.validate()?;
        let mut mean = [0.0; 128];
        for (m, v) in mean.iter_mut().zip(&stats.pca.mean) {
            *m = f64::from(*v);
        }
        let basis = stats
            .pca
            .basis
            .iter()
            .take(stats.dims)
            .map(|r| {
                let mut row = [0.0; 128];
                for (o, v) in row.iter_mut().zip(r) {
                    *o = f64::from(*v);
                }
                row
            })
            .collect();
        Ok(Self {
            stats,
            camera: camera(stats),
            basis,
            mean,
            difficulty: 1.0,
        })
    }

    /// A stress test beyond the measured statistics (not a measurement): code residuals
    /// `factor` times as large, landmarks in view detected `factor` times less often, and
    /// `factor` times as many distractors; 1 is the measured model.
    ///
    /// # Errors
    /// A factor that is not finite or below 1.
    pub fn with_difficulty(mut self, factor: f64) -> Result<Self, CalibrationError> {
        if !(factor.is_finite() && factor >= 1.0) {
            return Err(CalibrationError(
                "the difficulty must be finite and at least 1".into(),
            ));
        }
        self.difficulty = factor;
        Ok(self)
    }

    /// The codes of `d` under the model's PCA (as floor-db's projector, in `f64`).
    fn project(&self, d: &[f64; 128], out: &mut [f64]) {
        let scale = f64::from(self.stats.pca.scale);
        for (o, row) in out.iter_mut().zip(&self.basis) {
            let dot: f64 = row
                .iter()
                .zip(d)
                .zip(&self.mean)
                .map(|((c, v), m)| c * (v - m))
                .sum();
            *o = (dot / scale + 128.0).round().clamp(0.0, 255.0);
        }
    }

    /// A 128-byte descriptor whose codes are `code` (or as near as bytes allow): the mean plus
    /// the components, corrected a few times for rounding and clipping.
    pub fn descriptor(&self, code: &[u8]) -> Descriptor {
        let scale = f64::from(self.stats.pca.scale);
        let target: Vec<f64> = code.iter().map(|&c| f64::from(c)).collect();
        let mut real = self.mean;
        for (row, t) in self.basis.iter().zip(&target) {
            for (r, c) in real.iter_mut().zip(row) {
                *r += c * (t - 128.0) * scale;
            }
        }
        let mut bytes = [0.0f64; 128];
        let mut got = vec![0.0; target.len()];
        for _ in 0..6 {
            for (b, r) in bytes.iter_mut().zip(&real) {
                *b = r.round().clamp(0.0, 255.0);
            }
            self.project(&bytes, &mut got);
            if got == target {
                break;
            }
            for ((row, t), g) in self.basis.iter().zip(&target).zip(&got) {
                for (r, c) in real.iter_mut().zip(row) {
                    *r += c * (t - g) * scale;
                }
            }
        }
        let mut d = Descriptor::ZERO;
        for (o, b) in d.0.iter_mut().zip(&bytes) {
            *o = *b as u8;
        }
        d
    }

    /// A frame of a camera at a random pose at least its half diagonal inside the square
    /// `[0, side]^2`, seeing `landmarks` (the map's, read back, so that its truth indices are
    /// the map's).
    pub fn query(&self, landmarks: &Landmarks<'_>, side: f64, rng: &mut Pcg64) -> Query {
        let c = &self.camera;
        let (w, h) = (f64::from(c.width - 1), f64::from(c.height - 1));
        let reach = 0.5 * w.hypot(h) * c.metres_per_pixel;
        let span = (side - 2.0 * reach).max(0.0);
        let pose = Pose2::new(
            reach.min(side / 2.0) + unit(rng) * span,
            reach.min(side / 2.0) + unit(rng) * span,
            unit(rng) * TAU,
        );
        self.query_at(landmarks, &pose, rng)
    }

    /// A frame of a camera at `pose`.
    pub fn query_at(&self, landmarks: &Landmarks<'_>, pose: &Pose2, rng: &mut Pcg64) -> Query {
        let c = &self.camera;
        let q = &self.stats.query;
        let dims = self.stats.dims;
        let (w, h) = (f64::from(c.width - 1), f64::from(c.height - 1));
        let border = q.border_px;
        // (response, keypoint, code, truth)
        let mut drawn: Vec<(f64, Keypoint, Vec<u8>, Option<u32>)> = Vec::new();
        let mut residual = vec![0.0; dims];
        let mut pixel = [0.0; 2];
        let mut seen = Vec::new();
        in_view(landmarks, c, pose, border, |i, p, l| seen.push((i, p, *l)));
        for (i, p, l) in seen {
            let bin = usize::from(l.seen.max(1) - 1).min(q.detection.len() - 1);
            if unit(rng) >= q.detection[bin] / self.difficulty {
                continue;
            }
            q.pixel.draw(rng, &mut pixel);
            let (x, y) = (p[0] + pixel[0], p[1] + pixel[1]);
            if !(x >= 0.0 && x <= w && y >= 0.0 && y <= h) {
                continue;
            }
            let angle = (pose.yaw - l.orientation + q.angle.draw(rng)).rem_euclid(TAU);
            let size = if l.size > 0.0 {
                f64::from(l.size) * q.log_size_ratio.draw(rng).exp()
            } else {
                q.distractor_log_size.draw(rng).exp()
            };
            q.code.draw(rng, &mut residual);
            for r in &mut residual {
                *r *= self.difficulty;
            }
            let code: Vec<u8> = landmarks
                .code(i)
                .unwrap_or(&[])
                .iter()
                .zip(&residual)
                .map(|(&m, r)| (f64::from(m) + r).round().clamp(0.0, 255.0) as u8)
                .collect();
            let response = q.response_matched.draw(rng);
            drawn.push((
                response,
                keypoint(x, y, size, angle, response),
                code,
                u32::try_from(i).ok(),
            ));
        }
        let distractors = (q.distractors.draw(rng) * self.difficulty).round().max(0.0) as usize;
        let mut code = vec![0.0; dims];
        for _ in 0..distractors {
            let x = border + unit(rng) * (w - 2.0 * border);
            let y = border + unit(rng) * (h - 2.0 * border);
            let size = q.distractor_log_size.draw(rng).exp();
            let angle = unit(rng) * TAU;
            q.distractor_codes.draw(rng, &mut code);
            let response = q.response_distractor.draw(rng);
            drawn.push((
                response,
                keypoint(x, y, size, angle, response),
                code.iter()
                    .map(|v| v.round().clamp(0.0, 255.0) as u8)
                    .collect(),
                None,
            ));
        }
        drawn.sort_by(|a, b| b.0.total_cmp(&a.0));
        drawn.truncate(q.max_keypoints);
        Query {
            pose: *pose,
            keypoints: drawn.iter().map(|d| d.1).collect(),
            descriptors: drawn.iter().map(|d| self.descriptor(&d.2)).collect(),
            truth: drawn.iter().map(|d| d.3).collect(),
        }
    }
}

fn keypoint(x: f64, y: f64, size: f64, angle: f64, response: f64) -> Keypoint {
    Keypoint {
        x: x as f32,
        y: y as f32,
        size: size as f32,
        angle: angle as f32,
        response: response as f32,
        octave: 0,
    }
}
