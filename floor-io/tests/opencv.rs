//! The OpenCV backend (feature `opencv`), and the pure-Rust stages measured against it on the
//! same inputs: SIFT repeatability, matching score and sub-pixel accuracy on procedural
//! floor pairs with a known transform; robust 2-D fits on the same correspondences; video
//! capture round trips.
#![cfg(feature = "opencv")]

#[path = "fits/mod.rs"]
mod fits;
#[path = "../../floor-features/tests/common/mod.rs"]
mod scene;

use fits::{correspondences, grid_error, pairs};
use floor_features::{ImageView, Sift, SiftConfig};
use floor_io::cv::{
    self, CvRansac, OpenCvSift, OpenCvSiftConfig, VideoSource, estimate_affine_partial_2d,
    find_homography,
};
use floor_io::{FrameSource, GrayImage};
use floor_pose::{HomographyEstimator, RansacConfig, SimilarityEstimator, Transform2, ransac};
use rand_core::SeedableRng;
use scene::{Photometry, Scene, Warp, evaluate, median, render};

const W: usize = 404;
const H: usize = 304;
const N: u32 = 256;
const TOL: f64 = 1.5;

fn grey(bytes: Vec<u8>, w: usize, h: usize) -> GrayImage {
    GrayImage::from_raw(w as u32, h as u32, bytes).unwrap()
}

type Feats = (Vec<floor_graph::Keypoint>, Vec<floor_graph::Descriptor>);

fn ours(img: &GrayImage) -> Feats {
    let mut sift = Sift::new(SiftConfig::default().with_max_features(N as usize)).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    let view = ImageView::packed(img.as_raw(), img.width(), img.height()).unwrap();
    sift.detect_and_compute(view, &mut k, &mut d).unwrap();
    (k, d)
}

fn theirs(img: &GrayImage) -> Feats {
    let mut sift = OpenCvSift::new(OpenCvSiftConfig {
        nfeatures: N,
        ..Default::default()
    })
    .unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    sift.detect_and_compute(img, &mut k, &mut d).unwrap();
    (k, d)
}

#[test]
fn opencv_sift_output_is_well_formed_and_deterministic() {
    cv::single_thread().unwrap();
    let img = grey(
        render(
            &Scene::for_image(5, W, H),
            &Warp::identity(W, H),
            W,
            H,
            3,
            &Photometry::default(),
        ),
        W,
        H,
    );
    let (k, d) = theirs(&img);
    assert!(k.len() >= 200, "only {} keypoints", k.len());
    // OpenCV's retainBest may keep a few more than asked when responses tie.
    assert!(k.len() <= N as usize + 8, "{} keypoints", k.len());
    assert_eq!(k.len(), d.len());
    for kp in &k {
        assert!(kp.is_finite(), "{kp:?}");
        assert!(kp.x >= 0.0 && kp.y >= 0.0 && kp.x < W as f32 && kp.y < H as f32);
        assert!((0.0..core::f32::consts::TAU).contains(&kp.angle), "{kp:?}");
    }
    assert!(d.iter().all(|d| d.0.iter().any(|&b| b > 0)));
    assert_eq!(theirs(&img), (k, d));
}

#[test]
fn opencv_refuses_bad_settings_and_empty_images() {
    let bad = OpenCvSiftConfig {
        sigma: f64::NAN,
        ..Default::default()
    };
    assert!(matches!(
        OpenCvSift::new(bad),
        Err(floor_io::DataError::InvalidArgument { .. })
    ));
    let mut sift = OpenCvSift::new(OpenCvSiftConfig::default()).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    assert!(
        sift.detect_and_compute(&GrayImage::new(0, 0), &mut k, &mut d)
            .is_err()
    );
}

/// Repeatability and matching score within 3 points of OpenCV's (or better) over rotations
/// 0-180 degrees, and a smaller sub-pixel error of the correct matches at every rotation: the
/// pure-Rust detector upsamples without OpenCV's half-pixel shift.
#[test]
fn pure_rust_sift_against_opencv_on_rotated_floor_pairs() {
    cv::single_thread().unwrap();
    let scene = Scene::for_image(2024, W, H);
    let base = grey(
        render(
            &scene,
            &Warp::identity(W, H),
            W,
            H,
            3,
            &Photometry::default(),
        ),
        W,
        H,
    );
    let (oa, ta) = (ours(&base), theirs(&base));
    let wa = Warp::identity(W, H);
    let (mut sum_ours, mut sum_theirs) = ([0.0; 2], [0.0; 2]);
    let angles = [0.0, 30.0, 90.0, 135.0, 180.0];
    for (i, &angle) in angles.iter().enumerate() {
        let wb = Warp::new(W, H, angle, (7.3, -4.6));
        let ph = Photometry {
            seed: 7 + i as u64,
            ..Photometry::default()
        };
        let img = grey(render(&scene, &wb, W, H, 3, &ph), W, H);
        let (ob, tb) = (ours(&img), theirs(&img));
        let (mut eo, mut et) = (Vec::new(), Vec::new());
        let so = evaluate(&oa.0, &oa.1, &ob.0, &ob.1, &wa, &wb, (W, H), TOL, &mut eo);
        let st = evaluate(&ta.0, &ta.1, &tb.0, &tb.1, &wa, &wb, (W, H), TOL, &mut et);
        let (mo, mt) = (median(&mut eo), median(&mut et));
        println!(
            "rot {angle:5.1}: ours rep {:.3} ms {:.3} err {mo:.3} px | OpenCV rep {:.3} ms {:.3} err {mt:.3} px",
            so.repeatability(),
            so.matching_score(),
            st.repeatability(),
            st.matching_score()
        );
        assert!(so.correct >= 20, "ours: {so:?}");
        assert!(st.correct >= 20, "OpenCV: {st:?}");
        if angle == 0.0 {
            // Both detectors shift both images alike; the biases cancel.
            assert!(mo <= mt + 0.01, "rot 0: ours {mo} px, OpenCV {mt} px");
        } else {
            assert!(mo < mt, "rot {angle}: ours {mo} px, OpenCV {mt} px");
        }
        sum_ours[0] += so.repeatability();
        sum_ours[1] += so.matching_score();
        sum_theirs[0] += st.repeatability();
        sum_theirs[1] += st.matching_score();
    }
    let n = angles.len() as f64;
    for (what, o, t) in [
        ("repeatability", sum_ours[0] / n, sum_theirs[0] / n),
        ("matching score", sum_ours[1] / n, sum_theirs[1] / n),
    ] {
        println!("mean {what}: ours {o:.3}, OpenCV {t:.3}");
        assert!(o >= t - 0.03, "{what}: ours {o:.3}, OpenCV {t:.3}");
    }
}

#[test]
fn similarity_fit_against_estimate_affine_partial_2d() {
    let (angle, scale, t) = (0.7f64, 1.02, [35.0, -20.0]);
    let truth = move |p: [f64; 2]| {
        let (s, c) = angle.sin_cos();
        [
            scale * (c * p[0] - s * p[1]) + t[0],
            scale * (s * p[0] + c * p[1]) + t[1],
        ]
    };
    for (seed, outliers) in [(1u64, 0.0), (2, 0.3), (3, 0.6)] {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let (src, dst) = pairs(&mut rng, &truth, 200, outliers);
        let theirs = estimate_affine_partial_2d(&src, &dst, &CvRansac::default())
            .unwrap()
            .expect("OpenCV found a model");
        let corr = correspondences(&src, &dst);
        let est = SimilarityEstimator::new(0.5, 2.0).unwrap();
        let ours = ransac(&est, &corr, &RansacConfig::default(), &mut rng).unwrap();
        let e_ours = grid_error(&|p| ours.model.apply(p).unwrap(), &truth);
        let e_theirs = grid_error(&|p| theirs.apply(p), &truth);
        println!(
            "outliers {outliers}: ours {e_ours:.4} px ({} inliers), OpenCV {e_theirs:.4} px ({} inliers)",
            ours.inliers, theirs.inliers
        );
        assert!(e_ours < 0.5, "ours {e_ours} px");
        assert!(e_theirs < 1.0, "OpenCV {e_theirs} px");
        assert!(ours.inliers + 5 >= theirs.inliers);
    }
}

#[test]
fn homography_fit_against_find_homography() {
    let h = [[1.01, 0.05, 12.0], [-0.04, 0.98, -7.0], [2e-5, -1e-5, 1.0]];
    let truth = move |p: [f64; 2]| {
        let z = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
        [
            (h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / z,
            (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / z,
        ]
    };
    for (seed, outliers) in [(4u64, 0.0), (5, 0.3), (6, 0.5)] {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let (src, dst) = pairs(&mut rng, &truth, 200, outliers);
        let theirs = find_homography(&src, &dst, &CvRansac::default())
            .unwrap()
            .expect("OpenCV found a model");
        let corr = correspondences(&src, &dst);
        let ours = ransac(
            &HomographyEstimator,
            &corr,
            &RansacConfig::default(),
            &mut rng,
        )
        .unwrap();
        let e_ours = grid_error(&|p| ours.model.apply(p).unwrap(), &truth);
        let e_theirs = grid_error(&|p| theirs.apply(p), &truth);
        println!(
            "outliers {outliers}: ours {e_ours:.4} px ({} inliers), OpenCV {e_theirs:.4} px ({} inliers)",
            ours.inliers, theirs.inliers
        );
        assert!(e_ours < 1.0, "ours {e_ours} px");
        assert!(ours.inliers + 5 >= theirs.inliers);
    }
}

#[test]
fn opencv_estimators_refuse_bad_input() {
    let r = CvRansac::default();
    assert!(estimate_affine_partial_2d(&[[0.0, 0.0]], &[[1.0, 1.0]], &r).is_err());
    assert!(find_homography(&[[0.0, 0.0]; 3], &[[0.0, 0.0]; 3], &r).is_err());
    assert!(find_homography(&[[0.0, f64::NAN]; 8], &[[0.0, 0.0]; 8], &r).is_err());
    assert!(estimate_affine_partial_2d(&[[0.0, 0.0]; 3], &[[0.0, 0.0]; 2], &r).is_err());
}

#[test]
fn video_file_round_trip() {
    use opencv::core::{Mat, Size};
    use opencv::prelude::*;
    use opencv::videoio::VideoWriter;

    let dir = std::env::temp_dir().join(format!("floor-io-video-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("floor.avi");
    let frames: Vec<GrayImage> = (0..12)
        .map(|i| {
            let warp = Warp::new(W, H, 0.0, (f64::from(i) * 3.0, 0.0));
            let img = render(
                &Scene::for_image(9, W, H),
                &warp,
                W,
                H,
                2,
                &Photometry::default(),
            );
            grey(img, W, H)
        })
        .collect();
    {
        let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let size = Size::new(W as i32, H as i32);
        let mut writer =
            VideoWriter::new(path.to_str().unwrap(), fourcc, 25.0, size, false).unwrap();
        assert!(writer.is_opened().unwrap());
        for f in &frames {
            let mat = Mat::new_rows_cols_with_data(H as i32, W as i32, f.as_raw()).unwrap();
            writer.write(&mat).unwrap();
        }
        writer.release().unwrap();
    }
    let mut source = VideoSource::open(path.to_str().unwrap()).unwrap();
    assert!((source.rate_hz() - 25.0).abs() < 1e-6);
    let mut last = f64::NEG_INFINITY;
    let mut n = 0;
    while let Some(frame) = source.next_frame() {
        let frame = frame.unwrap();
        assert_eq!(frame.image.dimensions(), (W as u32, H as u32));
        assert!(frame.timestamp > last, "timestamps must increase");
        assert!(
            (frame.timestamp - n as f64 / 25.0).abs() < 1e-3,
            "{}",
            frame.timestamp
        );
        last = frame.timestamp;
        let diff: f64 = frame
            .image
            .as_raw()
            .iter()
            .zip(frames[n].as_raw())
            .map(|(&a, &b)| f64::from(a.abs_diff(b)))
            .sum::<f64>()
            / (W * H) as f64;
        assert!(diff < 4.0, "frame {n}: mean abs difference {diff}");
        n += 1;
    }
    assert_eq!(n, frames.len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn video_source_names_what_is_missing() {
    let err = VideoSource::open("/nonexistent/floor.avi").unwrap_err();
    assert_eq!(
        err.path(),
        Some(std::path::Path::new("/nonexistent/floor.avi"))
    );
    let dir = std::env::temp_dir().join(format!("floor-io-notvideo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("garbage.avi");
    std::fs::write(&path, b"not a video at all").unwrap();
    let err = VideoSource::open_file(&path).unwrap_err();
    assert!(err.to_string().contains("garbage.avi"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ratio_match_keeps_unambiguous_nearest_neighbours() {
    use floor_graph::Descriptor;
    let desc = |seed: u8| {
        let mut d = [0u8; floor_graph::DESCRIPTOR_LEN];
        for (i, b) in d.iter_mut().enumerate() {
            *b = (i as u8).wrapping_mul(seed).wrapping_add(seed) % 200;
        }
        Descriptor(d)
    };
    let train: Vec<Descriptor> = (1..=8).map(desc).collect();
    // Queries 0..3 are train 4..7 exactly; query 4 is halfway between train 0 and train 1.
    let mut query: Vec<Descriptor> = train[4..].to_vec();
    let mut mid = train[0];
    for (m, (a, b)) in mid.0.iter_mut().zip(train[0].0.iter().zip(&train[1].0)) {
        *m = ((u16::from(*a) + u16::from(*b)) / 2) as u8;
    }
    query.push(mid);
    let matches = cv::ratio_match(&query, &train, 0.8).unwrap();
    let pairs: Vec<(usize, usize)> = matches.iter().map(|m| (m.query, m.train)).collect();
    assert_eq!(pairs, [(0, 4), (1, 5), (2, 6), (3, 7)]);
    assert!(matches.iter().all(|m| m.distance == 0.0));
    assert!(cv::ratio_match(&[], &train, 0.8).unwrap().is_empty());
    assert!(
        cv::ratio_match(&query, &train[..1], 0.8)
            .unwrap()
            .is_empty()
    );
    assert!(cv::ratio_match(&query, &train, 0.0).is_err());
    assert!(cv::ratio_match(&query, &train, f32::NAN).is_err());
}
