//! `INFO` (counts, embedding layout, model identity: the single source of every size) and
//! `CAMR` (the ideal camera and `T_base_camera`), the two fixed-size sections: their field
//! tables, parse and emit.

use floor_graph::{Camera, Pose2};

use crate::MapError;
use crate::fmap::{Quantization, tag};

/// Largest embedding dimension a map may have.
pub const MAX_DIM: usize = 1024;

pub(crate) mod field {
    /// `INFO`.
    pub(crate) mod info {
        use floor_graph::wire::Field;

        pub const IMAGES: Field<u32> = Field::new("images", 0);
        pub const KEYPOINTS: Field<u32> = Field::new("keypoints", 4);
        pub const DIM: Field<u32> = Field::new("embedding dimension", 8);
        pub const QUANT: Field<u8> = Field::new("quantization", 12);
        pub const FRAC_BITS: Field<u8> = Field::new("keypoint fractional bits", 13);
        pub const NODES: Field<u16> = Field::new("nodes", 14);
        pub const SCALE: Field<f32> = Field::new("embedding scale", 16);
        pub const RESERVED: Field<u32> = Field::new("reserved", 20);
        pub const MODEL: Field<u64> = Field::new("model", 24);
        pub const LEN: usize = MODEL.end();
    }
    /// `CAMR`.
    pub(crate) mod camr {
        use floor_graph::wire::Field;

        pub const WIDTH: Field<u32> = Field::new("image width", 0);
        pub const HEIGHT: Field<u32> = Field::new("image height", 4);
        pub const MPP: Field<f64> = Field::new("metres per pixel", 8);
        /// `T_base_camera` as `x, y, yaw`: `MOUNT.nth(0..3)`.
        pub const MOUNT: Field<f64> = Field::new("mount", 16);
        pub const LEN: usize = MOUNT.nth(2).end();
    }
}

/// Length of `INFO`.
pub(crate) const INFO_LEN: usize = field::info::LEN;
/// Length of `CAMR`.
pub(crate) const CAMR_LEN: usize = field::camr::LEN;

/// The `INFO` section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Info {
    pub images: usize,
    pub keypoints: usize,
    pub dim: usize,
    pub quantization: Quantization,
    pub frac_bits: u8,
    pub nodes: u16,
    pub scale: f32,
    pub model: u64,
}

impl Info {
    /// Checks the fields that need no other section (the fractional bits are checked
    /// against the camera by [`check_camera`](Self::check_camera)). The body's length is
    /// checked by its type ([`fixed`](crate::fmap::fixed)), so every field reads in bounds.
    pub(crate) fn parse(body: &[u8; INFO_LEN]) -> Result<Self, MapError> {
        use field::info as i;
        let bad = |field| MapError::BadField {
            tag: tag::INFO,
            field,
        };
        let short = MapError::short(tag::INFO);
        let images = i::IMAGES.get(body).map_err(&short)? as usize;
        let keypoints = i::KEYPOINTS.get(body).map_err(&short)? as usize;
        let dim = i::DIM.get(body).map_err(&short)? as usize;
        if dim == 0 || dim > MAX_DIM {
            return Err(bad("embedding dimension"));
        }
        let quantization = Quantization::from_code(i::QUANT.get(body).map_err(&short)?)
            .ok_or(bad("quantization"))?;
        let frac_bits = i::FRAC_BITS.get(body).map_err(&short)?;
        let nodes = i::NODES.get(body).map_err(&short)?;
        let scale = i::SCALE.get(body).map_err(&short)?;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(bad("embedding scale"));
        }
        if i::RESERVED.get(body).map_err(&short)? != 0 {
            return Err(bad("reserved"));
        }
        let model = i::MODEL.get(body).map_err(&short)?;
        Ok(Self {
            images,
            keypoints,
            dim,
            quantization,
            frac_bits,
            nodes,
            scale,
            model,
        })
    }

    /// Refuses fractional bits with which fixed-point keypoints cannot reach the last pixel
    /// centre of `camera`'s image.
    pub(crate) fn check_camera(&self, camera: &Camera) -> Result<(), MapError> {
        let max_side = u64::from(camera.width.max(camera.height));
        if self.frac_bits > 8 || ((max_side - 1) << self.frac_bits) > u64::from(u16::MAX) {
            return Err(MapError::BadField {
                tag: tag::INFO,
                field: "keypoint fractional bits",
            });
        }
        Ok(())
    }

    /// The `INFO` section (feature `alloc`; counts above `u32::MAX` were refused by the
    /// builder).
    #[cfg(feature = "alloc")]
    pub(crate) fn emit(&self) -> Result<alloc::vec::Vec<u8>, MapError> {
        use field::info as i;
        crate::fmap::header(tag::INFO, INFO_LEN, |out| {
            i::IMAGES.set(out, self.images as u32)?;
            i::KEYPOINTS.set(out, self.keypoints as u32)?;
            i::DIM.set(out, self.dim as u32)?;
            i::QUANT.set(out, self.quantization.code())?;
            i::FRAC_BITS.set(out, self.frac_bits)?;
            i::NODES.set(out, self.nodes)?;
            i::SCALE.set(out, self.scale)?;
            i::MODEL.set(out, self.model)
        })
    }
}

/// The fractional bits of fixed-point keypoint coordinates for `camera`: as many as fit in
/// `u16` (at most 8).
#[cfg(feature = "alloc")]
pub(crate) fn frac_bits(camera: &Camera) -> u8 {
    let max = u32::from(u16::MAX);
    let side = camera.width.max(camera.height) - 1;
    (0..=8u8)
        .rev()
        .find(|&b| (u64::from(side) << b) <= u64::from(max))
        .unwrap_or(0)
}

/// The `CAMR` section: the ideal camera the map's keypoints are in, and its mount.
pub(crate) fn parse_camera(body: &[u8; CAMR_LEN]) -> Result<(Camera, Pose2), MapError> {
    use field::camr as c;
    let short = MapError::short(tag::CAMR);
    let camera = Camera::ideal(
        c::WIDTH.get(body).map_err(&short)?,
        c::HEIGHT.get(body).map_err(&short)?,
        c::MPP.get(body).map_err(&short)?,
    );
    let mount = Pose2::new(
        c::MOUNT.nth(0).get(body).map_err(&short)?,
        c::MOUNT.nth(1).get(body).map_err(&short)?,
        c::MOUNT.nth(2).get(body).map_err(&short)?,
    );
    let bad = |field| MapError::BadField {
        tag: tag::CAMR,
        field,
    };
    if camera.width == 0 || camera.height == 0 {
        return Err(bad("image size"));
    }
    if !(camera.metres_per_pixel.is_finite() && camera.metres_per_pixel > 0.0) {
        return Err(bad("metres per pixel"));
    }
    if !mount.is_finite() {
        return Err(bad("mount"));
    }
    Ok((camera, mount))
}

/// The `CAMR` section (feature `alloc`) of `camera` mounted at `mount`.
#[cfg(feature = "alloc")]
pub(crate) fn emit_camera(camera: &Camera, mount: &Pose2) -> Result<alloc::vec::Vec<u8>, MapError> {
    use field::camr as c;
    crate::fmap::header(tag::CAMR, CAMR_LEN, |out| {
        c::WIDTH.set(out, camera.width)?;
        c::HEIGHT.set(out, camera.height)?;
        c::MPP.set(out, camera.metres_per_pixel)?;
        for (k, v) in [mount.x, mount.y, mount.yaw].into_iter().enumerate() {
            c::MOUNT.nth(k).set(out, v)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use floor_graph::wire::Short;

    use super::*;

    #[test]
    fn a_short_field_is_an_error_naming_it() {
        let short = field::info::MODEL.get(&[0; 30]).unwrap_err();
        assert_eq!(
            short,
            Short {
                field: "model",
                start: 24,
                width: 8,
                len: 30
            }
        );
        assert_eq!(
            MapError::short(tag::INFO)(short).to_string(),
            "map file: section INFO truncated: `model` (bytes 24..32) runs past the end of 30 bytes"
        );
        let mut info = [0; INFO_LEN];
        info[8] = 4;
        info[16..20].copy_from_slice(&1.0f32.to_le_bytes());
        assert_eq!(Info::parse(&info).map(|i| i.dim), Ok(4));
        assert!(matches!(
            crate::fmap::fixed::<INFO_LEN>(tag::INFO, &info[..31]),
            Err(MapError::SectionLength { found: 31, .. })
        ));
    }
}
