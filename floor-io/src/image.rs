//! Image loading (any depth, grey or colour, to 8-bit grey) and PNG writing.

use std::path::Path;

use image::{DynamicImage, GrayImage, ImageEncoder, ImageReader};

use crate::DataError;

fn image_error(path: &Path, e: image::ImageError) -> DataError {
    match e {
        // Opening failed: an I/O error. Reading failed mid-file: a corrupt (truncated) image.
        image::ImageError::IoError(source)
            if matches!(
                source.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied
            ) =>
        {
            DataError::io(path, source)
        }
        other => DataError::Image {
            path: path.into(),
            reason: other.to_string(),
        },
    }
}

/// Converts any decoded image to 8-bit grey: 16-bit and float samples are scaled to 0..255,
/// colour becomes luma (Rec. 709 weights, as the `image` crate computes it), alpha is dropped.
pub fn to_grey8(img: DynamicImage) -> GrayImage {
    match img {
        DynamicImage::ImageLuma8(g) => g,
        other => other.to_luma8(),
    }
}

/// The largest width and height [`load_grey`] accepts when the expected size is not known
/// (a floor photo, a single frame): 16384 px each, 256 MiB as 8-bit grey.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Loads an image file (PNG, JPEG or TIFF; 8/16-bit grey or colour) as 8-bit grey, refusing
/// one wider or higher than [`MAX_IMAGE_SIDE`] before decoding it.
///
/// # Errors
/// [`DataError::Io`] when the file cannot be opened, [`DataError::ImageTooLarge`] for a header past
/// the limit, [`DataError::Image`] when it cannot be decoded.
pub fn load_grey(path: &Path) -> Result<GrayImage, DataError> {
    load_grey_within(path, (MAX_IMAGE_SIDE, MAX_IMAGE_SIDE))
}

/// Loads an image as 8-bit grey, refusing one wider or higher than `limit` `(width,
/// height)` from its header, before any pixel is decoded (the decoder is also given the
/// limit and an allocation bound to match).
///
/// # Errors
/// As [`load_grey`], with `limit` as the bound.
pub fn load_grey_within(path: &Path, limit: (u32, u32)) -> Result<GrayImage, DataError> {
    let found = image_size(path)?;
    if found.0 > limit.0 || found.1 > limit.1 {
        return Err(DataError::ImageTooLarge {
            path: path.into(),
            found,
            limit,
        });
    }
    let mut reader = ImageReader::open(path)
        .map_err(|e| DataError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| DataError::io(path, e))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(limit.0);
    limits.max_image_height = Some(limit.1);
    // 16-bit RGBA output plus the grey copy, with room for the decoder's own buffers.
    let pixels = u64::from(limit.0) * u64::from(limit.1);
    limits.max_alloc = Some(pixels.saturating_mul(10).max(1 << 24));
    reader.limits(limits);
    let img = reader.decode().map_err(|e| image_error(path, e))?;
    Ok(to_grey8(img))
}

/// Loads an image and checks that it is `expected` `(width, height)`, from its header before
/// decoding (so a file that would decode to a huge image costs nothing).
///
/// # Errors
/// As [`load_grey`], and [`DataError::ImageSize`] for another size.
pub fn load_grey_sized(path: &Path, expected: (u32, u32)) -> Result<GrayImage, DataError> {
    let found = image_size(path)?;
    if found != expected {
        return Err(DataError::ImageSize {
            path: path.into(),
            expected,
            found,
        });
    }
    let img = load_grey_within(path, expected)?;
    // The header said so, but a decoder could still disagree.
    if img.dimensions() != expected {
        return Err(DataError::ImageSize {
            path: path.into(),
            expected,
            found: img.dimensions(),
        });
    }
    Ok(img)
}

/// Reads only the header of an image file: `(width, height)`.
///
/// # Errors
/// As [`load_grey`].
pub fn image_size(path: &Path) -> Result<(u32, u32), DataError> {
    image::image_dimensions(path).map_err(|e| image_error(path, e))
}

/// Encodes an 8-bit grey image as PNG (fast deflate: synthetic floors hardly compress).
///
/// # Errors
/// [`DataError::Image`] if encoding fails.
pub fn encode_png(path: &Path, img: &GrayImage) -> Result<Vec<u8>, DataError> {
    encode_png_pixels(
        path,
        img.as_raw(),
        img.dimensions(),
        image::ExtendedColorType::L8,
    )
}

fn encode_png_pixels(
    path: &Path,
    pixels: &[u8],
    (width, height): (u32, u32),
    colour: image::ExtendedColorType,
) -> Result<Vec<u8>, DataError> {
    let mut bytes = Vec::with_capacity(pixels.len() + 1024);
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    enc.write_image(pixels, width, height, colour)
        .map_err(|e| image_error(path, e))?;
    Ok(bytes)
}

/// Writes an 8-bit grey PNG atomically.
///
/// # Errors
/// [`DataError::Io`] or [`DataError::Image`] naming the file.
pub fn save_png(path: &Path, img: &GrayImage) -> Result<(), DataError> {
    let bytes = encode_png(path, img)?;
    crate::atomic::write_bytes_atomic(path, &bytes)
}

/// Writes an 8-bit RGB PNG atomically (pictures for people: mosaics, plots).
///
/// # Errors
/// [`DataError::Io`] or [`DataError::Image`] naming the file.
pub fn save_rgb_png(path: &Path, img: &image::RgbImage) -> Result<(), DataError> {
    let bytes = encode_png_pixels(
        path,
        img.as_raw(),
        (img.width(), img.height()),
        image::ExtendedColorType::Rgb8,
    )?;
    crate::atomic::write_bytes_atomic(path, &bytes)
}
