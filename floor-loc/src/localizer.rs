//! [`FrameLocalizer`]: one camera frame in, one fix out, with the time each stage took and,
//! for a frame that cannot be placed, the reason.

use core::fmt;
use std::time::Instant;

use floor_db::{Map, MapError};
use floor_features::{ImageView, Sift, SiftConfig, SiftError};
use floor_gcn::{FormatError, Scratch as GcnScratch, Weights};
use floor_graph::{Camera, Descriptor, Graph, GraphError, ImageSize, Keypoint, Pose2};
use floor_localize::{
    BaselineLocalizer, Config, Fix, LocalizeError, Localizer, Prediction, Prior, Scratch, Status,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

use crate::frame::Frame;

/// Node counts a [`FrameLocalizer`] is compiled for (a graph's size is a compile-time
/// constant); a map built with another count is refused.
pub const NODE_COUNTS: [usize; 8] = [16, 32, 64, 128, 192, 256, 320, 512];

/// How far a query camera's scale may differ from the map's by default (relative): within
/// it, keypoints are rectified into the map's scale, so a recalibrated camera needs no new map;
/// beyond it, the camera is refused (it is another camera, or a wrong calibration).
pub const SCALE_TOLERANCE: f64 = 0.05;

/// How a [`FrameLocalizer`] works.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// The Localizer's parameters (retrieval strategy, k, estimator, fusion).
    pub config: Config,
    /// SIFT without the initial 2x upsampling: the camera-rate mode (the map should be built
    /// the same way).
    pub fast: bool,
    /// Graph nodes per frame; `None` takes the map's count.
    pub nodes: Option<usize>,
    /// The paper's baseline (descriptor distances to every map image) instead of the
    /// embedding search: the accuracy yardstick, slow on purpose.
    pub baseline: bool,
    /// Seed of the RANSAC generator (fixes are reproducible for a seed and a frame order).
    pub seed: u64,
    /// Also time the embedding alone (it runs once more per frame; for evaluations).
    pub time_embedding: bool,
    /// The relative scale difference between the query camera and the map accepted.
    pub scale_tolerance: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            config: Config::default(),
            fast: false,
            nodes: None,
            baseline: false,
            seed: 1,
            time_embedding: false,
            scale_tolerance: SCALE_TOLERANCE,
        }
    }
}

/// Why a [`FrameLocalizer`] cannot be made.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The map file is refused (its checks name the section and the field).
    Map(MapError),
    /// The weights file is refused.
    Weights(FormatError),
    /// Map and weights do not belong together, or the configuration does not fit the map.
    Localize(LocalizeError),
    /// The SIFT configuration is refused.
    Sift(SiftError),
    /// A node count this crate is not compiled for.
    Nodes(usize),
    /// The query camera is not the map's.
    Camera(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Map(e) => write!(f, "map: {e}"),
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Localize(e) => write!(f, "{e}"),
            Self::Sift(e) => write!(f, "SIFT: {e}"),
            Self::Nodes(n) => write!(
                f,
                "{n} graph nodes are not supported; use one of {NODE_COUNTS:?}"
            ),
            Self::Camera(what) => f.write_str(what),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Map(e) => Some(e),
            Self::Weights(e) => Some(e),
            Self::Localize(e) => Some(e),
            Self::Sift(e) => Some(e),
            Self::Nodes(_) | Self::Camera(_) => None,
        }
    }
}

/// Why a frame has no pose.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Failure {
    /// The frame is not usable: wrong size, a buffer the detector refuses, a keypoint the
    /// graph refuses. Says what.
    BadInput(String),
    /// SIFT found fewer keypoints than a graph needs (a blank, dark or blurred frame).
    TooFewKeypoints {
        /// Keypoints found (after rectification).
        found: usize,
    },
    /// No retrieved map image gave a verified fit.
    NoVerifiedCandidate,
    /// Verified fits disagree on the place.
    Ambiguous,
}

impl Failure {
    /// A short machine-readable name: `bad_input`, `too_few_keypoints`,
    /// `no_verified_candidate`, `ambiguous`.
    pub const fn code(&self) -> &'static str {
        match self {
            Self::BadInput(_) => "bad_input",
            Self::TooFewKeypoints { .. } => "too_few_keypoints",
            Self::NoVerifiedCandidate => "no_verified_candidate",
            Self::Ambiguous => "ambiguous",
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadInput(what) => write!(f, "bad input: {what}"),
            Self::TooFewKeypoints { found } => write!(f, "too few keypoints ({found})"),
            Self::NoVerifiedCandidate => f.write_str("no verified candidate"),
            Self::Ambiguous => f.write_str("ambiguous candidates"),
        }
    }
}

/// Seconds spent per stage of one frame, on the calling thread.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Grey conversion, SIFT and rectification.
    pub features_s: f64,
    /// Building the graph.
    pub graph_s: f64,
    /// The embedding alone, measured separately (0 unless [`Options::time_embedding`]).
    pub embed_s: f64,
    /// Graph to pose: retrieval (embedding, search), matching, fits, fusion.
    pub locate_s: f64,
}

impl Timings {
    /// Image to pose: features, graph and graph to pose (the separate embedding timing is
    /// inside `locate_s` already).
    pub fn total_s(&self) -> f64 {
        self.features_s + self.graph_s + self.locate_s
    }
}

/// How the pose of a frame was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Search {
    /// The whole map (a kidnapped-robot solution).
    Global,
    /// Only map images within a prior's radius, ranked by the retrieval strategy.
    Near,
    /// The map images nearest a predicted pose, verified directly (tracking).
    Tracked,
}

/// One frame's answer.
#[derive(Clone, Debug)]
pub struct Located {
    /// The Localizer's fix when the pose stage ran (`fix.status` says whether it placed the
    /// frame); `fix.pose` is the query robot's `base_link` (the query camera's own mount).
    pub fix: Option<Fix>,
    /// Why the frame has no pose; `None` exactly when `fix` is `Some` with `Status::Ok`.
    pub failure: Option<Failure>,
    /// Keypoints found (after rectification).
    pub keypoints: usize,
    /// Time per stage.
    pub timings: Timings,
    /// The search the answer came from (the last one tried).
    pub search: Search,
}

impl Located {
    /// The `base_link` pose, if the frame was placed.
    pub fn pose(&self) -> Option<Pose2> {
        self.ok_fix().map(|f| f.pose)
    }

    /// The fix, if the frame was placed.
    pub fn ok_fix(&self) -> Option<&Fix> {
        self.fix.as_ref().filter(|f| f.status.is_ok())
    }

    fn failed(failure: Failure, keypoints: usize, timings: Timings) -> Self {
        Self {
            fix: None,
            failure: Some(failure),
            keypoints,
            timings,
            search: Search::Global,
        }
    }
}

/// Image -> pose for one map: owns the detector, the scratch buffers and the Localizer, so a
/// frame costs no allocation after the first. One per thread (it is `Send`, not shared).
///
/// ```no_run
/// # fn run(map: &[u8], weights: &[u8], image: &[u8]) -> Result<(), Box<dyn std::error::Error>> {
/// use floor_loc::{Frame, FrameLocalizer, Options};
/// use floor_graph::{Camera, Pose2};
///
/// let camera = Camera::ideal(808, 608, 0.135e-3);
/// let mut localizer = FrameLocalizer::new(map, weights, camera, Pose2::IDENTITY, Options::default())?;
/// let located = localizer.locate(&Frame::grey8(image, 808, 608)?);
/// match located.pose() {
///     Some(pose) => println!("base_link at {pose:?}"),
///     None => println!("no pose: {}", located.failure.unwrap()),
/// }
/// # Ok(())
/// # }
/// ```
pub struct FrameLocalizer<'a> {
    engine: Engine<'a>,
    weights: Weights<'a>,
    map: Map<'a>,
    sift: Sift,
    rng: Pcg64,
    camera: Camera,
    mount: Pose2,
    options: Options,
    grey: Vec<f32>,
    keypoints: Vec<Keypoint>,
    descriptors: Vec<Descriptor>,
}

impl fmt::Debug for FrameLocalizer<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrameLocalizer")
            .field("nodes", &self.engine.nodes())
            .field("camera", &self.camera)
            .field("mount", &self.mount)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

impl<'a> FrameLocalizer<'a> {
    /// A localizer of frames from `camera` (with its lens and tilt, if it has them) mounted
    /// at `mount` (`T_base_camera`) on the robot, against the map file `map` built with the
    /// weights file `weights`. Both files are checked whole.
    ///
    /// # Errors
    /// [`Error`]: a refused map or weights file, files that do not belong together, a
    /// strategy the map has no index for, a node count not in [`NODE_COUNTS`], or a camera
    /// whose size differs from the map's or whose scale differs by more than
    /// [`Options::scale_tolerance`] (the message names both).
    pub fn new(
        map: &'a [u8],
        weights: &'a [u8],
        camera: Camera,
        mount: Pose2,
        options: Options,
    ) -> Result<Self, Error> {
        let weights = Weights::parse(weights).map_err(Error::Weights)?;
        let map = Map::parse(map).map_err(Error::Map)?;
        check_camera(&map, &camera, options.scale_tolerance)?;
        if !mount.is_finite() {
            return Err(Error::Camera("the camera mount must be finite".to_owned()));
        }
        let nodes = options.nodes.unwrap_or(usize::from(map.nodes()));
        let localizer = Localizer::new(weights, map, options.config).map_err(Error::Localize)?;
        let baseline = BaselineLocalizer::new(map, options.config).map_err(Error::Localize)?;
        let engine = Engine::new(nodes, localizer, baseline)?;
        let config = if options.fast {
            SiftConfig::fast()
        } else {
            SiftConfig::default()
        };
        let sift = Sift::new(config.with_max_features(nodes)).map_err(Error::Sift)?;
        log::debug!(
            "frame localizer: {} map images, {nodes} nodes, camera {}x{} at {} m/px, map at {} m/px",
            map.len(),
            camera.width,
            camera.height,
            camera.metres_per_pixel,
            map.camera().metres_per_pixel
        );
        Ok(Self {
            engine,
            weights,
            map,
            sift,
            rng: Pcg64::seed_from_u64(options.seed),
            camera,
            mount,
            options,
            grey: Vec::new(),
            keypoints: Vec::new(),
            descriptors: Vec::new(),
        })
    }

    /// The map.
    pub const fn map(&self) -> &Map<'a> {
        &self.map
    }

    /// The query camera.
    pub const fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The options.
    pub const fn options(&self) -> &Options {
        &self.options
    }

    /// Graph nodes per frame.
    pub fn nodes(&self) -> usize {
        self.engine.nodes()
    }

    /// Localizes one frame against the whole map: every frame a kidnapped-robot solution.
    pub fn locate(&mut self, frame: &Frame<'_>) -> Located {
        self.run(frame, |_| None, None, None)
    }

    /// Localizes one frame among the map images within `prior.radius` of the prior's camera
    /// position, ranked by the retrieval strategy.
    pub fn locate_near(&mut self, frame: &Frame<'_>, prior: &Prior) -> Located {
        self.run(frame, |_| None, Some((Search::Near, *prior)), None)
    }

    /// Tracking: the map images nearest `prior` verified directly (no embedding, no search),
    /// with matching guided by `prediction` when there is one (each keypoint compared only
    /// with the map keypoints near where the predicted pose puts it); if that places the frame
    /// and `accept` agrees with the fix (for example: it is close to the prediction), that is
    /// the answer, else the same frame's graph is localized against the whole map.
    /// `Located::search` says which answered.
    pub fn track(
        &mut self,
        frame: &Frame<'_>,
        prior: &Prior,
        prediction: Option<&Prediction>,
        accept: impl Fn(&Fix) -> bool,
    ) -> Located {
        self.run(
            frame,
            |fix| Some(accept(fix)),
            Some((Search::Tracked, *prior)),
            prediction,
        )
    }

    fn run(
        &mut self,
        frame: &Frame<'_>,
        accept: impl Fn(&Fix) -> Option<bool>,
        first: Option<(Search, Prior)>,
        prediction: Option<&Prediction>,
    ) -> Located {
        let mut timings = Timings::default();
        let t = Instant::now();
        let found = self.features(frame);
        timings.features_s = t.elapsed().as_secs_f64();
        if let Err(failure) = found {
            log::debug!("frame refused: {failure}");
            return Located::failed(failure, 0, timings);
        }
        let keypoints = self.keypoints.len();
        let t = Instant::now();
        let size = ImageSize::new(self.camera.width, self.camera.height);
        let graph = self.engine.graph(size, &self.keypoints, &self.descriptors);
        timings.graph_s = t.elapsed().as_secs_f64();
        match graph {
            Err(GraphError::TooFewNodes { found, .. }) => {
                log::debug!("frame has {found} keypoints, too few for a graph");
                return Located::failed(Failure::TooFewKeypoints { found }, keypoints, timings);
            }
            Err(e) => return Located::failed(Failure::BadInput(e.to_string()), keypoints, timings),
            Ok(()) => {}
        }
        if self.options.time_embedding && !self.options.baseline {
            let t = Instant::now();
            self.engine.embed(&self.weights);
            timings.embed_s = t.elapsed().as_secs_f64();
        }
        let global = Some((Search::Global, NO_PRIOR));
        let searches = match first {
            Some(first) => [Some(first), global],
            None => [global, None],
        };
        let t = Instant::now();
        let mut answer = None;
        for (search, prior) in searches.into_iter().flatten() {
            let fix = self.engine.solve(
                search,
                &prior,
                prediction,
                self.options.baseline,
                &mut self.rng,
            );
            let done = match &fix {
                Ok(f) if search == Search::Tracked => {
                    let kept = f.status.is_ok() && accept(f).unwrap_or(true);
                    if !kept {
                        log::debug!(
                            "tracking: {} by the nearest images; searching the whole map",
                            if f.status.is_ok() {
                                "fix disagrees with the prediction"
                            } else {
                                f.status.as_str()
                            }
                        );
                    }
                    kept
                }
                _ => true,
            };
            answer = Some((search, fix));
            if done {
                break;
            }
        }
        timings.locate_s = t.elapsed().as_secs_f64();
        let Some((search, fix)) = answer else {
            return Located::failed(
                Failure::BadInput("no search ran".to_owned()),
                keypoints,
                timings,
            );
        };
        match fix {
            Err(e) => Located {
                search,
                ..Located::failed(Failure::BadInput(e.to_string()), keypoints, timings)
            },
            Ok(mut fix) => {
                // The query's own mount, not the map's: another robot's camera may sit
                // elsewhere on it.
                fix.rebase(&self.mount);
                let failure = match fix.status {
                    Status::Ok => None,
                    Status::NoVerifiedCandidate => Some(Failure::NoVerifiedCandidate),
                    Status::Ambiguous => Some(Failure::Ambiguous),
                };
                Located {
                    fix: Some(fix),
                    failure,
                    keypoints,
                    timings,
                    search,
                }
            }
        }
    }

    /// SIFT on the frame, rectified into the map's ideal camera.
    fn features(&mut self, frame: &Frame<'_>) -> Result<(), Failure> {
        let (w, h) = (frame.width(), frame.height());
        if (w, h) != (self.camera.width, self.camera.height) {
            return Err(Failure::BadInput(format!(
                "frame is {w}x{h} px, the camera {}x{} px",
                self.camera.width, self.camera.height
            )));
        }
        let bad = |e: SiftError| Failure::BadInput(e.to_string());
        if let Some(grey) = frame.packed_grey8() {
            let view = ImageView::packed(grey, w, h).map_err(bad)?;
            self.sift
                .detect_and_compute(view, &mut self.keypoints, &mut self.descriptors)
                .map_err(bad)?;
        } else {
            frame.grey_into(&mut self.grey);
            let view = ImageView::packed(self.grey.as_slice(), w, h).map_err(bad)?;
            self.sift
                .detect_and_compute(view, &mut self.keypoints, &mut self.descriptors)
                .map_err(bad)?;
        }
        let scale = self.map.camera().metres_per_pixel;
        if self.camera.optics.is_some() || scale != self.camera.metres_per_pixel {
            rectify_in_place(
                &self.camera,
                scale,
                &mut self.keypoints,
                &mut self.descriptors,
            );
        }
        Ok(())
    }
}

const NO_PRIOR: Prior = Prior {
    x: 0.0,
    y: 0.0,
    radius: 0.0,
};

/// Moves keypoints to where the ideal camera of scale `metres_per_pixel` would see them
/// (floor-graph's `Camera::rectify_to`), keeping their order; those that leave the image or
/// that the lens model cannot invert are dropped with their descriptors.
pub fn rectify_in_place(
    camera: &Camera,
    metres_per_pixel: f64,
    keypoints: &mut Vec<Keypoint>,
    descriptors: &mut Vec<Descriptor>,
) {
    let mut kept = 0;
    for i in 0..keypoints.len().min(descriptors.len()) {
        let k = keypoints[i];
        let Some(uv) = camera.rectify_to(metres_per_pixel, [f64::from(k.x), f64::from(k.y)]) else {
            continue;
        };
        if !camera.contains(uv) {
            continue;
        }
        keypoints[kept] = Keypoint {
            x: uv[0] as f32,
            y: uv[1] as f32,
            ..k
        };
        descriptors[kept] = descriptors[i];
        kept += 1;
    }
    keypoints.truncate(kept);
    descriptors.truncate(kept);
}

/// Refuses a query camera that is not the map's: another image size, or a scale that differs
/// by more than `tolerance` (relative).
///
/// # Errors
/// [`Error::Camera`] naming both cameras.
pub fn check_camera(map: &Map<'_>, camera: &Camera, tolerance: f64) -> Result<(), Error> {
    camera
        .validate()
        .map_err(|e| Error::Camera(format!("query camera: {e}")))?;
    let c = map.camera();
    let tolerance = tolerance.max(1e-9);
    let scale_ok =
        (c.metres_per_pixel - camera.metres_per_pixel).abs() <= tolerance * c.metres_per_pixel;
    if c.width != camera.width || c.height != camera.height || !scale_ok {
        return Err(Error::Camera(format!(
            "the map's camera is {}x{} px at {} m/px, the query camera {}x{} px at {} m/px \
             (the sizes must be equal, the scales within {:.1} %)",
            c.width,
            c.height,
            c.metres_per_pixel,
            camera.width,
            camera.height,
            camera.metres_per_pixel,
            100.0 * tolerance
        )));
    }
    Ok(())
}

/// The per-node-count state: the graph, the scratch buffers and the localizers of one `N`.
struct Sized<'a, const N: usize> {
    localizer: Localizer<'a>,
    baseline: BaselineLocalizer<'a>,
    graph: Box<Graph<N>>,
    scratch: Box<Scratch<N>>,
    gcn: Box<GcnScratch<N>>,
}

impl<'a, const N: usize> Sized<'a, N> {
    fn new(localizer: Localizer<'a>, baseline: BaselineLocalizer<'a>) -> Box<Self> {
        Box::new(Self {
            localizer,
            baseline,
            graph: Box::new(Graph::new()),
            scratch: Box::new(Scratch::new()),
            gcn: Box::new(GcnScratch::new()),
        })
    }

    fn graph(
        &mut self,
        size: ImageSize,
        k: &[Keypoint],
        d: &[Descriptor],
    ) -> Result<(), GraphError> {
        *self.graph = Graph::from_features(size, k, d)?;
        Ok(())
    }

    fn embed(&mut self, weights: &Weights<'_>) {
        // Timing only; the Localizer embeds again and reports any error itself.
        let _ = floor_gcn::embed(weights, &self.graph, &mut self.gcn);
    }

    fn solve(
        &mut self,
        search: Search,
        prior: &Prior,
        prediction: Option<&Prediction>,
        baseline: bool,
        rng: &mut Pcg64,
    ) -> Result<Fix, LocalizeError> {
        let (graph, scratch) = (&*self.graph, &mut *self.scratch);
        match (search, baseline) {
            (Search::Tracked, _) => self.localizer.track(graph, prior, prediction, scratch, rng),
            (Search::Near, false) => self.localizer.locate_near(graph, prior, scratch, rng),
            (Search::Near, true) => self.baseline.locate_near(graph, prior, scratch, rng),
            (Search::Global, false) => self.localizer.locate(graph, scratch, rng),
            (Search::Global, true) => self.baseline.locate(graph, scratch, rng),
        }
    }
}

/// [`Sized`] for the node count chosen at run time.
enum Engine<'a> {
    N16(Box<Sized<'a, 16>>),
    N32(Box<Sized<'a, 32>>),
    N64(Box<Sized<'a, 64>>),
    N128(Box<Sized<'a, 128>>),
    N192(Box<Sized<'a, 192>>),
    N256(Box<Sized<'a, 256>>),
    N320(Box<Sized<'a, 320>>),
    N512(Box<Sized<'a, 512>>),
}

/// Calls `$body` with `$e` bound to the [`Sized`] inside `$engine`.
macro_rules! dispatch {
    ($engine:expr, $e:ident => $body:expr) => {
        match $engine {
            Engine::N16($e) => $body,
            Engine::N32($e) => $body,
            Engine::N64($e) => $body,
            Engine::N128($e) => $body,
            Engine::N192($e) => $body,
            Engine::N256($e) => $body,
            Engine::N320($e) => $body,
            Engine::N512($e) => $body,
        }
    };
}

impl<'a> Engine<'a> {
    fn new(
        nodes: usize,
        localizer: Localizer<'a>,
        baseline: BaselineLocalizer<'a>,
    ) -> Result<Self, Error> {
        Ok(match nodes {
            16 => Self::N16(Sized::new(localizer, baseline)),
            32 => Self::N32(Sized::new(localizer, baseline)),
            64 => Self::N64(Sized::new(localizer, baseline)),
            128 => Self::N128(Sized::new(localizer, baseline)),
            192 => Self::N192(Sized::new(localizer, baseline)),
            256 => Self::N256(Sized::new(localizer, baseline)),
            320 => Self::N320(Sized::new(localizer, baseline)),
            512 => Self::N512(Sized::new(localizer, baseline)),
            n => return Err(Error::Nodes(n)),
        })
    }

    fn nodes(&self) -> usize {
        match self {
            Self::N16(_) => 16,
            Self::N32(_) => 32,
            Self::N64(_) => 64,
            Self::N128(_) => 128,
            Self::N192(_) => 192,
            Self::N256(_) => 256,
            Self::N320(_) => 320,
            Self::N512(_) => 512,
        }
    }

    fn graph(
        &mut self,
        size: ImageSize,
        k: &[Keypoint],
        d: &[Descriptor],
    ) -> Result<(), GraphError> {
        dispatch!(self, e => e.graph(size, k, d))
    }

    fn embed(&mut self, weights: &Weights<'_>) {
        dispatch!(self, e => e.embed(weights));
    }

    fn solve(
        &mut self,
        search: Search,
        prior: &Prior,
        prediction: Option<&Prediction>,
        baseline: bool,
        rng: &mut Pcg64,
    ) -> Result<Fix, LocalizeError> {
        dispatch!(self, e => e.solve(search, prior, prediction, baseline, rng))
    }
}
