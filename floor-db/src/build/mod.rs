//! Writing map files (feature `alloc`): [`MapBuilder`] collects the images, trains what the
//! optional sections need ([`train`]: the descriptor PCA, the k-means lists, the kd-tree) and
//! writes every section through its module's writer under [`section`](crate::section).

mod direct;
mod landmarks;
mod options;
mod select;
pub(crate) mod train;

use alloc::vec;
use alloc::vec::Vec;

use floor_graph::container::{Tag, Writer, encoded_len};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};

pub use direct::{DirectLandmarkMap, write_landmark_map};
pub use options::{
    CompressOptions, LandmarkOptions, MapImage, REPEAT_DISTANCE, Selection, VoteOptions,
};

use crate::MapError;
use crate::fmap::{FORMAT, Quantization, VERSION_MINOR, tag};
use crate::section::info::{self, Info, MAX_DIM};
use crate::section::ivf::{self, Layout, MAX_LISTS};
use crate::section::keypoints::{self, DESC_LEN};
use crate::section::pca::{self, MAX_PCA_DIMS};
use crate::section::{cells, embeddings, landmarks as landmark_section, poses, vote};
use landmarks::Views;
use train::{TrainedPca, kd_depth, kd_tree, kmeans, train_pca};

/// Collects mapped images and writes a `.fmap` file.
#[derive(Clone, Debug)]
pub struct MapBuilder {
    camera: Camera,
    mount: Pose2,
    model: u64,
    nodes: u16,
    quantization: Quantization,
    dim: usize,
    poses: Vec<[f64; 3]>,
    embeddings: Vec<f32>,
    offsets: Vec<u32>,
    positions: Vec<[f32; 2]>,
    responses: Vec<f32>,
    angles: Vec<f32>,
    sizes: Vec<f32>,
    descriptors: Vec<Descriptor>,
    vote: Option<VoteOptions>,
    compress: Option<CompressOptions>,
    cell_side: Option<f64>,
    ivf: Option<(usize, u64, Layout)>,
    landmarks: Option<LandmarkOptions>,
    image_keypoints: bool,
    views: Views,
}

impl MapBuilder {
    /// A builder for images from the ideal `camera` (a real camera's keypoints are rectified
    /// into the ideal camera of its size and scale first), embedded by the model whose weights
    /// file has identity `model`, with graphs of `nodes` nodes and embeddings of `dim` values.
    /// The camera sits at the robot's origin until [`mount`](Self::mount) says otherwise.
    ///
    /// # Errors
    /// [`MapError::BadInput`] for a camera with a lens or a tilt, a zero side, a non-positive
    /// or non-finite scale, a camera too large for fixed-point keypoints, or `dim` outside
    /// `1..=1024`.
    pub fn new(
        camera: Camera,
        model: u64,
        nodes: u16,
        dim: usize,
        quantization: Quantization,
    ) -> Result<Self, MapError> {
        let bad = |what| Err(MapError::BadInput { what, image: 0 });
        if camera.width == 0 || camera.height == 0 || camera.width.max(camera.height) > 65_536 {
            return bad("camera size must be 1..=65536 pixels per side");
        }
        if !(camera.metres_per_pixel.is_finite() && camera.metres_per_pixel > 0.0) {
            return bad("metres per pixel must be finite and positive");
        }
        if camera.optics.is_some() {
            return bad("the map's camera must be ideal: rectify a real camera's keypoints first");
        }
        if dim == 0 || dim > MAX_DIM {
            return bad("embedding dimension must be 1..=1024");
        }
        Ok(Self {
            camera,
            mount: Pose2::IDENTITY,
            model,
            nodes,
            quantization,
            dim,
            poses: Vec::new(),
            embeddings: Vec::new(),
            offsets: vec![0],
            positions: Vec::new(),
            responses: Vec::new(),
            angles: Vec::new(),
            sizes: Vec::new(),
            descriptors: Vec::new(),
            vote: None,
            compress: None,
            cell_side: None,
            ivf: None,
            landmarks: None,
            image_keypoints: true,
            views: Views::default(),
        })
    }

    /// The camera's pose in the robot's `base_link` frame, `T_base_camera`.
    ///
    /// # Errors
    /// [`MapError::BadInput`] for a non-finite pose.
    pub fn mount(&mut self, mount: Pose2) -> Result<&mut Self, MapError> {
        if !mount.is_finite() {
            return Err(MapError::BadInput {
                what: "camera mount must be finite",
                image: 0,
            });
        }
        self.mount = mount;
        Ok(self)
    }

    /// Also write a descriptor index for feature voting (and the PCA basis it needs).
    ///
    /// # Errors
    /// [`MapError::BadInput`] for `dims` outside `1..=MAX_PCA_DIMS`, or zero entries per
    /// image or per leaf.
    pub fn vote_index(&mut self, options: VoteOptions) -> Result<&mut Self, MapError> {
        if options.dims == 0 || options.dims > MAX_PCA_DIMS {
            return Err(MapError::BadInput {
                what: "descriptor index dimensions must be 1..=32",
                image: 0,
            });
        }
        if options.per_image == 0 || options.leaf == 0 {
            return Err(MapError::BadInput {
                what: "descriptor index needs entries per image and per leaf",
                image: 0,
            });
        }
        self.vote = Some(options);
        Ok(self)
    }

    /// Store keypoint descriptors as PCA codes, and at most `max_keypoints` per image.
    ///
    /// # Errors
    /// [`MapError::BadInput`] for `dims` outside `1..=MAX_PCA_DIMS` or no keypoints kept.
    pub fn compress_keypoints(&mut self, options: CompressOptions) -> Result<&mut Self, MapError> {
        if options.dims == 0 || options.dims > MAX_PCA_DIMS || options.max_keypoints == 0 {
            return Err(MapError::BadInput {
                what: "compressed keypoints need 1..=32 code bytes and at least one keypoint",
                image: 0,
            });
        }
        let radius = match options.selection {
            Selection::Repeatable { radius } => radius,
            Selection::Strongest => 1.0,
        };
        if !(radius.is_finite() && radius > 0.0) {
            return Err(MapError::BadInput {
                what: "repeatable keypoint selection needs a finite positive radius",
                image: 0,
            });
        }
        self.compress = Some(options);
        Ok(self)
    }

    /// Also write spatial cells of `side` metres over the mapped poses (for a pose prior).
    ///
    /// # Errors
    /// [`MapError::BadInput`] for a side that is not finite and positive.
    pub fn spatial_cells(&mut self, side: f64) -> Result<&mut Self, MapError> {
        if !(side.is_finite() && side > 0.0) {
            return Err(MapError::BadInput {
                what: "cell side must be finite and positive",
                image: 0,
            });
        }
        self.cell_side = Some(side);
        Ok(self)
    }

    /// Also write an inverted file: `lists` k-means centroids over the embeddings (trained
    /// with `seed`) and their image lists.
    ///
    /// # Errors
    /// [`MapError::BadInput`] for `lists` outside `1..=2^20`.
    pub fn inverted_file(&mut self, lists: usize, seed: u64) -> Result<&mut Self, MapError> {
        if lists == 0 || lists > MAX_LISTS {
            return Err(MapError::BadInput {
                what: "inverted file lists must be 1..=2^20",
                image: 0,
            });
        }
        self.ivf = Some((lists, seed, Layout::PerList));
        Ok(self)
    }

    /// Like [`inverted_file`](Self::inverted_file), but in minor 1's `ivfl` layout (one
    /// residual scale for the whole map, `i8` codes), so that its recall can be compared
    /// with the current layout's and older files' reading tested.
    ///
    /// # Errors
    /// As [`inverted_file`](Self::inverted_file).
    pub fn inverted_file_global_scale(
        &mut self,
        lists: usize,
        seed: u64,
    ) -> Result<&mut Self, MapError> {
        self.inverted_file(lists, seed)?;
        self.ivf = Some((lists, seed, Layout::Global));
        Ok(self)
    }

    /// Also write the landmark map (section `lmrk`, and the PCA basis its codes need): the stored keypoints that several images see of the same floor feature merged
    /// into one landmark in floor coordinates, for localization against the floor directly.
    /// The images' poses must be the map's (ground truth or a survey's adjustment).
    ///
    /// # Errors
    /// [`MapError::BadInput`] for `dims` outside `1..=MAX_PCA_DIMS`, `min_seen` or `leaf`
    /// zero, or a radius, angle or cell side that is not finite and positive.
    pub fn landmarks(&mut self, options: LandmarkOptions) -> Result<&mut Self, MapError> {
        let bad = |what| Err(MapError::BadInput { what, image: 0 });
        if options.dims == 0 || options.dims > MAX_PCA_DIMS {
            return bad("landmark code dimensions must be 1..=32");
        }
        if options.min_seen == 0 || options.leaf == 0 {
            return bad("landmarks need at least one view and one code per leaf");
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(f64::from(options.radius_px))
            && positive(f64::from(options.max_angle))
            && positive(options.cell_side))
        {
            return bad("landmark radius, angle and cell side must be finite and positive");
        }
        self.landmarks = Some(options);
        Ok(self)
    }

    /// Whether to store each image's keypoints (the default). Without them the map holds its
    /// images' poses and embeddings and the landmarks ([`landmarks`](Self::landmarks), which
    /// are still merged from every keypoint added): a landmark map, a fraction of the size,
    /// which localizes through its landmarks only.
    pub fn image_keypoints(&mut self, store: bool) -> &mut Self {
        self.image_keypoints = store;
        self
    }

    /// Adds the keypoints of a frame seen from the camera pose `pose` (`x, y, yaw`) that is not
    /// stored as a map image: they join the landmark merge ([`landmarks`](Self::landmarks)) as
    /// one more view, and nothing else. A survey keeps a few keyframes as images and observes
    /// every other frame it posed, so each landmark is the mean of all the views that saw it
    /// and a feature seen by too few keyframes can still become one. Without landmarks the
    /// views are kept but unused.
    ///
    /// # Errors
    /// [`MapError::BadInput`] naming the view (counted from 0 in the order observed) for a
    /// non-finite pose, keypoint and descriptor counts that differ, more keypoints than the
    /// builder's graph `nodes`, a keypoint off the image, or more than `u32::MAX` keypoints
    /// observed in all.
    pub fn observe(
        &mut self,
        pose: [f64; 3],
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), MapError> {
        let index = self.views.len();
        let bad = |what| Err(MapError::BadInput { what, image: index });
        if !pose.iter().all(|v| v.is_finite()) {
            return bad("view pose is not finite");
        }
        self.check_keypoints(keypoints, descriptors).or_else(bad)?;
        if u32::try_from(self.views.keypoints() + keypoints.len()).is_err() {
            return bad("more than u32::MAX keypoints observed");
        }
        self.views.push(pose, keypoints, descriptors);
        Ok(())
    }

    /// Number of views observed ([`observe`](Self::observe)).
    pub fn views(&self) -> usize {
        self.views.len()
    }

    /// The checks every added image's or view's keypoints pass: what is wrong, if anything.
    fn check_keypoints(
        &self,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), &'static str> {
        if keypoints.len() != descriptors.len() {
            return Err("keypoint and descriptor counts differ");
        }
        if keypoints.len() > usize::from(self.nodes) {
            return Err("more keypoints than the map's graph nodes");
        }
        let (xmax, ymax) = (
            (self.camera.width - 1) as f32,
            (self.camera.height - 1) as f32,
        );
        if keypoints
            .iter()
            .any(|k| !(k.x >= 0.0 && k.x <= xmax && k.y >= 0.0 && k.y <= ymax))
        {
            return Err("keypoint outside the pixel-centre grid [0, W-1] x [0, H-1]");
        }
        Ok(())
    }

    /// Number of images added.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether no image was added.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Adds one image.
    ///
    /// # Errors
    /// [`MapError::BadInput`] naming the image for a non-finite pose or embedding, an
    /// embedding of the wrong dimension (or negative values under [`Quantization::SqrtU8`]),
    /// keypoint and descriptor counts that differ, more keypoints than the builder's graph
    /// `nodes`, a keypoint off the image, or more than `u32::MAX` keypoints in all.
    pub fn add(&mut self, image: &MapImage<'_>) -> Result<(), MapError> {
        let index = self.poses.len();
        let bad = |what| Err(MapError::BadInput { what, image: index });
        if !image.pose.iter().all(|v| v.is_finite()) {
            return bad("pose is not finite");
        }
        if image.embedding.len() != self.dim || !image.embedding.iter().all(|v| v.is_finite()) {
            return bad("embedding has the wrong dimension or a non-finite value");
        }
        if self.quantization == Quantization::SqrtU8 && image.embedding.iter().any(|&v| v < 0.0) {
            return bad("square-root quantization needs non-negative embeddings");
        }
        self.check_keypoints(image.keypoints, image.descriptors)
            .or_else(bad)?;
        let total = self.positions.len() + image.keypoints.len();
        let Ok(total) = u32::try_from(total) else {
            return bad("more than u32::MAX keypoints in the map");
        };
        self.poses.push(image.pose);
        self.embeddings.extend_from_slice(image.embedding);
        self.positions
            .extend(image.keypoints.iter().map(|k| [k.x, k.y]));
        self.responses
            .extend(image.keypoints.iter().map(|k| k.response));
        self.angles.extend(image.keypoints.iter().map(|k| k.angle));
        self.sizes.extend(image.keypoints.iter().map(|k| k.size));
        self.descriptors.extend_from_slice(image.descriptors);
        self.offsets.push(total);
        Ok(())
    }

    /// Writes the map file.
    ///
    /// # Errors
    /// [`MapError::Container`] if the file would exceed the 4 GiB the format addresses.
    pub fn build(&self) -> Result<Vec<u8>, MapError> {
        let images = self.poses.len();
        let too_large = MapError::Container(floor_graph::container::ContainerError::TooLarge);
        // The keypoints stored, image by image.
        let mut kept: Vec<usize> = Vec::with_capacity(self.positions.len());
        let mut offsets: Vec<u32> = Vec::with_capacity(images + 1);
        offsets.push(0);
        let repeats = match self.compress.map(|c| c.selection) {
            Some(Selection::Repeatable { radius }) if self.image_keypoints => {
                Some(self.repeatability(radius))
            }
            _ => None,
        };
        for i in 0..images {
            match (self.compress, &repeats) {
                _ if !self.image_keypoints => {}
                (Some(c), Some(r)) => kept.extend(self.most_repeatable(i, c.max_keypoints, r)),
                (Some(c), None) => kept.extend(self.strongest(i, c.max_keypoints)),
                (None, _) => kept.extend(self.offsets[i] as usize..self.offsets[i + 1] as usize),
            }
            offsets.push(u32::try_from(kept.len()).map_err(|_| too_large)?);
        }
        let keypoints = kept.len();
        let pca_dims = self
            .vote
            .map(|v| v.dims)
            .max(self.compress.map(|c| c.dims))
            .max(self.landmarks.map(|l| l.dims))
            .unwrap_or(0);
        let pca: Option<TrainedPca> = (pca_dims > 0).then(|| {
            let all: Vec<[u8; DESC_LEN]> = self.descriptors.iter().map(|d| d.0).collect();
            train_pca(&all, pca_dims)
        });

        let frac_bits = info::frac_bits(&self.camera);
        let scale = embeddings::scale(&self.embeddings, self.quantization);
        let info = Info {
            images,
            keypoints,
            dim: self.dim,
            quantization: self.quantization,
            frac_bits,
            nodes: self.nodes,
            scale,
            model: self.model,
        };
        let mut sections: Vec<(Tag, Vec<u8>)> = vec![
            (tag::INFO, info.emit()?),
            (tag::CAMR, info::emit_camera(&self.camera, &self.mount)?),
            (tag::POSE, poses::emit(&self.poses)),
            (
                tag::EMBD,
                embeddings::emit(&self.embeddings, self.quantization, scale),
            ),
            (tag::KOFF, keypoints::emit_offsets(&offsets)),
            (
                tag::KPTS,
                keypoints::emit_positions(kept.iter().map(|&j| &self.positions[j]), frac_bits),
            ),
        ];
        let descriptors = kept.iter().map(|&j| &self.descriptors[j].0);
        match (self.compress, &pca) {
            (Some(c), Some(pca)) => {
                let body = keypoints::emit_codes(c.dims, descriptors, |d, out| {
                    pca.project(d, c.dims, out)
                })?;
                sections.push((tag::KCOD, body));
            }
            _ => sections.push((tag::DESC, keypoints::emit_descriptors(descriptors))),
        }
        if let Some(pca) = &pca {
            sections.push((tag::PCAB, pca::emit(&pca.mean, &pca.basis, pca.scale)?));
        }
        if let (Some(v), Some(pca)) = (self.vote, &pca) {
            sections.push((tag::VIDX, self.vote_section(v, pca)?));
        }
        if let (Some(options), Some(pca)) = (self.landmarks, &pca) {
            sections.push((tag::LMRK, self.landmark_section(&options, pca)?));
        }
        if let Some(side) = self.cell_side {
            let points: Vec<[f64; 2]> = self.poses.iter().map(|p| [p[0], p[1]]).collect();
            sections.push((tag::CELL, cells::emit(tag::CELL, &points, side)?));
        }
        if let Some((lists, seed, layout)) = self.ivf {
            sections.push((layout.tag(), self.ivf_section(lists, seed, layout)?));
        }

        seal(&sections)
    }

    fn vote_section(&self, v: VoteOptions, pca: &TrainedPca) -> Result<Vec<u8>, MapError> {
        let mut codes = Vec::new();
        let mut owners = Vec::new();
        for i in 0..self.poses.len() {
            for j in self.strongest(i, v.per_image) {
                pca.project(&self.descriptors[j].0, v.dims, &mut codes);
                owners.push(i as u32);
            }
        }
        let entries = owners.len();
        if u32::try_from(entries).is_err() {
            return Err(MapError::Container(
                floor_graph::container::ContainerError::TooLarge,
            ));
        }
        let depth = kd_depth(entries, v.leaf);
        let (nodes, order) = kd_tree(&codes, v.dims, depth);
        vote::emit(v.dims, depth, &nodes, &codes, &owners, &order)
    }

    /// The `lmrk` section.
    fn landmark_section(
        &self,
        options: &LandmarkOptions,
        pca: &TrainedPca,
    ) -> Result<Vec<u8>, MapError> {
        let merged = self.merge_landmarks(options);
        let mut codes = Vec::with_capacity(merged.len() * options.dims);
        for m in &merged {
            pca.project(&m.descriptor, options.dims, &mut codes);
        }
        if u32::try_from(merged.len()).is_err() {
            return Err(MapError::Container(
                floor_graph::container::ContainerError::TooLarge,
            ));
        }
        let landmarks: Vec<_> = merged.iter().map(|m| m.landmark).collect();
        let depth = kd_depth(landmarks.len(), options.leaf);
        let (nodes, order) = kd_tree(&codes, options.dims, depth);
        landmark_section::emit(
            &landmarks,
            &codes,
            options.dims,
            options.cell_side,
            (depth, &nodes, &order),
        )
    }

    /// The inverted file of `layout`: `lists` k-means centroids (at most one per image)
    /// trained with `seed`, each image in the list of its nearest.
    fn ivf_section(&self, lists: usize, seed: u64, layout: Layout) -> Result<Vec<u8>, MapError> {
        let images = self.poses.len();
        let lists = lists.min(images.max(1));
        let dim = self.dim;
        let (centroids, assigned) = if images == 0 {
            (vec![0.0; lists * dim], Vec::new())
        } else {
            kmeans(&self.embeddings, dim, lists, KMEANS_ITERATIONS, seed)
        };
        ivf::emit(layout, dim, &self.embeddings, &centroids, &assigned)
    }
}

/// Lloyd iterations of the coarse quantizer.
const KMEANS_ITERATIONS: usize = 10;

/// The map file of `sections`, in order: the container's table, the bodies and the checksum.
///
/// # Errors
/// [`MapError::Container`] if the file would exceed the 4 GiB the format addresses.
pub(crate) fn seal(sections: &[(Tag, Vec<u8>)]) -> Result<Vec<u8>, MapError> {
    let layout: Vec<(Tag, usize)> = sections.iter().map(|(t, b)| (*t, b.len())).collect();
    let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1))?];
    let mut w = Writer::new(&mut out, &FORMAT, VERSION_MINOR, &layout)?;
    for (i, (_, body)) in sections.iter().enumerate() {
        if let Some(b) = w.body_mut(i) {
            b.copy_from_slice(body);
        }
    }
    w.finish();
    Ok(out)
}
