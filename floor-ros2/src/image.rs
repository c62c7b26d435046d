//! `sensor_msgs/Image` to the grey images floor-loc localizes, and back.
//!
//! Accepted encodings: `mono8` (passed through), `mono16` (16-bit grey, either byte order as
//! `is_bigendian` says), `bgr8` and `rgb8` (to 8-bit luma with the ITU-R BT.601 weights
//! 0.299 R + 0.587 G + 0.114 B, in 14-bit fixed point, rounded to nearest). Rows may be padded
//! (`step` larger than a row's pixels); `data` must be exactly `step * height` bytes.

use core::fmt;

use image::{GrayImage, ImageBuffer, Luma};

use crate::msg::{Header, Image};

/// A 16-bit grey image.
pub type Grey16Image = ImageBuffer<Luma<u16>, Vec<u16>>;

/// A grey frame from an `Image` message: 8-bit, or 16-bit for `mono16`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GreyImage {
    /// From `mono8`, `bgr8` or `rgb8`.
    Eight(GrayImage),
    /// From `mono16`.
    Sixteen(Grey16Image),
}

impl GreyImage {
    /// Columns and rows.
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            Self::Eight(g) => g.dimensions(),
            Self::Sixteen(g) => g.dimensions(),
        }
    }

    /// The 8-bit image (a 16-bit one keeps its high byte, rounded: `(v + 128) / 257`
    /// maps 0..=65535 onto 0..=255 evenly).
    pub fn into_grey8(self) -> GrayImage {
        match self {
            Self::Eight(g) => g,
            Self::Sixteen(g) => {
                let (w, h) = g.dimensions();
                let data = g
                    .into_raw()
                    .into_iter()
                    .map(|v| ((u32::from(v) + 128) / 257) as u8)
                    .collect();
                GrayImage::from_raw(w, h, data).unwrap_or_default()
            }
        }
    }
}

/// Why an `Image` message is not a frame floor-loc can use.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ImageError {
    /// An encoding other than `mono8`, `mono16`, `bgr8`, `rgb8`.
    UnsupportedEncoding(String),
    /// Width or height is zero.
    Empty {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// `step` is shorter than one row of pixels.
    StepTooSmall {
        /// The message's `step`.
        step: u32,
        /// `width` times the bytes per pixel.
        row_bytes: u64,
    },
    /// `data` is not `step * height` bytes.
    DataSize {
        /// `step * height`.
        expected: u64,
        /// `data.len()`.
        found: usize,
    },
    /// `is_bigendian` is neither 0 nor 1.
    BadEndianFlag(u8),
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnsupportedEncoding(e) => write!(
                f,
                "image encoding {e:?} is not supported (mono8, mono16, bgr8, rgb8)"
            ),
            Self::Empty { width, height } => write!(f, "image is {width} x {height} pixels"),
            Self::StepTooSmall { step, row_bytes } => write!(
                f,
                "image step {step} is shorter than a row of pixels ({row_bytes} bytes)"
            ),
            Self::DataSize { expected, found } => write!(
                f,
                "image data is {found} bytes, step * height is {expected}"
            ),
            Self::BadEndianFlag(v) => write!(f, "image is_bigendian is {v}, not 0 or 1"),
        }
    }
}

impl std::error::Error for ImageError {}

/// BT.601 luma weights scaled by 2^14 (they sum to exactly 16384).
const LUMA_R: u32 = 4899;
const LUMA_G: u32 = 9617;
const LUMA_B: u32 = 1868;

fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((LUMA_R * u32::from(r) + LUMA_G * u32::from(g) + LUMA_B * u32::from(b) + (1 << 13)) >> 14)
        as u8
}

/// The grey frame of an `Image` message.
///
/// # Errors
/// [`ImageError`] for an unsupported encoding, an empty image, a `step` shorter than a row,
/// `data` that is not `step * height` bytes, or an `is_bigendian` other than 0 or 1.
pub fn image_to_grey(msg: &Image) -> Result<GreyImage, ImageError> {
    let bytes_per_pixel: u64 = match msg.encoding.as_str() {
        "mono8" => 1,
        "mono16" => 2,
        "bgr8" | "rgb8" => 3,
        other => return Err(ImageError::UnsupportedEncoding(other.to_owned())),
    };
    let (w, h) = (msg.width, msg.height);
    if w == 0 || h == 0 {
        return Err(ImageError::Empty {
            width: w,
            height: h,
        });
    }
    if msg.is_bigendian > 1 {
        return Err(ImageError::BadEndianFlag(msg.is_bigendian));
    }
    let row_bytes = u64::from(w) * bytes_per_pixel;
    if u64::from(msg.step) < row_bytes {
        return Err(ImageError::StepTooSmall {
            step: msg.step,
            row_bytes,
        });
    }
    let expected = u64::from(msg.step) * u64::from(h);
    if msg.data.len() as u64 != expected {
        return Err(ImageError::DataSize {
            expected,
            found: msg.data.len(),
        });
    }
    // Every length below is at most data.len(), so usize holds it.
    let step = msg.step as usize;
    let row_bytes = row_bytes as usize;
    let rows = msg.data.chunks_exact(step).map(|r| &r[..row_bytes]);
    let pixels = w as usize * h as usize;
    let grey = match msg.encoding.as_str() {
        "mono8" => {
            let mut out = Vec::with_capacity(pixels);
            rows.for_each(|r| out.extend_from_slice(r));
            GreyImage::Eight(GrayImage::from_raw(w, h, out).unwrap_or_default())
        }
        "mono16" => {
            let big = msg.is_bigendian == 1;
            let mut out = Vec::with_capacity(pixels);
            for r in rows {
                out.extend(r.chunks_exact(2).map(|p| {
                    let b = [p[0], p[1]];
                    if big {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    }
                }));
            }
            GreyImage::Sixteen(Grey16Image::from_raw(w, h, out).unwrap_or_default())
        }
        enc => {
            let bgr = enc == "bgr8";
            let mut out = Vec::with_capacity(pixels);
            for r in rows {
                out.extend(r.chunks_exact(3).map(|p| {
                    if bgr {
                        luma(p[2], p[1], p[0])
                    } else {
                        luma(p[0], p[1], p[2])
                    }
                }));
            }
            GreyImage::Eight(GrayImage::from_raw(w, h, out).unwrap_or_default())
        }
    };
    Ok(grey)
}

/// A `mono8` message of an 8-bit grey image (rows unpadded).
pub fn grey8_to_image(header: Header, grey: &GrayImage) -> Image {
    let (width, height) = grey.dimensions();
    Image {
        header,
        height,
        width,
        encoding: "mono8".to_owned(),
        is_bigendian: 0,
        step: width,
        data: grey.as_raw().clone(),
    }
}

/// A `mono16` message of a 16-bit grey image (little-endian, rows unpadded).
///
/// # Panics
/// If a row is 4 GiB or longer.
pub fn grey16_to_image(header: Header, grey: &Grey16Image) -> Image {
    let (width, height) = grey.dimensions();
    Image {
        header,
        height,
        width,
        encoding: "mono16".to_owned(),
        is_bigendian: 0,
        step: width.checked_mul(2).expect("mono16 row longer than 4 GiB"),
        data: grey.as_raw().iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::default(),
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    #[test]
    fn mono8_passes_through_and_drops_row_padding() {
        let m = msg("mono8", 2, 2, 3, vec![1, 2, 99, 3, 4, 99]);
        let GreyImage::Eight(g) = image_to_grey(&m).unwrap() else {
            panic!("8-bit")
        };
        assert_eq!(g.as_raw(), &[1, 2, 3, 4]);
        let back = grey8_to_image(Header::default(), &g);
        assert_eq!((back.step, back.data.as_slice()), (2, &[1u8, 2, 3, 4][..]));
    }

    #[test]
    fn mono16_honours_byte_order() {
        let mut m = msg("mono16", 2, 1, 4, vec![0x34, 0x12, 0xff, 0x00]);
        let GreyImage::Sixteen(g) = image_to_grey(&m).unwrap() else {
            panic!("16-bit")
        };
        assert_eq!(g.as_raw(), &[0x1234, 0x00ff]);
        m.is_bigendian = 1;
        let GreyImage::Sixteen(g) = image_to_grey(&m).unwrap() else {
            panic!("16-bit")
        };
        assert_eq!(g.as_raw(), &[0x3412, 0xff00]);
        let back = grey16_to_image(Header::default(), &g);
        assert_eq!(back.data, vec![0x12, 0x34, 0x00, 0xff]);
        let g8 = GreyImage::Sixteen(Grey16Image::from_raw(3, 1, vec![0, 32896, 65535]).unwrap())
            .into_grey8();
        assert_eq!(g8.as_raw(), &[0, 128, 255]);
    }

    #[test]
    fn colour_becomes_bt601_luma() {
        // Pure red, green, blue, white, and one mixed pixel, in RGB order.
        let rgb = vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255, 10, 200, 30];
        let GreyImage::Eight(g) = image_to_grey(&msg("rgb8", 5, 1, 15, rgb.clone())).unwrap()
        else {
            panic!("8-bit")
        };
        // 0.299 * 255 = 76.2, 0.587 * 255 = 149.7, 0.114 * 255 = 29.1,
        // 0.299 * 10 + 0.587 * 200 + 0.114 * 30 = 123.8.
        assert_eq!(g.as_raw(), &[76, 150, 29, 255, 124]);
        let bgr: Vec<u8> = rgb.chunks(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
        let GreyImage::Eight(g2) = image_to_grey(&msg("bgr8", 5, 1, 15, bgr)).unwrap() else {
            panic!("8-bit")
        };
        assert_eq!(g, g2);
        // Against the real-valued formula, on every grey level and a few colours.
        for v in 0..=255u8 {
            assert_eq!(luma(v, v, v), v);
        }
        for (r, g, b) in [(1, 2, 3), (250, 3, 70), (17, 171, 239), (128, 64, 32)] {
            let exact = 0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b);
            assert!((f64::from(luma(r, g, b)) - exact).abs() <= 0.5 + 1e-3);
        }
    }

    #[test]
    fn bad_messages_are_refused() {
        assert_eq!(
            image_to_grey(&msg("yuv422", 2, 2, 4, vec![0; 8])),
            Err(ImageError::UnsupportedEncoding("yuv422".into()))
        );
        assert_eq!(
            image_to_grey(&msg("mono8", 0, 2, 0, vec![])),
            Err(ImageError::Empty {
                width: 0,
                height: 2
            })
        );
        assert_eq!(
            image_to_grey(&msg("bgr8", 2, 2, 5, vec![0; 10])),
            Err(ImageError::StepTooSmall {
                step: 5,
                row_bytes: 6
            })
        );
        assert_eq!(
            image_to_grey(&msg("mono8", 2, 2, 2, vec![0; 5])),
            Err(ImageError::DataSize {
                expected: 4,
                found: 5
            })
        );
        // A header claiming 4 Gi x 4 Gi pixels with 4 bytes of data.
        assert!(matches!(
            image_to_grey(&msg("mono16", u32::MAX, u32::MAX, u32::MAX, vec![0; 4])),
            Err(ImageError::StepTooSmall { .. })
        ));
        assert!(matches!(
            image_to_grey(&msg("mono8", u32::MAX, u32::MAX, u32::MAX, vec![0; 4])),
            Err(ImageError::DataSize { .. })
        ));
        let mut m = msg("mono16", 1, 1, 2, vec![0; 2]);
        m.is_bigendian = 2;
        assert_eq!(image_to_grey(&m), Err(ImageError::BadEndianFlag(2)));
        assert!(
            ImageError::StepTooSmall {
                step: 5,
                row_bytes: 6
            }
            .to_string()
            .contains("step 5")
        );
    }
}
