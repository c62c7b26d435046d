//! Micro-GPS / HD Ground `database.txt`: alternating lines, an image path, then 9 numbers, a
//! row-major 3x3 transform from image pixels to stitched-map pixels. HD Ground marks
//! unreliable entries with a leading `* `; they are skipped and counted.
//!
//! The camera pose (docs/ARCHITECTURE.md, "Frames and units") is the floor position of the
//! image centre and the direction of the image's `+u` axis. Both come from pushing the centre,
//! and the centre plus one pixel along `+u`, through the transform; map pixels become metres
//! with `--mm-per-px`, and the map's `v` axis (down) becomes `-y`.

use std::path::{Path, PathBuf};

use crate::{Camera, DataError, DatasetMeta, DatasetWriter, Pose2};

/// Which image pixel coordinates the transform expects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum PixelOrigin {
    /// `(0, 0)` is the centre of the top-left pixel (OpenCV); the centre is `((W-1)/2, (H-1)/2)`.
    #[default]
    TopLeftPixel,
    /// `(0, 0)` is the outer top-left corner of the image; the centre is `(W/2, H/2)`.
    TopLeftCorner,
    /// `(1, 1)` is the centre of the top-left pixel (MATLAB); the centre is `((W+1)/2, (H+1)/2)`.
    OneBased,
    /// `(0, 0)` is the image centre.
    Centre,
}

impl PixelOrigin {
    /// The image centre in these coordinates, for a `w x h` image.
    pub fn centre(self, w: u32, h: u32) -> [f64; 2] {
        let (w, h) = (f64::from(w), f64::from(h));
        match self {
            Self::TopLeftPixel => [(w - 1.0) / 2.0, (h - 1.0) / 2.0],
            Self::TopLeftCorner => [w / 2.0, h / 2.0],
            Self::OneBased => [(w + 1.0) / 2.0, (h + 1.0) / 2.0],
            Self::Centre => [0.0, 0.0],
        }
    }
}

impl std::str::FromStr for PixelOrigin {
    type Err = DataError;

    fn from_str(s: &str) -> Result<Self, DataError> {
        match s {
            "top-left-pixel" => Ok(Self::TopLeftPixel),
            "top-left-corner" => Ok(Self::TopLeftCorner),
            "one-based" => Ok(Self::OneBased),
            "centre" | "center" => Ok(Self::Centre),
            _ => Err(DataError::invalid(format!(
                "pixel origin {s:?}: expected top-left-pixel, top-left-corner, one-based or centre"
            ))),
        }
    }
}

/// One reliable entry of a `database.txt`.
#[derive(Clone, Debug, PartialEq)]
pub struct MicroGpsEntry {
    /// The image path as written.
    pub image: String,
    /// Row-major 3x3 transform, image pixels to map pixels.
    pub transform: [f64; 9],
    /// The line of the image path (1-based).
    pub line: usize,
}

impl MicroGpsEntry {
    fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let m = &self.transform;
        let w = m[6] * p[0] + m[7] * p[1] + m[8];
        (w.abs() > 1e-12).then(|| {
            [
                (m[0] * p[0] + m[1] * p[1] + m[2]) / w,
                (m[3] * p[0] + m[4] * p[1] + m[5]) / w,
            ]
        })
    }

    /// The camera pose (docs/ARCHITECTURE.md, "Frames and units") and the local scale (map
    /// pixels per image pixel) for a `w x h` image, given map pixel size `mm_per_px`.
    pub fn pose(
        &self,
        w: u32,
        h: u32,
        origin: PixelOrigin,
        mm_per_px: f64,
    ) -> Option<(Pose2, f64)> {
        let c = origin.centre(w, h);
        let m0 = self.apply(c)?;
        let m1 = self.apply([c[0] + 1.0, c[1]])?;
        let (du, dv) = (m1[0] - m0[0], m1[1] - m0[1]);
        let scale = du.hypot(dv);
        let s = mm_per_px * 1e-3;
        let pose = Pose2::new(m0[0] * s, -m0[1] * s, (-dv).atan2(du));
        (pose.is_finite() && scale > 0.0).then_some((pose, scale))
    }
}

/// Whether the row-major 3x3 transform `m` mirrors the image: its determinant, taken with the
/// sign of `m[8]` (a homography and its negation are the same map), is negative.
fn mirrored(m: &[f64; 9]) -> bool {
    let det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
        + m[2] * (m[3] * m[7] - m[4] * m[6]);
    det * m[8].signum() < 0.0
}

/// Parses `database.txt`. Returns the reliable entries and the number of skipped (`* `)
/// entries. Blank lines are ignored; numbers may be separated by spaces, tabs or commas.
///
/// # Errors
/// [`DataError::Parse`] naming the line for a missing or malformed transform line, or a
/// transform that mirrors the image;
/// [`DataError::NonFinite`] for NaN or infinite numbers.
pub fn parse_database(path: &Path, text: &str) -> Result<(Vec<MicroGpsEntry>, usize), DataError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let mut entries = Vec::new();
    let mut skipped = 0;
    while let Some((line, image)) = lines.next() {
        let (unreliable, image) = match image.strip_prefix("* ") {
            Some(rest) => (true, rest.trim()),
            None => (false, image),
        };
        let Some((mline, mtext)) = lines.next() else {
            return Err(DataError::parse(
                path,
                line + 1,
                "a line of 9 numbers (3x3 transform) after the image path",
                "",
            ));
        };
        let mtext = mtext.strip_prefix("* ").unwrap_or(mtext);
        let mut m = [0.0f64; 9];
        let mut n = 0;
        for tok in mtext
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
        {
            if n == 9 {
                return Err(DataError::parse(
                    path,
                    mline,
                    "exactly 9 numbers (row-major 3x3 transform)",
                    mtext,
                ));
            }
            m[n] = tok.parse().map_err(|_| {
                DataError::parse(path, mline, "9 numbers (row-major 3x3 transform)", mtext)
            })?;
            if !m[n].is_finite() {
                return Err(DataError::NonFinite {
                    path: path.into(),
                    line: mline,
                    field: "transform",
                });
            }
            n += 1;
        }
        if n != 9 {
            return Err(DataError::parse(
                path,
                mline,
                "exactly 9 numbers (row-major 3x3 transform)",
                mtext,
            ));
        }
        if unreliable {
            skipped += 1;
            continue;
        }
        if mirrored(&m) {
            return Err(DataError::parse(
                path,
                mline,
                "a transform that turns and moves the image, not one that mirrors it (its \
                 determinant is negative: a flipped image has no floor pose; check the axes of \
                 the tool that wrote it)",
                mtext,
            ));
        }
        entries.push(MicroGpsEntry {
            image: image.to_owned(),
            transform: m,
            line,
        });
    }
    Ok((entries, skipped))
}

/// Options of [`import_microgps`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicroGpsOptions {
    /// Millimetres per stitched-map pixel.
    pub mm_per_px: f64,
    /// Pixel coordinates the transforms expect.
    pub origin: PixelOrigin,
    /// Timestamps are `i / rate_hz` in file order (the database has no times).
    pub rate_hz: f64,
}

/// What an import did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicroGpsSummary {
    /// Frames written.
    pub frames: usize,
    /// Unreliable (`* `) entries skipped.
    pub skipped: usize,
    /// Median map pixels per image pixel (1 for a pure rigid stitch).
    pub median_scale: f64,
    /// The camera written to `dataset.toml`.
    pub camera: Camera,
}

/// Imports `database.txt` into a dataset folder at `out`: every image (paths relative to the
/// database's folder) converted to 8-bit grey PNG under `images/`, poses in
/// `groundtruth.tum`, and the camera (size of the first image; metres per pixel = the map's
/// times the median transform scale) in `dataset.toml`.
///
/// # Errors
/// Any parse error, [`DataError::Io`] / [`DataError::Image`] for the images, [`DataError::ImageSize`] for
/// an image whose size differs from the first, [`DataError::Parse`] for a degenerate transform.
pub fn import_microgps(
    database: &Path,
    out: &Path,
    opts: &MicroGpsOptions,
) -> Result<MicroGpsSummary, DataError> {
    if !(opts.mm_per_px.is_finite() && opts.mm_per_px > 0.0) {
        return Err(DataError::invalid("--mm-per-px must be finite and > 0"));
    }
    if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0) {
        return Err(DataError::invalid("rate must be finite and > 0 Hz"));
    }
    let text = std::fs::read_to_string(database).map_err(|e| DataError::io(database, e))?;
    let (entries, skipped) = parse_database(database, &text)?;
    let base = database.parent().map_or_else(PathBuf::new, Path::to_owned);
    let Some(first) = entries.first() else {
        return Err(DataError::parse(
            database,
            1,
            "at least one reliable entry",
            "",
        ));
    };
    let first_path = base.join(&first.image);
    let (w, h) = crate::image::image_size(&first_path)?;
    let side = crate::image::MAX_IMAGE_SIDE;
    if w > side || h > side {
        return Err(DataError::ImageTooLarge {
            path: first_path,
            found: (w, h),
            limit: (side, side),
        });
    }
    let mut poses = Vec::with_capacity(entries.len());
    for e in &entries {
        let (pose, scale) = e.pose(w, h, opts.origin, opts.mm_per_px).ok_or_else(|| {
            DataError::parse(
                database,
                e.line + 1,
                "a non-degenerate transform",
                &format!("{:?}", e.transform),
            )
        })?;
        poses.push((pose, scale));
    }
    let mut scales: Vec<f64> = poses.iter().map(|p| p.1).collect();
    scales.sort_by(f64::total_cmp);
    let median_scale = scales[scales.len() / 2];
    let camera = Camera::ideal(w, h, opts.mm_per_px * 1e-3 * median_scale);
    let mut writer = DatasetWriter::create(out, DatasetMeta::new(camera))?;
    for (i, (e, (pose, _))) in entries.iter().zip(&poses).enumerate() {
        let img = crate::image::load_grey_sized(&base.join(&e.image), (w, h))?;
        let rel = DatasetWriter::image_name(i);
        writer.save_image(&rel, &img)?;
        writer.push(i as f64 / opts.rate_hz, &rel, Some(*pose))?;
    }
    let ds = writer.finish()?;
    Ok(MicroGpsSummary {
        frames: ds.len(),
        skipped,
        median_scale,
        camera,
    })
}
