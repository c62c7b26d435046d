//! A landmark map written directly (feature `alloc`): landmarks already in floor coordinates
//! with their codes and the PCA basis they are codes of, instead of merged from the map
//! images' keypoints as [`MapBuilder::landmarks`](crate::MapBuilder::landmarks) does. For
//! landmarks from elsewhere: a synthetic floor of any area (scale benchmarks without
//! rendering), or a map re-written from another's landmarks.

use alloc::vec;
use alloc::vec::Vec;

use floor_graph::container::{ContainerError, Tag};
use floor_graph::{Camera, Pose2};

use super::train::{kd_depth, kd_tree};
use crate::MapError;
use crate::fmap::{Quantization, tag};
use crate::section::info::{self, Info, MAX_DIM};
use crate::section::keypoints::{self, DESC_LEN};
use crate::section::landmarks::{self as landmark_section, Landmark};
use crate::section::pca::{self, MAX_PCA_DIMS};
use crate::section::{embeddings, poses};

/// Everything a landmark map holds, ready to write with [`write_landmark_map`].
#[derive(Clone, Copy, Debug)]
pub struct DirectLandmarkMap<'a> {
    /// The ideal camera of the map's pixels (and the frames'), no lens, no tilt.
    pub camera: Camera,
    /// The camera's pose in the robot's `base_link` frame.
    pub mount: Pose2,
    /// Identity of the weights file the images' embeddings came from (0 when none).
    pub model: u64,
    /// Graph nodes per frame.
    pub nodes: u16,
    /// Embedding dimension, `1..=1024` (also with no images).
    pub dim: usize,
    /// The map images' camera poses `x, y, yaw` (may be empty).
    pub poses: &'a [[f64; 3]],
    /// Their embeddings, `dim` values each, symmetric `i8` quantized on writing.
    pub embeddings: &'a [f32],
    /// The descriptor PCA: mean descriptor.
    pub pca_mean: &'a [f32; DESC_LEN],
    /// Its components (orthonormal rows, strongest first), `1..=MAX_PCA_DIMS`.
    pub pca_basis: &'a [[f32; DESC_LEN]],
    /// Descriptor units per code step, `> 0`.
    pub pca_scale: f32,
    /// The landmarks, any order.
    pub landmarks: &'a [Landmark],
    /// Their codes, `dims` bytes each, landmark for landmark.
    pub codes: &'a [u8],
    /// Code bytes per landmark, `1..=` the PCA components.
    pub dims: usize,
    /// Codes per kd-tree leaf, about, `>= 1`.
    pub leaf: usize,
    /// Side of the floor cells the landmarks are stored by, metres, `> 0`.
    pub cell_side: f64,
}

/// Writes `map` as a `.fmap` file of format minor [`VERSION_MINOR`]: the images' poses and
/// embeddings (no keypoints), the PCA basis and the `lmrk` section, as a landmark-only map
/// from [`MapBuilder`](crate::MapBuilder) has them.
///
/// # Errors
/// [`MapError::BadInput`] for a camera that is not ideal or has a zero side or a bad scale,
/// `dim` out of range, embeddings that are not `dim` per pose or not finite, a pose that is
/// not finite, a PCA basis of no or too many components or non-finite values, codes that are
/// not `dims` per landmark, a landmark that is not finite, zero `leaf`, a bad cell side or a
/// grid of more than 2^24 cells; [`MapError::Container`] for a file past the 4 GiB the
/// format addresses (or more than `u32::MAX` landmarks).
pub fn write_landmark_map(map: &DirectLandmarkMap<'_>) -> Result<Vec<u8>, MapError> {
    let bad = |what| Err(MapError::BadInput { what, image: 0 });
    let camera = &map.camera;
    if camera.width == 0 || camera.height == 0 || camera.width.max(camera.height) > 65_536 {
        return bad("camera size must be 1..=65536 pixels per side");
    }
    if !(camera.metres_per_pixel.is_finite() && camera.metres_per_pixel > 0.0) {
        return bad("metres per pixel must be finite and positive");
    }
    if camera.optics.is_some() {
        return bad("the map's camera must be ideal");
    }
    if !map.mount.is_finite() {
        return bad("camera mount must be finite");
    }
    if map.dim == 0 || map.dim > MAX_DIM {
        return bad("embedding dimension must be 1..=1024");
    }
    if map.embeddings.len() != map.poses.len().saturating_mul(map.dim)
        || !map.embeddings.iter().all(|v| v.is_finite())
    {
        return bad("embeddings must be dim finite values per pose");
    }
    if !map.poses.iter().flatten().all(|v| v.is_finite()) {
        return bad("pose is not finite");
    }
    let components = map.pca_basis.len();
    if components == 0 || components > MAX_PCA_DIMS {
        return bad("PCA components must be 1..=32");
    }
    let finite = map
        .pca_mean
        .iter()
        .chain(map.pca_basis.iter().flatten())
        .all(|v| v.is_finite());
    if !(finite && map.pca_scale.is_finite() && map.pca_scale > 0.0) {
        return bad("PCA mean, components and scale must be finite (scale positive)");
    }
    if map.dims == 0 || map.dims > components {
        return bad("landmark code dimensions must be 1..=PCA components");
    }
    if map.codes.len() != map.landmarks.len().saturating_mul(map.dims) {
        return bad("codes must be dims bytes per landmark");
    }
    if let Some(index) = map.landmarks.iter().position(|l| {
        !(l.position.iter().all(|v| v.is_finite())
            && l.orientation.is_finite()
            && l.size.is_finite())
    }) {
        return Err(MapError::BadInput {
            what: "landmark position, orientation and size must be finite",
            image: index,
        });
    }
    if map.leaf == 0 || !(map.cell_side.is_finite() && map.cell_side > 0.0) {
        return bad("landmarks need codes per leaf and a finite positive cell side");
    }
    let too_large = MapError::Container(ContainerError::TooLarge);
    let images = map.poses.len();
    if u32::try_from(images).is_err() || u32::try_from(map.landmarks.len()).is_err() {
        return Err(too_large);
    }

    let depth = kd_depth(map.landmarks.len(), map.leaf);
    let (nodes, order) = kd_tree(map.codes, map.dims, depth);
    let lmrk = landmark_section::emit(
        map.landmarks,
        map.codes,
        map.dims,
        map.cell_side,
        (depth, &nodes, &order),
    )?;
    drop((nodes, order));
    let quantization = Quantization::SymmetricI8;
    let scale = embeddings::scale(map.embeddings, quantization);
    let info = Info {
        images,
        keypoints: 0,
        dim: map.dim,
        quantization,
        frac_bits: info::frac_bits(camera),
        nodes: map.nodes,
        scale,
        model: map.model,
    };
    let sections: Vec<(Tag, Vec<u8>)> = vec![
        (tag::INFO, info.emit()?),
        (tag::CAMR, info::emit_camera(camera, &map.mount)?),
        (tag::POSE, poses::emit(map.poses)),
        (
            tag::EMBD,
            embeddings::emit(map.embeddings, quantization, scale),
        ),
        (tag::KOFF, keypoints::emit_offsets(&vec![0u32; images + 1])),
        (
            tag::KPTS,
            keypoints::emit_positions(core::iter::empty(), info.frac_bits),
        ),
        (tag::DESC, keypoints::emit_descriptors(core::iter::empty())),
        (
            tag::PCAB,
            pca::emit(map.pca_mean, map.pca_basis, map.pca_scale)?,
        ),
        (tag::LMRK, lmrk),
    ];
    super::seal(&sections)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Map;

    fn basis() -> ([f32; DESC_LEN], Vec<[f32; DESC_LEN]>) {
        let mut basis = vec![[0.0f32; DESC_LEN]; 8];
        for (i, row) in basis.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        ([10.0; DESC_LEN], basis)
    }

    fn spec<'a>(
        mean: &'a [f32; DESC_LEN],
        basis: &'a [[f32; DESC_LEN]],
        landmarks: &'a [Landmark],
        codes: &'a [u8],
    ) -> DirectLandmarkMap<'a> {
        DirectLandmarkMap {
            camera: Camera::ideal(808, 608, 1.35e-4),
            mount: Pose2::IDENTITY,
            model: 7,
            nodes: 256,
            dim: 4,
            poses: &[],
            embeddings: &[],
            pca_mean: mean,
            pca_basis: basis,
            pca_scale: 2.0,
            landmarks,
            codes,
            dims: 8,
            leaf: 8,
            cell_side: 0.02,
        }
    }

    #[test]
    fn a_direct_map_parses_with_every_landmark_and_code() {
        let (mean, basis) = basis();
        let landmarks: Vec<Landmark> = (0..500)
            .map(|i| Landmark {
                position: [f64::from(i % 25) * 0.004, f64::from(i / 25) * 0.0037],
                orientation: f64::from(i) * 0.01,
                size: 3.0 + (i % 7) as f32,
                seen: (i % 20 + 1) as u8,
            })
            .collect();
        let codes: Vec<u8> = (0..500 * 8).map(|i| (i * 37 % 251) as u8).collect();
        let bytes = write_landmark_map(&spec(&mean, &basis, &landmarks, &codes)).unwrap();
        let map = Map::parse(&bytes).unwrap();
        assert_eq!(map.len(), 0);
        let got = map.landmarks().unwrap();
        assert_eq!(got.len(), 500);
        // Every landmark is stored once, to the cell grid's precision, with its code.
        let mut found = vec![false; 500];
        for i in 0..got.len() {
            let l = got.get(i).unwrap();
            let code = got.code(i).unwrap();
            let j = landmarks
                .iter()
                .position(|m| {
                    (m.position[0] - l.position[0]).abs() < 1e-6
                        && (m.position[1] - l.position[1]).abs() < 1e-6
                })
                .unwrap();
            assert!(!found[j]);
            found[j] = true;
            assert_eq!(code, &codes[j * 8..j * 8 + 8]);
            assert_eq!(l.seen, landmarks[j].seen);
        }
        // The tree finds an exact code.
        let hits = got.tree().nearest(&codes[80..88], 1, 1 << 20);
        assert_eq!(hits[0].distance, 0);
    }

    #[test]
    fn bad_input_is_refused_not_written() {
        let (mean, basis) = basis();
        let landmarks = [Landmark {
            position: [0.0, f64::NAN],
            orientation: 0.0,
            size: 1.0,
            seen: 1,
        }];
        let codes = [0u8; 8];
        let err = write_landmark_map(&spec(&mean, &basis, &landmarks, &codes)).unwrap_err();
        assert!(matches!(err, MapError::BadInput { image: 0, .. }));
        let mut s = spec(&mean, &basis, &[], &codes);
        assert!(write_landmark_map(&s).is_err());
        s.codes = &[];
        s.dims = 9;
        assert!(write_landmark_map(&s).is_err());
        s.dims = 8;
        s.cell_side = 0.0;
        assert!(write_landmark_map(&s).is_err());
        s.cell_side = 0.02;
        assert!(write_landmark_map(&s).is_ok());
    }
}
