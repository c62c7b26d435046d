//! The descriptor PCA basis (section `pcab`) and the projection of SIFT descriptors to short
//! 8-bit codes, shared by the descriptor index and compressed keypoint storage.

use floor_graph::container::Tag;

use crate::MapError;
use crate::format::{DESC_LEN, f32_at, u16_at};

/// Most principal components a map stores.
pub const MAX_PCA_DIMS: usize = 32;

pub(crate) mod field {
    pub const DIMS: usize = 0;
    pub const RESERVED: usize = 2;
    pub const SCALE: usize = 4;
    pub const MEAN: usize = 8;
    pub const BASIS: usize = MEAN + 4 * super::DESC_LEN;
}

/// Length of a `pcab` section with `dims` components.
pub(crate) const fn pca_len(dims: usize) -> usize {
    field::BASIS + dims * 4 * DESC_LEN
}

/// The checked PCA basis of a map: a mean descriptor, `dims` orthonormal components (rows of
/// 128 `f32`) and one code scale. Code `c` of component `i` stands for
/// `(c - 128) * scale = (d - mean) . basis_i`.
#[derive(Clone, Copy, Debug)]
pub struct Pca<'a> {
    body: &'a [u8],
    dims: usize,
    scale: f32,
}

impl<'a> Pca<'a> {
    pub(crate) fn parse(tag: Tag, body: &'a [u8]) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        if body.len() < field::BASIS {
            return Err(MapError::SectionLength {
                tag,
                expected: field::BASIS,
                found: body.len(),
            });
        }
        let dims = usize::from(u16_at(body, field::DIMS));
        if dims == 0 || dims > MAX_PCA_DIMS {
            return Err(bad("components"));
        }
        if u16_at(body, field::RESERVED) != 0 {
            return Err(bad("reserved"));
        }
        let scale = f32_at(body, field::SCALE);
        if !(scale.is_finite() && scale > 0.0) {
            return Err(bad("code scale"));
        }
        if body.len() != pca_len(dims) {
            return Err(MapError::SectionLength {
                tag,
                expected: pca_len(dims),
                found: body.len(),
            });
        }
        let values = body.get(field::MEAN..).unwrap_or_default();
        if let Some(index) = values
            .chunks_exact(4)
            .position(|v| !f32_at(v, 0).is_finite())
        {
            return Err(MapError::BadEntry { tag, index });
        }
        Ok(Self { body, dims, scale })
    }

    /// Number of components.
    pub const fn dims(&self) -> usize {
        self.dims
    }

    /// Descriptor units per code step.
    pub const fn scale(&self) -> f32 {
        self.scale
    }

    /// Element `j` of the mean descriptor.
    pub fn mean(&self, j: usize) -> f32 {
        f32_at(self.body, field::MEAN + 4 * j)
    }

    /// Element `j` of component `i`.
    pub fn component(&self, i: usize, j: usize) -> f32 {
        f32_at(self.body, field::BASIS + 4 * (i * DESC_LEN + j))
    }
}

/// A PCA basis decoded to `f32` for fast projection (about 17 KiB; keep it in scratch memory).
#[derive(Clone, Debug)]
pub struct Projector {
    basis: [[f32; DESC_LEN]; MAX_PCA_DIMS],
    bias: [f32; MAX_PCA_DIMS],
    dims: usize,
}

impl Default for Projector {
    fn default() -> Self {
        Self::new()
    }
}

impl Projector {
    /// An empty projector (zero components) until [`load`](Self::load).
    pub const fn new() -> Self {
        Self {
            basis: [[0.0; DESC_LEN]; MAX_PCA_DIMS],
            bias: [0.0; MAX_PCA_DIMS],
            dims: 0,
        }
    }

    /// Decodes `pca`, with each component pre-divided by the code scale.
    pub fn load(&mut self, pca: &Pca<'_>) {
        self.dims = pca.dims().min(MAX_PCA_DIMS);
        let inv = 1.0 / pca.scale();
        for i in 0..self.dims {
            let mut bias = 0.0f32;
            for j in 0..DESC_LEN {
                let b = pca.component(i, j) * inv;
                self.basis[i][j] = b;
                bias += b * pca.mean(j);
            }
            // The code offset 128 is folded into the bias, with 0.5 for rounding.
            self.bias[i] = 128.5 - bias;
        }
    }

    /// Components loaded.
    pub const fn dims(&self) -> usize {
        self.dims
    }

    /// Writes the codes of the first `out.len()` components of `descriptor` (at most the
    /// loaded dims; extra outputs are left alone).
    pub fn project(&self, descriptor: &[u8; DESC_LEN], out: &mut [u8]) {
        let mut d = [0.0f32; DESC_LEN];
        for (d, &b) in d.iter_mut().zip(descriptor) {
            *d = f32::from(b);
        }
        for (o, (row, &bias)) in out
            .iter_mut()
            .zip(self.basis.iter().zip(&self.bias).take(self.dims))
        {
            *o = code(dot(row, &d) + bias);
        }
    }
}

/// A value already offset by 128.5 to its code, saturating.
#[inline]
pub(crate) fn code(v: f32) -> u8 {
    // `as` saturates and maps NaN to 0.
    v.clamp(0.0, 255.0) as u8
}

#[inline(always)]
fn dot(a: &[f32; DESC_LEN], b: &[f32; DESC_LEN]) -> f32 {
    let mut acc = [0.0f32; 16];
    for (ca, cb) in a.chunks_exact(16).zip(b.chunks_exact(16)) {
        for ((s, &x), &y) in acc.iter_mut().zip(ca).zip(cb) {
            *s += x * y;
        }
    }
    let mut width = 16;
    while width > 1 {
        width /= 2;
        let (lo, hi) = acc.split_at_mut(width);
        for (l, &h) in lo.iter_mut().zip(hi.iter()) {
            *l += h;
        }
    }
    acc[0]
}
