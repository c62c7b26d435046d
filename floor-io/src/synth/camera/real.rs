//! Where each sample of a real camera (lens distortion, tilt, height) falls on the floor: a
//! homography for a distortion-free lens, a cubic grid of the model for a distorted one, or
//! the model at every sample.

use floor_graph::{Camera, Lens, Mount};

use crate::DataError;

/// Grid spacing, pixels, of [`RealMap::Grid`].
pub(super) const GRID_STEP: usize = 8;

/// The largest error, pixels, that [`RealMap::Grid`] may make at the centre of a grid cell
/// (where cubic interpolation errs most); a lens the grid fits worse is rendered through
/// [`RealMap::Exact`].
const GRID_TOLERANCE_PX: f64 = 2e-5;

/// An affine map of the plane, `[x, y] -> a [x, y, 1]`.
pub(super) type Affine = [[f64; 3]; 2];

#[inline]
fn affine(a: &Affine, p: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * p[0] + a[0][1] * p[1] + a[0][2],
        a[1][0] * p[0] + a[1][1] * p[1] + a[1][2],
    ]
}

/// The weights of cubic Lagrange interpolation on the nodes `-1, 0, 1, 2` at `t`.
#[inline]
fn cubic_weights(t: f64) -> [f64; 4] {
    let (a, b, c, d) = (t + 1.0, t, t - 1.0, t - 2.0);
    [
        -b * c * d / 6.0,
        a * c * d / 2.0,
        -a * b * d / 2.0,
        a * b * c / 6.0,
    ]
}

/// The coefficients `c0 + c1 t + c2 t^2 + c3 t^3` of cubic Lagrange interpolation of the
/// values `f` at the nodes `-1, 0, 1, 2`.
#[inline]
fn cubic_coefficients(f: [f64; 4]) -> [f64; 4] {
    [
        f[1],
        -f[0] / 3.0 - f[1] / 2.0 + f[2] - f[3] / 6.0,
        (f[0] + f[2]) / 2.0 - f[1],
        (f[3] - f[0]) / 6.0 + (f[1] - f[2]) / 2.0,
    ]
}

/// floor-graph's tilt `R_pitch R_roll` (camera frame to level frame) as a matrix.
fn tilt_matrix(mount: &Mount) -> [[f64; 3]; 3] {
    let (sr, cr) = mount.roll.sin_cos();
    let (sp, cp) = mount.pitch.sin_cos();
    [
        [cp, sp * sr, sp * cr],
        [0.0, cr, -sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// How the samples of a padded real-camera image map to floor offsets (camera floor frame,
/// metres): the same for every pose of an exposure, so built once per frame by
/// [`CameraSim::real_offsets`](super::CameraSim::real_offsets).
pub(super) enum RealMap {
    /// A distortion-free lens: the offset is `(X / W, Y / W)` with `[X, Y, W] = m [u, v, 1]`
    /// (a tilted pinhole over a plane is a homography), floor-graph's model exactly.
    Homography([[f64; 3]; 3]),
    /// A lens with distortion: the model's offsets at the nodes `u = -0.5 + GRID_STEP (c - 1)`,
    /// `v = -0.5 + GRID_STEP (r - 1)` (row-major, `r < rows`, `c < cols`: one node beyond each
    /// side of the image for the cubic stencil), tensor-product cubic Lagrange in between.
    Grid {
        nodes: Vec<[f64; 2]>,
        cols: usize,
        rows: usize,
    },
    /// Every sample's offset from the model, row by row: sample row `j` of pixel row `v`,
    /// then pixel `u`, then sample `i` (for a lens the grid does not fit).
    Exact(Vec<[f64; 2]>),
}

/// The floor offsets of every sample of a padded real-camera image (see
/// [`CameraSim::real_offsets`](super::CameraSim::real_offsets)).
pub(super) struct RealOffsets {
    pub(super) map: RealMap,
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) n: usize,
}

impl RealOffsets {
    /// Position of sample `k` along a padded image row or column, pixels.
    #[inline]
    pub(super) fn sample_pos(&self, k: usize) -> f64 {
        (k as f64 + 0.5) / self.n as f64 - 0.5
    }

    /// `a` applied to the floor offset of pixel position `(u, v)` (for the grid, its
    /// interpolation there).
    fn point(&self, a: &Affine, u: f64, v: f64) -> [f64; 2] {
        match &self.map {
            RealMap::Homography(m) => {
                let h = [
                    m[0][0] * u + m[0][1] * v + m[0][2],
                    m[1][0] * u + m[1][1] * v + m[1][2],
                    m[2][0] * u + m[2][1] * v + m[2][2],
                ];
                affine(a, [h[0] / h[2], h[1] / h[2]])
            }
            RealMap::Grid { nodes, cols, rows } => {
                let step = GRID_STEP as f64;
                let cell = |x: f64, cells: usize| {
                    let g = ((x + 0.5) / step).floor().clamp(0.0, (cells - 1) as f64);
                    (g as usize, (x + 0.5) / step - g)
                };
                let (gx, s) = cell(u, cols - 3);
                let (gy, t) = cell(v, rows - 3);
                let (ws, wt) = (cubic_weights(s), cubic_weights(t));
                let mut p = [0.0; 2];
                for (r, wr) in wt.iter().enumerate() {
                    for (c, wc) in ws.iter().enumerate() {
                        let q = nodes[(gy + r) * cols + gx + c];
                        p[0] += wr * wc * q[0];
                        p[1] += wr * wc * q[1];
                    }
                }
                affine(a, p)
            }
            RealMap::Exact(offsets) => {
                // Only at sample positions: sample i of sample row j.
                let n = self.n as f64;
                let (i, j) = (((u + 0.5) * n) as usize, ((v + 0.5) * n) as usize);
                affine(a, offsets[j * self.w * self.n + i])
            }
        }
    }

    /// The bounding box of `a` applied to every sample's floor offset. For the homography
    /// and the grid the samples on the border of the image (the map is close to affine, so
    /// neither coordinate has an extremum inside).
    pub(super) fn bounds(&self, a: &Affine) -> ([f64; 2], [f64; 2]) {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        let mut add = |q: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        };
        if let RealMap::Exact(offsets) = &self.map {
            offsets.iter().for_each(|p| add(affine(a, *p)));
            return (lo, hi);
        }
        let (nw, nh) = (self.w * self.n, self.h * self.n);
        let (u0, u1) = (self.sample_pos(0), self.sample_pos(nw - 1));
        let (v0, v1) = (self.sample_pos(0), self.sample_pos(nh - 1));
        for k in 0..nw {
            let u = self.sample_pos(k);
            add(self.point(a, u, v0));
            add(self.point(a, u, v1));
        }
        for k in 0..nh {
            let v = self.sample_pos(k);
            add(self.point(a, u0, v));
            add(self.point(a, u1, v));
        }
        (lo, hi)
    }

    /// Calls `f(v, u, x, y)` for every sample of the image in order (sample row `j` of pixel
    /// row `v`, then pixel `u`, then sample `i`), `(x, y)` being `a` applied to the sample's
    /// floor offset.
    #[inline]
    pub(super) fn for_each_sample(&self, a: &Affine, mut f: impl FnMut(usize, usize, f64, f64)) {
        let (w, h, n) = (self.w, self.h, self.n);
        match &self.map {
            RealMap::Exact(offsets) => {
                for (k, p) in offsets.iter().enumerate() {
                    let q = affine(a, *p);
                    f(k / (n * w * n), (k / n) % w, q[0], q[1]);
                }
            }
            RealMap::Homography(m) => {
                // a [X / W, Y / W, 1] = (a [X, Y, W]) / W: the rows of the composed homography.
                let row = |r: usize| -> [f64; 3] {
                    core::array::from_fn(|c| {
                        a[r][0] * m[0][c] + a[r][1] * m[1][c] + a[r][2] * m[2][c]
                    })
                };
                let (mx, my, mw) = (row(0), row(1), m[2]);
                let du = 1.0 / n as f64;
                let first = 0.5 * du - 0.5;
                // Numerator and denominator are affine in u: sample k of a sample row is
                // b + k d, one division per sample.
                let d = [mx[0] * du, my[0] * du, mw[0] * du];
                for v in 0..h {
                    for j in 0..n {
                        let vv = v as f64 + (j as f64 + 0.5) * du - 0.5;
                        let b = [
                            mx[0] * first + mx[1] * vv + mx[2],
                            my[0] * first + my[1] * vv + my[2],
                            mw[0] * first + mw[1] * vv + mw[2],
                        ];
                        let mut k = 0.0;
                        for u in 0..w {
                            for _ in 0..n {
                                let r = 1.0 / (b[2] + k * d[2]);
                                f(v, u, (b[0] + k * d[0]) * r, (b[1] + k * d[1]) * r);
                                k += 1.0;
                            }
                        }
                    }
                }
            }
            RealMap::Grid { nodes, cols, .. } => {
                let cols = *cols;
                let nodes: Vec<[f64; 2]> = nodes.iter().map(|p| affine(a, *p)).collect();
                let cells = cols - 3;
                let per_cell = n * GRID_STEP;
                // The local coordinate of sample k of a cell, and its square and cube.
                let powers: Vec<[f64; 3]> = (0..per_cell)
                    .map(|k| {
                        let s = (k as f64 + 0.5) / per_cell as f64;
                        [s, s * s, s * s * s]
                    })
                    .collect();
                let mut column = vec![[0.0; 2]; cols];
                let mut coefficients = vec![[[0.0; 4]; 2]; cells];
                for v in 0..h {
                    let (gy, rv) = (v / GRID_STEP, v % GRID_STEP);
                    let r = &nodes[gy * cols..(gy + 4) * cols];
                    for j in 0..n {
                        // Along v: the sample row's value under every grid column.
                        let wt = cubic_weights(powers[rv * n + j][0]);
                        for (c, out) in column.iter_mut().enumerate() {
                            for k in 0..2 {
                                out[k] = wt[0] * r[c][k]
                                    + wt[1] * r[cols + c][k]
                                    + wt[2] * r[2 * cols + c][k]
                                    + wt[3] * r[3 * cols + c][k];
                            }
                        }
                        // Along u: one cubic per cell.
                        for (g, cf) in coefficients.iter_mut().enumerate() {
                            for k in 0..2 {
                                cf[k] = cubic_coefficients([
                                    column[g][k],
                                    column[g + 1][k],
                                    column[g + 2][k],
                                    column[g + 3][k],
                                ]);
                            }
                        }
                        for (g, [cx, cy]) in coefficients.iter().enumerate() {
                            let u0 = g * GRID_STEP;
                            for u in u0..(u0 + GRID_STEP).min(w) {
                                let base = (u - u0) * n;
                                for s in &powers[base..base + n] {
                                    let x = cx[0] + cx[1] * s[0] + cx[2] * s[1] + cx[3] * s[2];
                                    let y = cy[0] + cy[1] * s[0] + cy[2] * s[1] + cy[3] * s[2];
                                    f(v, u, x, y);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The homography of a distortion-free `lens` at `mount` over a `w x h` image, `n x n`
/// samples per pixel; `None` if a corner's ray misses the floor (as floor-graph would say).
pub(super) fn real_homography(
    lens: &Lens,
    mount: &Mount,
    w: usize,
    h: usize,
    n: usize,
) -> Option<RealOffsets> {
    // The ray in the level frame is T K^-1 [u, v, 1]; the offset is height (d0, -d1) / d2.
    let t = tilt_matrix(mount);
    let row = |r: usize, scale: f64| -> [f64; 3] {
        let (a, b, c) = (t[r][0] / lens.fx, t[r][1] / lens.fy, t[r][2]);
        [
            scale * a,
            scale * b,
            scale * (c - a * lens.cx - b * lens.cy),
        ]
    };
    let m = [row(0, mount.height), row(1, -mount.height), row(2, 1.0)];
    // The denominator is d2, affine in (u, v): positive everywhere if at the corners.
    let corners = [(-0.5, -0.5), (w as f64 - 0.5, -0.5), (-0.5, h as f64 - 0.5)];
    let ok = corners
        .iter()
        .chain(&[(w as f64 - 0.5, h as f64 - 0.5)])
        .all(|&(u, v)| m[2][0] * u + m[2][1] * v + m[2][2] > 1e-9);
    ok.then_some(RealOffsets {
        map: RealMap::Homography(m),
        w,
        h,
        n,
    })
}

/// The model of `padded` (a `w x h` image, `n x n` samples per pixel) on the grid of
/// [`RealMap::Grid`]; `None` if the model does not invert at a node or the interpolation
/// errs by more than [`GRID_TOLERANCE_PX`] at a cell centre.
pub(super) fn real_grid(padded: &Camera, w: usize, h: usize, n: usize) -> Option<RealOffsets> {
    let (cells_u, cells_v) = (w.div_ceil(GRID_STEP), h.div_ceil(GRID_STEP));
    let (cols, rows) = (cells_u + 3, cells_v + 3);
    let node = |i: usize| -0.5 + GRID_STEP as f64 * (i as f64 - 1.0);
    let mut nodes = Vec::with_capacity(cols * rows);
    for r in 0..rows {
        for c in 0..cols {
            nodes.push(padded.pixel_to_floor([node(c), node(r)])?);
        }
    }
    let real = RealOffsets {
        map: RealMap::Grid { nodes, cols, rows },
        w,
        h,
        n,
    };
    let identity: Affine = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let tolerance = GRID_TOLERANCE_PX * padded.metres_per_pixel;
    let half = 0.5 * GRID_STEP as f64;
    for gy in 0..cells_v {
        for gx in 0..cells_u {
            let (u, v) = (node(gx + 1) + half, node(gy + 1) + half);
            let exact = padded.pixel_to_floor([u, v])?;
            let p = real.point(&identity, u, v);
            if (p[0] - exact[0]).hypot(p[1] - exact[1]) > tolerance {
                return None;
            }
        }
    }
    Some(real)
}

/// Every sample's floor offset from the model of `padded` (a `w x h` image, `n x n` samples
/// per pixel).
pub(super) fn real_exact(
    padded: &Camera,
    w: usize,
    h: usize,
    n: usize,
) -> Result<RealOffsets, DataError> {
    let mut offsets = Vec::with_capacity(w * h * n * n);
    for v in 0..h {
        for j in 0..n {
            let vv = v as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
            for u in 0..w {
                for i in 0..n {
                    let uu = u as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                    let p = padded.pixel_to_floor([uu, vv]).ok_or_else(|| {
                        DataError::invalid(format!(
                            "camera: the lens model does not invert at pixel ({uu:.1}, {vv:.1})"
                        ))
                    })?;
                    offsets.push(p);
                }
            }
        }
    }
    Ok(RealOffsets {
        map: RealMap::Exact(offsets),
        w,
        h,
        n,
    })
}
