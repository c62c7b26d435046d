//! The OpenCV pipeline: OpenCV's SIFT on the query and on each neighbour's map image,
//! ratio-tested matches, a similarity fit per neighbour, and the fused answer; the
//! neighbours are ours or those nearest the true position.

use std::collections::HashMap;
use std::time::Instant;

use floor_db::Map;
use floor_graph::Camera;
use floor_io::cv::{self, CvRansac, OpenCvSift, OpenCvSiftConfig};
use floor_io::{Dataset, GrayImage, Pose2};
use floor_localize::{Fix, Status};

use super::{BaselineArgs, NeighbourSource};
use crate::CliError;
use crate::frontend::{Features, rectify};
use crate::localizing::FrameResult;
use crate::progress::progress;

/// What one neighbour says about the query's camera pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CvCandidate {
    /// Camera position, metres.
    pub position: [f64; 2],
    /// Camera yaw, radians.
    pub yaw: f64,
    /// Inliers of the fit.
    pub inliers: usize,
}

/// The candidate of one fit of query pixels to neighbour pixels (as floor-pose's
/// `candidate`): the query's image centre through the fit into the neighbour image and on to
/// the world with the neighbour's camera pose; the yaw is the neighbour's minus the fit's
/// pixel rotation (the v axis points down, so a clockwise pixel rotation is a
/// counter-clockwise world one). `None` for a non-finite result.
pub fn cv_candidate(fit: &cv::CvFit, camera: &Camera, neighbour: &Pose2) -> Option<CvCandidate> {
    let in_neighbour = fit.apply(camera.centre());
    let position = camera.pixel_to_world(neighbour, in_neighbour)?;
    let m = &fit.matrix;
    let yaw = floor_io::wrap_angle(neighbour.yaw - m[1][0].atan2(m[0][0]));
    (yaw.is_finite() && position.iter().all(|c| c.is_finite())).then_some(CvCandidate {
        position,
        yaw,
        inliers: fit.inliers,
    })
}

/// The median of `v` (sorted in place), the mean of the middle two for an even count.
fn middle(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

/// OpenCV's answer from its candidates: those with at least `min_inliers` inliers, their
/// per-axis median position and the circular median of their yaws (robust to one wrong
/// neighbour out of three, with no tuning). `None` if no candidate qualifies.
pub fn fuse_cv(candidates: &[CvCandidate], min_inliers: usize) -> Option<(Pose2, usize, usize)> {
    let used: Vec<&CvCandidate> = candidates
        .iter()
        .filter(|c| c.inliers >= min_inliers)
        .collect();
    let mut xs: Vec<f64> = used.iter().map(|c| c.position[0]).collect();
    let mut ys: Vec<f64> = used.iter().map(|c| c.position[1]).collect();
    let yaws: Vec<f64> = used.iter().map(|c| c.yaw).collect();
    let (x, y) = (middle(&mut xs)?, middle(&mut ys)?);
    let yaw = floor_pose::circular_median(&yaws).ok()?;
    let inliers = used.iter().map(|c| c.inliers).sum();
    Some((Pose2::new(x, y, yaw), used.len(), inliers))
}

/// For each map image, the index of the mapping dataset's frame with its camera pose.
///
/// # Errors
/// A map image has no frame with its pose (the map was built from another dataset, or from
/// a survey's estimated poses).
pub fn pair_map_images(map: &Map<'_>, dataset: &Dataset) -> Result<Vec<usize>, CliError> {
    const TOLERANCE: f64 = 1e-9;
    let mut posed: Vec<(Pose2, usize)> = (0..dataset.len())
        .filter_map(|j| dataset.camera_pose(j).map(|p| (p, j)))
        .collect();
    posed.sort_by(|a, b| a.0.x.total_cmp(&b.0.x));
    (0..map.len())
        .map(|i| {
            let p = map
                .pose(i)
                .ok_or_else(|| format!("map image {i} has no pose"))?;
            let from = posed.partition_point(|q| q.0.x < p[0] - TOLERANCE);
            posed[from..]
                .iter()
                .take_while(|q| q.0.x <= p[0] + TOLERANCE)
                .find(|q| {
                    (q.0.y - p[1]).abs() <= TOLERANCE
                        && floor_pose::angle_distance(q.0.yaw, p[2]) <= TOLERANCE
                })
                .map(|q| q.1)
                .ok_or_else(|| {
                    format!(
                        "map image {i} (camera at {:.6}, {:.6}, {:.6}) matches no frame of {} by \
                         its ground-truth pose: give the dataset the map was built from",
                        p[0],
                        p[1],
                        p[2],
                        dataset.root().display()
                    )
                    .into()
                })
        })
        .collect()
}

/// The `k` map images whose camera positions are nearest `position`, nearest first.
pub fn nearest_map_images(map: &Map<'_>, position: [f64; 2], k: usize) -> Vec<u32> {
    let mut by_distance: Vec<(f64, u32)> = (0..map.len())
        .filter_map(|i| {
            let p = map.pose(i)?;
            let (dx, dy) = (p[0] - position[0], p[1] - position[1]);
            Some((dx * dx + dy * dy, u32::try_from(i).ok()?))
        })
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    by_distance.into_iter().take(k).map(|(_, i)| i).collect()
}

/// OpenCV's SIFT with the positions made comparable with ours: optionally a quarter pixel
/// off (OpenCV 4.6 reports upsampled keypoints at `x_up / 2`, it sampled at
/// `x_up / 2 - 0.25`), then the lens taken out into the ideal camera of the map's scale as
/// our front end does ([`rectify`]).
struct CvFront {
    sift: OpenCvSift,
    quarter_pixel: bool,
    scale: f64,
}

impl CvFront {
    fn features(&mut self, image: &GrayImage, camera: &Camera) -> Result<Features, CliError> {
        let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
        self.sift
            .detect_and_compute(image, &mut keypoints, &mut descriptors)?;
        if self.quarter_pixel {
            for k in &mut keypoints {
                k.x -= 0.25;
                k.y -= 0.25;
            }
        }
        if camera.optics.is_some() || camera.metres_per_pixel != self.scale {
            return Ok(rectify(camera, self.scale, &keypoints, &descriptors));
        }
        Ok(Features {
            keypoints,
            descriptors,
        })
    }
}

/// Matches, fits and fuses one query against its neighbours.
fn locate_cv(
    query: &Features,
    neighbours: &[(Pose2, &Features)],
    camera: &Camera,
    args: &BaselineArgs,
) -> Result<Option<(Pose2, usize, usize)>, CliError> {
    let ransac = CvRansac::default();
    let mut found = Vec::with_capacity(neighbours.len());
    for (pose, feats) in neighbours {
        let matches = cv::ratio_match(&query.descriptors, &feats.descriptors, args.ratio)?;
        if matches.len() < 2 {
            continue;
        }
        let mut src = Vec::with_capacity(matches.len());
        let mut dst = Vec::with_capacity(matches.len());
        for m in &matches {
            let (Some(q), Some(t)) = (query.keypoints.get(m.query), feats.keypoints.get(m.train))
            else {
                continue;
            };
            src.push([f64::from(q.x), f64::from(q.y)]);
            dst.push([f64::from(t.x), f64::from(t.y)]);
        }
        if let Some(fit) = cv::estimate_affine_partial_2d(&src, &dst, &ransac)? {
            found.extend(cv_candidate(&fit, camera, pose));
        }
    }
    Ok(fuse_cv(&found, args.min_inliers))
}

/// Runs the OpenCV pipeline on every query frame of `dataset` (with `ours`, our results
/// for the same frames, in order), each map image described once when first needed
/// (`map_dataset`'s frame `frame_of[id]` is map image `id`); returns its results, the map
/// images it described and the seconds that took.
///
/// # Errors
/// A frame without ground truth, an image that cannot be read, OpenCV refusing an input.
pub(super) fn locate_all(
    args: &BaselineArgs,
    map: &Map<'_>,
    (map_dataset, frame_of): (&Dataset, &[usize]),
    dataset: &Dataset,
    ours: &[FrameResult],
) -> Result<(Vec<FrameResult>, usize, f64), CliError> {
    // OpenCV, on one thread like ours.
    cv::single_thread()?;
    let c = map.camera();
    let camera = Camera::ideal(c.width, c.height, c.metres_per_pixel);
    camera.validate().map_err(|e| format!("map camera: {e}"))?;
    let mut front = CvFront {
        sift: OpenCvSift::new(OpenCvSiftConfig {
            nfeatures: args.cv_features,
            ..OpenCvSiftConfig::default()
        })?,
        quarter_pixel: !args.raw_cv_keypoints,
        scale: c.metres_per_pixel,
    };
    let (query_camera, map_camera) = (dataset.meta().camera, map_dataset.meta().camera);
    let mut cache: HashMap<u32, Features> = HashMap::new();
    let mut map_features_s = 0.0;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        progress(dataset.len(), "opencv")
    };
    let mut theirs = Vec::with_capacity(dataset.len());
    for (i, r) in ours.iter().enumerate() {
        let truth = r
            .truth
            .ok_or_else(|| format!("{}: no ground truth", r.image))?;
        let ids: Vec<u32> = match args.retrieval {
            NeighbourSource::Ours => r
                .fix
                .as_ref()
                .map(|f| f.neighbours.iter().copied().take(args.k).collect())
                .unwrap_or_default(),
            NeighbourSource::Truth => {
                let t = dataset.meta().camera_pose(&truth);
                nearest_map_images(map, [t.x, t.y], args.k)
            }
        };
        let t = Instant::now();
        for &id in &ids {
            if cache.contains_key(&id) {
                continue;
            }
            let j = *frame_of
                .get(id as usize)
                .ok_or_else(|| format!("map image {id} is not in the map"))?;
            let image = map_dataset.load_image(j)?;
            let feats = front
                .features(&image, &map_camera)
                .map_err(|e| format!("{}: {e}", map_dataset.frames()[j].image))?;
            cache.insert(id, feats);
        }
        map_features_s += t.elapsed().as_secs_f64();
        let neighbours: Vec<(Pose2, &Features)> = ids
            .iter()
            .filter_map(|id| {
                let p = map.pose(*id as usize)?;
                Some((Pose2::new(p[0], p[1], p[2]), cache.get(id)?))
            })
            .collect();
        let image = dataset.load_image(i)?;
        let t = Instant::now();
        let query = front
            .features(&image, &query_camera)
            .map_err(|e| format!("{}: {e}", r.image))?;
        let features_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let answer = locate_cv(&query, &neighbours, &camera, args)?;
        let locate_s = t.elapsed().as_secs_f64();
        let mut fix = Fix {
            status: Status::NoVerifiedCandidate,
            pose: Pose2::IDENTITY,
            camera_pose: Pose2::IDENTITY,
            covariance: [[0.0; 3]; 3],
            camera_covariance: [[0.0; 3]; 3],
            inliers: 0,
            used: 0,
            // OpenCV's estimateAffinePartial2D fits a similarity.
            model: floor_pose::ModelKind::Similarity,
            neighbours: Default::default(),
        };
        for &id in &ids {
            let _ = fix.neighbours.push(id);
        }
        if let Some((camera_pose, used, inliers)) = answer {
            fix.status = Status::Ok;
            fix.camera_pose = camera_pose;
            fix.pose = dataset.meta().base_pose(&camera_pose);
            (fix.used, fix.inliers) = (used, inliers);
        }
        let placed = fix.status.is_ok();
        theirs.push(FrameResult {
            timestamp: r.timestamp,
            image: r.image.clone(),
            fix: Some(fix),
            failure: (!placed).then_some(floor_loc::Failure::NoVerifiedCandidate),
            mode: if placed {
                floor_loc::Mode::Global
            } else {
                floor_loc::Mode::Lost
            },
            truth: r.truth,
            features_s,
            graph_s: 0.0,
            embed_s: 0.0,
            locate_s,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok((theirs, cache.len(), map_features_s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    fn cand(x: f64, y: f64, yaw: f64, inliers: usize) -> CvCandidate {
        CvCandidate {
            position: [x, y],
            yaw,
            inliers,
        }
    }

    #[test]
    fn fusion_takes_medians_of_the_neighbours_with_enough_inliers() {
        let c = [
            cand(1.0, 2.0, PI - 0.01, 50),
            cand(1.2, 2.4, -PI + 0.03, 40),
            cand(9.0, -9.0, 0.0, 5),
            cand(1.1, 2.1, PI - 0.02, 12),
        ];
        let (pose, used, inliers) = fuse_cv(&c, 10).unwrap();
        assert_eq!((used, inliers), (3, 102));
        assert!((pose.x - 1.1).abs() < 1e-12 && (pose.y - 2.1).abs() < 1e-12);
        // Across the wrap: the middle of the three yaws (pi - 0.02, pi - 0.01, pi + 0.03).
        assert!(floor_pose::angle_distance(pose.yaw, PI - 0.01) < 1e-12);
        let (two, _, _) = fuse_cv(&c[..2], 10).unwrap();
        assert!((two.x - 1.1).abs() < 1e-12 && (two.y - 2.2).abs() < 1e-12);
        assert!(fuse_cv(&c[2..3], 10).is_none());
        assert!(fuse_cv(&[], 10).is_none());
    }

    #[test]
    fn candidate_follows_the_pixel_and_yaw_convention() {
        let camera = Camera::ideal(5, 3, 0.5);
        // The query's centre (2, 1) lands on neighbour pixel (4, 1), rotated by +90 degrees
        // in the pixel frame.
        let (s, c) = (PI / 2.0).sin_cos();
        let [cu, cv] = camera.centre();
        let fit = cv::CvFit {
            matrix: [
                [c, -s, 4.0 - (c * cu - s * cv)],
                [s, c, 1.0 - (s * cu + c * cv)],
                [0.0, 0.0, 1.0],
            ],
            inliers: 20,
        };
        let neighbour = Pose2::new(10.0, 20.0, 0.3);
        let got = cv_candidate(&fit, &camera, &neighbour).unwrap();
        let want = camera.pixel_to_world(&neighbour, [4.0, 1.0]).unwrap();
        assert!((got.position[0] - want[0]).abs() < 1e-12);
        assert!((got.position[1] - want[1]).abs() < 1e-12);
        assert!(floor_pose::angle_distance(got.yaw, 0.3 - PI / 2.0) < 1e-12);
        assert_eq!(got.inliers, 20);
    }
}
