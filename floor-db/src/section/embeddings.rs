//! `EMBD`: one quantized embedding per image, `dim` 8-bit codes each, decoded by the
//! [`Quantization`] and scale of `INFO`.

use crate::MapError;
use crate::fmap::{Len, Quantization, check_len, counted, tag};
use crate::section::info::Info;

/// The checked embeddings of a map.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Embeddings<'a> {
    /// `images` rows of `dim` codes.
    codes: &'a [u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
}

impl<'a> Embeddings<'a> {
    /// Checks the length against `INFO`'s image count and dimension.
    pub(crate) fn parse(body: &'a [u8], info: &Info) -> Result<Self, MapError> {
        let len = counted(info.images.checked_mul(info.dim))?;
        check_len(tag::EMBD, body, Len::Exactly(len))?;
        Ok(Self {
            codes: body,
            dim: info.dim,
            quantization: info.quantization,
            scale: info.scale,
        })
    }

    /// Every code, image by image.
    pub(crate) const fn as_bytes(&self) -> &'a [u8] {
        self.codes
    }

    /// Values per embedding.
    pub(crate) const fn dim(&self) -> usize {
        self.dim
    }

    /// How the codes are quantized, and their scale.
    pub(crate) const fn quantization(&self) -> (Quantization, f32) {
        (self.quantization, self.scale)
    }

    /// The codes of image `i`.
    pub(crate) fn codes(&self, i: usize) -> Option<&'a [u8]> {
        self.codes.get(i.checked_mul(self.dim)?..)?.get(..self.dim)
    }

    /// Writes the decoded embedding of image `i` into `out` (`dim` values); `None` for a bad
    /// index or a short buffer.
    pub(crate) fn decode(&self, i: usize, out: &mut [f32]) -> Option<()> {
        let codes = self.codes(i)?;
        for (o, &c) in out.get_mut(..self.dim)?.iter_mut().zip(codes) {
            *o = self.quantization.decode(c, self.scale);
        }
        Some(())
    }
}

/// The quantization scale of `values` (feature `alloc`): the largest magnitude maps to the
/// largest code; 1 when every value is 0.
#[cfg(feature = "alloc")]
pub(crate) fn scale(values: &[f32], quantization: Quantization) -> f32 {
    let max = values.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let s = match quantization {
        Quantization::SymmetricI8 => max / 127.0,
        Quantization::SqrtU8 => floor_graph::math::sqrt(max) / 255.0,
    };
    if s > 0.0 && s.is_finite() { s } else { 1.0 }
}

/// The code of `v` at `scale`.
#[cfg(feature = "alloc")]
fn quantize(quantization: Quantization, v: f32, scale: f32) -> u8 {
    use crate::fmap::round;
    match quantization {
        Quantization::SymmetricI8 => {
            let c = round(v / scale).clamp(-127.0, 127.0);
            (c as i8) as u8
        }
        Quantization::SqrtU8 => {
            round(floor_graph::math::sqrt(v.max(0.0)) / scale).clamp(0.0, 255.0) as u8
        }
    }
}

/// The `EMBD` section of `values` (feature `alloc`), one code per value.
#[cfg(feature = "alloc")]
pub(crate) fn emit(values: &[f32], quantization: Quantization, scale: f32) -> alloc::vec::Vec<u8> {
    values
        .iter()
        .map(|&v| quantize(quantization, v, scale))
        .collect()
}
