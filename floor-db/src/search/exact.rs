//! Exact search of the quantized embeddings (section `EMBD`): the top-k by squared
//! Euclidean distance, over every image or over some of them.

use floor_graph::cpu::{Isa, Kernel, dispatch};
use heapless::Vec as HVec;

use crate::MapError;
use crate::fmap::Quantization;
use crate::limits::MAX_K;
use crate::section::info::MAX_DIM;

/// One search result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index of the map image.
    pub image: u32,
    /// Squared Euclidean distance between the query and the decoded embedding.
    pub distance: f32,
}

/// The `k` nearest of the embeddings `codes` (rows of `dim` bytes) to `query`, nearest first,
/// ties to the lower index. Distances are computed between the `f32` query and the decoded
/// codes, so quantization costs only the codes' own rounding. The scan is compiled for the
/// best instruction set the CPU has ([`floor_graph::cpu::dispatch`]); the same operations in
/// the same order on every CPU, so the same results.
///
/// # Errors
/// [`MapError::BadQuery`] if `query.len() != dim` or a value is not finite;
/// [`MapError::BadK`] if `k` is not in `1..=MAX_K`.
pub fn search_exact(
    codes: &[u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
    query: &[f32],
    k: usize,
) -> Result<HVec<Hit, MAX_K>, MapError> {
    check_query(dim, query, k)?;
    let mut best = TopK::<MAX_K>::new(k);
    dispatch(Exact {
        codes,
        dim,
        quantization,
        scale,
        query,
        best: &mut best,
    });
    Ok(best.hits)
}

/// The scan of [`search_exact`] as a [`Kernel`].
struct Exact<'a> {
    codes: &'a [u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
    query: &'a [f32],
    best: &'a mut TopK<MAX_K>,
}

impl Kernel for Exact<'_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) {
        let Self {
            codes,
            dim,
            quantization,
            scale,
            query,
            best,
        } = self;
        exact_scan(codes, dim, quantization, scale, query, best);
    }
}

#[inline(always)]
fn exact_scan(
    codes: &[u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
    query: &[f32],
    best: &mut TopK<MAX_K>,
) {
    match (quantization, dim) {
        (Quantization::SymmetricI8, 16) => scan::<16, MAX_K>(codes, query, scale, decode_i8, best),
        (Quantization::SymmetricI8, 32) => scan::<32, MAX_K>(codes, query, scale, decode_i8, best),
        (Quantization::SymmetricI8, _) => scan_dyn(codes, dim, query, scale, decode_i8, best),
        (Quantization::SqrtU8, 16) => scan::<16, MAX_K>(codes, query, scale, decode_sqrt, best),
        (_, _) => scan_dyn(codes, dim, query, scale, decode_sqrt, best),
    }
}

#[inline(always)]
fn decode_i8(code: u8, scale: f32) -> f32 {
    f32::from(code as i8) * scale
}

#[inline(always)]
fn decode_sqrt(code: u8, scale: f32) -> f32 {
    let r = f32::from(code) * scale;
    r * r
}

/// The `k` best hits so far, nearest first.
pub(crate) struct TopK<const C: usize = MAX_K> {
    k: usize,
    pub(crate) hits: HVec<Hit, C>,
    worst: f32,
}

impl<const C: usize> TopK<C> {
    pub(crate) fn new(k: usize) -> Self {
        Self {
            k: k.min(C),
            hits: HVec::new(),
            worst: f32::INFINITY,
        }
    }

    #[inline(always)]
    pub(crate) fn offer(&mut self, image: usize, distance: f32) {
        if distance >= self.worst && self.hits.len() == self.k {
            return;
        }
        self.insert(Hit {
            image: image as u32,
            distance,
        });
    }

    #[inline(never)]
    fn insert(&mut self, hit: Hit) {
        // After every hit at least as near: earlier images win ties.
        let at = self
            .hits
            .iter()
            .position(|h| h.distance > hit.distance)
            .unwrap_or(self.hits.len());
        if self.hits.len() == self.k {
            self.hits.pop();
        }
        // Cannot fail: there is room after the pop, and `at <= len`.
        let _ = self.hits.insert(at.min(self.hits.len()), hit);
        if self.hits.len() == self.k {
            self.worst = self.hits.last().map_or(f32::INFINITY, |h| h.distance);
        }
    }
}

/// Scan with the dimension known at compile time, so each row is a few vector operations.
#[inline(always)]
fn scan<const D: usize, const C: usize>(
    codes: &[u8],
    query: &[f32],
    scale: f32,
    decode: impl Fn(u8, f32) -> f32,
    best: &mut TopK<C>,
) {
    let Ok(q) = <&[f32; D]>::try_from(query) else {
        return;
    };
    for (image, row) in codes.chunks_exact(D).enumerate() {
        let Ok(row) = <&[u8; D]>::try_from(row) else {
            continue;
        };
        let mut d = [0.0f32; D];
        for ((d, &c), &q) in d.iter_mut().zip(row).zip(q) {
            let e = q - decode(c, scale);
            *d = e * e;
        }
        best.offer(image, tree_sum(&mut d));
    }
}

/// Sum by halving (lanes `i` and `i + D/2` first), which vectorises; a left-to-right sum is a
/// chain of dependent additions. `D` is a power of two here.
#[inline(always)]
pub(crate) fn tree_sum<const D: usize>(d: &mut [f32; D]) -> f32 {
    let mut width = D;
    while width > 1 {
        width /= 2;
        let (lo, hi) = d.split_at_mut(width);
        for (a, &b) in lo.iter_mut().zip(hi.iter()) {
            *a += b;
        }
    }
    d[0]
}

#[inline(always)]
fn scan_dyn<const C: usize>(
    codes: &[u8],
    dim: usize,
    query: &[f32],
    scale: f32,
    decode: impl Fn(u8, f32) -> f32,
    best: &mut TopK<C>,
) {
    for (image, row) in codes.chunks_exact(dim).enumerate() {
        let distance: f32 = row
            .iter()
            .zip(query)
            .map(|(&c, &q)| {
                let e = q - decode(c, scale);
                e * e
            })
            .sum();
        best.offer(image, distance);
    }
}

/// Checks a query and `k` as [`search_exact`] does.
pub(crate) fn check_query(dim: usize, query: &[f32], k: usize) -> Result<(), MapError> {
    if query.len() != dim || dim == 0 || dim > MAX_DIM || !query.iter().all(|v| v.is_finite()) {
        return Err(MapError::BadQuery {
            expected: dim,
            found: query.len(),
        });
    }
    if k == 0 || k > MAX_K {
        return Err(MapError::BadK { k });
    }
    Ok(())
}

/// Squared distance between `query` and row `image` of `codes`, or `None` past the end.
#[inline(always)]
pub(crate) fn row_distance(
    codes: &[u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
    query: &[f32],
    image: usize,
) -> Option<f32> {
    let row = codes.get(image.checked_mul(dim)?..)?.get(..dim)?;
    Some(match (quantization, dim) {
        (Quantization::SymmetricI8, 16) => fixed::<16>(row, query, scale, decode_i8)?,
        (Quantization::SymmetricI8, 32) => fixed::<32>(row, query, scale, decode_i8)?,
        (Quantization::SymmetricI8, _) => dynamic(row, query, scale, decode_i8),
        (Quantization::SqrtU8, 16) => fixed::<16>(row, query, scale, decode_sqrt)?,
        (_, _) => dynamic(row, query, scale, decode_sqrt),
    })
}

#[inline(always)]
fn fixed<const D: usize>(
    row: &[u8],
    query: &[f32],
    scale: f32,
    decode: impl Fn(u8, f32) -> f32,
) -> Option<f32> {
    let q = <&[f32; D]>::try_from(query).ok()?;
    let row = <&[u8; D]>::try_from(row).ok()?;
    let mut d = [0.0f32; D];
    for ((d, &c), &q) in d.iter_mut().zip(row).zip(q) {
        let e = q - decode(c, scale);
        *d = e * e;
    }
    Some(tree_sum(&mut d))
}

#[inline(always)]
fn dynamic(row: &[u8], query: &[f32], scale: f32, decode: impl Fn(u8, f32) -> f32) -> f32 {
    row.iter()
        .zip(query)
        .map(|(&c, &q)| {
            let e = q - decode(c, scale);
            e * e
        })
        .sum()
}
