//! The statistics a synthetic floor is drawn from, and their calibration on a real
//! (rendered) landmark map and its query frames with ground truth.

use core::f64::consts::{PI, TAU};

use floor_db::{Landmarks, Map, Projector};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::model::{Gmm, Quantiles, Residual};

/// Version of the statistics file's layout.
pub const STATS_VERSION: u32 = 1;
/// Gaussians of the code mixtures.
const GMM_COMPONENTS: usize = 12;
/// EM rounds.
const GMM_ITERATIONS: usize = 40;
/// A frame keypoint is a landmark's when it lies within this many pixels of the landmark's
/// projection through the true pose (the map merges keypoints within 1.5 px) ...
pub const MATCH_PX: f64 = 2.0;
/// ... and its angle agrees within this many radians (the map merges within 0.35).
pub const MATCH_ANGLE: f64 = 0.35;
/// Views counts kept apart in the detection table; more are pooled in the last entry.
const VIEWS_BINS: usize = 64;

/// The PCA basis the codes are in (the calibration map's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PcaModel {
    /// Mean descriptor, 128 values.
    pub mean: Vec<f32>,
    /// Components, 128 values each.
    pub basis: Vec<Vec<f32>>,
    /// Descriptor units per code step.
    pub scale: f32,
}

/// What a query frame shows of the floor, measured on real frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueryStats {
    /// Frames measured.
    pub frames: usize,
    /// Most keypoints a frame had (the detector's cap).
    pub max_keypoints: usize,
    /// Keypoints closer than this to the image border were never seen, pixels.
    pub border_px: f64,
    /// Probability that a landmark in view (inside the border) is detected, by its views
    /// count (index `v - 1`; the last entry pools the rest).
    pub detection: Vec<f64>,
    /// Landmarks in view measured per entry of `detection`.
    pub detection_samples: Vec<u64>,
    /// Keypoints without a landmark, per frame.
    pub distractors: Quantiles,
    /// Fraction of a frame's keypoints that have a landmark (for the report; the generator
    /// draws `detection` and `distractors`).
    pub matched_fraction: Quantiles,
    /// Keypoint pixel minus the landmark's projection (2-D).
    pub pixel: Residual,
    /// Keypoint angle minus the landmark's predicted angle, radians.
    pub angle: Quantiles,
    /// `ln(keypoint size / landmark size)`.
    pub log_size_ratio: Quantiles,
    /// Keypoint code (the map's PCA) minus the landmark's code.
    pub code: Residual,
    /// Detector responses of keypoints with a landmark ...
    pub response_matched: Quantiles,
    /// ... and without.
    pub response_distractor: Quantiles,
    /// Codes of the keypoints without a landmark.
    pub distractor_codes: Gmm,
    /// `ln(size)` of the keypoints without a landmark, pixels.
    pub distractor_log_size: Quantiles,
}

/// Everything a synthetic floor and its frames are drawn from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// [`STATS_VERSION`].
    pub version: u32,
    /// What the statistics were measured on.
    pub source: String,
    /// Camera width, height (pixels) and metres per pixel.
    pub camera: (u32, u32, f64),
    /// The PCA basis.
    pub pca: PcaModel,
    /// Code bytes per landmark.
    pub dims: usize,
    /// Landmarks per m^2 inside the map (the image centres' box less half a footprint).
    pub density_per_m2: f64,
    /// Landmarks per m^2 over the image centres' whole box (for the report).
    pub density_box_per_m2: f64,
    /// `(size step, views, count)`: the joint histogram of the landmarks' stored size byte
    /// and views count.
    pub size_views: Vec<(u8, u8, u64)>,
    /// The landmark codes.
    pub codes: Gmm,
    /// The query frames.
    pub query: QueryStats,
}

/// A real frame with its true camera pose: keypoints strongest first, with descriptors.
pub struct TruthFrame {
    /// Camera pose in the map frame.
    pub pose: Pose2,
    /// Keypoints in the map camera's pixels.
    pub keypoints: Vec<Keypoint>,
    /// Their descriptors.
    pub descriptors: Vec<Descriptor>,
}

/// The stored size byte of a landmark size (as the map writes it).
pub fn size_step(size: f32) -> u8 {
    if size <= 0.0 {
        return 0;
    }
    ((size * 4.0).max(1.0).log2() * 16.0)
        .round()
        .clamp(0.0, 255.0) as u8
}

/// The size of a stored size byte.
pub fn step_size(step: u8) -> f32 {
    match step {
        0 => 0.0,
        v => (f32::from(v) / 16.0).exp2() / 4.0,
    }
}

/// `a - b` wrapped to `(-pi, pi]`.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    if d > PI { d - TAU } else { d }
}

/// Calls `visit(index, pixel, landmark)` for each landmark a camera at `pose` sees at least
/// `border` pixels inside its image.
pub fn in_view(
    landmarks: &Landmarks<'_>,
    camera: &Camera,
    pose: &Pose2,
    border: f64,
    visit: impl FnMut(usize, [f64; 2], &floor_db::Landmark),
) {
    floor_localize::for_each_in_view(landmarks, camera, pose, -border, visit);
}

/// The landmark of keypoint `k` in a frame at `pose`: the nearest projection within
/// [`MATCH_PX`] whose angle agrees within [`MATCH_ANGLE`]; its index and pixel.
pub fn landmark_of(
    landmarks: &Landmarks<'_>,
    camera: &Camera,
    pose: &Pose2,
    k: &Keypoint,
) -> Option<(usize, [f64; 2])> {
    let world = camera.pixel_to_world(pose, [f64::from(k.x), f64::from(k.y)])?;
    let r = MATCH_PX * camera.metres_per_pixel;
    let ([c0, c1], [r0, r1]) = landmarks.cover(world, r)?;
    let mut best: Option<(f64, usize, [f64; 2])> = None;
    for row in r0..=r1 {
        for column in c0..=c1 {
            for (i, l) in landmarks.in_cell(column, row) {
                let Some(p) = camera.world_to_pixel(pose, l.position) else {
                    continue;
                };
                let d = (p[0] - f64::from(k.x)).hypot(p[1] - f64::from(k.y));
                let angle = angle_diff(f64::from(k.angle), pose.yaw - l.orientation);
                if d <= MATCH_PX && angle.abs() <= MATCH_ANGLE && best.is_none_or(|(b, _, _)| d < b)
                {
                    best = Some((d, i, p));
                }
            }
        }
    }
    best.map(|(_, i, p)| (i, p))
}

/// Why calibration failed.
#[derive(Debug)]
pub struct CalibrationError(pub String);

impl core::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CalibrationError {}

/// Measures [`Stats`] on a landmark `map` and real `frames` of its floor with their true
/// poses; `source` says what they are, `seed` seeds the mixture fits.
///
/// # Errors
/// The map has no landmarks or PCA basis, no frames, or too few samples to fit a model.
pub fn calibrate(
    map: &Map<'_>,
    frames: &[TruthFrame],
    source: &str,
    seed: u64,
) -> Result<Stats, CalibrationError> {
    let fail = |s: &str| CalibrationError(s.to_owned());
    let landmarks = map
        .landmarks()
        .ok_or_else(|| fail("the map has no landmarks (lmrk)"))?;
    let pca = map
        .pca()
        .ok_or_else(|| fail("the map has no PCA basis (pcab)"))?;
    if frames.is_empty() {
        return Err(fail("no frames to measure"));
    }
    let camera = map.camera();
    let dims = landmarks.dims();
    let mut rng = Pcg64::seed_from_u64(seed);

    // The map: density inside, the size and views histogram, the codes.
    let centres: Vec<[f64; 3]> = (0..map.len()).filter_map(|i| map.pose(i)).collect();
    if centres.is_empty() {
        return Err(fail("the map has no images to bound its floor"));
    }
    let lo = |a: usize| centres.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
    let hi = |a: usize| {
        centres
            .iter()
            .map(|p| p[a])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let half = 0.5 * f64::from(camera.width.max(camera.height)) * camera.metres_per_pixel;
    let boxed = [[lo(0), hi(0)], [lo(1), hi(1)]];
    let inner = [
        [boxed[0][0] + half, boxed[0][1] - half],
        [boxed[1][0] + half, boxed[1][1] - half],
    ];
    let area = |b: [[f64; 2]; 2]| (b[0][1] - b[0][0]) * (b[1][1] - b[1][0]);
    if area(inner).partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
        return Err(fail(
            "the map is smaller than a footprint: no interior to measure",
        ));
    }
    let inside = |b: [[f64; 2]; 2], p: [f64; 2]| {
        p[0] >= b[0][0] && p[0] <= b[0][1] && p[1] >= b[1][0] && p[1] <= b[1][1]
    };
    let (mut n_inner, mut n_box) = (0u64, 0u64);
    let mut histogram = std::collections::BTreeMap::<(u8, u8), u64>::new();
    let mut codes = Vec::new();
    for i in 0..landmarks.len() {
        let (Some(l), Some(code)) = (landmarks.get(i), landmarks.code(i)) else {
            continue;
        };
        n_box += u64::from(inside(boxed, l.position));
        if inside(inner, l.position) {
            n_inner += 1;
            *histogram.entry((size_step(l.size), l.seen)).or_default() += 1;
            codes.extend(code.iter().map(|&c| f64::from(c)));
        }
    }
    let gmm = Gmm::fit(&codes, dims, GMM_COMPONENTS, GMM_ITERATIONS, &mut rng)
        .ok_or_else(|| fail("too few landmarks inside the map to fit their codes"))?;

    // The frames.
    let mut projector = Projector::new();
    projector.load(pca);
    let (w, h) = (f64::from(camera.width - 1), f64::from(camera.height - 1));
    let mut edge = Vec::new();
    let mut max_keypoints = 0;
    for f in frames {
        max_keypoints = max_keypoints.max(f.keypoints.len());
        for k in &f.keypoints {
            let (x, y) = (f64::from(k.x), f64::from(k.y));
            edge.push(x.min(y).min(w - x).min(h - y));
        }
    }
    let border = Quantiles::of(&edge).at(0.001).max(0.0);
    let mut in_view_count = vec![0u64; VIEWS_BINS];
    let mut detected = vec![0u64; VIEWS_BINS];
    let bin = |seen: u8| usize::from(seen.max(1) - 1).min(VIEWS_BINS - 1);
    let (mut pixel, mut angle, mut log_size, mut code_res) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut response_m, mut response_d, mut distractor_codes, mut distractor_size) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut distractors, mut fraction) = (Vec::new(), Vec::new());
    let mut code = [0u8; floor_db::MAX_PCA_DIMS];
    for f in frames {
        let mut seen_here = std::collections::BTreeSet::new();
        let mut unmatched = 0usize;
        for (k, d) in f.keypoints.iter().zip(&f.descriptors) {
            projector.project(&d.0, &mut code[..dims]);
            match landmark_of(landmarks, &camera, &f.pose, k) {
                Some((i, p)) => {
                    let (Some(l), Some(lc)) = (landmarks.get(i), landmarks.code(i)) else {
                        continue;
                    };
                    seen_here.insert(i);
                    pixel.push(f64::from(k.x) - p[0]);
                    pixel.push(f64::from(k.y) - p[1]);
                    angle.push(angle_diff(f64::from(k.angle), f.pose.yaw - l.orientation));
                    if k.size > 0.0 && l.size > 0.0 {
                        log_size.push((f64::from(k.size) / f64::from(l.size)).ln());
                    }
                    code_res.extend(
                        code[..dims]
                            .iter()
                            .zip(lc)
                            .map(|(&q, &m)| f64::from(q) - f64::from(m)),
                    );
                    response_m.push(f64::from(k.response));
                }
                None => {
                    unmatched += 1;
                    response_d.push(f64::from(k.response));
                    distractor_codes.extend(code[..dims].iter().map(|&c| f64::from(c)));
                    if k.size > 0.0 {
                        distractor_size.push(f64::from(k.size).ln());
                    }
                }
            }
        }
        in_view(landmarks, &camera, &f.pose, border, |i, _, l| {
            in_view_count[bin(l.seen)] += 1;
            detected[bin(l.seen)] += u64::from(seen_here.contains(&i));
        });
        distractors.push(unmatched as f64);
        fraction.push(1.0 - unmatched as f64 / f.keypoints.len().max(1) as f64);
    }
    let too_few = |what: &str| CalibrationError(format!("too few {what} to fit a model"));
    let query = QueryStats {
        frames: frames.len(),
        max_keypoints,
        border_px: border,
        detection: detected
            .iter()
            .zip(&in_view_count)
            .map(|(&d, &n)| if n == 0 { 0.0 } else { d as f64 / n as f64 })
            .collect(),
        detection_samples: in_view_count,
        distractors: Quantiles::of(&distractors),
        matched_fraction: Quantiles::of(&fraction),
        pixel: Residual::fit(&pixel, 2).ok_or_else(|| too_few("matched keypoints"))?,
        angle: Quantiles::of(&angle),
        log_size_ratio: Quantiles::of(&log_size),
        code: Residual::fit(&code_res, dims).ok_or_else(|| too_few("matched keypoints"))?,
        response_matched: Quantiles::of(&response_m),
        response_distractor: Quantiles::of(&response_d),
        distractor_codes: Gmm::fit(
            &distractor_codes,
            dims,
            GMM_COMPONENTS,
            GMM_ITERATIONS,
            &mut rng,
        )
        .ok_or_else(|| too_few("keypoints without a landmark"))?,
        distractor_log_size: Quantiles::of(&distractor_size),
    };
    let pca_model = PcaModel {
        mean: (0..128).map(|j| pca.mean(j).unwrap_or(0.0)).collect(),
        basis: (0..pca.dims())
            .map(|i| {
                (0..128)
                    .map(|j| pca.component(i, j).unwrap_or(0.0))
                    .collect()
            })
            .collect(),
        scale: pca.scale(),
    };
    Ok(Stats {
        version: STATS_VERSION,
        source: source.to_owned(),
        camera: (camera.width, camera.height, camera.metres_per_pixel),
        pca: pca_model,
        dims,
        density_per_m2: n_inner as f64 / area(inner),
        density_box_per_m2: n_box as f64 / area(boxed),
        size_views: histogram.into_iter().map(|((s, v), n)| (s, v, n)).collect(),
        codes: gmm,
        query,
    })
}

impl Stats {
    /// Checks that every model is well formed (a statistics file is input).
    ///
    /// # Errors
    /// A message naming the first problem.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let fail = |s: &str| Err(CalibrationError(format!("statistics: {s}")));
        if self.version != STATS_VERSION {
            return fail("unknown version");
        }
        let (w, h, s) = self.camera;
        if w < 16 || h < 16 || !(s.is_finite() && s > 0.0) {
            return fail("bad camera");
        }
        let dims = self.dims;
        if dims == 0
            || dims > self.pca.basis.len()
            || self.pca.basis.len() > floor_db::MAX_PCA_DIMS
            || self.pca.mean.len() != 128
            || self.pca.basis.iter().any(|r| r.len() != 128)
            || !(self.pca.scale.is_finite() && self.pca.scale > 0.0)
        {
            return fail("bad PCA basis or code dimensions");
        }
        if !(self.density_per_m2.is_finite() && self.density_per_m2 > 0.0) {
            return fail("bad density");
        }
        if self.size_views.iter().map(|e| e.2).sum::<u64>() == 0
            || self.size_views.iter().any(|e| e.1 == 0)
        {
            return fail("empty size and views histogram");
        }
        let q = &self.query;
        let models = [
            self.codes.is_valid() && self.codes.dims == dims,
            q.distractor_codes.is_valid() && q.distractor_codes.dims == dims,
            q.code.is_valid() && q.code.dims == dims,
            q.pixel.is_valid() && q.pixel.dims == 2,
        ];
        if models.contains(&false) {
            return fail("bad code or residual model");
        }
        if q.detection.is_empty()
            || q.detection.iter().any(|p| !(0.0..=1.0).contains(p))
            || q.max_keypoints == 0
            || !(q.border_px.is_finite() && q.border_px >= 0.0 && q.border_px * 2.0 < f64::from(h))
        {
            return fail("bad query detection model");
        }
        Ok(())
    }
}
