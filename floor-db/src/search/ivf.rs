//! Probing the inverted file (sections `ivfq` and `ivfl`, [`InvertedFile`]): the lists whose
//! centroids are nearest to a query, then a scan of their residual codes (for `ivfq` the
//! 8-bit high bytes, the best [`RERANK`] re-scored with the full 16-bit codes).

use floor_graph::wire::values;
use heapless::Vec as HVec;

use crate::MapError;
use crate::limits::{MAX_K, MAX_PROBES};
use crate::search::exact::{Hit, TopK, check_query, tree_sum};
use crate::section::info::MAX_DIM;
use crate::section::ivf::{InvertedFile, Layout};

/// Entries of the 8-bit scan of an `ivfq` section re-scored with their 16-bit codes (at
/// least `k`).
pub const RERANK: usize = 32;

impl InvertedFile<'_> {
    /// The `probes` lists whose centroids are nearest to `query`, nearest first.
    pub(crate) fn nearest_lists(&self, query: &[f32], probes: usize) -> HVec<Hit, MAX_PROBES> {
        let mut best = TopK::<MAX_PROBES>::new(probes);
        let centroids = self.centroids().as_bytes();
        match self.dim() {
            16 => centroid_scan::<16>(centroids, query, &mut best),
            32 => centroid_scan::<32>(centroids, query, &mut best),
            _ => {
                let mut row = [0.0f32; 64];
                for (l, c) in centroids.chunks_exact(4 * self.dim()).enumerate() {
                    let mut d = 0.0f32;
                    // Blocks of 64 values decoded, then a plain reduction.
                    for (block, q) in c.chunks(4 * 64).zip(query.chunks(64)) {
                        let n = q.len();
                        for (r, v) in row.iter_mut().zip(values::<f32>(block)) {
                            *r = v;
                        }
                        d += row[..n]
                            .iter()
                            .zip(q)
                            .map(|(&a, &b)| (a - b) * (a - b))
                            .sum::<f32>();
                    }
                    best.offer(l, d);
                }
            }
        }
        best.hits
    }

    /// The `k` nearest images among those in the `probes` lists nearest to `query`, by the
    /// residual codes: `|q - c - r|^2` for centroid `c` and decoded residual `r` (for `ivfq`,
    /// the best `max(k, RERANK)` by the high bytes, re-scored with the full codes).
    pub(crate) fn search(
        &self,
        query: &[f32],
        k: usize,
        probes: usize,
    ) -> Result<HVec<Hit, MAX_K>, MapError> {
        check_query(self.dim(), query, k)?;
        if probes == 0 || probes > MAX_PROBES {
            return Err(MapError::BadProbes { probes });
        }
        let dim = self.dim();
        let images = self.entries();
        let (high, low) = self
            .residuals()
            .split_at((images * dim).min(self.residuals().len()));
        // Entries (positions in list order), not images, so that they can be re-scored.
        let shortlist = match self.layout() {
            Layout::Global => k,
            Layout::PerList => k.max(RERANK),
        };
        let mut best = TopK::<{ 2 * MAX_K }>::new(shortlist);
        let mut shifted = [0.0f32; MAX_DIM];
        let mut step = [0.0f32; MAX_DIM];
        let (shifted, step) = (&mut shifted[..dim], &mut step[..dim]);
        for list in self.nearest_lists(query, probes) {
            let l = list.image as usize;
            // Every row and list exists (checked by `parse`); a list that did not would be
            // skipped, not scored against made-up values.
            let Some(centroid) = self.centroid(l) else {
                continue;
            };
            let per_value = shifted.iter_mut().zip(step.iter_mut());
            let query_values = query.iter().zip(centroid.iter());
            match self.layout() {
                Layout::Global => {
                    // Signed i8 codes are u8 codes offset by 128: the kernel of the u8 ones.
                    let (lo, s) = (-128.0 * self.scale(), self.scale());
                    for ((shifted, step), (&q, c)) in per_value.zip(query_values) {
                        *shifted = q - c - lo;
                        *step = s;
                    }
                }
                Layout::PerList => {
                    let (Some(lo), Some(steps)) = (self.lo(l), self.steps(l)) else {
                        continue;
                    };
                    // High bytes of 16-bit codes are 8-bit codes of 256 steps centred in
                    // their range.
                    let tables = lo.iter().zip(steps.iter());
                    for (((shifted, step), (&q, c)), (lo, s)) in
                        per_value.zip(query_values).zip(tables)
                    {
                        *shifted = q - c - (lo + 127.5 * s);
                        *step = 256.0 * s;
                    }
                }
            }
            let (Some(lo), Some(hi)) = (self.offset(l), self.offset(l + 1)) else {
                continue;
            };
            let (lo, hi) = (lo as usize, (hi as usize).max(lo as usize));
            let rows = high.get(lo * dim..hi * dim).unwrap_or_default();
            let flip = if self.layout() == Layout::Global {
                0x80
            } else {
                0
            };
            match dim {
                16 => list_scan::<16>(rows, lo, shifted, step, flip, &mut best),
                32 => list_scan::<32>(rows, lo, shifted, step, flip, &mut best),
                _ => {
                    for (e, row) in (lo..).zip(rows.chunks_exact(dim)) {
                        let d: f32 = row
                            .iter()
                            .zip(shifted.iter().zip(step.iter()))
                            .map(|(&c, (&q, &s))| {
                                let e = q - f32::from(c ^ flip) * s;
                                e * e
                            })
                            .sum();
                        best.offer(e, d);
                    }
                }
            }
        }
        let mut out = TopK::<MAX_K>::new(k);
        for hit in best.hits {
            let e = hit.image as usize;
            let Some(image) = self.image(e) else {
                continue;
            };
            let image = image as usize;
            let distance = match self.layout() {
                Layout::Global => hit.distance,
                Layout::PerList => self.full_distance(query, e, high, low),
            };
            out.offer(image, distance);
        }
        Ok(out.hits)
    }

    /// `|q - c - r|^2` for entry `e` by its full 16-bit codes (`ivfq`).
    fn full_distance(&self, query: &[f32], e: usize, high: &[u8], low: &[u8]) -> f32 {
        // The list holding entry `e`: the last list starting at or before it.
        let lists = self.lists();
        let starts_by = |l: usize| self.offset(l).is_some_and(|s| s as usize <= e);
        let (mut a, mut b) = (0usize, lists);
        while b - a > 1 {
            let m = a + (b - a) / 2;
            if starts_by(m) { a = m } else { b = m }
        }
        let dim = self.dim();
        let (Some(h), Some(w), Some(centroid), Some(lo), Some(steps)) = (
            high.get(e * dim..(e + 1) * dim),
            low.get(e * dim..(e + 1) * dim),
            self.centroid(a),
            self.lo(a),
            self.steps(a),
        ) else {
            return f32::INFINITY;
        };
        let tables = centroid.iter().zip(lo.iter()).zip(steps.iter());
        let mut d = 0.0f32;
        for (((&h, &w), &q), ((c, lo), s)) in h.iter().zip(w).zip(query).zip(tables) {
            let code = f32::from(u16::from(h) << 8 | u16::from(w));
            let r = lo + code * s;
            let x = q - c - r;
            d += x * x;
        }
        d
    }
}

/// Squared distances from `query` to every centroid of dimension `D`.
fn centroid_scan<const D: usize>(centroids: &[u8], query: &[f32], best: &mut TopK<MAX_PROBES>) {
    let Ok(q) = <&[f32; D]>::try_from(query) else {
        return;
    };
    for (l, c) in centroids.chunks_exact(4 * D).enumerate() {
        let mut d = [0.0f32; D];
        for ((d, &q), c) in d.iter_mut().zip(q).zip(values::<f32>(c)) {
            let e = q - c;
            *d = e * e;
        }
        best.offer(l, tree_sum(&mut d));
    }
}

/// One list's rows of `D` codes: `|shifted - (code ^ flip) * step|^2` per row.
#[inline(always)]
fn list_scan<const D: usize>(
    rows: &[u8],
    first: usize,
    shifted: &[f32],
    step: &[f32],
    flip: u8,
    best: &mut TopK<{ 2 * MAX_K }>,
) {
    let (Ok(q), Ok(s)) = (<&[f32; D]>::try_from(shifted), <&[f32; D]>::try_from(step)) else {
        return;
    };
    for (e, row) in (first..).zip(rows.chunks_exact(D)) {
        let Ok(row) = <&[u8; D]>::try_from(row) else {
            continue;
        };
        let mut d = [0.0f32; D];
        for (((d, &c), &q), &s) in d.iter_mut().zip(row).zip(q).zip(s) {
            let e = q - f32::from(c ^ flip) * s;
            *d = e * e;
        }
        best.offer(e, tree_sum(&mut d));
    }
}
