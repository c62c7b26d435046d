//! Every public solver on degenerate and arbitrary input: errors or `None`, never a panic, never
//! a confident wrong model. The fuzz targets (later) call the same entry points.
#![allow(clippy::unwrap_used, missing_docs)]

mod synthetic;

use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_pose::*;
use proptest::prelude::*;
use synthetic::*;

/// Floats of every kind: ordinary pixel values, huge, tiny, zero, infinities, NaN.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1000.0f64..1000.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e300),
        1 => Just(0.0),
    ]
}

fn all_fits(pairs: &[Correspondence], seed: u64) {
    let config = RansacConfig {
        max_iterations: 200,
        min_inliers: 3,
        ..RansacConfig::default()
    };
    let mut r = rng(seed);
    if let Ok(f) = ransac(&RigidEstimator, pairs, &config, &mut r) {
        assert!(f.model.angle.is_finite() && f.model.t.iter().all(|x| x.is_finite()));
        assert!(f.inliers >= 3 && f.rms_px.is_finite());
    }
    if let Ok(f) = ransac(&SimilarityEstimator::default(), pairs, &config, &mut r) {
        assert!(f.model.scale.is_finite() && f.inliers >= 3);
    }
    if let Ok(f) = ransac(&HomographyEstimator, pairs, &config, &mut r) {
        assert!(f.model.h.iter().flatten().all(|x| x.is_finite()) && f.inliers >= 5);
    }
    let _ = SimilarityEstimator::default().fit(pairs.iter());
    let _ = RigidEstimator.fit(pairs.iter());
    let _ = HomographyEstimator.fit(pairs.iter());
    if pairs.len() >= 4 {
        let _ = HomographyEstimator.fit_sample(&pairs[..4]);
    }
}

#[test]
fn solvers_survive_arbitrary_correspondences() {
    let pair = (wild(), wild(), wild(), wild())
        .prop_map(|(a, b, c, d)| Correspondence::new([a, b], [c, d]));
    runner(11, 300)
        .run(
            &(prop::collection::vec(pair, 0..30), any::<u64>()),
            |(pairs, seed)| {
                all_fits(&pairs, seed);
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn finite_but_extreme_values_do_not_panic() {
    for scale in [1e-300, 1e-10, 1e10, 1e150, 1e300, f64::MAX] {
        let pairs: Vec<Correspondence> = (0..20)
            .map(|i| {
                let x = f64::from(i) * scale;
                Correspondence::new([x, -x * 0.5], [x * 0.3, x])
            })
            .collect();
        all_fits(&pairs, 1);
    }
}

#[test]
fn degenerate_inputs_fail() {
    let cfg = RansacConfig::default();
    let mut r = rng(3);
    // Too few.
    let few = [Correspondence::new([0.0, 0.0], [1.0, 1.0]); 3];
    assert!(matches!(
        ransac(&RigidEstimator, &few, &cfg, &mut r),
        Err(PoseError::TooFewCorrespondences { .. })
    ));
    assert!(matches!(
        ransac(&RigidEstimator, &[], &cfg, &mut r),
        Err(PoseError::TooFewCorrespondences { .. })
    ));
    // All the same pair.
    let dup = [Correspondence::new([5.0, 5.0], [7.0, 7.0]); 50];
    for e in [
        ransac(&RigidEstimator, &dup, &cfg, &mut r).err(),
        ransac(&SimilarityEstimator::default(), &dup, &cfg, &mut r).err(),
        ransac(&HomographyEstimator, &dup, &cfg, &mut r).err(),
    ] {
        assert_eq!(e, Some(PoseError::Degenerate));
    }
    // Collinear points through a true similarity: the homography is not determined.
    let truth = Similarity {
        scale: 1.0,
        angle: 0.3,
        t: [5.0, 5.0],
    };
    let line: Vec<Correspondence> = (0..50)
        .map(|i| {
            let s = [f64::from(i) * 10.0, f64::from(i) * 5.0 + 3.0];
            Correspondence::new(s, truth.apply(s).unwrap())
        })
        .collect();
    assert!(ransac(&HomographyEstimator, &line, &cfg, &mut r).is_err());
    // All outliers: no model with 8 inliers.
    let mut g = rng(4);
    let noise: Vec<Correspondence> = (0..200)
        .map(|_| {
            Correspondence::new(
                [
                    uniform_f64(&mut g, 0.0, 807.0),
                    uniform_f64(&mut g, 0.0, 607.0),
                ],
                [
                    uniform_f64(&mut g, 0.0, 807.0),
                    uniform_f64(&mut g, 0.0, 607.0),
                ],
            )
        })
        .collect();
    for e in [
        ransac(&RigidEstimator, &noise, &cfg, &mut r).err(),
        ransac(&SimilarityEstimator::default(), &noise, &cfg, &mut r).err(),
        ransac(&HomographyEstimator, &noise, &cfg, &mut r).err(),
    ] {
        assert!(matches!(e, Some(PoseError::NoConsensus { .. })), "{e:?}");
        assert_eq!(e.unwrap().kind(), ErrorKind::Failed);
    }
    // Non-finite input is an error naming the pair.
    let mut bad = noise.clone();
    bad[17].dst[1] = f64::NAN;
    assert_eq!(
        ransac(&RigidEstimator, &bad, &cfg, &mut r).err(),
        Some(PoseError::NonFinite { index: 17 })
    );
    // Bad configuration.
    for c in [
        RansacConfig {
            threshold_px: 0.0,
            ..cfg
        },
        RansacConfig {
            threshold_px: f64::NAN,
            ..cfg
        },
        RansacConfig {
            confidence: 1.0,
            ..cfg
        },
        RansacConfig {
            max_iterations: 0,
            ..cfg
        },
    ] {
        assert_eq!(
            ransac(&RigidEstimator, &noise, &c, &mut r)
                .err()
                .map(|e| e.kind()),
            Some(ErrorKind::InvalidInput)
        );
    }
}

#[test]
fn repeated_keypoints_do_not_make_a_consensus() {
    // 40 copies of one pair and 5 other pairs, all consistent with a rigid motion: the model
    // has 45 inliers but only 6 distinct positions, fewer than the 8 required.
    let truth = Rigid {
        angle: 0.4,
        t: [3.0, 4.0],
    };
    let mut pairs =
        vec![Correspondence::new([100.0, 100.0], truth.apply([100.0, 100.0]).unwrap()); 40];
    for i in 0..5 {
        let s = [200.0 + 90.0 * f64::from(i), 50.0 + 70.0 * f64::from(i % 2)];
        pairs.push(Correspondence::new(s, truth.apply(s).unwrap()));
    }
    let e = ransac(
        &RigidEstimator,
        &pairs,
        &RansacConfig::default(),
        &mut rng(5),
    )
    .err();
    assert_eq!(
        e,
        Some(PoseError::NoConsensus {
            inliers: 6,
            required: 8
        })
    );
    // Three more distinct pairs reach the minimum.
    for i in 0..3 {
        let s = [300.0 + 50.0 * f64::from(i), 400.0];
        pairs.push(Correspondence::new(s, truth.apply(s).unwrap()));
    }
    let fit = ransac(
        &RigidEstimator,
        &pairs,
        &RansacConfig::default(),
        &mut rng(5),
    )
    .unwrap();
    assert_eq!(fit.inliers, 48);
}

#[test]
fn same_seed_same_result() {
    let mut g = rng(8);
    let truth = Rigid {
        angle: 1.0,
        t: [10.0, 20.0],
    };
    let pairs: Vec<Correspondence> = (0..100)
        .map(|i| {
            let s = [
                uniform_f64(&mut g, 0.0, 807.0),
                uniform_f64(&mut g, 0.0, 607.0),
            ];
            let d = if i % 2 == 0 {
                truth.apply(s).unwrap()
            } else {
                [
                    uniform_f64(&mut g, 0.0, 807.0),
                    uniform_f64(&mut g, 0.0, 607.0),
                ]
            };
            Correspondence::new(s, d)
        })
        .collect();
    let a = ransac(
        &HomographyEstimator,
        &pairs,
        &RansacConfig::default(),
        &mut rng(99),
    )
    .unwrap();
    let b = ransac(
        &HomographyEstimator,
        &pairs,
        &RansacConfig::default(),
        &mut rng(99),
    )
    .unwrap();
    assert_eq!(a, b);
    // The mask agrees with the fit's inlier count, and marks the 50 true inliers.
    let mut mask = vec![false; pairs.len()];
    assert_eq!(
        inlier_mask(
            &a.model,
            &pairs,
            RansacConfig::default().threshold_px,
            &mut mask
        ),
        a.inliers
    );
    assert!(mask.iter().step_by(2).all(|&m| m));
}

#[test]
fn matching_and_correspondences_survive_arbitrary_input() {
    let desc = prop::collection::vec(any::<u8>(), DESCRIPTOR_LEN)
        .prop_map(|v| Descriptor(v.try_into().unwrap()));
    let strategy = (
        prop::collection::vec(desc.clone(), 0..20),
        prop::collection::vec(desc, 0..20),
        0.0f32..1.0,
        any::<bool>(),
    );
    runner(12, 100)
        .run(&strategy, |(q, t, ratio, mutual)| {
            let cfg = MatchConfig {
                ratio: ratio.max(0.01),
                mutual,
                max_distance_squared: u32::MAX,
            };
            let m = match_descriptors::<20>(&q, &t, &cfg).unwrap();
            prop_assert!(
                m.iter()
                    .all(|m| (m.query as usize) < q.len() && (m.train as usize) < t.len())
            );
            let kq: Vec<Keypoint> = (0..q.len())
                .map(|i| Keypoint::at(i as f32, f32::NAN, 0.0))
                .collect();
            let kt: Vec<Keypoint> = (0..t.len())
                .map(|i| Keypoint::at(i as f32, 1.0, 0.0))
                .collect();
            // NaN keypoints are reported, short keypoint slices are reported.
            if !m.is_empty() {
                prop_assert_eq!(
                    correspondences::<20>(&kq, &kt, &m).err(),
                    Some(PoseError::NonFinite { index: 0 })
                );
                prop_assert_eq!(
                    correspondences::<20>(&[], &kt, &m).err(),
                    Some(PoseError::IndexOutOfRange { index: 0 })
                );
            }
            Ok(())
        })
        .unwrap();
}

fn wild_candidate() -> impl Strategy<Value = Candidate> {
    (
        wild(),
        wild(),
        wild(),
        wild(),
        wild(),
        0usize..100,
        wild(),
        wild(),
    )
        .prop_map(|(yaw, a, b, c, d, inliers, pv, yv)| Candidate {
            yaw,
            neighbour_position: [a, b],
            projected_position: [c, d],
            inliers,
            position_variance: pv,
            yaw_variance: yv,
            model: ModelKind::Rigid,
        })
}

#[test]
fn fusion_dbscan_and_median_survive_arbitrary_input() {
    let strategy = (
        prop::collection::vec(wild_candidate(), 0..12),
        wild(),
        0usize..4,
        any::<bool>(),
    );
    runner(13, 400)
        .run(&strategy, |(cands, eps, min_points, paper)| {
            let mode = if paper {
                PositionMode::Neighbour
            } else {
                PositionMode::Projected
            };
            let cfg = FusionConfig {
                mode,
                eps_m: eps,
                min_points,
            };
            if let Ok(est) = fuse::<12>(&cands, &cfg) {
                prop_assert!(est.cluster_size >= 1 && est.cluster_size <= cands.len());
                prop_assert!(
                    (-core::f64::consts::PI..core::f64::consts::PI).contains(&est.pose.yaw)
                );
            }
            let pts: Vec<[f64; 2]> = cands.iter().map(|c| c.projected_position).collect();
            let _ = dbscan::<12>(&pts, eps, min_points);
            let yaws: Vec<f64> = cands.iter().map(|c| c.yaw).collect();
            let _ = circular_median(&yaws);
            Ok(())
        })
        .unwrap();
    assert_eq!(
        fuse::<4>(&[], &FusionConfig::default()).err(),
        Some(PoseError::NoCandidates)
    );
}

#[test]
fn candidate_rejects_bad_poses_and_cameras() {
    let fit = Fit {
        model: Rigid {
            angle: 0.0,
            t: [0.0, 0.0],
        },
        inliers: 10,
        total: 10,
        rms_px: 0.1,
        centroid_px: [400.0, 300.0],
        spread_px2: 100.0,
        iterations: 1,
    };
    let cam = camera();
    assert_eq!(
        candidate(
            &fit,
            &cam,
            &Pose2 {
                x: f64::NAN,
                y: 0.0,
                yaw: 0.0
            },
            &cam
        )
        .err(),
        Some(PoseError::BadParameter(Parameter::Pose))
    );
    let behind = Fit {
        model: Homography {
            h: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]],
        },
        inliers: 10,
        total: 10,
        rms_px: 0.1,
        centroid_px: [0.0, 0.0],
        spread_px2: 1.0,
        iterations: 1,
    };
    assert_eq!(
        candidate(&behind, &cam, &Pose2::default(), &cam).err(),
        Some(PoseError::Degenerate)
    );
}
