//! A picture of a surveyed floor: the frames stitched at their estimated poses (downsampled),
//! with the survey path, the loop closures, the worst pairs and a scale bar drawn over it.

use floor_graph::Pose2;
use floor_io::{Camera, Dataset};
use image::{Rgb, RgbImage};
use rayon::prelude::*;

use crate::{LinkKind, Survey, SurveyError};

/// How the mosaic is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MosaicOptions {
    /// Floor size of one mosaic pixel, as a multiple of the camera's metres per pixel.
    pub downsample: u32,
    /// The longest side, pixels; the downsampling grows until the mosaic fits.
    pub max_side: u32,
}

impl Default for MosaicOptions {
    /// Four camera pixels per mosaic pixel, at most 4000 pixels a side.
    fn default() -> Self {
        Self {
            downsample: 4,
            max_side: 4000,
        }
    }
}

/// What the mosaic shows, besides the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MosaicInfo {
    /// Metres per mosaic pixel.
    pub metres_per_pixel: f64,
    /// Length of the scale bar, metres.
    pub scale_bar_m: f64,
    /// Width and height, pixels.
    pub size: (u32, u32),
}

const PATH: Rgb<u8> = Rgb([220, 30, 30]);
const LOOP: Rgb<u8> = Rgb([40, 110, 230]);
const WORST: Rgb<u8> = Rgb([255, 150, 0]);

/// One frame, box-filtered by `k` and resampled into the mosaic's pixels it covers:
/// `(x0, y0, w, h, values, weights)`.
type Patch = (i64, i64, usize, usize, Vec<f32>, Vec<f32>);

/// Renders the mosaic of `survey` over the frames of `dataset`.
///
/// # Errors
/// [`SurveyError::Io`] if a posed frame's image cannot be read;
/// [`SurveyError::BadConfig`] for a zero downsampling or side, or no posed frame.
pub fn mosaic(
    dataset: &Dataset,
    survey: &Survey,
    options: &MosaicOptions,
) -> Result<(RgbImage, MosaicInfo), SurveyError> {
    if options.downsample == 0 || options.max_side < 16 {
        return Err(SurveyError::BadConfig(
            "mosaic downsampling must be >= 1 and its side >= 16 px",
        ));
    }
    let camera = dataset.meta().camera;
    let posed: Vec<(usize, Pose2)> = survey
        .poses
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .collect();
    if posed.is_empty() {
        return Err(SurveyError::BadConfig("the survey posed no frame"));
    }
    let mut bounds = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for (_, p) in &posed {
        for c in camera.footprint_corners(p) {
            bounds = [
                bounds[0].min(c[0]),
                bounds[1].min(c[1]),
                bounds[2].max(c[0]),
                bounds[3].max(c[1]),
            ];
        }
    }
    let span = (bounds[2] - bounds[0]).max(bounds[3] - bounds[1]);
    // The smallest downsampling at least the asked one that fits `max_side`.
    let needed = (span / (camera.metres_per_pixel * f64::from(options.max_side))).ceil();
    if !(needed.is_finite() && needed < 1e6) {
        return Err(SurveyError::BadConfig(
            "the survey's poses span too large an area for a mosaic",
        ));
    }
    let k = options.downsample.max(needed as u32);
    let mpp = f64::from(k) * camera.metres_per_pixel;
    let width = (((bounds[2] - bounds[0]) / mpp).ceil() as u32).max(1);
    let height = (((bounds[3] - bounds[1]) / mpp).ceil() as u32).max(1);
    // Mosaic pixel (c, r) has its centre at (x0 + (c + 0.5) mpp, y1 - (r + 0.5) mpp).
    let to_px = |p: [f64; 2]| {
        [
            (p[0] - bounds[0]) / mpp - 0.5,
            (bounds[3] - p[1]) / mpp - 0.5,
        ]
    };
    let patches: Vec<Result<Patch, SurveyError>> = posed
        .par_iter()
        .map(|&(i, pose)| {
            let image = dataset.load_image(i)?;
            Ok(patch(
                &camera,
                &image,
                &pose,
                k,
                &to_px,
                mpp,
                [bounds[0], bounds[3]],
            ))
        })
        .collect();
    let (w, h) = (width as usize, height as usize);
    let mut sum = vec![0.0f32; w * h];
    let mut weight = vec![0.0f32; w * h];
    for p in patches {
        let (x0, y0, pw, ph, values, weights) = p?;
        for r in 0..ph {
            let y = y0 + r as i64;
            if y < 0 || y >= h as i64 {
                continue;
            }
            for c in 0..pw {
                let x = x0 + c as i64;
                if x < 0 || x >= w as i64 {
                    continue;
                }
                let (src, dst) = (r * pw + c, y as usize * w + x as usize);
                sum[dst] += values[src] * weights[src];
                weight[dst] += weights[src];
            }
        }
    }
    let mut out = RgbImage::from_fn(width, height, |x, y| {
        let i = y as usize * w + x as usize;
        let v = if weight[i] > 0.0 {
            sum[i] / weight[i]
        } else {
            255.0
        };
        let g = v.clamp(0.0, 255.0) as u8;
        Rgb([g, g, g])
    });
    let centre = |p: &Pose2| to_px([p.x, p.y]);
    for link in &survey.links {
        if link.kind != LinkKind::Sequential
            && let (Some(a), Some(b)) = (survey.poses[link.from], survey.poses[link.to])
        {
            line_alpha(&mut out, centre(&a), centre(&b), 0, LOOP, 0.15);
        }
    }
    // The drive, where it was not interrupted by dropped frames.
    for pair in posed.windows(2).filter(|p| p[1].0 - p[0].0 <= 3) {
        line(&mut out, centre(&pair[0].1), centre(&pair[1].1), 1, PATH);
    }
    for worst in survey.report.worst_pairs.iter().take(5) {
        if let (Some(a), Some(b)) = (survey.poses[worst.from], survey.poses[worst.to]) {
            line(&mut out, centre(&a), centre(&b), 2, WORST);
        }
    }
    let scale_bar_m = scale_bar(&mut out, mpp);
    Ok((
        out,
        MosaicInfo {
            metres_per_pixel: mpp,
            scale_bar_m,
            size: (width, height),
        },
    ))
}

fn patch(
    camera: &Camera,
    image: &floor_io::GrayImage,
    pose: &Pose2,
    k: u32,
    to_px: &dyn Fn([f64; 2]) -> [f64; 2],
    mpp: f64,
    origin: [f64; 2],
) -> Patch {
    // Box filter by k: the frame at the mosaic's resolution.
    let (iw, ih) = image.dimensions();
    let (sw, sh) = ((iw / k).max(1) as usize, (ih / k).max(1) as usize);
    let mut small = vec![0.0f32; sw * sh];
    for (r, row) in small.chunks_mut(sw).enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let mut acc = 0.0f32;
            for dy in 0..k {
                for dx in 0..k {
                    let (x, y) = (c as u32 * k + dx, r as u32 * k + dy);
                    acc += f32::from(image.get_pixel(x.min(iw - 1), y.min(ih - 1)).0[0]);
                }
            }
            *v = acc / (k * k) as f32;
        }
    }
    let corners = camera.footprint_corners(pose).map(to_px);
    let x0 = corners
        .iter()
        .map(|c| c[0])
        .fold(f64::INFINITY, f64::min)
        .floor() as i64;
    let y0 = corners
        .iter()
        .map(|c| c[1])
        .fold(f64::INFINITY, f64::min)
        .floor() as i64;
    let x1 = corners
        .iter()
        .map(|c| c[0])
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64;
    let y1 = corners
        .iter()
        .map(|c| c[1])
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64;
    let (pw, ph) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    let mut values = vec![0.0f32; pw * ph];
    let mut weights = vec![0.0f32; pw * ph];
    let kf = f64::from(k);
    for r in 0..ph {
        for c in 0..pw {
            let (mx, my) = (x0 + c as i64, y0 + r as i64);
            let world = [
                origin[0] + (mx as f64 + 0.5) * mpp,
                origin[1] - (my as f64 + 0.5) * mpp,
            ];
            let Some([u, v]) = camera.world_to_pixel(pose, world) else {
                continue;
            };
            // In the box-filtered frame.
            let (su, sv) = ((u + 0.5) / kf - 0.5, (v + 0.5) / kf - 0.5);
            if su < 0.0 || sv < 0.0 || su > (sw - 1) as f64 || sv > (sh - 1) as f64 {
                continue;
            }
            let (cu, cv) = (su.floor() as usize, sv.floor() as usize);
            let (fu, fv) = ((su - cu as f64) as f32, (sv - cv as f64) as f32);
            let at = |x: usize, y: usize| small[y.min(sh - 1) * sw + x.min(sw - 1)];
            let top = at(cu, cv) * (1.0 - fu) + at(cu + 1, cv) * fu;
            let bottom = at(cu, cv + 1) * (1.0 - fu) + at(cu + 1, cv + 1) * fu;
            // Feathered towards the frame's border, so seams blend.
            let edge = su
                .min(sv)
                .min((sw - 1) as f64 - su)
                .min((sh - 1) as f64 - sv);
            values[r * pw + c] = top * (1.0 - fv) + bottom * fv;
            weights[r * pw + c] = (edge as f32 + 0.5).min(8.0);
        }
    }
    (x0, y0, pw, ph, values, weights)
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    blend(img, x, y, colour, 1.0);
}

/// `alpha` of `colour` over the pixel.
fn blend(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>, alpha: f32) {
    if x >= 0 && y >= 0 && x < i64::from(img.width()) && y < i64::from(img.height()) {
        let p = img.get_pixel_mut(x as u32, y as u32);
        for (c, &v) in p.0.iter_mut().zip(&colour.0) {
            *c = (f32::from(*c) * (1.0 - alpha) + f32::from(v) * alpha).round() as u8;
        }
    }
}

/// A line from `a` to `b` (mosaic pixels), `half` pixels either side of its centre.
fn line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], half: i64, colour: Rgb<u8>) {
    line_alpha(img, a, b, half, colour, 1.0);
}

/// [`line`], `alpha` over what is there.
fn line_alpha(
    img: &mut RgbImage,
    a: [f64; 2],
    b: [f64; 2],
    half: i64,
    colour: Rgb<u8>,
    alpha: f32,
) {
    let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (
            (a[0] + t * (b[0] - a[0])).round() as i64,
            (a[1] + t * (b[1] - a[1])).round() as i64,
        );
        for dy in -half..=half {
            for dx in -half..=half {
                blend(img, x + dx, y + dy, colour, alpha);
            }
        }
    }
}

/// 3 x 5 digits, then `c`, `m`: one row of three bits each, top first.
const GLYPHS: [[u8; 5]; 12] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
    [0, 7, 4, 4, 7],
    [0, 7, 7, 5, 5],
];

fn text(img: &mut RgbImage, s: &str, x: i64, y: i64, px: i64) {
    for (n, ch) in s.chars().enumerate() {
        let glyph = match ch {
            '0'..='9' => GLYPHS[ch as usize - '0' as usize],
            'c' => GLYPHS[10],
            'm' => GLYPHS[11],
            _ => continue,
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..px {
                        for dx in 0..px {
                            put(
                                img,
                                x + (n as i64 * 4 + col) * px + dx,
                                y + row as i64 * px + dy,
                                Rgb([0, 0, 0]),
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Draws the longest round scale bar that fits a quarter of the width, bottom left, with its
/// length written above it; returns its length in metres.
fn scale_bar(img: &mut RgbImage, mpp: f64) -> f64 {
    let quarter = f64::from(img.width()) / 4.0 * mpp;
    let choices = [
        (1.0, "1m"),
        (0.5, "50cm"),
        (0.1, "10cm"),
        (0.05, "5cm"),
        (0.01, "1cm"),
        (0.005, "5mm"),
        (0.001, "1mm"),
    ];
    let (len, label) = choices
        .into_iter()
        .find(|(m, _)| *m <= quarter)
        .unwrap_or((0.001, "1mm"));
    let px = (len / mpp).round() as i64;
    let h = i64::from(img.height());
    let glyph = (h / 150).clamp(1, 6);
    let (x0, y0) = (10, h - 10 - 2 * glyph);
    for y in y0..y0 + 2 * glyph {
        for x in x0..x0 + px {
            put(img, x, y, Rgb([0, 0, 0]));
        }
    }
    text(img, label, x0, y0 - 7 * glyph, glyph);
    len
}
