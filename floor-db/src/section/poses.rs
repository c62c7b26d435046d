//! `POSE`: one camera pose per image, `x, y, yaw` as `f64` (metres, radians, map frame).

use floor_graph::wire::Array;

use crate::MapError;
use crate::fmap::{table, tag};

/// Bytes per pose: `x, y, yaw`, `f64` each.
#[cfg(feature = "alloc")]
pub(crate) const POSE_LEN: usize = 24;

/// Length of `POSE` for `images` images.
#[cfg(feature = "alloc")]
pub(crate) const fn poses_len(images: usize) -> usize {
    images * POSE_LEN
}

/// The checked poses of a map.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Poses<'a> {
    /// `x, y, yaw` per image.
    values: Array<'a, f64>,
}

impl<'a> Poses<'a> {
    /// Checks the length against the image count.
    pub(crate) fn parse(body: &'a [u8], images: usize) -> Result<Self, MapError> {
        let values = table::<f64>(tag::POSE, "poses", body, images.checked_mul(3))?;
        Ok(Self { values })
    }

    /// Refuses a non-finite pose ([`MapError::BadEntry`] naming the image).
    pub(crate) fn validate(&self) -> Result<(), MapError> {
        match self.values.iter().position(|v| !v.is_finite()) {
            Some(value) => Err(MapError::BadEntry {
                tag: tag::POSE,
                index: value / 3,
            }),
            None => Ok(()),
        }
    }

    /// Camera pose `x, y, yaw` of image `i`.
    pub(crate) fn get(&self, i: usize) -> Option<[f64; 3]> {
        let p = self.values.slice(i.checked_mul(3)?, 3)?;
        Some([p.get(0)?, p.get(1)?, p.get(2)?])
    }
}

/// The `POSE` section of `poses` (feature `alloc`).
#[cfg(feature = "alloc")]
pub(crate) fn emit(poses: &[[f64; 3]]) -> alloc::vec::Vec<u8> {
    let mut body = alloc::vec::Vec::with_capacity(poses_len(poses.len()));
    for v in poses.iter().flatten() {
        body.extend_from_slice(&v.to_le_bytes());
    }
    body
}
