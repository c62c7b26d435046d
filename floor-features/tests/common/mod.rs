//! Seeded procedural floor textures, area-sampled warps and the repeatability / matching
//! metrics, shared by the tests, the `eval` example and the bench.
#![allow(dead_code)]

use floor_features::{Descriptor, Keypoint};

/// SplitMix64: tiny, seeded, the same on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A soft-edged disc: `tone` inside radius `r`, fading over about one pixel.
#[derive(Clone, Copy, Debug)]
struct Blob {
    x: f64,
    y: f64,
    r: f64,
    tone: f64,
}

/// A speckled floor: background plus random discs of several sizes and tones, on an
/// unbounded plane (scene units = pixels of the unwarped image).
#[derive(Clone, Debug)]
pub struct Scene {
    blobs: Vec<Blob>,
    background: f64,
    cell: f64,
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    grid: Vec<Vec<u32>>,
}

const EDGE: f64 = 0.6;

impl Scene {
    /// Discs covering `[x0, x0 + extent) x [y0, y0 + extent)`, `density` discs per 1000 px^2.
    pub fn new(seed: u64, x0: f64, y0: f64, extent: f64, density: f64) -> Self {
        let mut rng = Rng::new(seed);
        let count = (extent * extent * density / 1000.0) as usize;
        let mut blobs = Vec::with_capacity(count);
        for _ in 0..count {
            // Radii log-uniform from 1.2 to 10 px; tones dark and light around the background.
            let r = (rng.range(1.2f64.ln(), 10.0f64.ln())).exp();
            let tone = if rng.uniform() < 0.5 {
                rng.range(10.0, 80.0)
            } else {
                rng.range(170.0, 250.0)
            };
            blobs.push(Blob {
                x: x0 + rng.uniform() * extent,
                y: y0 + rng.uniform() * extent,
                r,
                tone,
            });
        }
        let cell = 16.0;
        let nx = (extent / cell).ceil() as usize + 1;
        let ny = nx;
        let mut grid = vec![Vec::new(); nx * ny];
        for (i, b) in blobs.iter().enumerate() {
            let reach = b.r + EDGE;
            let cx0 = (((b.x - reach - x0) / cell).floor().max(0.0)) as usize;
            let cx1 = ((((b.x + reach - x0) / cell).floor()) as usize).min(nx - 1);
            let cy0 = (((b.y - reach - y0) / cell).floor().max(0.0)) as usize;
            let cy1 = ((((b.y + reach - y0) / cell).floor()) as usize).min(ny - 1);
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    grid[cy * nx + cx].push(i as u32);
                }
            }
        }
        Self {
            blobs,
            background: 120.0,
            cell,
            x0,
            y0,
            nx,
            ny,
            grid,
        }
    }

    /// A scene that covers any similarity warp of a `w x h` image about its centre.
    pub fn for_image(seed: u64, w: usize, h: usize) -> Self {
        let d = ((w * w + h * h) as f64).sqrt() + 64.0;
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        Self::new(seed, cx - d / 2.0, cy - d / 2.0, d, 9.0)
    }

    /// The intensity at scene point `(x, y)`; later discs paint over earlier ones.
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let cx = ((x - self.x0) / self.cell).floor();
        let cy = ((y - self.y0) / self.cell).floor();
        if cx < 0.0 || cy < 0.0 || cx as usize >= self.nx || cy as usize >= self.ny {
            return self.background;
        }
        let mut v = self.background;
        for &i in &self.grid[cy as usize * self.nx + cx as usize] {
            let b = self.blobs[i as usize];
            let d2 = (x - b.x).powi(2) + (y - b.y).powi(2);
            let reach = b.r + EDGE;
            if d2 < reach * reach {
                let a = ((b.r + EDGE - d2.sqrt()) / (2.0 * EDGE)).clamp(0.0, 1.0);
                let a = a * a * (3.0 - 2.0 * a);
                v = v * (1.0 - a) + b.tone * a;
            }
        }
        v
    }
}

/// A similarity about the image centre: image pixel `p` shows scene point
/// `R(angle) (p - c) + c + shift`.
#[derive(Clone, Copy, Debug)]
pub struct Warp {
    pub angle: f64,
    pub shift: (f64, f64),
    pub centre: (f64, f64),
}

impl Warp {
    pub fn identity(w: usize, h: usize) -> Self {
        Self::new(w, h, 0.0, (0.0, 0.0))
    }
    pub fn new(w: usize, h: usize, angle_deg: f64, shift: (f64, f64)) -> Self {
        Self {
            angle: angle_deg.to_radians(),
            shift,
            centre: ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0),
        }
    }
    /// Image pixel to scene point.
    pub fn to_scene(self, x: f64, y: f64) -> (f64, f64) {
        let (c, s) = (self.angle.cos(), self.angle.sin());
        let (dx, dy) = (x - self.centre.0, y - self.centre.1);
        (
            c * dx - s * dy + self.centre.0 + self.shift.0,
            s * dx + c * dy + self.centre.1 + self.shift.1,
        )
    }
    /// Scene point to image pixel.
    pub fn to_image(self, x: f64, y: f64) -> (f64, f64) {
        let (c, s) = (self.angle.cos(), self.angle.sin());
        let (dx, dy) = (
            x - self.centre.0 - self.shift.0,
            y - self.centre.1 - self.shift.1,
        );
        (
            c * dx + s * dy + self.centre.0,
            -s * dx + c * dy + self.centre.1,
        )
    }
}

/// Photometric changes applied after sampling.
#[derive(Clone, Copy, Debug)]
pub struct Photometry {
    pub gain: f64,
    pub offset: f64,
    pub noise_sigma: f64,
    pub blur_sigma: f64,
    pub seed: u64,
}

impl Default for Photometry {
    fn default() -> Self {
        Self {
            gain: 1.0,
            offset: 0.0,
            noise_sigma: 0.0,
            blur_sigma: 0.0,
            seed: 0,
        }
    }
}

/// Renders `scene` through `warp` into a `w x h` u8 image, averaging `ss x ss` samples over
/// each pixel's area (pixel centres at integers), then blur, gain, offset, noise, rounding.
pub fn render(
    scene: &Scene,
    warp: &Warp,
    w: usize,
    h: usize,
    ss: usize,
    ph: &Photometry,
) -> Vec<u8> {
    let mut img = vec![0.0f64; w * h];
    let inv = 1.0 / (ss * ss) as f64;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for j in 0..ss {
                for i in 0..ss {
                    let px = x as f64 - 0.5 + (i as f64 + 0.5) / ss as f64;
                    let py = y as f64 - 0.5 + (j as f64 + 0.5) / ss as f64;
                    let (sx, sy) = warp.to_scene(px, py);
                    acc += scene.at(sx, sy);
                }
            }
            img[y * w + x] = acc * inv;
        }
    }
    if ph.blur_sigma > 0.0 {
        img = gaussian_blur(&img, w, h, ph.blur_sigma);
    }
    let mut rng = Rng::new(ph.seed ^ 0xA5A5_5A5A);
    img.iter()
        .map(|&v| {
            let v = v * ph.gain + ph.offset + ph.noise_sigma * rng.normal();
            v.round().clamp(0.0, 255.0) as u8
        })
        .collect()
}

fn gaussian_blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / sum).collect();
    let clampi = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-r..=r)
                .map(|d| k[(d + r) as usize] * img[y * w + clampi(x as isize + d, w)])
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (-r..=r)
                .map(|d| k[(d + r) as usize] * tmp[clampi(y as isize + d, h) * w + x])
                .sum();
        }
    }
    out
}

/// Position of image-A pixel `(x, y)` in image B, for A rendered with `wa` and B with `wb`.
pub fn a_to_b(wa: &Warp, wb: &Warp, x: f64, y: f64) -> (f64, f64) {
    let (sx, sy) = wa.to_scene(x, y);
    wb.to_image(sx, sy)
}

/// Repeatability, matching score and sub-pixel error of one image pair.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairStats {
    /// A keypoints whose true position lies in B (at least `margin` px inside).
    pub in_overlap: usize,
    /// Of those, how many have a B keypoint within `tol` px of the true position.
    pub repeated: usize,
    /// Mutual nearest-neighbour descriptor matches (A keypoints in the overlap).
    pub mutual: usize,
    /// Of those, how many lie within `tol` px of the true position.
    pub correct: usize,
    /// Sum and list of the position errors of the correct matches (px).
    pub errors_sum: f64,
    pub errors: usize,
    pub errors_sorted: [f64; 0],
}

impl PairStats {
    pub fn repeatability(&self) -> f64 {
        self.repeated as f64 / self.in_overlap.max(1) as f64
    }
    pub fn matching_score(&self) -> f64 {
        self.correct as f64 / self.mutual.max(1) as f64
    }
    pub fn mean_error(&self) -> f64 {
        self.errors_sum / self.errors.max(1) as f64
    }
}

/// Evaluates keypoints and descriptors of A and B against the true warps (tolerance `tol` px).
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    ka: &[Keypoint],
    da: &[Descriptor],
    kb: &[Keypoint],
    db: &[Descriptor],
    wa: &Warp,
    wb: &Warp,
    size_b: (usize, usize),
    tol: f64,
    errors: &mut Vec<f64>,
) -> PairStats {
    let margin = 4.0;
    let mut st = PairStats::default();
    let truth: Vec<(f64, f64)> = ka
        .iter()
        .map(|k| a_to_b(wa, wb, f64::from(k.x), f64::from(k.y)))
        .collect();
    let inside = |p: (f64, f64)| {
        p.0 >= margin
            && p.1 >= margin
            && p.0 <= size_b.0 as f64 - 1.0 - margin
            && p.1 <= size_b.1 as f64 - 1.0 - margin
    };
    let dist = |p: (f64, f64), k: &Keypoint| {
        ((p.0 - f64::from(k.x)).powi(2) + (p.1 - f64::from(k.y)).powi(2)).sqrt()
    };
    for &p in &truth {
        if !inside(p) {
            continue;
        }
        st.in_overlap += 1;
        if kb.iter().any(|k| dist(p, k) <= tol) {
            st.repeated += 1;
        }
    }
    let nn = |d: &Descriptor, set: &[Descriptor]| {
        set.iter()
            .enumerate()
            .min_by_key(|(i, e)| (d.distance_squared(e), *i))
            .map(|(i, _)| i)
    };
    for (i, d) in da.iter().enumerate() {
        if !inside(truth[i]) {
            continue;
        }
        let Some(j) = nn(d, db) else { continue };
        if nn(&db[j], da) != Some(i) {
            continue;
        }
        st.mutual += 1;
        let e = dist(truth[i], &kb[j]);
        if e <= tol {
            st.correct += 1;
            st.errors_sum += e;
            st.errors += 1;
            errors.push(e);
        }
    }
    st
}

/// Median of a list (sorted in place); 0 for an empty list.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
