//! A floor from the user's own large photo or stitched mosaic.

use std::path::{Path, PathBuf};

use super::Floor;
use crate::{Camera, DataError};

/// A floor that is one grey image: pixel `(i, j)` (column, row from the top) is the texel
/// whose centre lies at `((i + 0.5) t, (H - 1 - j + 0.5) t)` metres, so the photo's
/// bottom-left corner is the world origin, `+x` runs right and `+y` runs up the photo.
#[derive(Debug)]
pub struct PhotoFloor {
    path: Option<PathBuf>,
    texel: f64,
    width: usize,
    height: usize,
    /// Rows from the bottom (world `y` increasing), values in `[0, 1]`.
    data: Vec<f32>,
}

impl PhotoFloor {
    /// Loads a photo (any format and depth the crate reads) with `metres_per_pixel` metres per
    /// photo pixel.
    ///
    /// # Errors
    /// [`DataError::Io`] or [`DataError::Image`] for the file; [`DataError::InvalidArgument`] for a bad scale.
    pub fn open(path: &Path, metres_per_pixel: f64) -> Result<Self, DataError> {
        let img = crate::image::load_grey(path)?;
        let mut floor = Self::from_image(&img, metres_per_pixel)?;
        floor.path = Some(path.to_owned());
        Ok(floor)
    }

    /// A floor from an image in memory.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for a non-positive or non-finite scale or an empty image.
    pub fn from_image(img: &image::GrayImage, metres_per_pixel: f64) -> Result<Self, DataError> {
        if !(metres_per_pixel.is_finite() && metres_per_pixel > 0.0) {
            return Err(DataError::invalid(
                "photo meters per pixel must be finite and > 0",
            ));
        }
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || h == 0 {
            return Err(DataError::invalid("photo is empty"));
        }
        let mut data = vec![0f32; w * h];
        for (j, row) in img.as_raw().chunks_exact(w).enumerate() {
            let dst = (h - 1 - j) * w;
            for (d, s) in data[dst..dst + w].iter_mut().zip(row) {
                *d = f32::from(*s) / 255.0;
            }
        }
        Ok(Self {
            path: None,
            texel: metres_per_pixel,
            width: w,
            height: h,
            data,
        })
    }

    /// The region covered, `[x0, y0, x1, y1]` metres.
    pub fn extent(&self) -> [f64; 4] {
        [
            0.0,
            0.0,
            self.width as f64 * self.texel,
            self.height as f64 * self.texel,
        ]
    }

    /// Checks that a camera centred anywhere in `area` (`[x0, y0, x1, y1]` m) at any yaw
    /// sees only photo, with a margin for the renderer's filters.
    ///
    /// # Errors
    /// [`DataError::FloorTooSmall`] naming the photo, the region needed and the region it covers.
    pub fn check_covers(&self, area: [f64; 4], camera: &Camera) -> Result<(), DataError> {
        let [fw, fh] = camera.footprint();
        let reach = 0.5 * fw.hypot(fh) + 4.0 * camera.metres_per_pixel + 2.0 * self.texel;
        let needed = [
            area[0] - reach,
            area[1] - reach,
            area[2] + reach,
            area[3] + reach,
        ];
        let have = self.extent();
        if needed[0] < have[0] || needed[1] < have[1] || needed[2] > have[2] || needed[3] > have[3]
        {
            return Err(DataError::FloorTooSmall {
                path: self.path.clone(),
                needed,
                available: have,
            });
        }
        Ok(())
    }
}

impl Floor for PhotoFloor {
    fn texel_size(&self) -> f64 {
        self.texel
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        Some(self.extent())
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        let inside = ix0 >= 0
            && iy0 >= 0
            && ix0 as usize + w <= self.width
            && iy0 as usize + h <= self.height;
        if !inside || out.len() < w * h {
            let t = self.texel;
            return Err(DataError::FloorTooSmall {
                path: self.path.clone(),
                needed: [
                    ix0 as f64 * t,
                    iy0 as f64 * t,
                    (ix0 + w as i64) as f64 * t,
                    (iy0 + h as i64) as f64 * t,
                ],
                available: self.extent(),
            });
        }
        for y in 0..h {
            let src = (iy0 as usize + y) * self.width + ix0 as usize;
            out[y * w..(y + 1) * w].copy_from_slice(&self.data[src..src + w]);
        }
        Ok(())
    }
}
