//! Building a map file from a mapping dataset: its images' features and graphs, embedded,
//! with the optional sections `floor map` can add.

use clap::{Args, ValueEnum};
use floor_db::{Map, MapBuilder, MapImage, Quantization};
use floor_gcn::Scratch as GcnScratch;
use floor_graph::{Camera, Descriptor, Graph, ImageSize, Keypoint};
use floor_io::{Dataset, Pose2};
use indicatif::ProgressBar;
use rayon::prelude::*;

use crate::CliError;
use crate::frontend::{FeatureArgs, Features, features, graph};
use crate::progress::progress;
use crate::weights::{MAX_NODES, Model};

/// The camera a map of `dataset` stores: the ideal camera of the dataset's size and scale,
/// which its keypoints are rectified into.
pub fn map_camera(dataset: &Dataset) -> Camera {
    let c = dataset.meta().camera;
    Camera::ideal(c.width, c.height, c.metres_per_pixel)
}

/// Keypoint selection of compressed maps on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SelectionArg {
    /// The keypoints that the most overlapping map images detect again (ties by response).
    Repeatable,
    /// The strongest by detector response.
    Strongest,
}

/// Optional map sections.
#[derive(Clone, Copy, Debug, Args)]
pub struct MapOptions {
    /// Add the descriptor index for feature voting (`--retrieval voting`): this many
    /// strongest descriptors per image, PCA-reduced to 16 bytes.
    #[arg(long, default_value_t = 32)]
    pub vote_per_image: usize,
    /// PCA components (bytes) per descriptor index entry.
    #[arg(long, default_value_t = 16)]
    pub vote_dims: usize,
    /// Leave the descriptor index out.
    #[arg(long)]
    pub no_vote_index: bool,
    /// Store keypoint descriptors as PCA codes of this many bytes (and at most
    /// `--keep-keypoints` per image) instead of 128-byte SIFT descriptors.
    #[arg(long)]
    pub compress: Option<usize>,
    /// Keypoints kept per image with `--compress`.
    #[arg(long, default_value_t = 256)]
    pub keep_keypoints: usize,
    /// Which keypoints `--compress` keeps.
    #[arg(long, value_enum, default_value_t = SelectionArg::Repeatable)]
    pub selection: SelectionArg,
    /// With `--selection repeatable`: pixels between a keypoint's predicted position in an
    /// overlapping map image and the keypoint detected there.
    #[arg(long, default_value_t = 1.5, value_parser = floor_io::flags::positive::<f32>)]
    pub repeat_radius: f32,
    /// Spatial cells of this side, metres, for the pose prior (tracking mode).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub cells: Option<f64>,
    /// Inverted-file index with this many lists (large maps; `--probes` at query time).
    #[arg(long)]
    pub ivf: Option<usize>,
    /// Add the landmark map (`floor eval --landmarks`): the keypoints that several images
    /// see of the same floor feature merged into one landmark in floor coordinates.
    #[arg(long)]
    pub landmarks: bool,
    /// A landmark map only: `--landmarks` without the images' own keypoints and without the
    /// descriptor index (localization then goes through the landmarks; a fraction of the
    /// size).
    #[arg(long)]
    pub landmarks_only: bool,
    /// PCA code bytes per landmark.
    #[arg(long, default_value_t = 8)]
    pub landmark_dims: usize,
    /// Fewest map images that must see a feature for it to become a landmark.
    #[arg(long, default_value_t = 3)]
    pub landmark_min_seen: usize,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self {
            vote_per_image: 32,
            vote_dims: 16,
            no_vote_index: false,
            compress: None,
            keep_keypoints: 256,
            selection: SelectionArg::Repeatable,
            repeat_radius: 1.5,
            cells: None,
            ivf: None,
            landmarks: false,
            landmarks_only: false,
            landmark_dims: 8,
            landmark_min_seen: 3,
        }
    }
}

impl MapOptions {
    fn apply(&self, builder: &mut MapBuilder) -> Result<(), CliError> {
        // The builder's refusal of an option, naming the flags (not "image 0").
        let flags = |flags: String| {
            move |e: floor_db::MapError| -> CliError {
                match e {
                    floor_db::MapError::BadInput { what, .. } => format!("{flags}: {what}"),
                    e => format!("{flags}: {e}"),
                }
                .into()
            }
        };
        if !self.no_vote_index && !self.landmarks_only {
            builder
                .vote_index(floor_db::VoteOptions {
                    per_image: self.vote_per_image,
                    dims: self.vote_dims,
                    ..floor_db::VoteOptions::default()
                })
                .map_err(flags(format!(
                    "--vote-per-image {} --vote-dims {}",
                    self.vote_per_image, self.vote_dims
                )))?;
        }
        if let Some(dims) = self.compress {
            builder
                .compress_keypoints(floor_db::CompressOptions {
                    dims,
                    max_keypoints: self.keep_keypoints,
                    selection: match self.selection {
                        SelectionArg::Repeatable => floor_db::Selection::Repeatable {
                            radius: self.repeat_radius,
                        },
                        SelectionArg::Strongest => floor_db::Selection::Strongest,
                    },
                })
                .map_err(flags(format!(
                    "--compress {dims} --keep-keypoints {}",
                    self.keep_keypoints
                )))?;
        }
        if let Some(side) = self.cells {
            builder
                .spatial_cells(side)
                .map_err(flags(format!("--cells {}", floor_io::flags::show(side))))?;
        }
        if self.landmarks_only {
            builder.image_keypoints(false);
        }
        if self.landmarks || self.landmarks_only {
            builder
                .landmarks(floor_db::LandmarkOptions {
                    dims: self.landmark_dims,
                    min_seen: self.landmark_min_seen,
                    ..floor_db::LandmarkOptions::default()
                })
                .map_err(flags(format!(
                    "--landmark-dims {} --landmark-min-seen {}",
                    self.landmark_dims, self.landmark_min_seen
                )))?;
        }
        if let Some(lists) = self.ivf {
            builder
                .inverted_file(lists, 1)
                .map_err(flags(format!("--ivf {lists}")))?;
        }
        Ok(())
    }
}

/// Builds a map file from the given frames of a mapping dataset (`(frame index, camera pose)`,
/// from the ground truth or a survey): features, graphs and embeddings on every core, then
/// the images in the order given.
///
/// # Errors
/// An image cannot be read or has too few keypoints, or the map builder refuses an entry;
/// the message names the image.
pub fn build_map(
    nodes: usize,
    dataset: &Dataset,
    frames: &[(usize, Pose2)],
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
) -> Result<Vec<u8>, CliError> {
    build_map_onto(
        nodes,
        None,
        dataset,
        frames,
        model,
        feature_args,
        options,
        show_progress,
    )
}

/// [`build_map`] onto an existing map: its images first (graphs rebuilt from the keypoints
/// and full descriptors it stores, embeddings recomputed with the same model, poses kept),
/// then the new frames.
///
/// # Errors
/// As [`build_map`]; the old map keeps no full descriptors (`--compress`), has another node
/// count, or was built with another model.
#[allow(clippy::too_many_arguments)] // the map's inputs, each its own value
pub fn build_map_onto(
    nodes: usize,
    old: Option<&Map<'_>>,
    dataset: &Dataset,
    frames: &[(usize, Pose2)],
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
) -> Result<Vec<u8>, CliError> {
    build_map_corrected(
        nodes,
        old,
        dataset,
        (frames, &[]),
        model,
        feature_args,
        options,
        show_progress,
        &|_, features| features,
    )
}

/// Frames of a dataset with their camera poses, `(frame index, pose)`.
pub type Posed<'a> = &'a [(usize, Pose2)];

/// A frame's rectified features corrected before its graph is built: the dataset index of
/// the frame and its features, strongest first.
pub type Correction<'a> = &'a (dyn Fn(usize, Features) -> Features + Sync);

/// [`build_map_onto`] of `frames.0` with each frame's rectified features passed through
/// `correct` first (a survey's per-frame camera estimate). With landmarks, the frames
/// `frames.1` (posed, not stored as images: a survey's frames between keyframes) are
/// observed too: their keypoints join the landmark merge.
///
/// # Errors
/// As [`build_map_onto`].
#[allow(clippy::too_many_arguments)]
pub fn build_map_corrected(
    nodes: usize,
    old: Option<&Map<'_>>,
    dataset: &Dataset,
    (frames, views): (Posed<'_>, Posed<'_>),
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
    correct: Correction<'_>,
) -> Result<Vec<u8>, CliError> {
    let weights = model.weights()?;
    let camera = dataset.meta().camera;
    let dim = weights.config().embedding_len();
    let stored_nodes = u16::try_from(nodes).map_err(|_| "node count too large")?;
    let mut builder = MapBuilder::new(
        map_camera(dataset),
        weights.identity(),
        stored_nodes,
        dim,
        Quantization::SymmetricI8,
    )?;
    builder.mount(dataset.meta().mount)?;
    options.apply(&mut builder)?;
    let views = if options.landmarks || options.landmarks_only {
        views
    } else {
        &[]
    };
    let bar = if show_progress {
        progress(frames.len() + views.len(), "map")
    } else {
        ProgressBar::hidden()
    };
    // The graph's nodes (keypoints, descriptors), embedding and pose of each frame.
    type Entry = (Vec<Keypoint>, Vec<Descriptor>, Vec<f32>, Pose2);
    let entries: Vec<Result<Entry, CliError>> = frames
        .par_iter()
        .map_init(
            || {
                (
                    feature_args.sift(nodes),
                    Box::new(GcnScratch::<MAX_NODES>::new()),
                )
            },
            |(sift, scratch), &(i, pose)| {
                let name = dataset.root().join(&dataset.frames()[i].image);
                let name = name.display();
                let sift = sift.as_mut().map_err(|e| e.to_string())?;
                let image = dataset.load_image(i)?;
                let feats =
                    features(sift, &image, Some(&camera)).map_err(|e| format!("{name}: {e}"))?;
                let feats = correct(i, feats);
                let g = graph(nodes, image.dimensions(), &feats).map_err(|e| {
                    format!(
                        "{name}: {e}; every map image needs floor texture (leave this frame out \
                         of images.csv, or check its exposure and focus)"
                    )
                })?;
                let e = floor_gcn::embed(&weights, g.view(), scratch)
                    .map_err(|e| format!("{name}: embedding: {e}"))?;
                bar.inc(1);
                let (keypoints, descriptors) = (g.keypoints().to_vec(), g.descriptors().to_vec());
                Ok((keypoints, descriptors, e.as_slice().to_vec(), pose))
            },
        )
        .collect();
    // The views' graph nodes, as a map image of theirs would hold them.
    type View = (Vec<Keypoint>, Vec<Descriptor>, Pose2);
    let observed: Vec<Result<View, CliError>> = views
        .par_iter()
        .map_init(
            || feature_args.sift(nodes),
            |sift, &(i, pose)| {
                let name = dataset.root().join(&dataset.frames()[i].image);
                let name = name.display();
                let sift = sift.as_mut().map_err(|e| e.to_string())?;
                let image = dataset.load_image(i)?;
                let feats =
                    features(sift, &image, Some(&camera)).map_err(|e| format!("{name}: {e}"))?;
                let g = graph(nodes, image.dimensions(), &correct(i, feats))
                    .map_err(|e| format!("{name}: {e}"))?;
                bar.inc(1);
                Ok((g.keypoints().to_vec(), g.descriptors().to_vec(), pose))
            },
        )
        .collect();
    bar.finish_and_clear();
    if let Some(old) = old {
        if usize::from(old.nodes()) != nodes {
            return Err(format!(
                "--nodes {nodes}: the map to extend has {} nodes per image; pass --nodes {}",
                old.nodes(),
                old.nodes()
            )
            .into());
        }
        if old.model_identity() != weights.identity() {
            return Err(format!(
                "--extend: the map was built with another model than {}; pass the one it was \
                 built with as --model",
                model.name
            )
            .into());
        }
        let mut scratch = Box::new(GcnScratch::<MAX_NODES>::new());
        for i in 0..old.len() {
            let g = stored_graph(old, i, nodes)?;
            let e = floor_gcn::embed(&weights, g.view(), &mut scratch)
                .map_err(|e| format!("map image {i}: embedding: {e}"))?;
            let pose = old
                .pose(i)
                .ok_or_else(|| format!("map image {i}: no pose"))?;
            builder
                .add(&MapImage {
                    pose,
                    embedding: e.as_slice(),
                    keypoints: g.keypoints(),
                    descriptors: g.descriptors(),
                })
                .map_err(|e| format!("map image {i}: {e}"))?;
        }
    }
    for (&(i, _), entry) in frames.iter().zip(entries) {
        let (keypoints, descriptors, embedding, pose) = entry?;
        builder
            .add(&MapImage {
                pose: [pose.x, pose.y, pose.yaw],
                embedding: &embedding,
                keypoints: &keypoints,
                descriptors: &descriptors,
            })
            .map_err(|e| {
                let path = dataset.root().join(&dataset.frames()[i].image);
                format!("{}: {e}", path.display())
            })?;
    }
    for (&(i, _), view) in views.iter().zip(observed) {
        let (keypoints, descriptors, pose) = view?;
        builder
            .observe([pose.x, pose.y, pose.yaw], &keypoints, &descriptors)
            .map_err(|e| {
                let path = dataset.root().join(&dataset.frames()[i].image);
                format!("{}: {e}", path.display())
            })?;
    }
    Ok(builder.build()?)
}

/// The graph of capacity `nodes` of map image `i` of `map`, rebuilt from the map's stored
/// keypoints (strongest first, as the builder wrote them) and full descriptors.
pub fn stored_graph(
    map: &Map<'_>,
    i: usize,
    nodes: usize,
) -> Result<Box<Graph<MAX_NODES>>, CliError> {
    let kps = map
        .keypoints(i)
        .ok_or_else(|| format!("map image {i}: no keypoints"))?;
    let n = kps.len();
    let mut keypoints = Vec::with_capacity(n);
    let mut descriptors = Vec::with_capacity(n);
    for j in 0..n {
        let (Some([x, y]), Some(d)) = (kps.position(j), kps.descriptor(j)) else {
            return Err(format!(
                "map image {i}: keypoint {j} has no full descriptor (rebuilding a map image's \
                 graph needs a map built without --compress)"
            )
            .into());
        };
        keypoints.push(Keypoint {
            x,
            y,
            size: 1.0,
            angle: 0.0,
            // Stored strongest first: keep that order when the graph picks its nodes.
            response: (n - j) as f32,
            octave: 0,
        });
        descriptors.push(Descriptor(*d));
    }
    let c = map.camera();
    let mut graph = Box::new(Graph::new());
    graph
        .rebuild_with_capacity(
            nodes,
            ImageSize::new(c.width, c.height),
            &keypoints,
            &descriptors,
        )
        .map_err(|e| format!("map image {i}: {e}"))?;
    Ok(graph)
}

/// Every frame of a map set with its ground-truth camera pose.
///
/// # Errors
/// A frame has no pose.
pub fn ground_truth_frames(dataset: &Dataset) -> Result<Vec<(usize, Pose2)>, CliError> {
    (0..dataset.len())
        .map(|i| {
            dataset.camera_pose(i).map(|p| (i, p)).ok_or_else(|| {
                format!("{}: a map image needs a pose", dataset.frames()[i].image).into()
            })
        })
        .collect()
}
