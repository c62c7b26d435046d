//! The scale benchmark: generated query frames localized against a map, kidnapped
//! ([`LandmarkLocalizer::locate`]) and tracked from a prediction with an error
//! ([`LandmarkLocalizer::track`]), each timed alone; plus how many of the global search's
//! voters find their true landmark among their nearest codes, which is what degrades with
//! area.

use std::time::Instant;

use floor_db::{Landmarks, Projector};
use floor_graph::{ImageSize, Pose2};
use floor_localize::{Frame, LandmarkConfig, LandmarkLocalizer, LandmarkScratch, Prediction};
use rand_pcg::Pcg64;
use serde::Serialize;

use crate::generate::Query;
use crate::model::normal;

/// A fix within this of the truth is a success (as `floor eval`'s "under 5 mm").
pub const SUCCESS_MM: f64 = 5.0;
/// Position error of the tracking prediction, one standard deviation per axis, metres.
pub const PREDICTION_SIGMA_M: f64 = 0.0005;
/// Its yaw error, one standard deviation, radians (0.5 degrees).
pub const PREDICTION_SIGMA_RAD: f64 = 0.5 * core::f64::consts::PI / 180.0;
/// The prediction's allowed error (floor-loc's tracker default guide: 2 mm, 2 degrees).
pub const GUIDE_M: f64 = 0.002;
/// ... and yaw.
pub const GUIDE_RAD: f64 = 2.0 * core::f64::consts::PI / 180.0;

/// One frame's outcome.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FrameResult {
    /// Kidnapped: seconds in `locate`.
    pub locate_s: f64,
    /// Kidnapped: the position error of the fix, mm (`None`: no fix).
    pub locate_mm: Option<f64>,
    /// Tracking: seconds in `track`.
    pub track_s: f64,
    /// Tracking: the position error, mm.
    pub track_mm: Option<f64>,
    /// Voters (the strongest keypoints the global search uses) that show a landmark.
    pub voters_with_landmark: usize,
    /// ... whose landmark is among their nearest codes as the search looks them up.
    pub voters_found: usize,
}

/// A percentile of `v` (sorted in place), `q` in `[0, 1]`; NaN for none.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let at = (q * (v.len() - 1) as f64).round() as usize;
    v[at.min(v.len() - 1)]
}

/// The summary of a run.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Frames.
    pub frames: usize,
    /// Kidnapped: fraction of frames fixed within [`SUCCESS_MM`].
    pub locate_success: f64,
    /// Kidnapped: fraction of frames with any fix.
    pub locate_placed: f64,
    /// Kidnapped: median position error of the fixes, mm.
    pub locate_median_mm: f64,
    /// Kidnapped: median and 95th percentile time per frame, ms.
    pub locate_median_ms: f64,
    /// ...
    pub locate_p95_ms: f64,
    /// Tracking: fraction within [`SUCCESS_MM`].
    pub track_success: f64,
    /// Tracking: median and 95th percentile time per frame, ms.
    pub track_median_ms: f64,
    /// ...
    pub track_p95_ms: f64,
    /// Mean voters that show a landmark, per frame.
    pub voters_with_landmark: f64,
    /// Mean voters whose landmark the lookup finds, per frame.
    pub voters_found: f64,
}

impl Summary {
    /// The summary of `results`.
    pub fn of(results: &[FrameResult]) -> Self {
        let n = results.len().max(1) as f64;
        let ok = |e: Option<f64>| e.is_some_and(|e| e < SUCCESS_MM);
        let mut locate: Vec<f64> = results.iter().map(|r| r.locate_s * 1e3).collect();
        let mut track: Vec<f64> = results.iter().map(|r| r.track_s * 1e3).collect();
        let mut errors: Vec<f64> = results.iter().filter_map(|r| r.locate_mm).collect();
        Self {
            frames: results.len(),
            locate_success: results.iter().filter(|r| ok(r.locate_mm)).count() as f64 / n,
            locate_placed: results.iter().filter(|r| r.locate_mm.is_some()).count() as f64 / n,
            locate_median_mm: quantile(&mut errors, 0.5),
            locate_median_ms: quantile(&mut locate, 0.5),
            locate_p95_ms: quantile(&mut locate, 0.95),
            track_success: results.iter().filter(|r| ok(r.track_mm)).count() as f64 / n,
            track_median_ms: quantile(&mut track, 0.5),
            track_p95_ms: quantile(&mut track, 0.95),
            voters_with_landmark: results
                .iter()
                .map(|r| r.voters_with_landmark)
                .sum::<usize>() as f64
                / n,
            voters_found: results.iter().map(|r| r.voters_found).sum::<usize>() as f64 / n,
        }
    }
}

fn error_mm(fix: &floor_localize::Fix, truth: &Pose2) -> Option<f64> {
    fix.status
        .is_ok()
        .then(|| 1e3 * (fix.camera_pose.x - truth.x).hypot(fix.camera_pose.y - truth.y))
}

/// How many of the first `config.voters` keypoints of `q` show a landmark, and how many of
/// those find it among their `config.neighbours` nearest codes (`config.leaves` leaves).
pub fn voter_recall(
    landmarks: &Landmarks<'_>,
    projector: &Projector,
    q: &Query,
    config: &LandmarkConfig,
) -> (usize, usize) {
    let dims = landmarks.dims();
    let mut code = [0u8; floor_db::MAX_PCA_DIMS];
    let (mut with, mut found) = (0, 0);
    for (d, truth) in q.descriptors.iter().zip(&q.truth).take(config.voters) {
        let Some(t) = truth else { continue };
        with += 1;
        projector.project(&d.0, &mut code[..dims]);
        let hits = landmarks
            .tree()
            .nearest(&code[..dims], config.neighbours, config.leaves);
        found += usize::from(hits.iter().any(|h| h.entry == *t));
    }
    (with, found)
}

/// Localizes every query kidnapped and tracked; `rng` draws the tracking predictions' errors
/// and seeds the pose stage.
///
/// # Errors
/// A frame the localizer refuses as bad input (not a failed fix).
pub fn run(
    localizer: &LandmarkLocalizer<'_>,
    queries: &[Query],
    config: &LandmarkConfig,
    rng: &mut Pcg64,
) -> Result<Vec<FrameResult>, floor_localize::LocalizeError> {
    let map = localizer.map();
    let camera = map.camera();
    let image = ImageSize::new(camera.width, camera.height);
    let mut scratch = Box::new(LandmarkScratch::new());
    let mut projector = Box::new(Projector::new());
    if let Some(pca) = map.pca() {
        projector.load(pca);
    }
    let mut out = Vec::with_capacity(queries.len());
    for q in queries {
        let frame = Frame {
            image,
            keypoints: &q.keypoints,
            descriptors: &q.descriptors,
        };
        let t = Instant::now();
        let fix = localizer.locate(&frame, &mut scratch, rng)?;
        let locate_s = t.elapsed().as_secs_f64();
        let predicted = Pose2::new(
            q.pose.x + PREDICTION_SIGMA_M * normal(rng),
            q.pose.y + PREDICTION_SIGMA_M * normal(rng),
            q.pose.yaw + PREDICTION_SIGMA_RAD * normal(rng),
        );
        let prediction = Prediction {
            camera_pose: predicted,
            position_m: GUIDE_M,
            yaw_rad: GUIDE_RAD,
        };
        let t = Instant::now();
        let tracked = localizer.track(&frame, &prediction, &mut scratch, rng)?;
        let track_s = t.elapsed().as_secs_f64();
        let (with, found) = match map.landmarks() {
            Some(l) => voter_recall(l, &projector, q, config),
            None => (0, 0),
        };
        out.push(FrameResult {
            locate_s,
            locate_mm: error_mm(&fix, &q.pose),
            track_s,
            track_mm: error_mm(&tracked, &q.pose),
            voters_with_landmark: with,
            voters_found: found,
        });
    }
    Ok(out)
}
