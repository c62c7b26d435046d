//! The Localizer and the baseline on arbitrary frames against a small valid map (built once,
//! seeded): never a panic; a frame is refused with an error or answered with a fix, and an
//! `Ok` fix has a finite pose with yaw in `[-pi, pi)`, at most `k` neighbours and a positive
//! inlier count. Frames are either arbitrary keypoints, or a map image's keypoints moved by an
//! arbitrary rigid motion plus per-keypoint noise, so the fuzzer also reaches the fits and
//! the fusion that only matching frames get to.
//!
//! Work that is the same for every input is done once: the weights and the map are parsed
//! once (both are constant, so parsing them again checked nothing new and cost about 6% of a
//! perf profile in tensor checks), and each localizer is built once per distinct
//! `(k, estimator, iterations, baseline)` and kept (`Localizer::new` on the constant fixture
//! always succeeds and hashed the whole weights file every time, about 2.5%). Every input
//! still reaches the same `locate` calls with the same configurations.
#![no_main]

use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::OnceLock;

use arbitrary::Arbitrary;
use floor_db::Map;
use floor_graph::Camera;
use floor_gcn::Weights;
use floor_graph::{Descriptor, Graph, ImageSize, Keypoint};
use floor_localize::{BaselineLocalizer, Config, EstimatorKind, Localizer, Scratch, Status};
use libfuzzer_sys::fuzz_target;
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

// The synthetic keypoint floor, weights and map builder of the embedded example's host.
use floor_fixture::Floor;

const N: usize = 32;
const WIDTH: u32 = 160;
const HEIGHT: u32 = 120;
const MPP: f64 = 0.000_5;
const GRID: usize = 2;
const SPACING: f64 = 0.02;

struct Fixture {
    weights: Weights<'static>,
    map: Map<'static>,
}

/// Seeded random weights and a 2 x 2 map of a random keypoint floor (the embedded example's
/// fixture, with this target's sizes), parsed (the bytes live for the whole process).
fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let mut rng = Pcg64::seed_from_u64(9);
        let floor = Floor::random(&mut rng, 800, 0.14, 0.05);
        let weights = floor_fixture::weights_file(&mut rng).unwrap();
        let camera = Camera::ideal(WIDTH, HEIGHT, MPP);
        let map =
            floor_fixture::map_file::<N>(&floor, &weights, camera, GRID, SPACING, &mut rng, |_| {})
                .unwrap()
                .bytes;
        let weights: &'static [u8] = weights.leak();
        let map: &'static [u8] = map.leak();
        Fixture {
            weights: Weights::parse(weights).unwrap(),
            map: Map::parse(map).unwrap(),
        }
    })
}

#[derive(Arbitrary, Debug)]
struct Input {
    /// Even: a moved map image; odd: arbitrary keypoints.
    mode: u8,
    image: u8,
    k: u8,
    estimator: u8,
    baseline: bool,
    /// RANSAC's iteration cap, 1..=256 (the default 2000 only slows the fuzzer down).
    iterations: u8,
    seed: u64,
    /// Rigid motion in pixels and radians (moved map image), or the image size (arbitrary).
    shift: (f32, f32, f32),
    size: (u16, u16),
    points: Vec<(f32, f32, f32, u8, u8)>,
}

/// A localizer or the baseline over the fixture.
#[derive(Clone, Copy)]
enum Any {
    Embedding(Localizer<'static>),
    Baseline(BaselineLocalizer<'static>),
}

thread_local! {
    static SCRATCH: RefCell<Box<Scratch<N>>> = RefCell::new(Box::new(Scratch::new()));
    /// Localizers by `(k, estimator, iterations, baseline)`: at most 4 * 3 * 256 * 2.
    static LOCALIZERS: RefCell<HashMap<(usize, u8, u32, bool), Any>> = RefCell::new(HashMap::new());
}

fuzz_target!(|input: Input| {
    let fixture = fixture();
    let (weights, map) = (fixture.weights, fixture.map);
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    let mut image = ImageSize::new(WIDTH, HEIGHT);
    if input.mode % 2 == 0 {
        let stored = map.keypoints(usize::from(input.image) % map.len()).unwrap();
        let (dx, dy, yaw) = input.shift;
        let (s, c) = (yaw.sin(), yaw.cos());
        let (cu, cv) = ((WIDTH as f32 - 1.0) / 2.0, (HEIGHT as f32 - 1.0) / 2.0);
        for j in 0..stored.len() {
            let [x, y] = stored.position(j).unwrap();
            let noise = input.points.get(j).map_or((0.0, 0.0), |p| (p.0, p.1));
            let (a, b) = (x - cu, y - cv);
            let u = cu + c * a - s * b + dx + noise.0;
            let v = cv + s * a + c * b + dy + noise.1;
            if u >= 0.0 && v >= 0.0 && u <= WIDTH as f32 - 1.0 && v <= HEIGHT as f32 - 1.0 {
                keypoints.push(Keypoint::at(u, v, 1.0 + j as f32));
                descriptors.push(Descriptor(*stored.descriptor(j).unwrap()));
            }
        }
    } else {
        if input.mode % 4 == 3 {
            image = ImageSize::new(u32::from(input.size.0), u32::from(input.size.1));
        }
        for &(x, y, r, a, b) in &input.points {
            keypoints.push(Keypoint::at(x, y, r));
            let mut d = [a; 128];
            d[usize::from(b % 128)] = b;
            descriptors.push(Descriptor(d));
        }
    }
    let Ok(graph) = Graph::<N>::from_features(image, &keypoints, &descriptors) else {
        return;
    };
    let k = 1 + usize::from(input.k) % map.len();
    let (estimator, iterations) = (input.estimator % 4, 1 + u32::from(input.iterations));
    let localizer = LOCALIZERS.with(|cache| {
        *cache
            .borrow_mut()
            .entry((k, estimator, iterations, input.baseline))
            .or_insert_with(|| {
                let mut config = Config {
                    k,
                    estimator: match estimator {
                        0 => EstimatorKind::Rigid,
                        1 => EstimatorKind::Similarity,
                        2 => EstimatorKind::Homography,
                        _ => EstimatorKind::Auto,
                    },
                    ..Config::default()
                };
                config.ransac.max_iterations = iterations;
                if input.baseline {
                    Any::Baseline(BaselineLocalizer::new(map, config).unwrap())
                } else {
                    Any::Embedding(Localizer::new(weights, map, config).unwrap())
                }
            })
    });
    let mut rng = Pcg64::seed_from_u64(input.seed);
    let fix = SCRATCH.with(|scratch| {
        let scratch = &mut **scratch.borrow_mut();
        match localizer {
            Any::Baseline(b) => b.locate(graph.view(), scratch, &mut rng),
            Any::Embedding(l) => l.locate(graph.view(), scratch, &mut rng),
        }
    });
    let Ok(fix) = fix else { return };
    assert!(fix.neighbours.len() <= k);
    if fix.status == Status::Ok {
        assert!(
            fix.pose.is_finite() && fix.camera_pose.is_finite(),
            "{fix:?}"
        );
        let pi = std::f64::consts::PI;
        assert!((-pi..pi).contains(&fix.camera_pose.yaw), "{fix:?}");
        assert!(fix.inliers > 0 && fix.used >= 1 && fix.used <= k, "{fix:?}");
        assert!(
            fix.covariance.iter().flatten().all(|v| !v.is_nan()),
            "{fix:?}"
        );
    }
});
