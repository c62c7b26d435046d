//! Map file round trips, refusal of damaged files, and search against brute force.
#![cfg(feature = "alloc")]

use floor_db::{Map, MapBuilder, MapError, MapImage, Quantization};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

const CAMERA: Camera = Camera::ideal(808, 608, 0.000_135);
const MOUNT: Pose2 = Pose2 {
    x: 0.01,
    y: -0.02,
    yaw: 0.5,
};

struct Image {
    pose: [f64; 3],
    embedding: Vec<f32>,
    keypoints: Vec<Keypoint>,
    descriptors: Vec<Descriptor>,
}

fn random_images(rng: &mut TestRng, n: usize, dim: usize, signed: bool) -> Vec<Image> {
    (0..n)
        .map(|_| {
            let count = rng.random_range(0..6usize);
            Image {
                pose: [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-3.0..3.0),
                ],
                embedding: (0..dim)
                    .map(|_| {
                        if signed {
                            rng.random_range(-1.0..1.0f32)
                        } else {
                            rng.random_range(0.0..0.3f32)
                        }
                    })
                    .collect(),
                keypoints: (0..count)
                    .map(|_| {
                        Keypoint::at(
                            rng.random_range(0.0..=807.0),
                            rng.random_range(0.0..=607.0),
                            1.0,
                        )
                    })
                    .collect(),
                descriptors: (0..count)
                    .map(|_| Descriptor(core::array::from_fn(|_| rng.random())))
                    .collect(),
            }
        })
        .collect()
}

fn build(images: &[Image], dim: usize, q: Quantization) -> Vec<u8> {
    let mut b = MapBuilder::new(CAMERA, 0x1234_5678_9abc_def0, 256, dim, q).unwrap();
    b.mount(MOUNT).unwrap();
    for im in images {
        b.add(&MapImage {
            pose: im.pose,
            embedding: &im.embedding,
            keypoints: &im.keypoints,
            descriptors: &im.descriptors,
        })
        .unwrap();
    }
    b.build().unwrap()
}

/// Fixed-point keypoints of an 808-pixel-wide camera keep 6 fractional bits: half of 1/64 px.
const POSITION_TOL: f32 = 0.5 / 64.0 + 1e-4;

#[test]
fn round_trip_preserves_everything() {
    let mut runner = TestRunner::new_with_rng(
        Config::with_cases(64),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    runner
        .run(
            &(1usize..20, 1usize..40, any::<bool>(), any::<u64>()),
            |(n, dim, signed, seed)| {
                let mut rng =
                    TestRng::from_seed(RngAlgorithm::ChaCha, &seed.to_le_bytes().repeat(4));
                let images = random_images(&mut rng, n, dim, signed);
                let q = if signed {
                    Quantization::SymmetricI8
                } else {
                    Quantization::SqrtU8
                };
                let bytes = build(&images, dim, q);
                let map = Map::parse(&bytes).unwrap();
                prop_assert_eq!(map.len(), n);
                prop_assert_eq!(map.dim(), dim);
                prop_assert_eq!(map.camera(), CAMERA);
                prop_assert_eq!(map.mount(), MOUNT);
                prop_assert_eq!(map.model_identity(), 0x1234_5678_9abc_def0);
                let (_, scale) = map.quantization();
                let max = images
                    .iter()
                    .flat_map(|i| i.embedding.iter())
                    .fold(0.0f32, |m, v| m.max(v.abs()));
                let mut decoded = vec![0.0; dim];
                for (i, im) in images.iter().enumerate() {
                    prop_assert_eq!(map.pose(i), Some(im.pose));
                    map.embedding(i, &mut decoded).unwrap();
                    for (&got, &want) in decoded.iter().zip(&im.embedding) {
                        // Symmetric: half a step of max/127. Square root: half a step in sqrt space.
                        let tol = match q {
                            Quantization::SymmetricI8 => 0.5 * scale + 1e-6,
                            _ => (want.sqrt() + scale) * scale + 1e-6,
                        };
                        prop_assert!(
                            (got - want).abs() <= tol,
                            "{} vs {} (max {})",
                            got,
                            want,
                            max
                        );
                    }
                    let kps = map.keypoints(i).unwrap();
                    prop_assert_eq!(kps.len(), im.keypoints.len());
                    for (j, (k, d)) in im.keypoints.iter().zip(&im.descriptors).enumerate() {
                        let [x, y] = kps.position(j).unwrap();
                        prop_assert!(
                            (x - k.x).abs() <= POSITION_TOL && (y - k.y).abs() <= POSITION_TOL
                        );
                        prop_assert_eq!(kps.descriptor(j).unwrap(), d.as_bytes());
                    }
                    prop_assert!(kps.position(kps.len()).is_none());
                }
                prop_assert!(map.pose(n).is_none());
                prop_assert!(map.keypoints(n).is_none());
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn every_truncation_and_bit_flip_is_refused() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let images = random_images(&mut rng, 3, 4, true);
    let bytes = build(&images, 4, Quantization::SymmetricI8);
    assert!(Map::parse(&bytes).is_ok());
    for len in 0..bytes.len() {
        let e = Map::parse(&bytes[..len]).unwrap_err();
        assert!(
            matches!(e, MapError::Container(_)),
            "truncated to {len}: {e}"
        );
    }
    for bit in 0..bytes.len() * 8 {
        let mut damaged = bytes.clone();
        damaged[bit / 8] ^= 1 << (bit % 8);
        let e = Map::parse(&damaged).expect_err("a flipped bit must be refused");
        assert!(!e.to_string().is_empty());
    }
}

#[test]
fn other_weights_are_refused() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let bytes = build(
        &random_images(&mut rng, 2, 3, true),
        3,
        Quantization::SymmetricI8,
    );
    assert!(Map::parse_for_model(&bytes, 0x1234_5678_9abc_def0).is_ok());
    assert_eq!(
        Map::parse_for_model(&bytes, 7).unwrap_err(),
        MapError::ModelMismatch {
            map: 0x1234_5678_9abc_def0,
            weights: 7
        }
    );
}

#[test]
fn builder_refuses_bad_images() {
    let mut b = MapBuilder::new(CAMERA, 1, 256, 2, Quantization::SqrtU8).unwrap();
    let kp = [Keypoint::at(808.0, 3.0, 1.0)];
    let d = [Descriptor::ZERO];
    let image = |pose, embedding, keypoints, descriptors| MapImage {
        pose,
        embedding,
        keypoints,
        descriptors,
    };
    assert!(b.add(&image([0.0; 3], &[0.1, 0.2], &[], &[])).is_ok());
    for bad in [
        image([f64::NAN, 0.0, 0.0], &[0.1, 0.2], &[], &[]),
        image([0.0; 3], &[0.1], &[], &[]),
        image([0.0; 3], &[0.1, f32::INFINITY], &[], &[]),
        image([0.0; 3], &[0.1, -0.2], &[], &[]),
        image([0.0; 3], &[0.1, 0.2], &kp, &[]),
        image([0.0; 3], &[0.1, 0.2], &kp, &d),
    ] {
        assert!(
            matches!(b.add(&bad), Err(MapError::BadInput { image: 1, .. })),
            "{bad:?}"
        );
    }
    assert_eq!(b.len(), 1);
    let zero = Camera { width: 0, ..CAMERA };
    assert!(MapBuilder::new(zero, 1, 256, 2, Quantization::SqrtU8).is_err());
    assert!(MapBuilder::new(CAMERA, 1, 256, 0, Quantization::SqrtU8).is_err());
    let tilted = Camera::real(
        808,
        608,
        floor_graph::Lens::pinhole(1000.0, 1000.0, 403.5, 303.5),
        floor_graph::Mount {
            height: 0.135,
            roll: 0.01,
            pitch: 0.0,
        },
    )
    .unwrap();
    assert!(MapBuilder::new(tilted, 1, 256, 2, Quantization::SqrtU8).is_err());
    let mut b = MapBuilder::new(CAMERA, 1, 256, 2, Quantization::SqrtU8).unwrap();
    assert!(b.mount(Pose2::new(f64::NAN, 0.0, 0.0)).is_err());
}

#[test]
fn images_hold_at_most_the_graph_nodes() {
    let kps = [1.0f32, 2.0, 3.0].map(|x| Keypoint::at(x, 4.0, 1.0));
    let descs = [Descriptor::ZERO; 3];
    let image = MapImage {
        pose: [0.0; 3],
        embedding: &[0.1, 0.2],
        keypoints: &kps,
        descriptors: &descs,
    };
    // The builder refuses an image with more keypoints than its graphs have nodes.
    let mut b = MapBuilder::new(CAMERA, 1, 2, 2, Quantization::SymmetricI8).unwrap();
    assert_eq!(
        b.add(&image),
        Err(MapError::BadInput {
            what: "more keypoints than the map's graph nodes",
            image: 0
        })
    );
    // A file that says 2 nodes but holds 3 keypoints in an image (CRCs made to match) is
    // refused by the parser, naming the image's keypoint offset.
    let mut b = MapBuilder::new(CAMERA, 1, 3, 2, Quantization::SymmetricI8).unwrap();
    b.add(&image).unwrap();
    let mut bytes = b.build().unwrap();
    assert!(Map::parse(&bytes).is_ok());
    set_nodes(&mut bytes, 2);
    assert_eq!(
        Map::parse(&bytes).unwrap_err(),
        MapError::BadEntry {
            tag: floor_db::tag::KOFF,
            index: 1
        }
    );
    set_nodes(&mut bytes, 3);
    assert!(Map::parse(&bytes).is_ok());
}

/// Rewrites the INFO section's graph-node count and reseals the section's and the header's
/// CRC-32C, as a writer with that count would have.
fn set_nodes(bytes: &mut [u8], nodes: u16) {
    use floor_graph::container::crc32c;
    let u32_at = |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let sections = u32_at(bytes, 8) as usize;
    let table_end = 16 + 16 * sections;
    let entry = (0..sections)
        .map(|i| 16 + 16 * i)
        .find(|&e| &bytes[e..e + 4] == b"INFO")
        .unwrap();
    let (offset, len) = (
        u32_at(bytes, entry + 4) as usize,
        u32_at(bytes, entry + 8) as usize,
    );
    bytes[offset + 14..offset + 16].copy_from_slice(&nodes.to_le_bytes());
    let crc = crc32c(&bytes[offset..offset + len]);
    bytes[entry + 12..entry + 16].copy_from_slice(&crc.to_le_bytes());
    let header: Vec<u8> = [&bytes[..12], &bytes[16..table_end]].concat();
    let crc = crc32c(&header);
    bytes[12..16].copy_from_slice(&crc.to_le_bytes());
}

/// Brute force in f64 over the decoded embeddings, with the same tie rule.
fn brute_force(map: &Map<'_>, query: &[f32], k: usize) -> Vec<u32> {
    let mut decoded = vec![0.0; map.dim()];
    let mut all: Vec<(f64, u32)> = (0..map.len())
        .map(|i| {
            map.embedding(i, &mut decoded).unwrap();
            let d: f64 = decoded
                .iter()
                .zip(query)
                .map(|(&a, &b)| f64::from(a - b).powi(2))
                .sum();
            (d, i as u32)
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.into_iter().take(k).map(|(_, i)| i).collect()
}

#[test]
fn search_equals_brute_force_and_quantization_keeps_recall() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let dim = 16;
    let images = random_images(&mut rng, 2000, dim, true);
    let bytes = build(&images, dim, Quantization::SymmetricI8);
    let map = Map::parse(&bytes).unwrap();
    let (mut agree, mut total) = (0usize, 0usize);
    for _ in 0..50 {
        let query: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        let hits = map.search(&query, 10).unwrap();
        let got: Vec<u32> = hits.iter().map(|h| h.image).collect();
        assert_eq!(got, brute_force(&map, &query, 10));
        assert!(hits.windows(2).all(|w| w[0].distance <= w[1].distance));
        // Against exact search over the unquantized embeddings.
        let mut exact: Vec<(f32, u32)> = images
            .iter()
            .enumerate()
            .map(|(i, im)| {
                (
                    im.embedding
                        .iter()
                        .zip(&query)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum(),
                    i as u32,
                )
            })
            .collect();
        exact.sort_by(|a, b| a.0.total_cmp(&b.0));
        agree += exact
            .iter()
            .take(10)
            .filter(|(_, i)| got.contains(i))
            .count();
        total += 10;
    }
    let recall = agree as f64 / total as f64;
    // Random 16-d vectors are the hard case for 8-bit codes (no structure, tiny gaps).
    assert!(
        recall >= 0.95,
        "recall@10 of quantized against f32 search: {recall}"
    );
}

#[test]
fn bad_queries_are_refused() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let bytes = build(
        &random_images(&mut rng, 5, 3, true),
        3,
        Quantization::SymmetricI8,
    );
    let map = Map::parse(&bytes).unwrap();
    assert_eq!(
        map.search(&[0.0; 2], 3).unwrap_err(),
        MapError::BadQuery {
            expected: 3,
            found: 2
        }
    );
    assert!(matches!(
        map.search(&[0.0, f32::NAN, 0.0], 3),
        Err(MapError::BadQuery { .. })
    ));
    assert_eq!(
        map.search(&[0.0; 3], 0).unwrap_err(),
        MapError::BadK { k: 0 }
    );
    assert_eq!(
        map.search(&[0.0; 3], 33).unwrap_err(),
        MapError::BadK { k: 33 }
    );
    assert_eq!(map.search(&[0.0; 3], 32).unwrap().len(), 5);
}
