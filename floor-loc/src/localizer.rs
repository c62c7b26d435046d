//! [`FrameLocalizer`]: one camera frame in, one fix out, with the time each stage took and,
//! for a frame that cannot be placed, the reason.

use core::fmt;
use std::time::Instant;

use floor_db::Map;
use floor_features::{ImageView, Sift, SiftConfig, SiftError};
use floor_gcn::Weights;
use floor_graph::{Camera, Descriptor, GraphError, ImageSize, Keypoint, Pose2};
use floor_localize::{
    Config, Fix, LandmarkConfig, LandmarkLocalizer, LandmarkScratch, Localizer, Prediction, Prior,
    Status, Strategy,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

use crate::camera::{SCALE_TOLERANCE, check_camera, rectify_in_place};
use crate::engine::Engine;
use crate::error::Error;
use crate::frame::Frame;
use crate::located::{Failure, Located, Search, Timings};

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
    /// The paper's baseline (descriptor distances to every map image,
    /// [`Strategy::Baseline`], no re-ranking) instead of `config.strategy` for the global and
    /// near searches: the accuracy yardstick, slow on purpose. `config` is still checked
    /// against the map whole.
    pub baseline: bool,
    /// Seed of the RANSAC generator (fixes are reproducible for a seed and a frame order).
    pub seed: u64,
    /// Also time the embedding alone (it runs once more per frame; for evaluations).
    pub time_embedding: bool,
    /// The relative scale difference between the query camera and the map accepted.
    pub scale_tolerance: f64,
    /// Localize against the map's landmarks ([`LandmarkLocalizer`]) instead of its images:
    /// the global search matches keypoints to landmarks directly, tracking matches the
    /// landmarks in the predicted view. The map must have landmarks (`floor map
    /// --landmarks`); `config` still gives the pose stage. A map of landmarks only (no image
    /// keypoints, `floor map --landmarks-only`) is localized this way with the default
    /// [`LandmarkConfig`] when this is `None`.
    pub landmarks: Option<LandmarkConfig>,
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
            landmarks: None,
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
    landmarks: Option<(LandmarkLocalizer<'a>, Box<LandmarkScratch>)>,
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
    /// strategy the map has no index for, a node count not in [`NODE_COUNTS`](crate::NODE_COUNTS), or a camera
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
        let mut localizer =
            Localizer::new(weights, map, options.config).map_err(Error::Localize)?;
        if options.baseline {
            let config = Config {
                strategy: Strategy::Baseline,
                rerank: None,
                ..options.config
            };
            localizer = Localizer::new(weights, map, config).map_err(Error::Localize)?;
        }
        let engine = Engine::new(nodes, localizer).ok_or(Error::Nodes(nodes))?;
        // A landmark map without image keypoints localizes through its landmarks.
        let landmark_map = map.landmarks().is_some() && map.keypoint_count() == 0;
        let landmark_config = options
            .landmarks
            .or(landmark_map.then(LandmarkConfig::default));
        let landmarks = match landmark_config {
            Some(landmark) => Some((
                LandmarkLocalizer::new(map, options.config, landmark).map_err(Error::Localize)?,
                Box::new(LandmarkScratch::new()),
            )),
            None => None,
        };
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
            landmarks,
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

    /// Whether frames are localized against the map's landmarks ([`Options::landmarks`], or
    /// a map of landmarks only).
    pub const fn uses_landmarks(&self) -> bool {
        self.landmarks.is_some()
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
        if self.landmarks.is_some() {
            return self.run_landmarks(accept, first, prediction, timings);
        }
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
            let fix = self.engine.solve(search, &prior, prediction, &mut self.rng);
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
        self.answer(answer, keypoints, timings)
    }

    /// [`run`](Self::run) against the map's landmarks: tracked from the prediction when there
    /// is one, else (or when tracking fails or `accept` refuses) the global search.
    fn run_landmarks(
        &mut self,
        accept: impl Fn(&Fix) -> Option<bool>,
        first: Option<(Search, Prior)>,
        prediction: Option<&Prediction>,
        mut timings: Timings,
    ) -> Located {
        let keypoints = self.keypoints.len();
        let Some((localizer, scratch)) = &mut self.landmarks else {
            return Located::failed(
                Failure::BadInput("no landmarks".to_owned()),
                keypoints,
                timings,
            );
        };
        // Strongest first, ties in detection order.
        let t = Instant::now();
        let mut order: Vec<usize> = (0..keypoints).collect();
        order.sort_by(|&a, &b| {
            self.keypoints[b]
                .response
                .total_cmp(&self.keypoints[a].response)
        });
        let sorted_keypoints: Vec<Keypoint> = order.iter().map(|&i| self.keypoints[i]).collect();
        let sorted_descriptors: Vec<Descriptor> =
            order.iter().map(|&i| self.descriptors[i]).collect();
        timings.graph_s = t.elapsed().as_secs_f64();
        let frame = floor_localize::Frame {
            image: ImageSize::new(self.camera.width, self.camera.height),
            keypoints: &sorted_keypoints,
            descriptors: &sorted_descriptors,
        };
        let t = Instant::now();
        let mut answer = None;
        if let (Some((Search::Tracked, _)), Some(prediction)) = (first, prediction) {
            let fix = localizer.track(&frame, prediction, scratch, &mut self.rng);
            let kept = matches!(&fix, Ok(f) if f.status.is_ok() && accept(f).unwrap_or(true));
            answer = Some((Search::Tracked, fix));
            if !kept {
                log::debug!("tracking against the landmarks failed; searching the whole map");
                answer = None;
            }
        }
        if answer.is_none() {
            let fix = localizer.locate(&frame, scratch, &mut self.rng);
            answer = Some((Search::Global, fix));
        }
        timings.locate_s = t.elapsed().as_secs_f64();
        self.answer(answer, keypoints, timings)
    }

    /// The [`Located`] of the last search's answer.
    fn answer(
        &self,
        answer: Option<(Search, Result<Fix, floor_localize::LocalizeError>)>,
        keypoints: usize,
        timings: Timings,
    ) -> Located {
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
