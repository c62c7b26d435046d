//! [`Map`], the checked zero-copy view of a `.fmap` file: the container and the views of its
//! sections (each checked by its module under [`section`](crate::section)), with the
//! searches of [`search`](crate::search) over them.

use floor_graph::container::{Container, ContainerError, Tag};
use floor_graph::{Camera, Pose2};
use heapless::Vec as HVec;

use crate::MapError;
use crate::fmap::{FORMAT, Quantization, fixed, tag};
use crate::limits::MAX_K;
use crate::search::exact::{Hit, search_exact};
use crate::search::near::Places;
use crate::section::cells::Cells;
use crate::section::embeddings::Embeddings;
use crate::section::info::{CAMR_LEN, INFO_LEN, Info, parse_camera};
use crate::section::ivf::{InvertedFile, Layout};
use crate::section::keypoints::{ImageKeypoints, Keypoints};
use crate::section::landmarks::Landmarks;
use crate::section::pca::Pca;
use crate::section::poses::Poses;
use crate::section::vote::VoteIndex;

/// A checked, zero-copy view of a `.fmap` file (from flash, `include_bytes!` or an mmap).
///
/// [`Map::parse`] checks everything once; afterwards no accessor can panic or read out of
/// bounds, and indices past the end give `None`.
#[derive(Clone, Copy, Debug)]
pub struct Map<'a> {
    container: Container<'a>,
    info: Info,
    camera: Camera,
    mount: Pose2,
    poses: Poses<'a>,
    embeddings: Embeddings<'a>,
    keypoints: Keypoints<'a>,
    pca: Option<Pca<'a>>,
    vote: Option<VoteIndex<'a>>,
    cells: Option<Cells<'a>>,
    ivf: Option<InvertedFile<'a>>,
    landmarks: Option<Landmarks<'a>>,
}

/// The error for a section that another needs and the file lacks.
const fn missing(tag: Tag) -> MapError {
    MapError::Container(ContainerError::MissingSection { tag })
}

impl<'a> Map<'a> {
    /// Checks `bytes` and returns the view.
    ///
    /// # Errors
    /// The first problem found: the container ([`MapError::Container`]), a section length
    /// ([`MapError::SectionLength`]), a field ([`MapError::BadField`]) or an entry
    /// ([`MapError::BadEntry`]: a non-finite pose, decreasing keypoint offsets, an image
    /// with more keypoints than the map's graph nodes, a keypoint outside the image).
    pub fn parse(bytes: &'a [u8]) -> Result<Self, MapError> {
        let container = Container::parse(bytes, &FORMAT)?;
        container.refuse_unknown_required(&tag::KNOWN)?;
        let info = fixed::<INFO_LEN>(tag::INFO, container.require(tag::INFO)?)?;
        let camr = fixed::<CAMR_LEN>(tag::CAMR, container.require(tag::CAMR)?)?;
        let info = Info::parse(info)?;
        let (camera, mount) = parse_camera(camr)?;
        info.check_camera(&camera)?;

        let poses = Poses::parse(container.require(tag::POSE)?, info.images)?;
        let embeddings = Embeddings::parse(container.require(tag::EMBD)?, &info)?;
        let mut keypoints = Keypoints::parse(&container, &info)?;
        let pca = match container.section(tag::PCAB) {
            Some(body) => Some(Pca::parse(tag::PCAB, body)?),
            None => None,
        };
        let pca_dims = pca.map(|p| p.dims());
        keypoints.parse_descriptors(&container, info.keypoints, pca_dims)?;
        let vote = match container.section(tag::VIDX) {
            Some(body) => {
                let pca_dims = pca_dims.ok_or(missing(tag::PCAB))?;
                Some(VoteIndex::parse(tag::VIDX, body, info.images, pca_dims)?)
            }
            None => None,
        };
        let cells = match container.section(tag::CELL) {
            Some(body) => Some(Cells::parse(tag::CELL, body, info.images)?),
            None => None,
        };
        let ivf = match (container.section(tag::IVFQ), container.section(tag::IVFL)) {
            (Some(_), Some(_)) => {
                return Err(MapError::BadField {
                    tag: tag::IVFQ,
                    field: "present together with ivfl",
                });
            }
            (Some(body), None) => Some((Layout::PerList, body)),
            (None, Some(body)) => Some((Layout::Global, body)),
            (None, None) => None,
        };
        let ivf = match ivf {
            Some((layout, body)) => Some(InvertedFile::parse(
                layout.tag(),
                layout,
                body,
                info.images,
                info.dim,
            )?),
            None => None,
        };

        let landmarks = match container.section(tag::LMRK) {
            Some(body) => {
                let pca_dims = pca_dims.ok_or(missing(tag::PCAB))?;
                Some(Landmarks::parse(tag::LMRK, body, pca_dims)?)
            }
            None => None,
        };

        poses.validate()?;
        keypoints.validate(&info, &camera)?;
        Ok(Self {
            container,
            info,
            camera,
            mount,
            poses,
            embeddings,
            keypoints,
            pca,
            vote,
            cells,
            ivf,
            landmarks,
        })
    }

    /// Like [`parse`](Self::parse), and also refuses a map built with other weights.
    ///
    /// # Errors
    /// As [`parse`](Self::parse), or [`MapError::ModelMismatch`].
    pub fn parse_for_model(bytes: &'a [u8], weights_identity: u64) -> Result<Self, MapError> {
        let map = Self::parse(bytes)?;
        if map.info.model != weights_identity {
            return Err(MapError::ModelMismatch {
                map: map.info.model,
                weights: weights_identity,
            });
        }
        Ok(map)
    }

    /// The whole file.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.container.as_bytes()
    }
    /// `(major, minor)` version.
    pub const fn version(&self) -> (u16, u16) {
        (FORMAT.major, self.container.minor())
    }
    /// Number of mapped images.
    pub const fn len(&self) -> usize {
        self.info.images
    }
    /// Whether the map has no images.
    pub const fn is_empty(&self) -> bool {
        self.info.images == 0
    }
    /// Keypoints over all images.
    pub const fn keypoint_count(&self) -> usize {
        self.info.keypoints
    }
    /// Embedding dimension.
    pub const fn dim(&self) -> usize {
        self.info.dim
    }
    /// How embeddings are quantized, and their scale.
    pub const fn quantization(&self) -> (Quantization, f32) {
        (self.info.quantization, self.info.scale)
    }
    /// Graph nodes per image used when mapping.
    pub const fn nodes(&self) -> u16 {
        self.info.nodes
    }
    /// Identity of the weights file the embeddings were computed with.
    pub const fn model_identity(&self) -> u64 {
        self.info.model
    }
    /// The ideal camera the map's keypoints are in (a real camera's frames are rectified into
    /// it before they are mapped or localized).
    pub const fn camera(&self) -> Camera {
        self.camera
    }

    /// `T_base_camera`: the camera's pose in the robot's `base_link` frame.
    pub const fn mount(&self) -> Pose2 {
        self.mount
    }

    /// Camera pose `x, y, yaw` of image `i`.
    pub fn pose(&self, i: usize) -> Option<[f64; 3]> {
        self.poses.get(i)
    }

    /// The quantized embedding of image `i`.
    pub fn embedding_codes(&self, i: usize) -> Option<&'a [u8]> {
        self.embeddings.codes(i)
    }

    /// Writes the decoded embedding of image `i` into `out` (`dim` values); returns `None`
    /// for a bad index or a short buffer.
    pub fn embedding(&self, i: usize, out: &mut [f32]) -> Option<()> {
        self.embeddings.decode(i, out)
    }

    /// The keypoints of image `i`.
    pub fn keypoints(&self, i: usize) -> Option<ImageKeypoints<'a>> {
        self.keypoints.image(i)
    }

    /// Bytes per stored keypoint descriptor code if the map stores PCA codes (`KCOD`), or
    /// `None` for full 128-byte descriptors.
    pub const fn keypoint_code_dims(&self) -> Option<usize> {
        self.keypoints.code_dims()
    }
    /// The descriptor PCA basis, if the map has one.
    pub const fn pca(&self) -> Option<&Pca<'a>> {
        self.pca.as_ref()
    }
    /// The descriptor index for feature voting, if the map has one.
    pub const fn vote_index(&self) -> Option<&VoteIndex<'a>> {
        self.vote.as_ref()
    }
    /// The spatial cells, if the map has them.
    pub const fn cells(&self) -> Option<&Cells<'a>> {
        self.cells.as_ref()
    }
    /// The landmarks, if the map has them.
    pub const fn landmarks(&self) -> Option<&Landmarks<'a>> {
        self.landmarks.as_ref()
    }
    /// The inverted file, if the map has one.
    pub const fn inverted_file(&self) -> Option<&InvertedFile<'a>> {
        self.ivf.as_ref()
    }
    /// Bytes of each section, in file order.
    pub fn sections(&self) -> impl Iterator<Item = (Tag, usize)> + 'a {
        self.container.sections().map(|(t, b)| (t, b.len()))
    }

    /// Calls `visit` with every image whose pose position lies within `radius` metres of
    /// `centre`, in increasing image order when the map has no cells (cell by cell, each in
    /// increasing order, when it has). Uses the spatial cells when present, else scans
    /// every pose.
    pub fn for_each_near(&self, centre: [f64; 2], radius: f64, visit: impl FnMut(u32)) {
        self.places().for_each_near(centre, radius, visit);
    }

    /// The `k` nearest images to `query` among those within `radius` of `centre` (a pose
    /// prior, tracking mode), exact over that subset.
    ///
    /// # Errors
    /// As [`search`](Self::search).
    pub fn search_near(
        &self,
        query: &[f32],
        k: usize,
        centre: [f64; 2],
        radius: f64,
    ) -> Result<HVec<Hit, MAX_K>, MapError> {
        self.places()
            .search_near(&self.embeddings, query, k, centre, radius)
    }

    /// The `k` nearest images to `query` by the inverted file: exact distances over the
    /// images of the `probes` lists whose centroids are nearest.
    ///
    /// # Errors
    /// As [`search`](Self::search); [`MapError::Container`] with `MissingSection` if the map
    /// has no inverted file; [`MapError::BadProbes`] for `probes` outside `1..=MAX_PROBES`.
    pub fn search_ivf(
        &self,
        query: &[f32],
        k: usize,
        probes: usize,
    ) -> Result<HVec<Hit, MAX_K>, MapError> {
        let ivf = self.ivf.as_ref().ok_or(missing(tag::IVFL))?;
        ivf.search(query, k, probes)
    }

    /// The `k` nearest images to `query` by squared Euclidean distance to the decoded
    /// embeddings, exhaustively; nearest first, ties to the lower image index.
    ///
    /// # Errors
    /// [`MapError::BadQuery`] for a query of the wrong dimension or with a non-finite value,
    /// [`MapError::BadK`] for `k` outside `1..=MAX_K`.
    pub fn search(&self, query: &[f32], k: usize) -> Result<HVec<Hit, MAX_K>, MapError> {
        let (quantization, scale) = self.embeddings.quantization();
        search_exact(
            self.embeddings.as_bytes(),
            self.info.dim,
            quantization,
            scale,
            query,
            k,
        )
    }

    /// The poses and cells, for the searches with a pose prior.
    fn places(&self) -> Places<'_, 'a> {
        Places {
            poses: &self.poses,
            cells: self.cells.as_ref(),
            images: self.info.images,
        }
    }
}
