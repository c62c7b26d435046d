//! `pcab`: the descriptor PCA basis and the projection of SIFT descriptors to short
//! 8-bit codes, shared by the descriptor index and compressed keypoint storage.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_len};
use crate::section::keypoints::DESC_LEN;

/// Most principal components a map stores.
pub const MAX_PCA_DIMS: usize = 32;

pub(crate) mod field {
    use floor_graph::wire::Field;

    pub const DIMS: Field<u16> = Field::new("components", 0);
    pub const RESERVED: Field<u16> = Field::new("reserved", 2);
    pub const SCALE: Field<f32> = Field::new("code scale", 4);
    /// The mean descriptor, `DESC_LEN` values `f32`.
    pub const MEAN: Field<f32> = Field::new("mean", SCALE.end());
    /// Where the components start, `DESC_LEN` values `f32` each.
    pub const BASIS: usize = MEAN.nth(super::DESC_LEN).start();
}

/// Length of a `pcab` section with `dims` components.
pub(crate) const fn pca_len(dims: usize) -> usize {
    field::BASIS + dims * 4 * DESC_LEN
}

/// The `pcab` section (feature `alloc`) of the basis `basis` (one row per component,
/// strongest first) around `mean`, with code scale `scale`.
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    mean: &[f32; DESC_LEN],
    basis: &[[f32; DESC_LEN]],
    scale: f32,
) -> Result<alloc::vec::Vec<u8>, MapError> {
    let dims = basis.len();
    let mut body = crate::fmap::header(crate::fmap::tag::PCAB, field::MEAN.start(), |out| {
        field::DIMS.set(out, dims as u16)?;
        field::SCALE.set(out, scale)
    })?;
    body.reserve(pca_len(dims) - body.len());
    for v in mean.iter().chain(basis.iter().flatten()) {
        body.extend_from_slice(&v.to_le_bytes());
    }
    Ok(body)
}

/// The checked PCA basis of a map: a mean descriptor, `dims` orthonormal components (rows of
/// 128 `f32`) and one code scale. Code `c` of component `i` stands for
/// `(c - 128) * scale = (d - mean) . basis_i`.
#[derive(Clone, Copy, Debug)]
pub struct Pca<'a> {
    mean: Array<'a, f32>,
    /// `dims` rows of `DESC_LEN`.
    basis: Array<'a, f32>,
    dims: usize,
    scale: f32,
}

impl<'a> Pca<'a> {
    pub(crate) fn parse(tag: Tag, body: &'a [u8]) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::BASIS))?;
        let short = MapError::short(tag);
        let dims = usize::from(field::DIMS.get(body).map_err(&short)?);
        if dims == 0 || dims > MAX_PCA_DIMS {
            return Err(bad("components"));
        }
        if field::RESERVED.get(body).map_err(&short)? != 0 {
            return Err(bad("reserved"));
        }
        let scale = field::SCALE.get(body).map_err(&short)?;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(bad("code scale"));
        }
        check_len(tag, body, Len::Exactly(pca_len(dims)))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::MEAN.start()).map_err(&short)?;
        let mean = cursor.array::<f32>("mean", DESC_LEN).map_err(&short)?;
        let basis = cursor
            .array::<f32>("components", dims * DESC_LEN)
            .map_err(&short)?;
        if let Some(index) = mean.iter().chain(basis.iter()).position(|v| !v.is_finite()) {
            return Err(MapError::BadEntry { tag, index });
        }
        Ok(Self {
            mean,
            basis,
            dims,
            scale,
        })
    }

    /// Number of components.
    pub const fn dims(&self) -> usize {
        self.dims
    }

    /// Descriptor units per code step.
    pub const fn scale(&self) -> f32 {
        self.scale
    }

    /// Element `j` of the mean descriptor (`None` for `j >= 128`).
    pub fn mean(&self, j: usize) -> Option<f32> {
        self.mean.get(j)
    }

    /// Element `j` of component `i` (`None` past the components or for `j >= 128`).
    pub fn component(&self, i: usize, j: usize) -> Option<f32> {
        self.row(i)?.get(j)
    }

    /// Component `i`, `DESC_LEN` values.
    fn row(&self, i: usize) -> Option<Array<'a, f32>> {
        self.basis.slice(i.checked_mul(DESC_LEN)?, DESC_LEN)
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
        // Every component is there (`Pca::parse` checked the length); counted, not assumed.
        self.dims = (0..pca.dims().min(MAX_PCA_DIMS))
            .take_while(|&i| pca.row(i).is_some())
            .count();
        let inv = 1.0 / pca.scale();
        let rows = self.basis.iter_mut().zip(self.bias.iter_mut());
        let components = (0..self.dims).map_while(|i| pca.row(i));
        for ((basis, bias_out), row) in rows.zip(components) {
            let mut bias = 0.0f32;
            for ((out, c), m) in basis.iter_mut().zip(row.iter()).zip(pca.mean.iter()) {
                let b = c * inv;
                *out = b;
                bias += b * m;
            }
            // The code offset 128 is folded into the bias, with 0.5 for rounding.
            *bias_out = 128.5 - bias;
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
