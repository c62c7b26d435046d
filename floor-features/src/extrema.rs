//! Scale-space extrema of the DoG images and their quadratic sub-pixel, sub-scale
//! refinement (OpenCV's `findScaleSpaceExtrema` / `adjustLocalExtrema`).

use alloc::vec::Vec;

use floor_graph::cpu::{Isa, Kernel, dispatch};

/// Pixels this close to an octave's edge are never extrema (`SIFT_IMG_BORDER`).
pub(crate) const IMG_BORDER: usize = 5;
/// Refinement steps before a candidate is dropped (`SIFT_MAX_INTERP_STEPS`).
const MAX_INTERP_STEPS: usize = 5;
/// DoG values are on the 0..255 pixel scale; the refinement works on 0..1.
const IMG_SCALE: f32 = 1.0 / 255.0;

/// A refined extremum, before orientation assignment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Candidate {
    /// Octave index in our pyramid (0 is the first, possibly upsampled, octave).
    pub(crate) octave: u8,
    /// Layer `1..=layers` after refinement.
    pub(crate) layer: u8,
    /// Integer row and column after refinement (where orientation is measured).
    pub(crate) r: u32,
    pub(crate) c: u32,
    /// Sub-pixel position in the octave's pixel frame.
    pub(crate) x: f32,
    pub(crate) y: f32,
    /// Sub-scale offset, `(-0.5, 0.5)`.
    pub(crate) xi: f32,
    /// `|D(x)|` at the refined extremum, on the 0..1 scale.
    pub(crate) response: f32,
}

/// Thresholds for the scan and the refinement.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ExtremaParams {
    pub(crate) layers: usize,
    pub(crate) contrast_threshold: f32,
    pub(crate) edge_threshold: f32,
}

impl ExtremaParams {
    /// OpenCV's prefilter: `floor(0.5 * contrast / layers * 255)`.
    fn prefilter(&self) -> f32 {
        libm::floorf(0.5 * self.contrast_threshold / self.layers as f32 * 255.0)
    }
}

/// Row buffers of the scan, reused across octaves and frames.
#[derive(Clone, Debug, Default)]
pub(crate) struct ExtremaScratch {
    /// Per DoG layer, two rows (row `y` in slot `y % 2`) of the DoG itself (only the tested
    /// layers `1..=layers` are written).
    dog: Vec<[Vec<f32>; 2]>,
    /// Per tested layer `1..=layers` (index `layer - 1`), three rows (ring, row `y` in slot
    /// `y % 3`) of the horizontal 3-max and 3-min of the pointwise max and min over the
    /// layer and its two neighbours.
    hmax: Vec<[Vec<f32>; 3]>,
    hmin: Vec<[Vec<f32>; 3]>,
    /// Per tested layer (`layers` rows of `w`), the pointwise max and min over it and its two
    /// neighbours of the current row.
    lmax: Vec<f32>,
    lmin: Vec<f32>,
    mask: Vec<u8>,
    /// Pixels that passed the 26-neighbour test, in scan order (row, layer, column); those
    /// from `next` on are not refined yet.
    hits: Vec<Hit>,
    next: usize,
    /// Hits whose refinement wandered past the rows built so far, refined at the end.
    later: Vec<Hit>,
}

/// Rows a hit waits for before it is refined in the pipeline (steps of up to
/// `REFINE_LAG - 1` rows down need nothing more; farther ones wait for the end).
const REFINE_LAG: usize = 3;

/// A pixel that passed the 26-neighbour test.
#[derive(Clone, Copy, Debug)]
struct Hit {
    layer: u8,
    r: u32,
    c: u32,
}

/// `max` as one `maxps`: `f32::max` also orders NaN, which costs two more instructions per
/// lane. With a NaN (only after overflow in the blur) the result is one of the operands; the
/// mask is then arbitrary but every index stays in range.
#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `min` as one `minps`, see [`max`].
#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// Maximum of each horizontal triple of `row_max` and minimum of each of `row_min`
/// (`out[x]` covers `x-1..=x+1`; the ends are left alone).
#[inline(always)]
fn row_max_min(row_max: &[f32], row_min: &[f32], hmax: &mut [f32], hmin: &mut [f32]) {
    let w = row_max.len();
    for ((mx, &a), (&b, &c)) in hmax[1..w - 1]
        .iter_mut()
        .zip(&row_max[..w - 2])
        .zip(row_max[1..w - 1].iter().zip(&row_max[2..]))
    {
        *mx = max(max(a, b), c);
    }
    for ((mn, &a), (&b, &c)) in hmin[1..w - 1]
        .iter_mut()
        .zip(&row_min[..w - 2])
        .zip(row_min[1..w - 1].iter().zip(&row_min[2..]))
    {
        *mn = min(min(a, b), c);
    }
}

/// The streaming extremum scan of one octave: fed the octave's rows in order as soon as
/// every Gaussian layer has them ([`Scan::push_row`]), it keeps two rows of each DoG
/// (`G[l + 1] - G[l]`, the same subtraction OpenCV stores) and tests the previous one, so
/// the DoG images are never stored and the rows are tested while they are in cache.
/// [`Scan::finish`] then refines the hits against the complete Gaussian layers.
///
/// The 26-neighbour test is branch-free and vectorises, and separable: per tested layer,
/// the pointwise max (and min) over it and its two neighbours, then the max of horizontal
/// triples (each row once, kept in a three-row ring), then of vertical triples. A pixel is an
/// extremum when it passes the prefilter and is `>=` that 3x3x3 maximum (or `<=` the
/// minimum), as in OpenCV (ties count as extrema).
pub(crate) struct Scan<'a> {
    s: &'a mut ExtremaScratch,
    out: &'a mut Vec<Candidate>,
    octave: u8,
    w: usize,
    h: usize,
    params: ExtremaParams,
    threshold: f32,
}

impl<'a> Scan<'a> {
    /// A scan of octave `octave`, `w x h` with `params.layers + 3` Gaussian layers, that
    /// appends its refined extrema to `out`.
    pub(crate) fn new(
        s: &'a mut ExtremaScratch,
        out: &'a mut Vec<Candidate>,
        octave: u8,
        w: usize,
        h: usize,
        params: &ExtremaParams,
    ) -> Self {
        let n_dog = params.layers + 2;
        s.dog.resize_with(n_dog, Default::default);
        s.hmax.resize_with(params.layers, Default::default);
        s.hmin.resize_with(params.layers, Default::default);
        for v in s
            .dog
            .iter_mut()
            .flat_map(|ring| ring.iter_mut())
            .chain(s.hmax.iter_mut().flat_map(|ring| ring.iter_mut()))
            .chain(s.hmin.iter_mut().flat_map(|ring| ring.iter_mut()))
        {
            v.clear();
            v.resize(w, 0.0);
        }
        for v in [&mut s.lmax, &mut s.lmin] {
            v.clear();
            v.resize(params.layers * w, 0.0);
        }
        s.mask.clear();
        s.mask.resize(w, 0);
        s.hits.clear();
        s.later.clear();
        s.next = 0;
        Self {
            s,
            out,
            octave,
            w,
            h,
            params: *params,
            threshold: params.prefilter(),
        }
    }

    /// Whether the octave is large enough to hold an extremum away from its border.
    fn active(&self) -> bool {
        self.w > 2 * IMG_BORDER && self.h > 2 * IMG_BORDER
    }

    /// Row `y` is complete in every layer of `gauss` (`layers + 3` images of `w x h`, in
    /// order); rows must be pushed in increasing order, every row once. Compiled for the
    /// best instruction set the CPU has ([`floor_graph::cpu::dispatch`]), with the same
    /// results on every CPU (subtractions and comparisons only).
    pub(crate) fn push_row(&mut self, gauss: &[f32], y: usize) {
        dispatch(PushRow {
            scan: self,
            gauss,
            y,
        });
    }

    /// [`Scan::push_row`], to be inlined into each compilation of [`PushRow`].
    #[inline(always)]
    fn push_row_body(&mut self, gauss: &[f32], y: usize) {
        if !self.active() || y + 1 < IMG_BORDER || y > self.h - IMG_BORDER {
            return;
        }
        let (w, n) = (self.w, self.w * self.h);
        let s = &mut *self.s;
        let k = y % 2;
        let g = |l: usize| &gauss[l * n + y * w..l * n + y * w + w];
        // The 3x3x3 max of a pixel is the 3x3 max of the pointwise max over its layer and the
        // two adjacent ones: the layer max first (straight from the Gaussian rows, keeping
        // only the tested layers' DoG rows), then horizontal triples, then (in `test_row`)
        // vertical triples of those.
        let layers = self.params.layers;
        let (lmax, lmin) = (&mut s.lmax[..layers * w], &mut s.lmin[..layers * w]);
        if let (3, [d1, d2, d3]) = (layers, &mut s.dog[1..=layers]) {
            let (x1, x23) = lmax.split_at_mut(w);
            let (x2, x3) = x23.split_at_mut(w);
            let (n1, n23) = lmin.split_at_mut(w);
            let (n2, n3) = n23.split_at_mut(w);
            let (d1, d2, d3) = (&mut d1[k][..w], &mut d2[k][..w], &mut d3[k][..w]);
            let (g0, g1, g2, g3, g4, g5) = (g(0), g(1), g(2), g(3), g(4), g(5));
            let (x1, x2, x3) = (&mut x1[..w], &mut x2[..w], &mut x3[..w]);
            let (n1, n2, n3) = (&mut n1[..w], &mut n2[..w], &mut n3[..w]);
            for i in 0..w {
                // The five DoG rows, each pair max and min shared by two layers.
                let e = [
                    g1[i] - g0[i],
                    g2[i] - g1[i],
                    g3[i] - g2[i],
                    g4[i] - g3[i],
                    g5[i] - g4[i],
                ];
                (d1[i], d2[i], d3[i]) = (e[1], e[2], e[3]);
                let (a12, a23) = (max(e[1], e[2]), max(e[2], e[3]));
                let (b12, b23) = (min(e[1], e[2]), min(e[2], e[3]));
                (x1[i], x2[i], x3[i]) = (max(e[0], a12), max(a12, e[3]), max(a23, e[4]));
                (n1[i], n2[i], n3[i]) = (min(e[0], b12), min(b12, e[3]), min(b23, e[4]));
            }
        } else {
            for layer in 1..=layers {
                let (g0, g1, g2, g3) = (g(layer - 1), g(layer), g(layer + 1), g(layer + 2));
                let (mx, mn) = (
                    &mut lmax[(layer - 1) * w..layer * w],
                    &mut lmin[(layer - 1) * w..layer * w],
                );
                for ((((mx, mn), d), (&a0, &a1)), (&a2, &a3)) in mx
                    .iter_mut()
                    .zip(mn.iter_mut())
                    .zip(s.dog[layer][k].iter_mut())
                    .zip(g0.iter().zip(g1))
                    .zip(g2.iter().zip(g3))
                {
                    let (p, c, nx) = (a1 - a0, a2 - a1, a3 - a2);
                    *d = c;
                    *mx = max(max(p, c), nx);
                    *mn = min(min(p, c), nx);
                }
            }
        }
        let slot = y % 3;
        for layer in 1..=layers {
            row_max_min(
                &s.lmax[(layer - 1) * w..layer * w],
                &s.lmin[(layer - 1) * w..layer * w],
                &mut s.hmax[layer - 1][slot],
                &mut s.hmin[layer - 1][slot],
            );
        }
        if y > IMG_BORDER {
            self.test_row(y - 1);
        }
        self.refine_ready(gauss, y);
    }

    /// Refines the hits at least [`REFINE_LAG`] rows above `y`, while their rows are in
    /// cache; every layer has rows `..= max_row`.
    fn refine_ready(&mut self, gauss: &[f32], max_row: usize) {
        let dog = Dog {
            gauss,
            w: self.w,
            n: self.w * self.h,
        };
        let s = &mut *self.s;
        while let Some(&hit) = s.hits.get(s.next) {
            if hit.r as usize + REFINE_LAG > max_row && max_row + 1 < self.h {
                break;
            }
            s.next += 1;
            let (layer, r, c) = (usize::from(hit.layer), hit.r as usize, hit.c as usize);
            match refine(
                &dog,
                self.h,
                self.octave,
                layer,
                r,
                c,
                &self.params,
                max_row,
            ) {
                Ok(Some(k)) => self.out.push(k),
                Ok(None) => {}
                Err(Later) => s.later.push(hit),
            }
        }
    }

    /// The 26-neighbour test of row `r` (rows `r - 1 ..= r + 1` are in the rings).
    #[inline(always)]
    fn test_row(&mut self, r: usize) {
        let (w, threshold) = (self.w, self.threshold);
        let s = &mut *self.s;
        for layer in 1..=self.params.layers {
            let cur = &s.dog[layer][r % 2];
            let [x0, x1, x2] = &s.hmax[layer - 1];
            let [n0, n1, n2] = &s.hmin[layer - 1];
            for (m, ((&v, (&a0, (&a1, &a2))), (&b0, (&b1, &b2)))) in s.mask.iter_mut().zip(
                cur.iter()
                    .zip(x0.iter().zip(x1.iter().zip(x2)))
                    .zip(n0.iter().zip(n1.iter().zip(n2))),
            ) {
                let is_max = (v > threshold) & (v >= max(max(a0, a1), a2));
                let is_min = (v < -threshold) & (v <= min(min(b0, b1), b2));
                *m = u8::from(is_max | is_min);
            }
            // Eight mask bytes at a time: almost all are zero.
            let hits = &s.mask[IMG_BORDER..w - IMG_BORDER];
            for (chunk_index, chunk) in hits.chunks(8).enumerate() {
                let word = <[u8; 8]>::try_from(chunk).map_or(1, u64::from_ne_bytes);
                if word == 0 {
                    continue;
                }
                for (k, &hit) in chunk.iter().enumerate() {
                    if hit != 0 {
                        s.hits.push(Hit {
                            layer: layer as u8,
                            r: r as u32,
                            c: (IMG_BORDER + chunk_index * 8 + k) as u32,
                        });
                    }
                }
            }
        }
    }

    /// Refines the remaining hits against the complete layers `gauss`. The candidates come
    /// out in another order than the scan's when a refinement had to wait; the detector's
    /// ordering does not depend on it (duplicates are identical in every field).
    pub(crate) fn finish(mut self, gauss: &[f32]) {
        let last = self.h.saturating_sub(1);
        self.refine_ready(gauss, last);
        let dog = Dog {
            gauss,
            w: self.w,
            n: self.w * self.h,
        };
        for &hit in &self.s.later {
            let (layer, r, c) = (usize::from(hit.layer), hit.r as usize, hit.c as usize);
            if let Ok(Some(k)) = refine(&dog, self.h, self.octave, layer, r, c, &self.params, last)
            {
                self.out.push(k);
            }
        }
    }
}

/// [`Scan::push_row`] as a [`Kernel`].
struct PushRow<'s, 'a, 'g> {
    scan: &'s mut Scan<'a>,
    gauss: &'g [f32],
    y: usize,
}

impl Kernel for PushRow<'_, '_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) {
        self.scan.push_row_body(self.gauss, self.y);
    }
}

/// The DoG of an octave, read from its Gaussian layers: `D[l] = G[l + 1] - G[l]`.
struct Dog<'a> {
    gauss: &'a [f32],
    w: usize,
    n: usize,
}

impl Dog<'_> {
    /// `D[l]` at pixel index `i`.
    #[inline]
    fn at(&self, l: usize, i: usize) -> f32 {
        self.gauss[(l + 1) * self.n + i] - self.gauss[l * self.n + i]
    }
}

/// Scans one octave whose layers `gauss` are complete (tests and small uses): every row
/// pushed, then [`Scan::finish`].
#[cfg(test)]
pub(crate) fn find_extrema(
    gauss: &[f32],
    w: usize,
    h: usize,
    octave: u8,
    params: &ExtremaParams,
    scratch: &mut ExtremaScratch,
    out: &mut Vec<Candidate>,
) {
    let mut scan = Scan::new(scratch, out, octave, w, h, params);
    for y in 0..h {
        scan.push_row(gauss, y);
    }
    scan.finish(gauss);
}

/// Solves `H x = b` for a symmetric 3x3 `H` by Gaussian elimination with partial pivoting;
/// `None` if `H` is singular (OpenCV's `Matx::solve` then yields zeros).
fn solve3(h: [[f32; 3]; 3], b: [f32; 3]) -> Option<[f32; 3]> {
    let mut m = [
        [h[0][0], h[0][1], h[0][2], b[0]],
        [h[1][0], h[1][1], h[1][2], b[1]],
        [h[2][0], h[2][1], h[2][2], b[2]],
    ];
    for col in 0..3 {
        let mut p = col;
        for row in col + 1..3 {
            if m[row][col].abs() > m[p][col].abs() {
                p = row;
            }
        }
        if m[p][col].abs() < f32::EPSILON * 1e-3 {
            return None;
        }
        m.swap(col, p);
        for row in col + 1..3 {
            let f = m[row][col] / m[col][col];
            let pivot = m[col];
            for (v, &p) in m[row].iter_mut().zip(&pivot).skip(col) {
                *v -= f * p;
            }
        }
    }
    let mut x = [0.0f32; 3];
    for row in (0..3).rev() {
        let mut s = m[row][3];
        for k in row + 1..3 {
            s -= m[row][k] * x[k];
        }
        x[row] = s / m[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Gradient and Hessian of the DoG at `(layer, r, c)`, on the 0..1 scale.
fn derivatives(dog: &Dog<'_>, layer: usize, r: usize, c: usize) -> ([f32; 3], [[f32; 3]; 3]) {
    let w = dog.w;
    let img = |i: usize| dog.at(layer, i);
    let prev = |i: usize| dog.at(layer - 1, i);
    let next = |i: usize| dog.at(layer + 1, i);
    let i = r * w + c;
    let ds = IMG_SCALE * 0.5;
    let cs = IMG_SCALE * 0.25;
    let grad = [
        (img(i + 1) - img(i - 1)) * ds,
        (img(i + w) - img(i - w)) * ds,
        (next(i) - prev(i)) * ds,
    ];
    let v2 = img(i) * 2.0;
    let dxx = (img(i + 1) + img(i - 1) - v2) * IMG_SCALE;
    let dyy = (img(i + w) + img(i - w) - v2) * IMG_SCALE;
    let dss = (next(i) + prev(i) - v2) * IMG_SCALE;
    let dxy = (img(i + w + 1) - img(i + w - 1) - img(i - w + 1) + img(i - w - 1)) * cs;
    let dxs = (next(i + 1) - next(i - 1) - prev(i + 1) + prev(i - 1)) * cs;
    let dys = (next(i + w) - next(i - w) - prev(i + w) + prev(i - w)) * cs;
    (grad, [[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]])
}

/// A refinement that needs rows the pipeline has not built yet.
#[derive(Debug)]
struct Later;

/// OpenCV's `adjustLocalExtrema`: up to five Newton steps on the DoG's quadratic model, then
/// the contrast test `|D| * layers >= contrast_threshold` and the edge test
/// `tr^2 * e < (e + 1)^2 * det`. [`Later`] if a step needs a row past `max_row` (the last
/// row every layer has so far).
#[allow(clippy::too_many_arguments)]
fn refine(
    dog: &Dog<'_>,
    h: usize,
    octave: u8,
    layer: usize,
    r: usize,
    c: usize,
    params: &ExtremaParams,
    max_row: usize,
) -> Result<Option<Candidate>, Later> {
    let w = dog.w;
    let (mut layer, mut r, mut c) = (layer as isize, r as isize, c as isize);
    let border = IMG_BORDER as isize;
    let mut offset = [0.0f32; 3];
    let mut converged = false;
    for _ in 0..MAX_INTERP_STEPS {
        if r as usize + 1 > max_row {
            return Err(Later);
        }
        let (grad, hess) = derivatives(dog, layer as usize, r as usize, c as usize);
        let x = solve3(hess, grad).unwrap_or([0.0; 3]);
        offset = [-x[0], -x[1], -x[2]];
        let [xc, xr, xi] = offset;
        if xi.abs() < 0.5 && xr.abs() < 0.5 && xc.abs() < 0.5 {
            converged = true;
            break;
        }
        let big = (i32::MAX / 3) as f32;
        if !(xi.abs() <= big && xr.abs() <= big && xc.abs() <= big) {
            return Ok(None);
        }
        c += libm::rintf(xc) as isize;
        r += libm::rintf(xr) as isize;
        layer += libm::rintf(xi) as isize;
        if layer < 1
            || layer > params.layers as isize
            || c < border
            || c >= w as isize - border
            || r < border
            || r >= h as isize - border
        {
            return Ok(None);
        }
    }
    if !converged {
        return Ok(None);
    }
    let (layer, r, c) = (layer as usize, r as usize, c as usize);
    let (grad, hess) = derivatives(dog, layer, r, c);
    let [xc, xr, xi] = offset;
    let t = grad[0] * xc + grad[1] * xr + grad[2] * xi;
    let contrast = dog.at(layer, r * w + c) * IMG_SCALE + t * 0.5;
    let strong = contrast.abs() * params.layers as f32 >= params.contrast_threshold;
    if !strong || contrast.is_nan() {
        return Ok(None);
    }
    let (dxx, dyy, dxy) = (hess[0][0], hess[1][1], hess[0][1]);
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let e = params.edge_threshold;
    let curved = det > 0.0 && tr * tr * e < (e + 1.0) * (e + 1.0) * det;
    if !curved {
        return Ok(None);
    }
    Ok(Some(Candidate {
        octave,
        layer: layer as u8,
        r: r as u32,
        c: c as u32,
        x: c as f32 + xc,
        y: r as f32 + xr,
        xi,
        response: contrast.abs(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve3_solves_and_refuses_singular() {
        let h = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = [0.3f32, -0.7, 1.1];
        let b = [
            h[0][0] * x[0] + h[0][1] * x[1] + h[0][2] * x[2],
            h[1][0] * x[0] + h[1][1] * x[1] + h[1][2] * x[2],
            h[2][0] * x[0] + h[2][1] * x[1] + h[2][2] * x[2],
        ];
        let got = solve3(h, b).unwrap();
        for k in 0..3 {
            assert!((got[k] - x[k]).abs() < 1e-5);
        }
        assert_eq!(
            solve3([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]], b),
            None
        );
    }

    /// A sampled 3-D quadratic with a known maximum: refinement must land on it.
    #[test]
    fn refinement_finds_the_quadratic_peak() {
        let (w, h, layers) = (21usize, 21usize, 3usize);
        let (px, py, ps) = (10.3f32, 9.8f32, 2.2f32);
        // Gaussian layers whose differences are the quadratic: G[0] = 0, G[s + 1] = G[s] + D[s].
        let mut gauss = vec![0.0f32; (layers + 3) * w * h];
        for s in 0..layers + 2 {
            for i in 0..w * h {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let d = (x - px).powi(2) + (y - py).powi(2) + 0.5 * (s as f32 - ps).powi(2);
                gauss[(s + 1) * w * h + i] = gauss[s * w * h + i] + 60.0 - 0.8 * d;
            }
        }
        let params = ExtremaParams {
            layers,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
        };
        let mut out = Vec::new();
        find_extrema(
            &gauss,
            w,
            h,
            0,
            &params,
            &mut ExtremaScratch::default(),
            &mut out,
        );
        assert_eq!(out.len(), 1);
        let k = out[0];
        // The same peak refined directly: it waits while its rows are not all built.
        let dog = Dog {
            gauss: &gauss,
            w,
            n: w * h,
        };
        let (r, c) = (k.r as usize, k.c as usize);
        let layer = usize::from(k.layer);
        assert!(refine(&dog, h, 0, layer, r, c, &params, r).is_err());
        assert_eq!(
            refine(&dog, h, 0, layer, r, c, &params, r + 1).ok(),
            Some(Some(k))
        );
        assert!((k.x - px).abs() < 1e-3 && (k.y - py).abs() < 1e-3, "{k:?}");
        assert!((f32::from(k.layer) + k.xi - ps).abs() < 1e-3, "{k:?}");
    }

    /// The separable scan marks exactly the pixels that a direct 26-neighbour comparison
    /// marks, on coarse values full of ties and plateaus and on fine ones.
    #[test]
    fn scan_hits_equal_a_direct_test() {
        // Three layers take the fused path, the others the general one.
        for layers in [3, 1, 2, 4] {
            scan_hits_equal_a_direct_test_with(layers);
        }
    }

    fn scan_hits_equal_a_direct_test_with(layers: usize) {
        let params = ExtremaParams {
            layers,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
        };
        let threshold = params.prefilter();
        for (w, h, levels) in [(23usize, 19usize, 4u64), (40, 31, 1000), (11, 12, 3)] {
            let n = w * h;
            let mut state = 0x1234_5678u64 ^ levels;
            let gauss: Vec<f32> = (0..(layers + 3) * n)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((state >> 33) % levels) as f32 * (12.0 / levels as f32) + (state >> 60) as f32
                })
                .collect();
            let mut scratch = ExtremaScratch::default();
            let mut out = Vec::new();
            find_extrema(&gauss, w, h, 0, &params, &mut scratch, &mut out);
            let got: Vec<(u8, u32, u32)> =
                scratch.hits.iter().map(|h| (h.layer, h.r, h.c)).collect();
            let d = |l: usize, y: usize, x: usize| {
                gauss[(l + 1) * n + y * w + x] - gauss[l * n + y * w + x]
            };
            let mut want = Vec::new();
            for r in IMG_BORDER..h.saturating_sub(IMG_BORDER) {
                for layer in 1..=layers {
                    for c in IMG_BORDER..w.saturating_sub(IMG_BORDER) {
                        let v = d(layer, r, c);
                        let mut ge = true;
                        let mut le = true;
                        for l in layer - 1..=layer + 1 {
                            for y in r - 1..=r + 1 {
                                for x in c - 1..=c + 1 {
                                    ge &= v >= d(l, y, x);
                                    le &= v <= d(l, y, x);
                                }
                            }
                        }
                        if (v > threshold && ge) || (v < -threshold && le) {
                            want.push((layer as u8, r as u32, c as u32));
                        }
                    }
                }
            }
            assert!(!want.is_empty() || w < 12, "{w}x{h}: no extrema to compare");
            assert_eq!(got, want, "{w}x{h}, {layers} layers");
        }
    }
}
