//! The `.fmap` map file: section layout and the checked zero-copy view.

use floor_graph::container::{Container, Format, Tag};
use floor_graph::wire::{Array, Cursor, Short, Value};
use floor_graph::{Camera, Pose2};
use heapless::Vec as HVec;

use crate::MapError;
use crate::cells::Cells;
use crate::index::{Hit, MAX_K, TopK, check_query, row_distance, search_exact};
use crate::info::{Info, parse_camera};
use crate::ivf::{InvertedFile, Layout};
use crate::pca::Pca;
use crate::vote::VoteIndex;

/// The container format of map files: magic `FMAP`, major version 1.
pub const FORMAT: Format = Format {
    magic: *b"FMAP",
    major: 1,
    max_sections: 32,
};
/// The minor version this crate writes. Any minor of major 1 is read; a minor bump only adds
/// optional sections.
///
/// Minor 1 adds the optional sections `pcab`, `vidx`, `cell` and `ivfl`, and the
/// alternative `KCOD` to `DESC` (compressed keypoint descriptors; a reader of minor 0 refuses
/// such a file as having an unknown required section, as it must).
///
/// Minor 2 writes the inverted file as `ivfq` (per-list, per-dimension residual codes)
/// instead of `ivfl`; `ivfl` sections of minor 1 files are still read.
pub const VERSION_MINOR: u16 = 2;

/// Section tags of the map file.
pub mod tag {
    use floor_graph::container::Tag;

    /// Counts, embedding layout, model identity (the single source of every size).
    pub const INFO: Tag = Tag(*b"INFO");
    /// The camera the map was recorded with.
    pub const CAMR: Tag = Tag(*b"CAMR");
    /// One camera pose per image: `x, y, yaw` as `f64` (metres, radians), map frame.
    pub const POSE: Tag = Tag(*b"POSE");
    /// One quantized embedding per image, `dim` bytes each.
    pub const EMBD: Tag = Tag(*b"EMBD");
    /// `images + 1` increasing `u32` offsets into the keypoint tables.
    pub const KOFF: Tag = Tag(*b"KOFF");
    /// Keypoint positions, `u16` pairs in fixed point (`frac_bits` fractional bits).
    pub const KPTS: Tag = Tag(*b"KPTS");
    /// Keypoint descriptors, 128 bytes each.
    pub const DESC: Tag = Tag(*b"DESC");

    /// Keypoint descriptors as PCA codes instead of `DESC` (compressed storage): a `u16`
    /// code length, a reserved `u16` = 0, then that many bytes per keypoint.
    pub const KCOD: Tag = Tag(*b"KCOD");
    /// Optional: the PCA basis of descriptors (needed by `vidx` and `KCOD`).
    pub const PCAB: Tag = Tag(*b"pcab");
    /// Optional: the descriptor index for feature voting.
    pub const VIDX: Tag = Tag(*b"vidx");
    /// Optional: spatial cells for a pose prior.
    pub const CELL: Tag = Tag(*b"cell");
    /// Optional: the inverted file (coarse quantizer and lists) over the embeddings.
    pub const IVFL: Tag = Tag(*b"ivfl");
    /// Optional (minor 2): the inverted file with per-list, per-dimension residual codes,
    /// written instead of `ivfl`.
    pub const IVFQ: Tag = Tag(*b"ivfq");

    /// Every required section this version reads.
    pub const KNOWN: [Tag; 8] = [INFO, CAMR, POSE, EMBD, KOFF, KPTS, DESC, KCOD];
}

/// The fields of the `KCOD` header, and the sizes of table entries.
pub(crate) mod field {
    /// The header of `KCOD`.
    pub(crate) mod kcod {
        use floor_graph::wire::Field;

        pub const DIMS: Field<u16> = Field::new("code length", 0);
        pub const RESERVED: Field<u16> = Field::new("reserved", 2);
        pub const LEN: usize = RESERVED.end();
    }
    /// `x, y, yaw`, `f64` each.
    #[cfg(feature = "alloc")]
    pub const POSE_LEN: usize = 24;
    /// `x, y`, `u16` each.
    #[cfg(feature = "alloc")]
    pub const KPT_LEN: usize = 4;
    pub const DESC_LEN: usize = 128;
}
pub(crate) use crate::info::{CAMR_LEN, INFO_LEN};
pub(crate) use field::DESC_LEN;
#[cfg(feature = "alloc")]
pub(crate) use field::{KPT_LEN, POSE_LEN};

/// How embeddings are stored in 8 bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantization {
    /// Symmetric signed: value = `code as i8 * scale` (for L2-normalised or signed outputs).
    SymmetricI8,
    /// Square root: value = `(code * scale)^2`, for non-negative outputs such as softmax,
    /// where most of the mass sits near zero.
    SqrtU8,
}

impl Quantization {
    #[cfg_attr(not(feature = "alloc"), allow(dead_code))]
    pub(crate) const fn code(self) -> u8 {
        match self {
            Self::SymmetricI8 => 0,
            Self::SqrtU8 => 1,
        }
    }

    pub(crate) const fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Self::SymmetricI8),
            1 => Some(Self::SqrtU8),
            _ => None,
        }
    }

    /// The value a code stands for.
    #[inline(always)]
    pub fn decode(self, code: u8, scale: f32) -> f32 {
        match self {
            Self::SymmetricI8 => f32::from(code as i8) * scale,
            Self::SqrtU8 => {
                let r = f32::from(code) * scale;
                r * r
            }
        }
    }
}

impl MapError {
    /// A field of section `tag` past its end.
    pub(crate) fn short(tag: Tag) -> impl Fn(Short) -> Self {
        move |short| Self::Truncated { tag, short }
    }
}

/// The whole of `body`, which must hold `count` values of `T` (`None`: the counts overflow),
/// as an array.
pub(crate) fn table<'a, T: Value>(
    tag: Tag,
    field: &'static str,
    body: &'a [u8],
    count: Option<usize>,
) -> Result<Array<'a, T>, MapError> {
    let count = count.ok_or(MapError::BadField {
        tag: tag::INFO,
        field: "counts overflow",
    })?;
    expect_len(tag, body, count.checked_mul(T::WIDTH))?;
    Cursor::new(body)
        .array(field, count)
        .map_err(MapError::short(tag))
}

/// A checked, zero-copy view of a `.fmap` file (from flash, `include_bytes!` or an mmap).
///
/// [`Map::parse`] checks everything once; afterwards no accessor can panic or read out of
/// bounds, and indices past the end give `None`.
#[derive(Clone, Copy, Debug)]
pub struct Map<'a> {
    container: Container<'a>,
    images: usize,
    keypoints: usize,
    dim: usize,
    quantization: Quantization,
    frac_bits: u8,
    nodes: u16,
    scale: f32,
    model: u64,
    camera: Camera,
    mount: Pose2,
    /// `x, y, yaw` per image.
    poses: Array<'a, f64>,
    embeddings: &'a [u8],
    offsets: Array<'a, u32>,
    /// `x, y` per keypoint.
    positions: Array<'a, u16>,
    descriptors: &'a [u8],
    codes: &'a [u8],
    code_dims: usize,
    pca: Option<Pca<'a>>,
    vote: Option<VoteIndex<'a>>,
    cells: Option<Cells<'a>>,
    ivf: Option<InvertedFile<'a>>,
}

/// Length of the `KCOD` header.
pub(crate) const KCOD_HEADER: usize = field::kcod::LEN;

pub(crate) fn expect_len(tag: Tag, body: &[u8], expected: Option<usize>) -> Result<(), MapError> {
    let expected = expected.ok_or(MapError::BadField {
        tag: tag::INFO,
        field: "counts overflow",
    })?;
    if body.len() == expected {
        Ok(())
    } else {
        Err(MapError::SectionLength {
            tag,
            expected,
            found: body.len(),
        })
    }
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
        let info = container.require(tag::INFO)?;
        expect_len(tag::INFO, info, Some(INFO_LEN))?;
        let camr = container.require(tag::CAMR)?;
        expect_len(tag::CAMR, camr, Some(CAMR_LEN))?;

        let Info {
            images,
            keypoints,
            dim,
            quantization,
            frac_bits,
            nodes,
            scale,
            model,
        } = Info::parse(info)?;
        let (camera, mount) = parse_camera(camr)?;
        let bad = |field| MapError::BadField {
            tag: tag::INFO,
            field,
        };
        // Fixed-point keypoints must reach the last pixel centre of the image.
        let max_side = u64::from(camera.width.max(camera.height));
        if frac_bits > 8 || ((max_side - 1) << frac_bits) > u64::from(u16::MAX) {
            return Err(bad("keypoint fractional bits"));
        }

        let poses = table::<f64>(
            tag::POSE,
            "poses",
            container.require(tag::POSE)?,
            images.checked_mul(3),
        )?;
        let embeddings = container.require(tag::EMBD)?;
        expect_len(tag::EMBD, embeddings, images.checked_mul(dim))?;
        let offsets = table::<u32>(
            tag::KOFF,
            "keypoint offsets",
            container.require(tag::KOFF)?,
            images.checked_add(1),
        )?;
        let positions = table::<u16>(
            tag::KPTS,
            "keypoint positions",
            container.require(tag::KPTS)?,
            keypoints.checked_mul(2),
        )?;
        let pca = match container.section(tag::PCAB) {
            Some(body) => Some(Pca::parse(tag::PCAB, body)?),
            None => None,
        };
        let (descriptors, codes, code_dims) = match container.section(tag::KCOD) {
            None => {
                let descriptors = container.require(tag::DESC)?;
                expect_len(tag::DESC, descriptors, keypoints.checked_mul(DESC_LEN))?;
                (descriptors, &[][..], 0)
            }
            Some(body) => {
                if container.section(tag::DESC).is_some() {
                    return Err(MapError::BadField {
                        tag: tag::KCOD,
                        field: "present together with DESC",
                    });
                }
                let pca = pca.ok_or(MapError::Container(
                    floor_graph::container::ContainerError::MissingSection { tag: tag::PCAB },
                ))?;
                use field::kcod as k;
                let bad_length = MapError::BadField {
                    tag: tag::KCOD,
                    field: "code length (1..=PCA components)",
                };
                let mut cursor = Cursor::new(body);
                let header = cursor.take("header", k::LEN).map_err(|_| bad_length)?;
                let short = MapError::short(tag::KCOD);
                let dims = usize::from(k::DIMS.get(header).map_err(&short)?);
                if dims == 0 || dims > pca.dims() {
                    return Err(bad_length);
                }
                if k::RESERVED.get(header).map_err(&short)? != 0 {
                    return Err(MapError::BadField {
                        tag: tag::KCOD,
                        field: "reserved",
                    });
                }
                expect_len(
                    tag::KCOD,
                    body,
                    keypoints
                        .checked_mul(dims)
                        .and_then(|n| n.checked_add(KCOD_HEADER)),
                )?;
                (&[][..], cursor.rest(), dims)
            }
        };
        let vote = match container.section(tag::VIDX) {
            Some(body) => {
                let pca = pca.ok_or(MapError::Container(
                    floor_graph::container::ContainerError::MissingSection { tag: tag::PCAB },
                ))?;
                Some(VoteIndex::parse(tag::VIDX, body, images, pca.dims())?)
            }
            None => None,
        };
        let cells = match container.section(tag::CELL) {
            Some(body) => Some(Cells::parse(tag::CELL, body, images)?),
            None => None,
        };
        let ivf = match (container.section(tag::IVFQ), container.section(tag::IVFL)) {
            (Some(_), Some(_)) => {
                return Err(MapError::BadField {
                    tag: tag::IVFQ,
                    field: "present together with ivfl",
                });
            }
            (Some(body), None) => Some(InvertedFile::parse(
                tag::IVFQ,
                Layout::PerList,
                body,
                images,
                dim,
            )?),
            (None, Some(body)) => Some(InvertedFile::parse(
                tag::IVFL,
                Layout::Global,
                body,
                images,
                dim,
            )?),
            (None, None) => None,
        };

        if let Some(value) = poses.iter().position(|v| !v.is_finite()) {
            return Err(MapError::BadEntry {
                tag: tag::POSE,
                index: value / 3,
            });
        }
        let mut previous = 0u32;
        for (index, o) in offsets.iter().enumerate() {
            // An image holds at most the `nodes` keypoints of its graph.
            let too_many = index > 0 && o.checked_sub(previous).is_some_and(|n| n > nodes.into());
            if (index == 0 && o != 0) || o < previous || too_many || o as usize > keypoints {
                return Err(MapError::BadEntry {
                    tag: tag::KOFF,
                    index,
                });
            }
            previous = o;
        }
        if previous as usize != keypoints {
            return Err(MapError::BadEntry {
                tag: tag::KOFF,
                index: images,
            });
        }
        // Keypoints lie on [0, W - 1] x [0, H - 1], the pixel-centre grid.
        let (xmax, ymax) = (
            (camera.width - 1) << frac_bits,
            (camera.height - 1) << frac_bits,
        );
        if let Some(value) = positions
            .iter()
            .enumerate()
            .position(|(v, p)| u32::from(p) > if v % 2 == 0 { xmax } else { ymax })
        {
            return Err(MapError::BadEntry {
                tag: tag::KPTS,
                index: value / 2,
            });
        }
        Ok(Self {
            container,
            images,
            keypoints,
            dim,
            quantization,
            frac_bits,
            nodes,
            scale,
            model,
            camera,
            mount,
            poses,
            embeddings,
            offsets,
            positions,
            descriptors,
            codes,
            code_dims,
            pca,
            vote,
            cells,
            ivf,
        })
    }

    /// Like [`parse`](Self::parse), and also refuses a map built with other weights.
    ///
    /// # Errors
    /// As [`parse`](Self::parse), or [`MapError::ModelMismatch`].
    pub fn parse_for_model(bytes: &'a [u8], weights_identity: u64) -> Result<Self, MapError> {
        let map = Self::parse(bytes)?;
        if map.model != weights_identity {
            return Err(MapError::ModelMismatch {
                map: map.model,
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
        self.images
    }
    /// Whether the map has no images.
    pub const fn is_empty(&self) -> bool {
        self.images == 0
    }
    /// Keypoints over all images.
    pub const fn keypoint_count(&self) -> usize {
        self.keypoints
    }
    /// Embedding dimension.
    pub const fn dim(&self) -> usize {
        self.dim
    }
    /// How embeddings are quantized, and their scale.
    pub const fn quantization(&self) -> (Quantization, f32) {
        (self.quantization, self.scale)
    }
    /// Graph nodes per image used when mapping.
    pub const fn nodes(&self) -> u16 {
        self.nodes
    }
    /// Identity of the weights file the embeddings were computed with.
    pub const fn model_identity(&self) -> u64 {
        self.model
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
        let p = self.poses.slice(i.checked_mul(3)?, 3)?;
        Some([p.get(0)?, p.get(1)?, p.get(2)?])
    }

    /// The quantized embedding of image `i`.
    pub fn embedding_codes(&self, i: usize) -> Option<&'a [u8]> {
        self.embeddings
            .get(i.checked_mul(self.dim)?..)?
            .get(..self.dim)
    }

    /// Writes the decoded embedding of image `i` into `out` (`dim` values); returns `None`
    /// for a bad index or a short buffer.
    pub fn embedding(&self, i: usize, out: &mut [f32]) -> Option<()> {
        let codes = self.embedding_codes(i)?;
        for (o, &c) in out.get_mut(..self.dim)?.iter_mut().zip(codes) {
            *o = self.quantization.decode(c, self.scale);
        }
        Some(())
    }

    /// The keypoints of image `i`.
    pub fn keypoints(&self, i: usize) -> Option<ImageKeypoints<'a>> {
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

    /// Bytes per stored keypoint descriptor code if the map stores PCA codes (`KCOD`), or
    /// `None` for full 128-byte descriptors.
    pub const fn keypoint_code_dims(&self) -> Option<usize> {
        if self.code_dims == 0 {
            None
        } else {
            Some(self.code_dims)
        }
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
    pub fn for_each_near(&self, centre: [f64; 2], radius: f64, mut visit: impl FnMut(u32)) {
        let near = |i: u32| {
            self.pose(i as usize).is_some_and(|p| {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                dx * dx + dy * dy <= radius * radius
            })
        };
        match &self.cells {
            Some(cells) => {
                let Some(([c0, c1], [r0, r1])) = cells.cover(centre, radius) else {
                    return;
                };
                for row in r0..=r1 {
                    for column in c0..=c1 {
                        for i in cells.cell(column, row) {
                            if near(i) {
                                visit(i);
                            }
                        }
                    }
                }
            }
            None => {
                for i in 0..self.images as u32 {
                    if near(i) {
                        visit(i);
                    }
                }
            }
        }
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
        check_query(self.dim, query, k)?;
        let mut best = TopK::<MAX_K>::new(k);
        self.for_each_near(centre, radius, |image| {
            if let Some(d) = row_distance(
                self.embeddings,
                self.dim,
                self.quantization,
                self.scale,
                query,
                image as usize,
            ) {
                best.offer(image as usize, d);
            }
        });
        Ok(best.hits)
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
        let ivf = self.ivf.as_ref().ok_or(MapError::Container(
            floor_graph::container::ContainerError::MissingSection { tag: tag::IVFL },
        ))?;
        ivf.search(query, k, probes)
    }

    /// The `k` nearest images to `query` by squared Euclidean distance to the decoded
    /// embeddings, exhaustively; nearest first, ties to the lower image index.
    ///
    /// # Errors
    /// [`MapError::BadQuery`] for a query of the wrong dimension or with a non-finite value,
    /// [`MapError::BadK`] for `k` outside `1..=MAX_K`.
    pub fn search(&self, query: &[f32], k: usize) -> Result<HVec<Hit, MAX_K>, MapError> {
        search_exact(
            self.embeddings,
            self.dim,
            self.quantization,
            self.scale,
            query,
            k,
        )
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
    /// Bytes per descriptor code when the map stores PCA codes ([`Map::keypoint_code_dims`]),
    /// else 0.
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
