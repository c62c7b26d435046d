//! The grey input image: a borrowed, strided view over `u8` or `f32` pixels.

use crate::SiftError;

mod sealed {
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for f32 {}
}

/// A grey pixel type the detector accepts: `u8`, or `f32` on the same 0..255 scale
/// (thresholds are absolute, as in OpenCV, which converts `u8` to float without scaling).
pub trait Pixel: Copy + sealed::Sealed {
    /// Converts one row to `f32`; returns the index of the first non-finite pixel, if any.
    #[doc(hidden)]
    fn load_row(src: &[Self], dst: &mut [f32]) -> Option<usize>;
}

impl Pixel for u8 {
    #[inline(always)]
    fn load_row(src: &[Self], dst: &mut [f32]) -> Option<usize> {
        for (d, &s) in dst.iter_mut().zip(src) {
            *d = f32::from(s);
        }
        None
    }
}

impl Pixel for f32 {
    #[inline(always)]
    fn load_row(src: &[Self], dst: &mut [f32]) -> Option<usize> {
        dst.copy_from_slice(&src[..dst.len()]);
        src[..dst.len()].iter().position(|v| !v.is_finite())
    }
}

/// A grey image borrowed from a caller's buffer: row `y` starts at `y * stride`.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a, P: Pixel> {
    data: &'a [P],
    width: u32,
    height: u32,
    stride: usize,
}

impl<'a, P: Pixel> ImageView<'a, P> {
    /// A view over `data` with the given size and row stride (in pixels).
    ///
    /// # Errors
    ///
    /// [`SiftError::EmptyImage`] for a zero side, [`SiftError::BadStride`] if
    /// `stride < width`, [`SiftError::BufferTooShort`] if `data` ends before the last pixel.
    /// Size limits are checked by the detector.
    pub fn new(data: &'a [P], width: u32, height: u32, stride: usize) -> Result<Self, SiftError> {
        if width == 0 || height == 0 {
            return Err(SiftError::EmptyImage);
        }
        let w = width as usize;
        if stride < w {
            return Err(SiftError::BadStride { width, stride });
        }
        let needed = stride
            .checked_mul(height as usize - 1)
            .and_then(|n| n.checked_add(w))
            .ok_or(SiftError::BufferTooShort {
                needed: usize::MAX,
                given: data.len(),
            })?;
        if data.len() < needed {
            return Err(SiftError::BufferTooShort {
                needed,
                given: data.len(),
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// A view over a tightly packed image (`stride == width`).
    ///
    /// # Errors
    ///
    /// As [`ImageView::new`].
    pub fn packed(data: &'a [P], width: u32, height: u32) -> Result<Self, SiftError> {
        Self::new(data, width, height, width as usize)
    }

    /// Width, pixels.
    pub const fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub const fn height(&self) -> u32 {
        self.height
    }

    /// Row stride, pixels.
    pub const fn stride(&self) -> usize {
        self.stride
    }

    /// Row `y` (exactly `width` pixels), or `None` past the last row.
    pub fn row(&self, y: u32) -> Option<&'a [P]> {
        if y >= self.height {
            return None;
        }
        let start = y as usize * self.stride;
        self.data.get(start..start + self.width as usize)
    }

    /// Converts the image to a packed `f32` buffer.
    /// Compiled for the best instruction set the CPU has ([`floor_graph::cpu::dispatch`]);
    /// conversions only, so the same result on every CPU.
    pub(crate) fn to_f32(self, dst: &mut alloc::vec::Vec<f32>) -> Result<(), SiftError> {
        floor_graph::cpu::dispatch(ToF32 { view: self, dst })
    }

    #[inline(always)]
    fn to_f32_body(self, dst: &mut alloc::vec::Vec<f32>) -> Result<(), SiftError> {
        let w = self.width as usize;
        let n = w * self.height as usize;
        if dst.len() < n {
            dst.resize(n, 0.0);
        }
        for (y, out) in dst[..n].chunks_exact_mut(w).enumerate() {
            let start = y * self.stride;
            let src = &self.data[start..start + w];
            if let Some(x) = P::load_row(src, out) {
                return Err(SiftError::NonFinitePixel {
                    x: x as u32,
                    y: y as u32,
                });
            }
        }
        Ok(())
    }
}

/// [`ImageView::to_f32`] as a [`floor_graph::cpu::Kernel`].
struct ToF32<'a, 'd, P: Pixel> {
    view: ImageView<'a, P>,
    dst: &'d mut alloc::vec::Vec<f32>,
}

impl<P: Pixel> floor_graph::cpu::Kernel for ToF32<'_, '_, P> {
    type Output = Result<(), SiftError>;

    #[inline(always)]
    fn run<I: floor_graph::cpu::Isa>(self, _isa: I) -> Self::Output {
        self.view.to_f32_body(self.dst)
    }
}
