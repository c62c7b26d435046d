//! The survey pipeline: sequential registration, the largest connected part, a first
//! adjustment, loop closures from the footprints it predicts, the joint adjustment, and the
//! rejection of outlier pairs.
//!
//! This file holds the settings, the result and [`solve`], the pipeline itself;
//! `pipeline/pairs.rs` registers pairs and proposes loop closures, `pipeline/connectivity.rs`
//! finds which frames the links tie together.

use std::time::Instant;

use floor_graph::stats::median;
use floor_graph::{Pose2, wrap_angle};
use floor_io::Camera;

use crate::SurveyError;
use crate::adjust::{
    AdjustConfig, Anchor, Perturbation, Problem, RelativePrior, adjust, link_rms_px,
};
use crate::align::rigid_alignment;
use crate::features::{FrameFeatures, MAX_KEYPOINTS};
use crate::register::{Link, LinkKind, RegisterConfig, Rejection};
use crate::report::{
    CameraPerturbations, DropReason, DroppedFrame, PairResidual, RejectedPair, SurveyReport,
};
use crate::retrieve::{RetrievalConfig, candidates as appearance_candidates};

mod connectivity;
mod pairs;

use connectivity::{UnionFind, bridges, parts, spanning_tree};
use pairs::{loop_candidates, register_all};

/// [`SurveyConfig::seed`] by default: any fixed value makes surveys reproducible.
const DEFAULT_SEED: u64 = 0x5eed_f100;

/// Settings of a survey.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurveyConfig {
    /// Keypoints per frame (at most [`MAX_KEYPOINTS`]).
    pub max_keypoints: usize,
    /// Each frame is registered with this many following frames.
    pub ahead: usize,
    /// Loop-closure candidates: pairs whose predicted footprints overlap by at least this
    /// fraction.
    pub loop_min_overlap: f64,
    /// At most this many loop-closure candidates per frame (the largest overlaps).
    pub loop_max_per_frame: usize,
    /// A verified loop closure is refused when it puts the pair this many pixels away from
    /// where the sequential solution has it.
    pub loop_tolerance_px: f64,
    /// ... or this many radians.
    pub loop_tolerance_rad: f64,
    /// Pair registration.
    pub register: RegisterConfig,
    /// The adjustment.
    pub adjust: AdjustConfig,
    /// A pair whose RMS residual after the adjustment exceeds both this (pixels) and
    /// `outlier_factor` times the median pair's is refused, and the adjustment rerun.
    pub outlier_px: f64,
    /// See `outlier_px`.
    pub outlier_factor: f64,
    /// Anchor position standard deviation, metres.
    pub anchor_sigma_m: f64,
    /// Anchor yaw standard deviation, radians.
    pub anchor_sigma_rad: f64,
    /// Odometry: position standard deviation per step, metres.
    pub odometry_sigma_m: f64,
    /// Odometry: yaw standard deviation per step, radians.
    pub odometry_sigma_rad: f64,
    /// Loop closures by appearance between parts that nothing else ties together.
    pub retrieval: RetrievalConfig,
    /// Two parts are joined only when at least this many verified appearance closures tie them
    /// (a single one could be a wrong match that nothing can contradict).
    pub retrieval_min_links: usize,
    /// Seed of the RANSAC samplers.
    pub seed: u64,
    /// Focal length of the rectified camera in pixels (its height over the scale), for the
    /// tilt prior of the adjustment; `None`: the dataset's lens, or else
    /// [`ASSUMED_FOCAL_WIDTHS`] times the image width.
    pub focal_px: Option<f64>,
}

/// The focal length, in image widths, that a camera without a lens model is assumed to have
/// (only the tilt prior uses it): a typical downward floor camera's.
pub const ASSUMED_FOCAL_WIDTHS: f64 = 1.2;

impl Default for SurveyConfig {
    fn default() -> Self {
        Self {
            max_keypoints: 1000,
            ahead: 3,
            loop_min_overlap: 0.2,
            loop_max_per_frame: 10,
            loop_tolerance_px: 60.0,
            loop_tolerance_rad: 0.05,
            register: RegisterConfig::default(),
            adjust: AdjustConfig::default(),
            outlier_px: 0.75,
            outlier_factor: 4.0,
            anchor_sigma_m: 0.1e-3,
            anchor_sigma_rad: 1e-3,
            odometry_sigma_m: 0.5e-3,
            odometry_sigma_rad: 5e-3,
            retrieval: RetrievalConfig::default(),
            retrieval_min_links: 2,
            seed: DEFAULT_SEED,
            focal_px: None,
        }
    }
}

impl SurveyConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SurveyError::BadConfig`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), SurveyError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if self.max_keypoints < 3 || self.max_keypoints > MAX_KEYPOINTS {
            return Err(SurveyError::BadConfig("max_keypoints must be in 3..=1024"));
        }
        if self.ahead == 0 {
            return Err(SurveyError::BadConfig("ahead must be at least 1"));
        }
        if !(self.loop_min_overlap > 0.0 && self.loop_min_overlap <= 1.0) {
            return Err(SurveyError::BadConfig("loop_min_overlap must be in (0, 1]"));
        }
        let all = [
            self.loop_tolerance_px,
            self.loop_tolerance_rad,
            self.register.threshold_px,
            self.adjust.huber_px,
            self.outlier_px,
            self.outlier_factor,
            self.anchor_sigma_m,
            self.anchor_sigma_rad,
            self.odometry_sigma_m,
            self.odometry_sigma_rad,
            self.adjust.tilt_sigma_rad,
            self.adjust.height_sigma,
            self.focal_px.unwrap_or(1.0),
        ];
        if !all.into_iter().all(positive) {
            return Err(SurveyError::BadConfig(
                "tolerances, thresholds and standard deviations must be finite and > 0",
            ));
        }
        if !(self.register.ratio > 0.0 && self.register.ratio <= 1.0) {
            return Err(SurveyError::BadConfig("ratio must be in (0, 1]"));
        }
        Ok(())
    }
}

/// What a survey knows besides its images.
#[derive(Clone, Debug, Default)]
pub struct Priors {
    /// Frames with known camera poses (surveyed points, a previous map), by frame index.
    pub anchors: Vec<(usize, Pose2)>,
    /// Wheel odometry: each frame's odometry camera pose, where there is one; consecutive
    /// frames that both have one get a relative-pose prior.
    pub odometry: Vec<Option<Pose2>>,
}

/// A solved survey.
#[derive(Clone, Debug)]
pub struct Survey {
    /// Each frame's camera pose in the map frame, `None` for a dropped frame: the floor point
    /// under the image centre and the local rotation there.
    pub poses: Vec<Option<Pose2>>,
    /// Each posed frame's estimated camera perturbation (tilt and height of that moment;
    /// [`Perturbation::NONE`] with
    /// [`CameraFreedom::Rigid`](crate::adjust::CameraFreedom::Rigid)), `None` for a dropped frame.
    pub perturbations: Vec<Option<Perturbation>>,
    /// The verified pairs of the final adjustment.
    pub links: Vec<Link>,
    /// The account.
    pub report: SurveyReport,
}

impl Survey {
    /// Where frame `frame`'s rectified point `r` (pixels from the image centre, `+y` up) is
    /// on the floor, in pixels from the frame's pose in its frame: where the ideal camera at
    /// the frame's pose sees it (`h(r)` of its [`Perturbation`]). `None` for a dropped frame.
    pub fn corrected(&self, frame: usize, r: [f64; 2]) -> Option<[f64; 2]> {
        self.perturbations.get(frame).copied().flatten()?.apply(r)
    }
}

/// Solves a survey from its frames' features (`Err` for a frame whose image could not be
/// read or described, with the reason).
///
/// # Errors
/// [`SurveyError::BadConfig`], [`SurveyError::TooFewFrames`], [`SurveyError::NothingRegistered`],
/// or a solver failure.
pub fn solve(
    camera: &Camera,
    features: &[Result<FrameFeatures, String>],
    priors: &Priors,
    config: &SurveyConfig,
) -> Result<Survey, SurveyError> {
    config.validate()?;
    let t_start = Instant::now();
    let n = features.len();
    if n < 2 {
        return Err(SurveyError::TooFewFrames { found: n });
    }
    let scale = camera.metres_per_pixel;
    let mut report = SurveyReport {
        frames: n,
        metres_per_pixel: scale,
        ..SurveyReport::default()
    };
    let mut dropped: Vec<Option<DropReason>> = features
        .iter()
        .map(|f| match f {
            Err(e) => Some(DropReason::Unreadable(e.clone())),
            Ok(f) if f.len() < config.register.min_inliers => {
                Some(DropReason::TooFewKeypoints(f.len()))
            }
            Ok(_) => None,
        })
        .collect();
    let usable = |i: usize, dropped: &[Option<DropReason>]| dropped[i].is_none();
    let feats = |i: usize| features[i].as_ref().ok();

    // 1. Each frame with the next few.
    let t = Instant::now();
    let candidates: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..=i.saturating_add(config.ahead).min(n - 1)).map(move |j| (i, j)))
        .filter(|&(i, j)| usable(i, &dropped) && usable(j, &dropped))
        .collect();
    report.sequential_candidates = candidates.len();
    let tried = register_all(&candidates, LinkKind::Sequential, &feats, scale, config);
    let mut links: Vec<Link> = Vec::new();
    for r in tried {
        match r {
            Ok(l) => links.push(l),
            Err(_) => report.unregistered_pairs += 1,
        }
    }
    report.seconds.sequential = t.elapsed().as_secs_f64();
    if links.is_empty() {
        return Err(SurveyError::NothingRegistered { frames: n });
    }

    // 2. Odometry priors between consecutive usable frames (across dropped ones: a featureless
    // stretch is exactly where odometry must carry the survey), wider for longer stretches.
    let with_odometry: Vec<(usize, Pose2)> = (0..n)
        .filter(|&i| usable(i, &dropped))
        .filter_map(|i| priors.odometry.get(i).copied().flatten().map(|p| (i, p)))
        .collect();
    let odometry: Vec<RelativePrior> = with_odometry
        .windows(2)
        .map(|w| {
            let ((i, a), (j, b)) = (w[0], w[1]);
            let steps = ((j - i) as f64).sqrt();
            RelativePrior {
                from: i,
                to: j,
                relative: a.inverse().compose(&b),
                sigma_xy: config.odometry_sigma_m * steps,
                sigma_yaw: config.odometry_sigma_rad * steps,
            }
        })
        .collect();

    // 3. The connected parts. Parts that nothing ties together search each other by
    // appearance; two parts are joined by enough verified closures. Then the largest part is
    // kept (the largest with an anchor, if any has one).
    let t = Instant::now();
    let mut uf = parts(n, &links, &odometry);
    let part: Vec<Option<usize>> = (0..n)
        .map(|i| usable(i, &dropped).then(|| uf.find(i)))
        .collect();
    let distinct: std::collections::HashSet<usize> = part.iter().flatten().copied().collect();
    let mut retrieval_pairs = Vec::new();
    if distinct.len() > 1 {
        let usable_features: Vec<Option<&FrameFeatures>> = (0..n)
            .map(|i| feats(i).filter(|_| usable(i, &dropped)))
            .collect();
        retrieval_pairs = appearance_candidates(&usable_features, &part, &config.retrieval);
        report.retrieval_candidates = retrieval_pairs.len();
        let strict = SurveyConfig {
            register: RegisterConfig {
                min_inliers: 2 * config.register.min_inliers,
                ..config.register
            },
            ..*config
        };
        let found: Vec<Link> = register_all(
            &retrieval_pairs,
            LinkKind::Retrieval,
            &feats,
            scale,
            &strict,
        )
        .into_iter()
        .filter_map(Result::ok)
        .collect();
        let mut ties: std::collections::HashMap<(usize, usize), usize> = Default::default();
        for l in &found {
            let (a, b) = (part[l.from].unwrap_or(l.from), part[l.to].unwrap_or(l.to));
            *ties.entry((a.min(b), a.max(b))).or_default() += 1;
        }
        for l in found {
            let (a, b) = (part[l.from].unwrap_or(l.from), part[l.to].unwrap_or(l.to));
            if ties[&(a.min(b), a.max(b))] >= config.retrieval_min_links {
                report.retrieval_closures += 1;
                links.push(l);
            }
        }
        uf = parts(n, &links, &odometry);
    }
    report.seconds.loop_closure += t.elapsed().as_secs_f64();
    let anchors_in = |root: usize, uf: &mut UnionFind| {
        priors
            .anchors
            .iter()
            .filter(|(f, _)| *f < n && usable(*f, &dropped) && uf.find(*f) == root)
            .count()
    };
    let mut sizes = vec![0usize; n];
    for i in (0..n).filter(|&i| usable(i, &dropped)) {
        let r = uf.find(i);
        sizes[r] += 1;
    }
    report.components = sizes.iter().filter(|&&s| s > 0).count();
    let mut best: Option<(bool, usize, usize)> = None;
    for r in (0..n).filter(|&r| sizes[r] > 0) {
        let key = (anchors_in(r, &mut uf) > 0, sizes[r], r);
        if best.is_none_or(|b| (key.0, key.1) > (b.0, b.1)) {
            best = Some(key);
        }
    }
    let root = best.map_or(0, |b| b.2);
    let mut active = vec![false; n];
    for i in 0..n {
        if usable(i, &dropped) && uf.find(i) == root {
            active[i] = true;
        } else if dropped[i].is_none() {
            dropped[i] = Some(DropReason::NotConnected);
        }
    }
    let anchors: Vec<Anchor> = priors
        .anchors
        .iter()
        .filter(|(f, p)| *f < n && active[*f] && p.is_finite())
        .map(|&(frame, pose)| Anchor {
            frame,
            pose,
            sigma_xy: config.anchor_sigma_m,
            sigma_yaw: config.anchor_sigma_rad,
        })
        .collect();
    links.retain(|l| active[l.from] && active[l.to]);

    // 4. Initial poses along a spanning tree from the first frame (or the first anchor).
    let start = anchors.first().map_or(root, |a| a.frame);
    let mut poses = spanning_tree(n, start, anchors.first().map(|a| a.pose), &links, &odometry);
    if anchors.len() >= 2 {
        let pairs: Vec<(Pose2, Pose2)> = anchors
            .iter()
            .filter_map(|a| poses[a.frame].map(|p| (p, a.pose)))
            .collect();
        if let Some(t) = rigid_alignment(&pairs) {
            for p in poses.iter_mut().flatten() {
                *p = t.compose(p);
            }
        }
    }
    let mut flat: Vec<Pose2> = poses.iter().map(|p| p.unwrap_or_default()).collect();
    let fixed = anchors.is_empty().then_some(start);

    // 5. A first adjustment on the sequential pairs.
    let t = Instant::now();
    let focal_px = config
        .focal_px
        .unwrap_or(ASSUMED_FOCAL_WIDTHS * f64::from(camera.width));
    let mut perts = vec![Perturbation::NONE; n];
    // Everything but the links, which grow with the loop closures.
    let base = Problem {
        scale,
        focal_px,
        links: &[],
        use_link: &[],
        active: &active,
        fixed,
        anchors: &anchors,
        odometry: &odometry,
    };
    let use_all = vec![true; links.len()];
    let first = Problem {
        links: &links,
        use_link: &use_all,
        ..base
    };
    adjust(&mut flat, &mut perts, &first, &config.adjust)?;
    let mut adjust_secs = t.elapsed().as_secs_f64();

    // 6. Loop closures where the footprints overlap.
    let t = Instant::now();
    let linked: std::collections::HashSet<(usize, usize)> =
        candidates.iter().chain(&retrieval_pairs).copied().collect();
    let loops = loop_candidates(camera, &flat, &active, &linked, config);
    report.loop_candidates = loops.len();
    for r in register_all(&loops, LinkKind::LoopClosure, &feats, scale, config)
        .into_iter()
        .zip(&loops)
    {
        match r {
            (Ok(l), _) => {
                let predicted = flat[l.to].inverse().compose(&flat[l.from]);
                let dx = (l.relative.x - predicted.x).hypot(l.relative.y - predicted.y) / scale;
                let dyaw = wrap_angle(l.relative.yaw - predicted.yaw).abs();
                if dx > config.loop_tolerance_px || dyaw > config.loop_tolerance_rad {
                    report.rejected_pairs.push(RejectedPair {
                        from: l.from,
                        to: l.to,
                        kind: l.kind,
                        reason: Rejection::Inconsistent,
                    });
                } else {
                    links.push(l);
                }
            }
            (Err(_), _) => report.unregistered_pairs += 1,
        }
    }
    report.seconds.loop_closure += t.elapsed().as_secs_f64();

    // 7. The joint adjustment, refusing outlier pairs until none is left.
    let t = Instant::now();
    let mut use_link = vec![true; links.len()];
    let mut stats;
    loop {
        let joint = Problem {
            links: &links,
            use_link: &use_link,
            ..base
        };
        stats = adjust(&mut flat, &mut perts, &joint, &config.adjust)?;
        let rms: Vec<f64> = links
            .iter()
            .map(|l| link_rms_px(l, &flat, &perts, scale))
            .collect();
        let mut used: Vec<f64> = rms
            .iter()
            .zip(&use_link)
            .filter(|(_, u)| **u)
            .map(|(r, _)| *r)
            .collect();
        let limit = config
            .outlier_px
            .max(config.outlier_factor * median(&mut used));
        let mut refused = false;
        for (k, l) in links.iter().enumerate() {
            if use_link[k] && rms[k] > limit && !bridges(k, &links, &use_link, &odometry, n) {
                use_link[k] = false;
                refused = true;
                report.rejected_pairs.push(RejectedPair {
                    from: l.from,
                    to: l.to,
                    kind: l.kind,
                    reason: Rejection::Outlier,
                });
            }
        }
        if !refused {
            break;
        }
    }
    adjust_secs += t.elapsed().as_secs_f64();
    report.seconds.adjustment = adjust_secs;

    // 8. The account.
    let mut kept = Vec::with_capacity(links.len());
    let (mut sum2, mut count) = (0.0, 0usize);
    for (l, u) in links.into_iter().zip(&use_link) {
        if *u {
            let r = link_rms_px(&l, &flat, &perts, scale);
            sum2 += r * r * l.points.len() as f64;
            count += l.points.len();
            report.worst_pairs.push(PairResidual {
                from: l.from,
                to: l.to,
                kind: l.kind,
                inliers: l.points.len(),
                rms_px: r,
            });
            match l.kind {
                LinkKind::Sequential => report.sequential_pairs += 1,
                LinkKind::LoopClosure | LinkKind::Retrieval => report.loop_closures += 1,
            }
            kept.push(l);
        }
    }
    report
        .worst_pairs
        .sort_by(|a, b| b.rms_px.total_cmp(&a.rms_px));
    report.worst_pairs.truncate(10);
    report.correspondences = count;
    report.residual_rms_px = (sum2 / count.max(1) as f64).sqrt();
    report.residual_rms_mm = report.residual_rms_px * scale * 1e3;
    report.adjustment_iterations = stats.iterations;
    report.anchors = anchors.len();
    report.odometry_priors = odometry
        .iter()
        .filter(|o| active[o.from] && active[o.to])
        .count();
    report.dropped = dropped
        .iter()
        .enumerate()
        .filter_map(|(frame, d)| d.clone().map(|reason| DroppedFrame { frame, reason }))
        .collect();
    let poses: Vec<Option<Pose2>> = (0..n).map(|i| active[i].then_some(flat[i])).collect();
    let perturbations: Vec<Option<Perturbation>> =
        (0..n).map(|i| active[i].then_some(perts[i])).collect();
    report.camera = CameraPerturbations::of(
        config.adjust.freedom,
        perturbations.iter().flatten(),
        focal_px,
    );
    report.posed = poses.iter().filter(|p| p.is_some()).count();
    report.seconds.total = t_start.elapsed().as_secs_f64();
    Ok(Survey {
        poses,
        perturbations,
        links: kept,
        report,
    })
}
