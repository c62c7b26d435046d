//! A camera frame as a robot's driver hands it over: 8- or 16-bit grey, or 8-bit colour, in
//! a caller's buffer with any row stride.

use core::fmt;

/// The pixel layout of a [`Frame`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// One byte per pixel (`mono8`).
    Grey8,
    /// One `u16` per pixel in native byte order (`mono16`); full scale 65535.
    Grey16,
    /// Three bytes per pixel, red first (`rgb8`).
    Rgb8,
    /// Three bytes per pixel, blue first (`bgr8`, OpenCV's and most USB cameras' order).
    Bgr8,
}

impl Encoding {
    /// Channels per pixel.
    pub const fn channels(self) -> usize {
        match self {
            Self::Grey8 | Self::Grey16 => 1,
            Self::Rgb8 | Self::Bgr8 => 3,
        }
    }

    /// The ROS name (`mono8`, `mono16`, `rgb8`, `bgr8`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Grey8 => "mono8",
            Self::Grey16 => "mono16",
            Self::Rgb8 => "rgb8",
            Self::Bgr8 => "bgr8",
        }
    }
}

/// Pixels borrowed from the caller.
#[derive(Clone, Copy, Debug)]
pub enum Pixels<'a> {
    /// For [`Encoding::Grey8`], [`Encoding::Rgb8`] and [`Encoding::Bgr8`].
    U8(&'a [u8]),
    /// For [`Encoding::Grey16`].
    U16(&'a [u16]),
}

/// One frame: `width x height` pixels, row `y` starting at element `y * stride` of the
/// buffer (elements are bytes for 8-bit encodings, `u16` for [`Encoding::Grey16`]).
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    pixels: Pixels<'a>,
    encoding: Encoding,
    width: u32,
    height: u32,
    stride: usize,
}

/// Why a buffer is not a frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// A zero side.
    Empty,
    /// The stride is shorter than a row.
    Stride {
        /// Elements a row needs.
        row: usize,
        /// The stride given.
        stride: usize,
    },
    /// The buffer ends before the last pixel.
    Short {
        /// Elements needed.
        needed: usize,
        /// Elements given.
        found: usize,
    },
    /// The pixel type does not fit the encoding (bytes for `mono16`, `u16` for 8-bit).
    Mismatch(Encoding),
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => f.write_str("frame has a zero side"),
            Self::Stride { row, stride } => {
                write!(
                    f,
                    "frame stride {stride} is shorter than a row ({row} elements)"
                )
            }
            Self::Short { needed, found } => write!(
                f,
                "frame buffer holds {found} elements, the frame needs {needed}"
            ),
            Self::Mismatch(e) => write!(f, "pixel buffer type does not fit {}", e.name()),
        }
    }
}

impl std::error::Error for FrameError {}

impl<'a> Frame<'a> {
    /// A frame over `pixels`, checked: sides at least 1, the stride at least a row, the
    /// buffer long enough for the last pixel.
    ///
    /// # Errors
    /// [`FrameError`] saying which check failed.
    pub fn new(
        pixels: Pixels<'a>,
        encoding: Encoding,
        width: u32,
        height: u32,
        stride: usize,
    ) -> Result<Self, FrameError> {
        let len = match (pixels, encoding) {
            (Pixels::U16(p), Encoding::Grey16) => p.len(),
            (Pixels::U8(p), Encoding::Grey8 | Encoding::Rgb8 | Encoding::Bgr8) => p.len(),
            _ => return Err(FrameError::Mismatch(encoding)),
        };
        if width == 0 || height == 0 {
            return Err(FrameError::Empty);
        }
        let row = width as usize * encoding.channels();
        if stride < row {
            return Err(FrameError::Stride { row, stride });
        }
        let needed = (height as usize - 1) * stride + row;
        if len < needed {
            return Err(FrameError::Short { needed, found: len });
        }
        Ok(Self {
            pixels,
            encoding,
            width,
            height,
            stride,
        })
    }

    /// A packed 8-bit grey frame.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn grey8(data: &'a [u8], width: u32, height: u32) -> Result<Self, FrameError> {
        Self::new(
            Pixels::U8(data),
            Encoding::Grey8,
            width,
            height,
            width as usize,
        )
    }

    /// A packed 16-bit grey frame.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn grey16(data: &'a [u16], width: u32, height: u32) -> Result<Self, FrameError> {
        Self::new(
            Pixels::U16(data),
            Encoding::Grey16,
            width,
            height,
            width as usize,
        )
    }

    /// Width, pixels.
    pub const fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub const fn height(&self) -> u32 {
        self.height
    }

    /// The pixel layout.
    pub const fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// The packed 8-bit grey pixels, if the frame is exactly that (no copy needed).
    pub(crate) fn packed_grey8(&self) -> Option<&'a [u8]> {
        match (self.pixels, self.encoding) {
            (Pixels::U8(p), Encoding::Grey8) if self.stride == self.width as usize => {
                p.get(..self.width as usize * self.height as usize)
            }
            _ => None,
        }
    }

    /// Grey values on the detector's 0..255 scale into `out` (resized to `width x height`,
    /// packed): 8-bit grey as is, 16-bit grey divided by 257 (no precision lost to
    /// rounding), colour as ITU-R BT.601 luma `0.299 R + 0.587 G + 0.114 B`.
    pub(crate) fn grey_into(&self, out: &mut Vec<f32>) {
        let (w, h) = (self.width as usize, self.height as usize);
        out.clear();
        out.reserve(w * h);
        for y in 0..h {
            let start = y * self.stride;
            match self.pixels {
                Pixels::U8(p) => {
                    let row = &p[start..start + w * self.encoding.channels()];
                    match self.encoding {
                        Encoding::Rgb8 => {
                            out.extend(row.chunks_exact(3).map(|c| luma(c[0], c[1], c[2])))
                        }
                        Encoding::Bgr8 => {
                            out.extend(row.chunks_exact(3).map(|c| luma(c[2], c[1], c[0])))
                        }
                        _ => out.extend(row.iter().map(|&v| f32::from(v))),
                    }
                }
                Pixels::U16(p) => {
                    out.extend(p[start..start + w].iter().map(|&v| f32::from(v) / 257.0));
                }
            }
        }
    }
}

fn luma(r: u8, g: u8, b: u8) -> f32 {
    0.299 * f32::from(r) + 0.587 * f32::from(g) + 0.114 * f32::from(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_are_checked() {
        assert_eq!(
            Frame::grey8(&[0; 5], 2, 3).unwrap_err(),
            FrameError::Short {
                needed: 6,
                found: 5
            }
        );
        assert_eq!(Frame::grey8(&[], 0, 3).unwrap_err(), FrameError::Empty);
        assert_eq!(
            Frame::new(Pixels::U8(&[0; 12]), Encoding::Rgb8, 2, 2, 5).unwrap_err(),
            FrameError::Stride { row: 6, stride: 5 }
        );
        assert_eq!(
            Frame::new(Pixels::U8(&[0; 4]), Encoding::Grey16, 2, 2, 2).unwrap_err(),
            FrameError::Mismatch(Encoding::Grey16)
        );
        // A padded last row need not be there.
        assert!(Frame::new(Pixels::U8(&[0; 14]), Encoding::Bgr8, 2, 2, 8).is_ok());
    }

    #[test]
    fn encodings_convert_to_one_grey_scale() {
        let mut out = Vec::new();
        Frame::grey16(&[0, 257, 65535, 514], 2, 2)
            .unwrap()
            .grey_into(&mut out);
        assert_eq!(out, [0.0, 1.0, 255.0, 2.0]);
        // Padded BGR rows: blue, green, red.
        let bgr = [255, 0, 0, 0, 255, 0, 9, 9, 0, 0, 255, 10, 10, 10, 9, 9];
        Frame::new(Pixels::U8(&bgr), Encoding::Bgr8, 2, 2, 8)
            .unwrap()
            .grey_into(&mut out);
        let expect = [0.114 * 255.0, 0.587 * 255.0, 0.299 * 255.0, 10.0];
        for (a, b) in out.iter().zip(expect) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
        let rgb = [1, 2, 3];
        Frame::new(Pixels::U8(&rgb), Encoding::Rgb8, 1, 1, 3)
            .unwrap()
            .grey_into(&mut out);
        assert!((out[0] - (0.299 + 0.587 * 2.0 + 0.114 * 3.0)).abs() < 1e-5);
        let grey = [7, 8, 9, 10];
        let f = Frame::grey8(&grey, 2, 2).unwrap();
        assert_eq!(f.packed_grey8(), Some(&grey[..]));
        f.grey_into(&mut out);
        assert_eq!(out, [7.0, 8.0, 9.0, 10.0]);
    }
}
