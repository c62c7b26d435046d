//! Capture effects that vary from frame to frame: a per-set description of their ranges
//! ([`Capture`]), one frame's draw from it ([`FrameCapture`]), the image-space effects
//! (debris, illumination gradient, hot spot, JPEG) and the exact ground truth of a frame
//! taken through a tilted or raised camera ([`captured_truth`]).
//!
//! **Ground truth.** A frame is rendered at the nominal camera pose (the nadir, as always)
//! through the perturbed mount. Its truth is what a perfectly calibrated *nominal* camera
//! would measure: the position is the floor point the perturbed camera sees at the
//! reference pixel (the pixel where the nominal camera sees its nadir: the image centre for
//! a level camera), not the nadir, and the yaw is the local rotation there: the rotation of
//! the polar decomposition of the Jacobian of "nominal floor offset -> perturbed floor
//! offset" at that point. An unperturbed frame's truth is its pose, exactly.

use std::fmt;
use std::str::FromStr;

use floor_graph::{Camera, Lens, Mount};
use image::GrayImage;

use super::noise::{HashStream, gradient_noise, mix64};
use crate::{DataError, Pose2};

/// Focal length, in image widths, of the pinhole a lens-less set is rendered through when
/// its frames are tilted or raised: 1.2 x width, principal point at the image centre.
pub const DEFAULT_FOCAL_WIDTHS: f64 = 1.2;

/// Per-set capture effects: the largest per-frame value of each, drawn anew for every frame
/// (see [`Capture::draw`]). [`Capture::NONE`] is the ideal capture (no effect).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capture {
    /// Tilt, degrees: roll and pitch are each uniform in `+-tilt_deg`, added to the mount's.
    pub tilt_deg: f64,
    /// Height change, a fraction: the camera is uniform in `+-height_change` higher or lower
    /// than calibrated, so the scale changes by as much.
    pub height_change: f64,
    /// Linear motion blur, pixels: length uniform in `[0, blur_px]`, direction uniform.
    pub blur_px: f64,
    /// Illumination gradient: the irradiance is multiplied by `1 + a t`, `t` in `[-1, 1]`
    /// across the frame along a random direction, `a` uniform in `+-gradient`.
    pub gradient: f64,
    /// Specular hot spot: a Gaussian highlight at a random position, of radius 10 % to 35 %
    /// of the image width, peak uniform in `[0, hot_spot]` of full scale, added before
    /// gain, noise and clipping.
    pub hot_spot: f64,
    /// JPEG compression: the 8-bit frame is encoded at a quality uniform in `[lo, hi]` and
    /// decoded back; `None` for none.
    pub jpeg: Option<(u8, u8)>,
    /// Debris: irregular dark or light blobs covering a fraction uniform in `[0, debris]` of
    /// the view.
    pub debris: f64,
}

impl Default for Capture {
    fn default() -> Self {
        Self::NONE
    }
}

impl Capture {
    /// No capture effect: frames are rendered exactly as without a capture.
    pub const NONE: Self = Self {
        tilt_deg: 0.0,
        height_change: 0.0,
        blur_px: 0.0,
        gradient: 0.0,
        hot_spot: 0.0,
        jpeg: None,
        debris: 0.0,
    };

    /// What a decent robot camera sees: tilt up to 0.5 degrees, height within 1 %, motion
    /// blur up to 2 px, an illumination gradient up to +-15 %, a hot spot up to 10 % of full
    /// scale, JPEG quality 80-95 and debris over up to 3 % of the view.
    pub const MODERATE: Self = Self {
        tilt_deg: 0.5,
        height_change: 0.01,
        blur_px: 2.0,
        gradient: 0.15,
        hot_spot: 0.1,
        jpeg: Some((80, 95)),
        debris: 0.03,
    };

    /// Whether no effect is on (every frame is rendered as without a capture).
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Whether frames may be tilted or raised (they then need a perspective camera).
    pub fn is_geometric(&self) -> bool {
        self.tilt_deg != 0.0 || self.height_change != 0.0
    }

    /// Checks every range.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] naming the first value out of range and its range.
    pub fn validate(&self) -> Result<(), DataError> {
        let check = |key: &str, v: f64, ok: bool, range: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(DataError::invalid(format!(
                    "capture {key}={v}: expected {range}"
                )))
            }
        };
        let t = self.tilt_deg;
        check("tilt", t, (0.0..10.0).contains(&t), "degrees in [0, 10)")?;
        let h = self.height_change;
        check(
            "height",
            h,
            (0.0..0.2).contains(&h),
            "a fraction in [0, 0.2)",
        )?;
        let b = self.blur_px;
        check("blur", b, (0.0..=50.0).contains(&b), "pixels in [0, 50]")?;
        let g = self.gradient;
        check(
            "gradient",
            g,
            (0.0..0.9).contains(&g),
            "a fraction in [0, 0.9)",
        )?;
        let s = self.hot_spot;
        check(
            "hotspot",
            s,
            (0.0..=1.0).contains(&s),
            "a fraction of full scale in [0, 1]",
        )?;
        let d = self.debris;
        check(
            "debris",
            d,
            (0.0..0.9).contains(&d),
            "a fraction in [0, 0.9)",
        )?;
        if let Some((lo, hi)) = self.jpeg
            && !(1 <= lo && lo <= hi && hi <= 100)
        {
            return Err(DataError::invalid(format!(
                "capture jpeg={lo}-{hi}: expected qualities LO-HI with 1 <= LO <= HI <= 100"
            )));
        }
        Ok(())
    }

    /// Frame `index`'s draw for a run seeded with `seed`: a pure function of both (see
    /// [`FrameCapture`]), so the output does not depend on threads. Every value is drawn in
    /// a fixed order whatever is on, so turning one effect on does not change another's draw.
    pub fn draw(&self, seed: u64, index: usize, width: u32, height: u32) -> FrameCapture {
        let mut r = HashStream::new(mix64(super::frame_seed(seed, index) ^ CAPTURE_SALT));
        let tilt = self.tilt_deg.to_radians();
        let roll = r.range(-tilt, tilt);
        let pitch = r.range(-tilt, tilt);
        let height_change = r.range(-self.height_change, self.height_change);
        let blur_len = r.range(0.0, self.blur_px);
        let blur_dir = r.range(0.0, core::f64::consts::TAU);
        let gradient = r.range(-self.gradient, self.gradient);
        let gradient_dir = r.range(0.0, core::f64::consts::TAU);
        let (w, h) = (f64::from(width), f64::from(height));
        let spot_centre = [r.range(0.0, w), r.range(0.0, h)];
        let spot_radius = r.range(0.10, 0.35) * w;
        let spot_peak = r.range(0.0, self.hot_spot);
        let q = r.unit();
        let jpeg_quality = self.jpeg.map(|(lo, hi)| {
            let span = f64::from(hi - lo) + 1.0;
            (lo as f64 + (q * span).floor()).min(f64::from(hi)) as u8
        });
        let debris = r.range(0.0, self.debris);
        let debris_seed = r.next_u64();
        // `range(-0, 0)` gives -0.0; keep zero draws plain zeros.
        let z = |v: f64| if v == 0.0 { 0.0 } else { v };
        FrameCapture {
            roll: z(roll),
            pitch: z(pitch),
            height_change: z(height_change),
            blur: [blur_len * blur_dir.cos(), blur_len * blur_dir.sin()].map(z),
            gradient: z(gradient),
            gradient_dir,
            spot_centre,
            spot_radius,
            spot_peak,
            jpeg_quality,
            debris,
            debris_seed,
        }
    }
}

impl fmt::Display for Capture {
    /// The spec [`Capture::from_str`] reads back: `none`, or the effects that are on, e.g.
    /// `tilt=1.5,height=0.02,jpeg=55-95`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_none() {
            return f.write_str("none");
        }
        let mut parts = Vec::new();
        for (key, v) in [
            ("tilt", self.tilt_deg),
            ("height", self.height_change),
            ("blur", self.blur_px),
            ("gradient", self.gradient),
            ("hotspot", self.hot_spot),
        ] {
            if v != 0.0 {
                parts.push(format!("{key}={v}"));
            }
        }
        if let Some((lo, hi)) = self.jpeg {
            parts.push(format!("jpeg={lo}-{hi}"));
        }
        if self.debris != 0.0 {
            parts.push(format!("debris={}", self.debris));
        }
        f.write_str(&parts.join(","))
    }
}

/// Mixed into a frame's seed for its capture draw, so that draw is independent of the other
/// per-frame streams of the same seed (the frame's noise).
const CAPTURE_SALT: u64 = 0xC0A7_0E55_F00D;

/// The keys of a capture spec and what each takes.
const SPEC_KEYS: &str = "tilt=DEG (< 10), height=FRACTION (< 0.2), blur=PX (<= 50), \
     gradient=FRACTION (< 0.9), hotspot=FRACTION (<= 1), jpeg=LO-HI or Q (1..=100), \
     debris=FRACTION (< 0.9), or a preset: none, moderate";

impl FromStr for Capture {
    type Err = DataError;

    /// Reads a spec: comma-separated `key=value` items and presets (`none`, `moderate`),
    /// applied left to right, e.g. `moderate,blur=5` or `tilt=1.5,jpeg=55-95`. Keys not named
    /// are 0 (off) unless a preset set them.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] naming the item, and the key's accepted range.
    fn from_str(spec: &str) -> Result<Self, DataError> {
        let mut c = Self::NONE;
        if spec.trim().is_empty() {
            return Err(DataError::invalid(format!(
                "capture spec is empty: expected comma-separated {SPEC_KEYS}"
            )));
        }
        for item in spec.split(',').map(str::trim) {
            let Some((key, value)) = item.split_once('=') else {
                c = match item {
                    "none" => Self::NONE,
                    "moderate" => Self::MODERATE,
                    _ => {
                        return Err(DataError::invalid(format!(
                            "capture spec item {item:?}: expected {SPEC_KEYS}"
                        )));
                    }
                };
                continue;
            };
            let (key, value) = (key.trim(), value.trim());
            let number = |range: &str| {
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        DataError::invalid(format!("capture {key}={value:?}: expected {range}"))
                    })
            };
            match key {
                "tilt" => c.tilt_deg = number("degrees in [0, 10)")?,
                "height" => c.height_change = number("a fraction in [0, 0.2)")?,
                "blur" => c.blur_px = number("pixels in [0, 50]")?,
                "gradient" => c.gradient = number("a fraction in [0, 0.9)")?,
                "hotspot" => c.hot_spot = number("a fraction of full scale in [0, 1]")?,
                "debris" => c.debris = number("a fraction in [0, 0.9)")?,
                "jpeg" => {
                    let bad = || {
                        DataError::invalid(format!(
                            "capture jpeg={value:?}: expected a quality Q or a range LO-HI, \
                             1 <= LO <= HI <= 100, or \"off\""
                        ))
                    };
                    c.jpeg = if value == "off" {
                        None
                    } else {
                        let (lo, hi) = value.split_once('-').unwrap_or((value, value));
                        let lo: u8 = lo.trim().parse().map_err(|_| bad())?;
                        let hi: u8 = hi.trim().parse().map_err(|_| bad())?;
                        if !(1 <= lo && lo <= hi && hi <= 100) {
                            return Err(bad());
                        }
                        Some((lo, hi))
                    };
                }
                _ => {
                    return Err(DataError::invalid(format!(
                        "capture key {key:?} unknown: expected {SPEC_KEYS}"
                    )));
                }
            }
        }
        c.validate()?;
        Ok(c)
    }
}

/// One frame's capture effects, drawn from a [`Capture`] by [`Capture::draw`];
/// [`FrameCapture::NONE`] changes nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCapture {
    /// Roll added to the mount's, radians.
    pub roll: f64,
    /// Pitch added to the mount's, radians.
    pub pitch: f64,
    /// The camera is `1 + height_change` times as high as calibrated.
    pub height_change: f64,
    /// Linear motion blur over the exposure, pixels `(u, v)`, centred on the frame's pose.
    pub blur: [f64; 2],
    /// Illumination gradient amplitude (`1 + a t`, `t` in `[-1, 1]` across the frame).
    pub gradient: f64,
    /// Direction of the gradient in the image, radians from `+u` towards `+v`.
    pub gradient_dir: f64,
    /// Hot spot centre, pixels.
    pub spot_centre: [f64; 2],
    /// Hot spot radius (Gaussian sigma), pixels.
    pub spot_radius: f64,
    /// Hot spot peak, fraction of full scale (0 = none).
    pub spot_peak: f64,
    /// JPEG quality, if the frame is compressed.
    pub jpeg_quality: Option<u8>,
    /// Fraction of the view covered by debris.
    pub debris: f64,
    /// Seed of the debris's shapes and tones.
    pub debris_seed: u64,
}

impl FrameCapture {
    /// No effect.
    pub const NONE: Self = Self {
        roll: 0.0,
        pitch: 0.0,
        height_change: 0.0,
        blur: [0.0, 0.0],
        gradient: 0.0,
        gradient_dir: 0.0,
        spot_centre: [0.0, 0.0],
        spot_radius: 1.0,
        spot_peak: 0.0,
        jpeg_quality: None,
        debris: 0.0,
        debris_seed: 0,
    };

    /// Whether the frame is tilted or raised.
    pub fn is_geometric(&self) -> bool {
        self.roll != 0.0 || self.pitch != 0.0 || self.height_change != 0.0
    }

    /// The perturbed mount: `nominal` tilted by this frame's roll and pitch and raised by its
    /// height change.
    pub fn mount(&self, nominal: &Mount) -> Mount {
        Mount {
            height: nominal.height * (1.0 + self.height_change),
            roll: nominal.roll + self.roll,
            pitch: nominal.pitch + self.pitch,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), DataError> {
        let finite = [
            self.roll,
            self.pitch,
            self.height_change,
            self.blur[0],
            self.blur[1],
            self.gradient,
            self.gradient_dir,
            self.spot_centre[0],
            self.spot_centre[1],
            self.spot_radius,
            self.spot_peak,
            self.debris,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite
            || self.height_change <= -0.5
            || self.spot_radius <= 0.0
            || self.gradient.abs() >= 1.0
            || !(0.0..0.95).contains(&self.debris)
            || self.jpeg_quality.is_some_and(|q| !(1..=100).contains(&q))
        {
            return Err(DataError::invalid(
                "frame capture: values must be finite, height change > -0.5, |gradient| < 1, \
                 spot radius > 0, debris in [0, 0.95), JPEG quality 1..=100",
            ));
        }
        Ok(())
    }

    /// Applies debris, the illumination gradient and the hot spot to a noiseless irradiance
    /// image (`w x h`, full scale 1.0), in that order: debris lies on the floor and is lit
    /// like it.
    pub(crate) fn apply_light(&self, img: &mut [f32], w: usize, h: usize) {
        if self.debris > 0.0 {
            debris(img, w, h, self.debris, self.debris_seed);
        }
        let (cu, cv) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        if self.gradient != 0.0 {
            let (s, c) = self.gradient_dir.sin_cos();
            let half = (cu * c).abs() + (cv * s).abs();
            let half = if half > 0.0 { half } else { 1.0 };
            for v in 0..h {
                for u in 0..w {
                    let t = ((u as f64 - cu) * c + (v as f64 - cv) * s) / half;
                    img[v * w + u] *= (1.0 + self.gradient * t) as f32;
                }
            }
        }
        if self.spot_peak > 0.0 {
            let k = -0.5 / (self.spot_radius * self.spot_radius);
            let [su, sv] = self.spot_centre;
            for v in 0..h {
                for u in 0..w {
                    let d2 = (u as f64 - su).powi(2) + (v as f64 - sv).powi(2);
                    img[v * w + u] += (self.spot_peak * (k * d2).exp()) as f32;
                }
            }
        }
    }

    /// JPEG-compresses an 8-bit frame at this frame's quality, if any, and decodes it back.
    pub(crate) fn apply_jpeg(&self, img: GrayImage) -> Result<GrayImage, DataError> {
        let Some(q) = self.jpeg_quality else {
            return Ok(img);
        };
        let mut buf = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q)
            .encode_image(&img)
            .map_err(|e| DataError::invalid(format!("JPEG encoding at quality {q}: {e}")))?;
        let decoded = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)
            .map_err(|e| DataError::invalid(format!("JPEG decoding: {e}")))?;
        Ok(decoded.to_luma8())
    }
}

/// Irregular debris blobs over a fraction `fraction` of the `w x h` image: 1 to 6 blobs with
/// wavy outlines (three harmonics), each dark (0.04..0.2) or light (0.75..0.95) with a faint
/// texture, a one-pixel soft edge; the outline level is the quantile that covers exactly
/// `fraction` of the pixels.
fn debris(img: &mut [f32], w: usize, h: usize, fraction: f64, seed: u64) {
    struct Blob {
        c: [f64; 2],
        r: f64,
        aspect: f64,
        cos: f64,
        sin: f64,
        harmonics: [(f64, f64); 3],
        tone: f64,
    }
    let n = w * h;
    if n == 0 {
        return;
    }
    let mut rs = HashStream::new(seed);
    let count = 1 + (rs.unit() * 6.0) as usize;
    let r0 = (fraction * n as f64 / (core::f64::consts::PI * count as f64)).sqrt();
    let blobs: Vec<Blob> = (0..count)
        .map(|_| {
            let angle = rs.range(0.0, core::f64::consts::PI);
            Blob {
                c: [rs.range(0.0, w as f64), rs.range(0.0, h as f64)],
                r: r0 * rs.range(0.6, 1.4),
                aspect: rs.range(1.0, 2.5),
                cos: angle.cos(),
                sin: angle.sin(),
                harmonics: [(); 3].map(|_| (rs.range(0.0, 0.25), rs.range(0.0, 6.3))),
                tone: if rs.unit() < 0.5 {
                    rs.range(0.04, 0.2)
                } else {
                    rs.range(0.75, 0.95)
                },
            }
        })
        .collect();
    // Each pixel's level (distance over the wavy outline radius) and nearest blob.
    let mut level = vec![0f64; n];
    let mut owner = vec![0u8; n];
    for v in 0..h {
        for u in 0..w {
            let mut best = (f64::MAX, 0usize);
            for (i, b) in blobs.iter().enumerate() {
                let (du, dv) = (u as f64 - b.c[0], v as f64 - b.c[1]);
                let (a, c) = (du * b.cos + dv * b.sin, -du * b.sin + dv * b.cos);
                let (a, c) = (a / b.aspect.sqrt(), c * b.aspect.sqrt());
                let theta = c.atan2(a);
                let wave: f64 = b
                    .harmonics
                    .iter()
                    .enumerate()
                    .map(|(k, (amp, phase))| amp * ((k as f64 + 2.0) * theta + phase).cos())
                    .sum();
                let l = a.hypot(c) / (b.r * (1.0 + wave));
                if l < best.0 {
                    best = (l, i);
                }
            }
            level[v * w + u] = best.0;
            owner[v * w + u] = best.1 as u8;
        }
    }
    let k = ((fraction * n as f64).round() as usize).min(n);
    if k == 0 {
        return;
    }
    let mut sorted = level.clone();
    let (_, kth, _) = sorted.select_nth_unstable_by(k - 1, f64::total_cmp);
    let threshold = *kth;
    for (p, (&l, &o)) in level.iter().zip(&owner).enumerate() {
        let b = &blobs[usize::from(o)];
        // About one pixel of soft edge: the level changes by 1 / r per pixel.
        let alpha = ((threshold - l) * b.r + 0.5).clamp(0.0, 1.0);
        if alpha > 0.0 {
            let (u, v) = ((p % w) as f64, (p / w) as f64);
            let grain = 0.04 * gradient_noise(seed, u64::from(o), u / 3.0, v / 3.0);
            let value = (b.tone + grain).clamp(0.0, 1.0);
            img[p] = (f64::from(img[p]) * (1.0 - alpha) + value * alpha) as f32;
        }
    }
}

/// The nominal camera's stand-in lens for a lens-less set whose frames are tilted or
/// raised: a pinhole of [`DEFAULT_FOCAL_WIDTHS`] x width at the image centre, at the height
/// that gives the camera's scale. Level, it sees exactly what the ideal camera sees.
pub fn default_optics(width: u32, height: u32, metres_per_pixel: f64) -> (Lens, Mount) {
    let f = DEFAULT_FOCAL_WIDTHS * f64::from(width);
    let [cx, cy] = Camera::ideal(width, height, metres_per_pixel).centre();
    (
        Lens::pinhole(f, f, cx, cy),
        Mount {
            height: f * metres_per_pixel,
            roll: 0.0,
            pitch: 0.0,
        },
    )
}

/// The ground-truth camera pose of a frame rendered at `pose` through `perturbed`, as a
/// perfectly calibrated `nominal` camera would measure it (see the module docs): the floor
/// point `perturbed` sees at the pixel where `nominal` sees its nadir, and `pose`'s yaw plus
/// the local rotation there, `atan2(J10 - J01, J00 + J11)` of the Jacobian `J` of
/// `q -> perturbed.pixel_to_floor(nominal.floor_to_pixel(q))` at `q = 0` (`q` a nominal
/// floor offset, i.e. a rectified pixel position as `(u, -v)`), by central differences of
/// one pixel.
///
/// # Errors
/// [`DataError::InvalidArgument`] where a camera model does not invert near the reference pixel.
pub fn captured_truth(
    nominal: &Camera,
    perturbed: &Camera,
    pose: &Pose2,
) -> Result<Pose2, DataError> {
    let g = |q: [f64; 2]| {
        nominal
            .floor_to_pixel(q)
            .and_then(|uv| perturbed.pixel_to_floor(uv))
            .ok_or_else(|| {
                DataError::invalid("capture: the camera does not see its reference pixel")
            })
    };
    let o = g([0.0, 0.0])?;
    let s = nominal.metres_per_pixel;
    let (xp, xm) = (g([s, 0.0])?, g([-s, 0.0])?);
    let (yp, ym) = (g([0.0, s])?, g([0.0, -s])?);
    // Columns of J: d g / d q_x and d g / d q_y (the common 1 / 2s factor cancels).
    let j00 = xp[0] - xm[0];
    let j10 = xp[1] - xm[1];
    let j01 = yp[0] - ym[0];
    let j11 = yp[1] - ym[1];
    let angle = (j10 - j01).atan2(j00 + j11);
    let p = pose.transform_point(o);
    Ok(Pose2::new(p[0], p[1], pose.yaw + angle))
}
