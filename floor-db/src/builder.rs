//! Writing map files (feature `alloc`).

use alloc::vec;
use alloc::vec::Vec;

use floor_graph::container::{Tag, Writer, encoded_len};
use floor_graph::wire::Short;
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};

use crate::format::field::kcod;
use crate::format::{CAMR_LEN, DESC_LEN, INFO_LEN, KCOD_HEADER, KPT_LEN, POSE_LEN};
use crate::index::MAX_DIM;
use crate::info::{Info, emit_camera};
use crate::ivf::Layout;
use crate::pca::{MAX_PCA_DIMS, pca_len};
use crate::train::{TrainedPca, kd_depth, kd_tree, kmeans, train_pca};
use crate::{FORMAT, MapError, Quantization, VERSION_MINOR, tag};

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
    descriptors: Vec<Descriptor>,
    vote: Option<VoteOptions>,
    compress: Option<CompressOptions>,
    cell_side: Option<f64>,
    ivf: Option<(usize, u64, Layout)>,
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
            descriptors: Vec::new(),
            vote: None,
            compress: None,
            cell_side: None,
            ivf: None,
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
        if lists == 0 || lists > crate::ivf::MAX_LISTS {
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
    pub fn inverted_file_minor1(&mut self, lists: usize, seed: u64) -> Result<&mut Self, MapError> {
        self.inverted_file(lists, seed)?;
        self.ivf = Some((lists, seed, Layout::Global));
        Ok(self)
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
        if image.keypoints.len() != image.descriptors.len() {
            return bad("keypoint and descriptor counts differ");
        }
        if image.keypoints.len() > usize::from(self.nodes) {
            return bad("more keypoints than the map's graph nodes");
        }
        let (xmax, ymax) = (
            (self.camera.width - 1) as f32,
            (self.camera.height - 1) as f32,
        );
        if image
            .keypoints
            .iter()
            .any(|k| !(k.x >= 0.0 && k.x <= xmax && k.y >= 0.0 && k.y <= ymax))
        {
            return bad("keypoint outside the pixel-centre grid [0, W-1] x [0, H-1]");
        }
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
        self.descriptors.extend_from_slice(image.descriptors);
        self.offsets.push(total);
        Ok(())
    }

    /// The fractional bits of fixed-point keypoint coordinates: as many as fit in `u16`.
    fn frac_bits(&self) -> u8 {
        let max = u32::from(u16::MAX);
        let side = self.camera.width.max(self.camera.height) - 1;
        (0..=8u8)
            .rev()
            .find(|&b| (u64::from(side) << b) <= u64::from(max))
            .unwrap_or(0)
    }

    /// The quantization scale: the largest magnitude maps to the largest code.
    fn scale(&self) -> f32 {
        let max = self.embeddings.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let s = match self.quantization {
            Quantization::SymmetricI8 => max / 127.0,
            Quantization::SqrtU8 => libm_sqrt(max) / 255.0,
        };
        if s > 0.0 && s.is_finite() { s } else { 1.0 }
    }

    fn quantize(&self, v: f32, scale: f32) -> u8 {
        match self.quantization {
            Quantization::SymmetricI8 => {
                let c = round(v / scale).clamp(-127.0, 127.0);
                (c as i8) as u8
            }
            Quantization::SqrtU8 => round(libm_sqrt(v.max(0.0)) / scale).clamp(0.0, 255.0) as u8,
        }
    }

    /// The indices (into the added keypoints) of image `i`'s `count` strongest keypoints,
    /// strongest first, ties to the earlier keypoint.
    fn strongest(&self, i: usize, count: usize) -> Vec<usize> {
        let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
        let mut order: Vec<usize> = (lo..hi).collect();
        order.sort_by(|&a, &b| {
            self.responses[b]
                .total_cmp(&self.responses[a])
                .then(a.cmp(&b))
        });
        order.truncate(count);
        order
    }

    /// Image `i`'s `count` most repeatable keypoints (scores `repeats`), ties by response,
    /// then to the earlier keypoint.
    fn most_repeatable(&self, i: usize, count: usize, repeats: &[u32]) -> Vec<usize> {
        let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
        let mut order: Vec<usize> = (lo..hi).collect();
        order.sort_by(|&a, &b| {
            repeats[b]
                .cmp(&repeats[a])
                .then(self.responses[b].total_cmp(&self.responses[a]))
                .then(a.cmp(&b))
        });
        order.truncate(count);
        order
    }

    /// Per added keypoint, the number of other images that detect it again (see
    /// [`Selection::Repeatable`]).
    fn repeatability(&self, radius: f32) -> Vec<u32> {
        let images = self.poses.len();
        let mut repeats = vec![0u32; self.positions.len()];
        let s = self.camera.metres_per_pixel;
        let (w, h) = (
            f64::from(self.camera.width - 1),
            f64::from(self.camera.height - 1),
        );
        let (cu, cv) = (w / 2.0, h / 2.0);
        // Images whose centres are farther apart than the footprint's diagonal do not overlap.
        let reach = s * libm::sqrt(w * w + h * h);
        let mut by_x: Vec<usize> = (0..images).collect();
        by_x.sort_by(|&a, &b| self.poses[a][0].total_cmp(&self.poses[b][0]));
        let r2 = f64::from(radius) * f64::from(radius);
        let limit = REPEAT_DISTANCE * REPEAT_DISTANCE;
        let trig: Vec<(f64, f64)> = self
            .poses
            .iter()
            .map(|p| (libm::sin(p[2]), libm::cos(p[2])))
            .collect();
        for (at, &i) in by_x.iter().enumerate() {
            let pi = self.poses[i];
            let (si, ci) = trig[i];
            let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            // World positions of image i's keypoints.
            let world: Vec<[f64; 2]> = (lo..hi)
                .map(|k| {
                    let [u, v] = self.positions[k];
                    let (a, b) = (s * (f64::from(u) - cu), -s * (f64::from(v) - cv));
                    [pi[0] + ci * a - si * b, pi[1] + si * a + ci * b]
                })
                .collect();
            let neighbours = by_x[at + 1..]
                .iter()
                .take_while(|&&j| self.poses[j][0] - pi[0] <= reach)
                .chain(
                    by_x[..at]
                        .iter()
                        .rev()
                        .take_while(|&&j| pi[0] - self.poses[j][0] <= reach),
                );
            for &j in neighbours {
                let pj = self.poses[j];
                if (pj[1] - pi[1]).abs() > reach {
                    continue;
                }
                let (sj, cj) = trig[j];
                let (jlo, jhi) = (self.offsets[j] as usize, self.offsets[j + 1] as usize);
                for (k, p) in (lo..hi).zip(&world) {
                    let (dx, dy) = (p[0] - pj[0], p[1] - pj[1]);
                    let (a, b) = ((cj * dx + sj * dy) / s, (-sj * dx + cj * dy) / s);
                    let (u, v) = (a + cu, cv - b);
                    if !(0.0..=w).contains(&u) || !(0.0..=h).contains(&v) {
                        continue;
                    }
                    let found = (jlo..jhi).any(|m| {
                        let [x, y] = self.positions[m];
                        let (eu, ev) = (f64::from(x) - u, f64::from(y) - v);
                        eu * eu + ev * ev <= r2
                            && distance2(&self.descriptors[k].0, &self.descriptors[m].0) < limit
                    });
                    if found {
                        repeats[k] += 1;
                    }
                }
            }
        }
        repeats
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
            Some(Selection::Repeatable { radius }) => Some(self.repeatability(radius)),
            _ => None,
        };
        for i in 0..images {
            match (self.compress, &repeats) {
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
            .unwrap_or(0);
        let pca: Option<TrainedPca> = (pca_dims > 0).then(|| {
            let all: Vec<[u8; DESC_LEN]> = self.descriptors.iter().map(|d| d.0).collect();
            train_pca(&all, pca_dims)
        });

        let frac_bits = self.frac_bits();
        let scale = self.scale();
        let mut sections: Vec<(Tag, Vec<u8>)> = Vec::new();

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
        sections.push((tag::INFO, header(tag::INFO, INFO_LEN, |b| info.emit(b))?));
        let camr = header(tag::CAMR, CAMR_LEN, |b| {
            emit_camera(&self.camera, &self.mount, b)
        })?;
        sections.push((tag::CAMR, camr));

        let mut pose = Vec::with_capacity(images * POSE_LEN);
        for p in &self.poses {
            for v in p {
                pose.extend_from_slice(&v.to_le_bytes());
            }
        }
        sections.push((tag::POSE, pose));
        let embd = self.embeddings.iter().map(|&v| self.quantize(v, scale));
        sections.push((tag::EMBD, embd.collect()));
        sections.push((
            tag::KOFF,
            offsets.iter().flat_map(|o| o.to_le_bytes()).collect(),
        ));

        let unit = f32::from(1u16 << frac_bits);
        let mut kpts = Vec::with_capacity(keypoints * KPT_LEN);
        for &j in &kept {
            for &v in &self.positions[j] {
                let fixed = round(v * unit).clamp(0.0, f32::from(u16::MAX)) as u16;
                kpts.extend_from_slice(&fixed.to_le_bytes());
            }
        }
        sections.push((tag::KPTS, kpts));
        match (self.compress, &pca) {
            (Some(c), Some(pca)) => {
                let mut body =
                    header(tag::KCOD, KCOD_HEADER, |b| kcod::DIMS.set(b, c.dims as u16))?;
                body.reserve(keypoints * c.dims);
                for &j in &kept {
                    pca.project(&self.descriptors[j].0, c.dims, &mut body);
                }
                sections.push((tag::KCOD, body));
            }
            _ => {
                let body = kept.iter().flat_map(|&j| self.descriptors[j].0);
                sections.push((tag::DESC, body.collect()));
            }
        }
        if let Some(pca) = &pca {
            let mut body = header(tag::PCAB, crate::pca::field::MEAN.start(), |b| {
                crate::pca::emit_header(b, pca_dims, pca.scale)
            })?;
            body.reserve(pca_len(pca_dims) - body.len());
            for v in pca.mean.iter().chain(pca.basis.iter().flatten()) {
                body.extend_from_slice(&v.to_le_bytes());
            }
            sections.push((tag::PCAB, body));
        }
        if let (Some(v), Some(pca)) = (self.vote, &pca) {
            sections.push((tag::VIDX, self.vote_section(v, pca)?));
        }
        if let Some(side) = self.cell_side {
            sections.push((tag::CELL, self.cell_section(side)?));
        }
        if let Some((lists, seed, layout)) = self.ivf {
            let tag = match layout {
                Layout::Global => tag::IVFL,
                Layout::PerList => tag::IVFQ,
            };
            sections.push((tag, self.ivf_section(tag, lists, seed, layout)?));
        }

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
        let mut body = header(tag::VIDX, crate::vote::field::NODES, |b| {
            crate::vote::emit_header(b, entries, v.dims, depth)
        })?;
        body.extend(nodes.iter().flatten());
        for &e in &order {
            let e = e as usize;
            body.extend_from_slice(&codes[e * v.dims..(e + 1) * v.dims]);
        }
        for &e in &order {
            body.extend_from_slice(&owners[e as usize].to_le_bytes());
        }
        Ok(body)
    }

    fn cell_section(&self, side: f64) -> Result<Vec<u8>, MapError> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &self.poses {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if self.poses.is_empty() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let span = |a: usize| libm::floor((hi[a] - lo[a]) / side) as usize + 1;
        let (columns, rows) = (span(0), span(1));
        if columns
            .checked_mul(rows)
            .is_none_or(|c| c > crate::cells::MAX_CELLS)
        {
            return Err(MapError::BadInput {
                what: "more than 2^24 spatial cells: choose a larger cell side",
                image: 0,
            });
        }
        let cell_of = |p: &[f64; 3]| {
            let c = (libm::floor((p[0] - lo[0]) / side) as usize).min(columns - 1);
            let r = (libm::floor((p[1] - lo[1]) / side) as usize).min(rows - 1);
            r * columns + c
        };
        let mut counts = vec![0u32; columns * rows + 1];
        for p in &self.poses {
            counts[cell_of(p) + 1] += 1;
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let mut ids = vec![0u32; self.poses.len()];
        let mut fill = counts.clone();
        for (i, p) in self.poses.iter().enumerate() {
            let c = cell_of(p);
            ids[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let mut body = header(tag::CELL, crate::cells::field::OFFSETS, |b| {
            crate::cells::emit_header(b, lo, side, (columns, rows), ids.len())
        })?;
        body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
        body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
        Ok(body)
    }

    /// The `ivfq` section: k-means lists, and per list and dimension the residual range
    /// `[lo, lo + 65535 step]` its 16-bit codes span (high-byte plane, then low-byte plane).
    fn ivf_section(
        &self,
        tag: Tag,
        lists: usize,
        seed: u64,
        layout: Layout,
    ) -> Result<Vec<u8>, MapError> {
        let images = self.poses.len();
        let lists = lists.min(images.max(1));
        let dim = self.dim;
        let (centroids, assigned) = if images == 0 {
            (vec![0.0; lists * dim], Vec::new())
        } else {
            kmeans(&self.embeddings, dim, lists, KMEANS_ITERATIONS, seed)
        };
        let mut counts = vec![0u32; lists + 1];
        for &a in &assigned {
            counts[a as usize + 1] += 1;
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let mut ids = vec![0u32; images];
        let mut fill = counts.clone();
        for (i, &a) in assigned.iter().enumerate() {
            ids[fill[a as usize] as usize] = i as u32;
            fill[a as usize] += 1;
        }
        let residual = |i: usize, d: usize| {
            self.embeddings[i * dim + d] - centroids[assigned[i] as usize * dim + d]
        };
        if layout == Layout::Global {
            return global_ivf(tag, &centroids, &counts, &ids, dim, residual);
        }
        let mut lo = vec![f32::INFINITY; lists * dim];
        let mut hi = vec![f32::NEG_INFINITY; lists * dim];
        for (i, &a) in assigned.iter().enumerate() {
            for d in 0..dim {
                let (r, at) = (residual(i, d), a as usize * dim + d);
                lo[at] = lo[at].min(r);
                hi[at] = hi[at].max(r);
            }
        }
        let steps: Vec<f32> = lo
            .iter_mut()
            .zip(&hi)
            .map(|(l, &h)| {
                if !l.is_finite() {
                    // An empty list: any finite range.
                    *l = 0.0;
                }
                let s = (h - *l) / 65_535.0;
                if s > 0.0 && s.is_finite() { s } else { 1.0 }
            })
            .collect();
        let mut body = header(tag, crate::ivf::field::CENTROIDS, |b| {
            crate::ivf::emit_header(b, lists, dim, None)
        })?;
        for table in [&centroids, &lo, &steps] {
            body.extend(table.iter().flat_map(|c| c.to_le_bytes()));
        }
        body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
        body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
        let codes: Vec<u16> = ids
            .iter()
            .flat_map(|&i| {
                let i = i as usize;
                let at = assigned[i] as usize * dim;
                (0..dim).map(move |d| (i, at + d, d))
            })
            .map(|(i, at, d)| {
                round((residual(i, d) - lo[at]) / steps[at]).clamp(0.0, 65_535.0) as u16
            })
            .collect();
        body.extend(codes.iter().map(|c| (c >> 8) as u8));
        body.extend(codes.iter().map(|&c| c as u8));
        Ok(body)
    }
}

/// A section body starting with a zeroed header of `len` bytes, its fields written by
/// `fill` through the section's field table.
fn header(
    tag: Tag,
    len: usize,
    fill: impl FnOnce(&mut [u8]) -> Result<(), Short>,
) -> Result<Vec<u8>, MapError> {
    let mut body = vec![0; len];
    fill(&mut body).map_err(MapError::short(tag))?;
    Ok(body)
}

/// Minor 1's `ivfl` body: one residual scale (the largest residual over 127), `i8` codes.
fn global_ivf(
    tag: Tag,
    centroids: &[f32],
    counts: &[u32],
    ids: &[u32],
    dim: usize,
    residual: impl Fn(usize, usize) -> f32,
) -> Result<Vec<u8>, MapError> {
    let max = (0..ids.len())
        .flat_map(|i| (0..dim).map(move |d| (i, d)))
        .fold(0.0f32, |m, (i, d)| m.max(residual(i, d).abs()));
    let rscale = if max > 0.0 && max.is_finite() {
        max / 127.0
    } else {
        1.0
    };
    let lists = counts.len() - 1;
    let mut body = header(tag, crate::ivf::field::CENTROIDS, |b| {
        crate::ivf::emit_header(b, lists, dim, Some(rscale))
    })?;
    body.extend(centroids.iter().flat_map(|c| c.to_le_bytes()));
    body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
    body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
    for &i in ids {
        for d in 0..dim {
            let c = round(residual(i as usize, d) / rscale).clamp(-127.0, 127.0);
            body.push((c as i8) as u8);
        }
    }
    Ok(body)
}

/// Lloyd iterations of the coarse quantizer.
const KMEANS_ITERATIONS: usize = 10;

/// Squared Euclidean distance between two descriptors.
fn distance2(a: &[u8; DESC_LEN], b: &[u8; DESC_LEN]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = u32::from(x.abs_diff(y));
            d * d
        })
        .sum()
}

fn round(v: f32) -> f32 {
    // Round half away from zero without libm: exact for |v| < 2^23.
    if v >= 0.0 {
        (v + 0.5) as i64 as f32
    } else {
        -((-v + 0.5) as i64 as f32)
    }
}

fn libm_sqrt(v: f32) -> f32 {
    floor_graph::math::sqrt(v)
}
