//! The options of [`MapBuilder`](crate::MapBuilder): the descriptor index, compressed
//! keypoints and their selection, and the images it takes.

use floor_graph::{Descriptor, Keypoint};

/// The descriptor index for feature voting (section `vidx`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoteOptions {
    /// PCA components per entry, `1..=MAX_PCA_DIMS`.
    pub dims: usize,
    /// Entries per image: its strongest keypoints (by response).
    pub per_image: usize,
    /// Entries per kd-tree leaf, about.
    pub leaf: usize,
}

impl Default for VoteOptions {
    /// 16 components, 32 entries per image, leaves of 8.
    fn default() -> Self {
        Self {
            dims: 16,
            per_image: 32,
            leaf: 8,
        }
    }
}

/// Which keypoints of a map image compressed storage keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Selection {
    /// The strongest by detector response.
    Strongest,
    /// The most repeatable: a keypoint scores one for every other map image whose footprint
    /// contains its position (the poses are known) and that has a keypoint within `radius`
    /// pixels of the predicted position with a descriptor closer than [`REPEAT_DISTANCE`];
    /// the highest scores are kept, ties by response. Keypoints that overlapping images
    /// detect again are the ones a query detects again.
    Repeatable {
        /// Pixels between the predicted and the detected position, `> 0`.
        radius: f32,
    },
}

/// The Euclidean distance between two SIFT descriptors (128 bytes, norm about 512) under
/// which [`Selection::Repeatable`] counts a keypoint near the predicted position as the same
/// floor feature.
pub const REPEAT_DISTANCE: u32 = 256;

impl VoteOptions {
    /// The descriptor index of compressed maps: 8 components, 48 entries per image, leaves
    /// of 8 (48 x 12 bytes per image; with fewer than 48 entries recall drops on rendered
    /// floors, and 8-byte codes leave room for more stored keypoints than 16-byte ones at
    /// the same recall).
    pub fn compact() -> Self {
        Self {
            dims: 8,
            per_image: 48,
            leaf: 8,
        }
    }
}

/// Compressed keypoint storage (section `KCOD` instead of `DESC`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompressOptions {
    /// PCA code bytes per keypoint descriptor, `1..=MAX_PCA_DIMS`.
    pub dims: usize,
    /// Keypoints kept per image.
    pub max_keypoints: usize,
    /// Which ones.
    pub selection: Selection,
}

impl Default for CompressOptions {
    /// 3 code bytes, the 155 most repeatable keypoints per image (radius 1.5 px): with the
    /// compact descriptor index ([`VoteOptions::compact`], 48 entries of 8 bytes) 1 788
    /// bytes per image on a 196-image map (3.99 MB/m^2 at the paper's 2232 images/m^2), the
    /// same median position error, failures and recall@3 as the uncompressed map on two
    /// rendered SIFT floors (see the crate README). On the pose stage, more keypoints with
    /// short codes beat fewer with long ones, and keypoints that overlapping images detect
    /// again beat the strongest.
    fn default() -> Self {
        Self {
            dims: 3,
            max_keypoints: 155,
            selection: Selection::Repeatable { radius: 1.5 },
        }
    }
}

/// The landmark map (section `lmrk`): see [`MapBuilder::landmarks`](crate::MapBuilder::landmarks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandmarkOptions {
    /// PCA code bytes per landmark, `1..=MAX_PCA_DIMS`.
    pub dims: usize,
    /// Fewest map images that must have seen a feature for it to become a landmark, `>= 1`.
    pub min_seen: usize,
    /// Floor distance, pixels of the map camera, within which two keypoints may be the same
    /// feature, `> 0`.
    pub radius_px: f32,
    /// Largest difference of orientation in the map frame, radians, between two keypoints of
    /// the same feature, `> 0`.
    pub max_angle: f32,
    /// Codes per kd-tree leaf, about.
    pub leaf: usize,
    /// Side of the floor cells the landmarks are stored by, metres, `> 0` (positions are
    /// stored to `1 / 65536` of it).
    pub cell_side: f64,
}

impl Default for LandmarkOptions {
    /// 8 code bytes; features seen by at least 3 images; 1.5 px and 0.35 rad (20 degrees) to
    /// merge; leaves of 8; cells of 2 cm (positions to 0.3 um).
    fn default() -> Self {
        Self {
            dims: 8,
            min_seen: 3,
            radius_px: 1.5,
            max_angle: 0.35,
            leaf: 8,
            cell_side: 0.02,
        }
    }
}

/// One mapped image as the builder takes it.
#[derive(Clone, Copy, Debug)]
pub struct MapImage<'a> {
    /// Camera pose `x, y, yaw` (metres, radians) in the map frame.
    pub pose: [f64; 3],
    /// The image's embedding, `f32`, as the encoder produced it.
    pub embedding: &'a [f32],
    /// Keypoints to keep for the pose stage (pixels, on `[0, W-1] x [0, H-1]`).
    pub keypoints: &'a [Keypoint],
    /// Their descriptors.
    pub descriptors: &'a [Descriptor],
}
