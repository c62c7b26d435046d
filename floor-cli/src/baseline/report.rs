//! The figures of `floor baseline`: one [`Summary`] per pipeline, the [`BaselineReport`]
//! with its table and ratios, and the per-frame CSV.

use std::path::Path;

use floor_io::Dataset;
use serde::Serialize;

use super::NeighbourSource;
use crate::CliError;
use crate::eval::{Report, errors, report};
use crate::localizing::FrameResult;
use crate::stats::quantile;

/// The figures of one pipeline: `floor eval`'s report plus the tail of the error
/// distribution and the time per frame.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// What `floor eval` reports for these results.
    #[serde(flatten)]
    pub report: Report,
    /// 90th percentile of the position error of successful fixes, mm.
    pub p90_position_mm: f64,
    /// Largest position error of a successful fix, mm.
    pub max_position_mm: f64,
    /// Median time per frame, image -> pose, ms.
    pub median_frame_ms: f64,
}

impl Summary {
    pub(super) fn of(
        map_bytes: &[u8],
        dataset: &Dataset,
        k: usize,
        results: &[FrameResult],
    ) -> Result<Self, CliError> {
        let report = report(map_bytes, dataset, k, results)?;
        let mut pos: Vec<f64> = errors(results).iter().flatten().map(|e| e.0).collect();
        let max_position_mm = pos.iter().copied().reduce(f64::max).unwrap_or(f64::NAN);
        Ok(Self {
            p90_position_mm: quantile(&mut pos, 0.9),
            max_position_mm,
            median_frame_ms: report.total.median_ms,
            report,
        })
    }

    fn row(&self, name: &str) -> String {
        let r = &self.report;
        format!(
            "| {name} | {:.1} % | {:.1} % | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} |",
            100.0 * r.success_rate,
            100.0 * r.failure_rate,
            r.median_position_mm,
            self.p90_position_mm,
            self.max_position_mm,
            r.median_rotation_deg,
            self.median_frame_ms
        )
    }
}

/// The OpenCV pipeline's settings, as run.
#[derive(Clone, Debug, Serialize)]
pub struct CvSettings {
    /// OpenCV's version.
    pub version: String,
    /// `SIFT::create`'s `nfeatures`.
    pub nfeatures: u32,
    /// Lowe's ratio.
    pub ratio: f32,
    /// `estimateAffinePartial2D`'s RANSAC threshold, pixels.
    pub ransac_threshold_px: f64,
    /// Inliers a neighbour needs to count.
    pub min_inliers: usize,
    /// Whether the quarter-pixel offset of OpenCV 4.6's SIFT was taken off.
    pub quarter_pixel_correction: bool,
    /// Map images whose features were computed (each once, not timed per frame).
    pub map_images_described: usize,
    /// Seconds spent on them.
    pub map_features_s: f64,
}

/// Everything `floor baseline` measures.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineReport {
    /// Query frames.
    pub frames: usize,
    /// Map images.
    pub map_images: usize,
    /// Neighbours per frame.
    pub k: usize,
    /// Where OpenCV's neighbours came from.
    pub retrieval: NeighbourSource,
    /// Our default `floor locate`.
    pub ours: Summary,
    /// The OpenCV pipeline.
    pub opencv: Summary,
    /// Its settings.
    pub opencv_settings: CvSettings,
    /// Our median position error over OpenCV's (below 1: ours is more accurate).
    pub median_position_ratio: f64,
    /// Our median rotation error over OpenCV's.
    pub median_rotation_ratio: f64,
    /// Our median time per frame over OpenCV's.
    pub median_time_ratio: f64,
}

impl BaselineReport {
    /// The figures as a markdown table with the ratios below it.
    pub fn table(&self) -> String {
        format!(
            "{} query frames against {} map images, k = {}, OpenCV neighbours: {:?}\n\n\
             | pipeline | success (< 5 mm) | failed | median position (mm) | p90 (mm) | max (mm) | median yaw (deg) | median time per frame (ms) |\n\
             | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n{}\n{}\n\n\
             ours / OpenCV: median position {:.3}, median yaw {:.3}, median time {:.3}",
            self.frames,
            self.map_images,
            self.k,
            self.retrieval,
            self.ours.row("ours (floor locate defaults)"),
            self.opencv.row(&format!(
                "OpenCV {} SIFT {} + ratio {} + estimateAffinePartial2D",
                self.opencv_settings.version,
                self.opencv_settings.nfeatures,
                self.opencv_settings.ratio
            )),
            self.median_position_ratio,
            self.median_rotation_ratio,
            self.median_time_ratio
        )
    }
}

/// Writes one line per frame: both pipelines' status, position and yaw errors and time.
///
/// # Errors
/// The file cannot be written.
pub fn write_frames_csv(
    path: &Path,
    ours: &[FrameResult],
    theirs: &[FrameResult],
) -> Result<(), CliError> {
    let (e_ours, e_theirs) = (errors(ours), errors(theirs));
    floor_io::write_atomic(path, |w: &mut dyn std::io::Write| {
        writeln!(
            w,
            "timestamp,image,neighbours,ours_status,ours_position_mm,ours_yaw_deg,ours_ms,\
             opencv_status,opencv_position_mm,opencv_yaw_deg,opencv_ms,opencv_used,opencv_inliers"
        )?;
        for (((a, b), ea), eb) in ours.iter().zip(theirs).zip(&e_ours).zip(&e_theirs) {
            let image = if a.image.contains([',', '"']) {
                format!("\"{}\"", a.image.replace('"', "\"\""))
            } else {
                a.image.clone()
            };
            let ids: Vec<String> = b
                .fix
                .iter()
                .flat_map(|f| f.neighbours.iter().map(u32::to_string))
                .collect();
            let status = |r: &FrameResult| if r.ok() { "ok" } else { "failed" };
            let err = |e: &Option<(f64, f64)>| {
                e.map_or((String::new(), String::new()), |(p, y)| {
                    (format!("{p:.6}"), format!("{y:.6}"))
                })
            };
            let ((pa, ya), (pb, yb)) = (err(ea), err(eb));
            let (used, inliers) = b.fix.as_ref().map_or((0, 0), |f| (f.used, f.inliers));
            writeln!(
                w,
                "{},{image},{},{},{pa},{ya},{:.3},{},{pb},{yb},{:.3},{used},{inliers}",
                a.timestamp,
                ids.join(" "),
                status(a),
                1e3 * a.total_s(),
                status(b),
                1e3 * b.total_s()
            )?;
        }
        Ok(())
    })?;
    Ok(())
}
