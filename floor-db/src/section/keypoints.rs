//! The keypoints of the map images: `KOFF` (`images + 1` offsets into the keypoint tables),
//! `KPTS` (positions, `x, y` as `u16` fixed point) and either `DESC` (128-byte SIFT
//! descriptors) or `KCOD` (PCA codes of the descriptors, compressed storage).

#[cfg(feature = "alloc")]
use alloc::vec::Vec;

use floor_graph::Camera;
use floor_graph::container::{Container, ContainerError};
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_len, check_offsets, counted, table, tag};
use crate::section::info::Info;

/// Bytes per SIFT descriptor.
pub(crate) const DESC_LEN: usize = 128;
/// Bytes per keypoint position: `x, y`, `u16` each.
#[cfg(feature = "alloc")]
pub(crate) const KPT_LEN: usize = 4;

/// The fields of the `KCOD` header.
pub(crate) mod field {
    /// The header of `KCOD`.
    pub(crate) mod kcod {
        use floor_graph::wire::Field;

        pub const DIMS: Field<u16> = Field::new("code length", 0);
        pub const RESERVED: Field<u16> = Field::new("reserved", 2);
        pub const LEN: usize = RESERVED.end();
    }
}

/// The checked keypoint sections of a map.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Keypoints<'a> {
    offsets: Array<'a, u32>,
    /// `x, y` per keypoint.
    positions: Array<'a, u16>,
    /// `DESC` (empty with `KCOD`).
    descriptors: &'a [u8],
    /// `KCOD`'s codes (empty with `DESC`).
    codes: &'a [u8],
    /// `KCOD`'s code length, 0 with `DESC`.
    code_dims: usize,
    frac_bits: u8,
}

impl<'a> Keypoints<'a> {
    /// Checks the lengths of `KOFF` and `KPTS` against `INFO`'s counts; the descriptors come
    /// from [`parse_descriptors`](Self::parse_descriptors).
    pub(crate) fn parse(container: &Container<'a>, info: &Info) -> Result<Self, MapError> {
        let offsets = table::<u32>(
            tag::KOFF,
            "keypoint offsets",
            container.require(tag::KOFF)?,
            info.images.checked_add(1),
        )?;
        let positions = table::<u16>(
            tag::KPTS,
            "keypoint positions",
            container.require(tag::KPTS)?,
            info.keypoints.checked_mul(2),
        )?;
        Ok(Self {
            offsets,
            positions,
            descriptors: &[],
            codes: &[],
            code_dims: 0,
            frac_bits: info.frac_bits,
        })
    }

    /// Checks `DESC`, or `KCOD` (which needs a PCA basis of `pca_dims` components and no
    /// `DESC`), against `keypoints`.
    pub(crate) fn parse_descriptors(
        &mut self,
        container: &Container<'a>,
        keypoints: usize,
        pca_dims: Option<usize>,
    ) -> Result<(), MapError> {
        let Some(body) = container.section(tag::KCOD) else {
            let descriptors = container.require(tag::DESC)?;
            let len = counted(keypoints.checked_mul(DESC_LEN))?;
            check_len(tag::DESC, descriptors, Len::Exactly(len))?;
            self.descriptors = descriptors;
            return Ok(());
        };
        if container.section(tag::DESC).is_some() {
            return Err(MapError::BadField {
                tag: tag::KCOD,
                field: "present together with DESC",
            });
        }
        let pca_dims = pca_dims.ok_or(MapError::Container(ContainerError::MissingSection {
            tag: tag::PCAB,
        }))?;
        use field::kcod as k;
        let bad_length = MapError::BadField {
            tag: tag::KCOD,
            field: "code length (1..=PCA components)",
        };
        let mut cursor = Cursor::new(body);
        let header = cursor.take("header", k::LEN).map_err(|_| bad_length)?;
        let short = MapError::short(tag::KCOD);
        let dims = usize::from(k::DIMS.get(header).map_err(&short)?);
        if dims == 0 || dims > pca_dims {
            return Err(bad_length);
        }
        if k::RESERVED.get(header).map_err(&short)? != 0 {
            return Err(MapError::BadField {
                tag: tag::KCOD,
                field: "reserved",
            });
        }
        let len = counted(
            keypoints
                .checked_mul(dims)
                .and_then(|n| n.checked_add(k::LEN)),
        )?;
        check_len(tag::KCOD, body, Len::Exactly(len))?;
        self.codes = cursor.rest();
        self.code_dims = dims;
        Ok(())
    }

    /// Checks the entries: offsets from 0, non-decreasing by at most `INFO`'s node count per
    /// image, ending at the keypoint count; every position on the pixel-centre grid
    /// `[0, W - 1] x [0, H - 1]` of `camera`.
    pub(crate) fn validate(&self, info: &Info, camera: &Camera) -> Result<(), MapError> {
        check_offsets(
            tag::KOFF,
            self.offsets,
            info.keypoints,
            u32::from(info.nodes),
        )?;
        let (xmax, ymax) = (
            (camera.width - 1) << self.frac_bits,
            (camera.height - 1) << self.frac_bits,
        );
        if let Some(value) = self
            .positions
            .iter()
            .enumerate()
            .position(|(v, p)| u32::from(p) > if v % 2 == 0 { xmax } else { ymax })
        {
            return Err(MapError::BadEntry {
                tag: tag::KPTS,
                index: value / 2,
            });
        }
        Ok(())
    }

    /// `KCOD`'s code length, or `None` for `DESC`.
    pub(crate) const fn code_dims(&self) -> Option<usize> {
        if self.code_dims == 0 {
            None
        } else {
            Some(self.code_dims)
        }
    }

    /// The keypoints of image `i`.
    pub(crate) fn image(&self, i: usize) -> Option<ImageKeypoints<'a>> {
        let start = self.offsets.get(i)? as usize;
        let count = (self.offsets.get(i.checked_add(1)?)? as usize).checked_sub(start)?;
        let d = self.code_dims;
        Some(ImageKeypoints {
            positions: self
                .positions
                .slice(start.checked_mul(2)?, count.checked_mul(2)?)?,
            descriptors: if d == 0 {
                let from = start.checked_mul(DESC_LEN)?;
                self.descriptors
                    .get(from..from.checked_add(count.checked_mul(DESC_LEN)?)?)?
            } else {
                &[]
            },
            codes: self
                .codes
                .get(start.checked_mul(d)?..)?
                .get(..count.checked_mul(d)?)?,
            code_dims: d,
            frac_bits: self.frac_bits,
        })
    }
}

/// The keypoints of one map image, zero-copy.
#[derive(Clone, Copy, Debug)]
pub struct ImageKeypoints<'a> {
    /// `x, y` per keypoint.
    positions: Array<'a, u16>,
    descriptors: &'a [u8],
    codes: &'a [u8],
    code_dims: usize,
    frac_bits: u8,
}

impl<'a> ImageKeypoints<'a> {
    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.positions.len() / 2
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Pixel position `(x, y)` of keypoint `j`.
    pub fn position(&self, j: usize) -> Option<[f32; 2]> {
        let p = self.positions.slice(j.checked_mul(2)?, 2)?;
        let s = 1.0 / f32::from(1u16 << self.frac_bits);
        Some([f32::from(p.get(0)?) * s, f32::from(p.get(1)?) * s])
    }
    /// Bytes per descriptor code when the map stores PCA codes
    /// ([`Map::keypoint_code_dims`](crate::Map::keypoint_code_dims)), else 0.
    pub const fn code_dims(&self) -> usize {
        self.code_dims
    }
    /// The PCA code of keypoint `j`, in a map with compressed descriptors.
    pub fn code(&self, j: usize) -> Option<&'a [u8]> {
        if self.code_dims == 0 {
            return None;
        }
        self.codes
            .get(j.checked_mul(self.code_dims)?..)?
            .get(..self.code_dims)
    }
    /// Descriptor of keypoint `j` (`None` in a map with compressed descriptors: see
    /// [`code`](Self::code)).
    pub fn descriptor(&self, j: usize) -> Option<&'a [u8; DESC_LEN]> {
        self.descriptors
            .get(j.checked_mul(DESC_LEN)?..)?
            .get(..DESC_LEN)?
            .try_into()
            .ok()
    }
}

/// The `KOFF` section of `offsets` (feature `alloc`).
#[cfg(feature = "alloc")]
pub(crate) fn emit_offsets(offsets: &[u32]) -> Vec<u8> {
    offsets.iter().flat_map(|o| o.to_le_bytes()).collect()
}

/// The `KPTS` section of pixel `positions` (feature `alloc`) with `frac_bits` fractional
/// bits, rounded and saturated to `u16`.
#[cfg(feature = "alloc")]
pub(crate) fn emit_positions<'p>(
    positions: impl ExactSizeIterator<Item = &'p [f32; 2]>,
    frac_bits: u8,
) -> Vec<u8> {
    let unit = f32::from(1u16 << frac_bits);
    let mut body = Vec::with_capacity(positions.len() * KPT_LEN);
    for &v in positions.flatten() {
        let fixed = crate::fmap::round(v * unit).clamp(0.0, f32::from(u16::MAX)) as u16;
        body.extend_from_slice(&fixed.to_le_bytes());
    }
    body
}

/// The `DESC` section of `descriptors` (feature `alloc`).
#[cfg(feature = "alloc")]
pub(crate) fn emit_descriptors<'d>(
    descriptors: impl Iterator<Item = &'d [u8; DESC_LEN]>,
) -> Vec<u8> {
    descriptors.flatten().copied().collect()
}

/// The `KCOD` section (feature `alloc`): codes of `dims` bytes, appended by `project` for
/// each of `descriptors`.
#[cfg(feature = "alloc")]
pub(crate) fn emit_codes<'d>(
    dims: usize,
    descriptors: impl ExactSizeIterator<Item = &'d [u8; DESC_LEN]>,
    mut project: impl FnMut(&[u8; DESC_LEN], &mut Vec<u8>),
) -> Result<Vec<u8>, MapError> {
    let mut body = crate::fmap::header(tag::KCOD, field::kcod::LEN, |b| {
        field::kcod::DIMS.set(b, dims as u16)
    })?;
    body.reserve(descriptors.len() * dims);
    for d in descriptors {
        project(d, &mut body);
    }
    Ok(body)
}
