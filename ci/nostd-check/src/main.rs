//! A bare-metal binary that calls the public API of every `no_std` floor-loc crate. It has its
//! own `#[panic_handler]` and no `std`: if any crate (or a dependency) pulls in `std`, linking
//! fails. CI builds it for `thumbv7em-none-eabihf` and `riscv32imac-unknown-none-elf`.
#![no_std]
#![no_main]

extern crate alloc;

use core::hint::black_box;
use core::panic::PanicInfo;

use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};

const N: usize = 16;

/// floor-features needs an allocator: a bump allocator over a static arena, never freed,
/// enough to link (this binary only has to link, not to run for long).
mod arena {
    use core::alloc::{GlobalAlloc, Layout};
    use core::cell::UnsafeCell;
    use core::sync::atomic::{AtomicUsize, Ordering};

    const SIZE: usize = 64 * 1024;

    pub struct Bump {
        memory: UnsafeCell<[u8; SIZE]>,
        next: AtomicUsize,
    }

    // SAFETY: `next` is only advanced atomically, so two callers never get overlapping
    // ranges of `memory`; the arena itself is never read or written by `Bump`.
    unsafe impl Sync for Bump {}

    // SAFETY: every returned pointer lies inside `memory`, is aligned as `layout` asks, and
    // its `layout.size()` bytes belong to no other allocation; exhaustion returns null.
    unsafe impl GlobalAlloc for Bump {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let base = self.memory.get() as usize;
            let mut current = self.next.load(Ordering::Relaxed);
            loop {
                let start = (base + current).next_multiple_of(layout.align()) - base;
                let Some(end) = start.checked_add(layout.size()).filter(|&e| e <= SIZE) else {
                    return core::ptr::null_mut();
                };
                match self.next.compare_exchange_weak(
                    current,
                    end,
                    Ordering::Relaxed,
                    Ordering::Relaxed,
                ) {
                    Ok(_) => return (base + start) as *mut u8,
                    Err(seen) => current = seen,
                }
            }
        }

        unsafe fn dealloc(&self, _: *mut u8, _: Layout) {}
    }

    #[global_allocator]
    static ALLOCATOR: Bump = Bump {
        memory: UnsafeCell::new([0; SIZE]),
        next: AtomicUsize::new(0),
    };
}

fn features_api() -> usize {
    use floor_features::{ImageView, Sift, SiftConfig};
    let pixels: [u8; 32 * 32] = core::array::from_fn(|i| black_box((i * 37 % 251) as u8));
    let Ok(view) = ImageView::new(&pixels, 32, 32, 32) else {
        return 0;
    };
    let Ok(mut sift) = Sift::new(SiftConfig::fast()) else {
        return 0;
    };
    let (mut keypoints, mut descriptors) = (alloc::vec::Vec::new(), alloc::vec::Vec::new());
    match sift.detect_and_compute(view, &mut keypoints, &mut descriptors) {
        Ok(()) => keypoints.len() + descriptors.len(),
        Err(_) => 0,
    }
}

fn graph_api() -> f32 {
    let image = ImageSize::new(808, 608);
    let keypoints: [Keypoint; 20] = core::array::from_fn(|i| {
        let f = i as f32;
        Keypoint::at(17.0 * f % 800.0, 29.0 * f % 600.0, black_box(f))
    });
    let descriptors = [Descriptor::ZERO; 20];
    let Ok(graph) = Graph::<N>::from_features(image, black_box(&keypoints), &descriptors) else {
        return -1.0;
    };
    let mut sum = 0.0;
    for weight in [
        EdgeWeight::Distance,
        EdgeWeight::Gaussian { sigma: 0.1 },
        EdgeWeight::Knn { k: 4, sigma: 0.1 },
    ] {
        // The adjacency's numbers in a buffer the caller lends (here the stack).
        let mut buffer = [0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
        let Ok(mut adj) = NormalizedAdjacency::new(graph.view(), black_box(weight), &mut buffer)
        else {
            return -1.0;
        };
        let x = [1.0f32; N * 4];
        let mut y = [0.0f32; N * 4];
        let mut dense = [0.0f32; N * N];
        if adj.apply(&x, &mut y, 4, 4).is_err() || adj.fill_dense(&mut dense).is_err() {
            return -1.0;
        }
        sum += y.iter().sum::<f32>() + floor_graph::math::exp(black_box(-1.0));
    }
    // The camera model: a tilted, distorted camera's pixel to the floor and back.
    let lens = floor_graph::Lens {
        k1: black_box(0.04),
        ..floor_graph::Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    };
    let mount = floor_graph::Mount {
        height: 0.13,
        roll: black_box(0.02),
        pitch: 0.01,
    };
    if let Ok(camera) = floor_graph::Camera::real(404, 304, lens, mount) {
        if let Some(p) = camera.pixel_to_floor(black_box([10.0, 20.0])) {
            sum += camera.floor_to_pixel(p).map_or(0.0, |uv| uv[0] as f32);
        }
    }
    sum
}

fn gcn_api(graph: &Graph<N>) -> f32 {
    use floor_gcn::{ModelConfig, Scratch, Weights, WeightsRepr, embed};
    let config = ModelConfig::paper();
    let Ok(len) = config.tensor_len() else {
        return -1.0;
    };
    let mut tensors = [0.01f32; 11_120];
    let Some(tensors) = tensors.get_mut(..len) else {
        return -1.0;
    };
    black_box(&mut *tensors);
    let repr = WeightsRepr::new(config, tensors);
    let mut file = [0u8; 48 * 1024];
    let Ok(written) = repr.emit(&mut file) else {
        return -1.0;
    };
    let Ok(weights) = Weights::parse(black_box(&file[..written])) else {
        return -1.0;
    };
    let mut scratch = Scratch::<N>::new();
    match embed(&weights, graph.view(), &mut scratch) {
        Ok(e) => e.as_slice().iter().sum::<f32>() + (weights.identity() as f32),
        Err(_) => -1.0,
    }
}

/// A tiny xorshift generator: the localizer takes any `rand_core` RNG.
struct XorShift(u64);

impl rand_core::RngCore for XorShift {
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand_core::impls::fill_bytes_via_next(self, dst)
    }
}

fn localize_api(weights_file: &[u8], graph: &Graph<N>) -> f32 {
    use floor_localize::{BaselineLocalizer, Config, Localizer, Scratch};
    let (Ok(weights), Ok(map)) = (
        floor_gcn::Weights::parse(weights_file),
        floor_db::Map::parse(black_box(&[0u8; 64][..])),
    ) else {
        return 0.0;
    };
    let mut scratch = Scratch::<N>::new();
    let mut rng = XorShift(black_box(7));
    let mut total = 0.0;
    if let Ok(localizer) = Localizer::new(weights, map, Config::default()) {
        if let Ok(fix) = localizer.locate(graph.view(), &mut scratch, &mut rng) {
            total += fix.pose.x as f32;
        }
    }
    // Feature voting, re-ranked, with a pose prior: the new strategies stay allocation-free.
    let voting = Config {
        strategy: floor_localize::Strategy::Voting(floor_localize::FeatureVoting::default()),
        rerank: Some(8),
        ..Config::default()
    };
    if let Ok(localizer) = Localizer::new(weights, map, voting) {
        let prior = floor_localize::Prior {
            x: 0.0,
            y: 0.0,
            radius: black_box(0.05),
        };
        if let Ok(fix) = localizer.locate_near(graph.view(), &prior, &mut scratch, &mut rng) {
            total += fix.pose.yaw as f32;
        }
    }
    if let Ok(baseline) = BaselineLocalizer::new(map, Config::default()) {
        if let Ok(fix) = baseline.locate(graph.view(), &mut scratch, &mut rng) {
            total += fix.pose.y as f32;
        }
    }
    total
}

fn pose_api() -> f32 {
    use floor_pose::{Correspondence, RansacConfig, RigidEstimator, circular_median, ransac};
    let pairs: [Correspondence; 8] = core::array::from_fn(|i| {
        let f = black_box(i as f64);
        Correspondence::new([f, 2.0 * f + 1.0], [f + 3.0, 2.0 * f - 1.0])
    });
    let mut rng = XorShift(black_box(3));
    let fit = ransac(&RigidEstimator, &pairs, &RansacConfig::default(), &mut rng);
    let yaw = circular_median(black_box(&[0.1, -3.1, 3.1])).unwrap_or(0.0);
    fit.map_or(0.0, |f| f.inliers as f32) + yaw as f32
}

fn db_api(query: &[f32]) -> f32 {
    // The reader needs no allocator: parse whatever bytes it is given and search them.
    let bytes = black_box(&[0u8; 64][..]);
    match floor_db::Map::parse(bytes) {
        Ok(map) => {
            let exact = map.search(query, 3).map_or(-1.0, |hits| hits.len() as f32);
            let ivf = map
                .search_ivf(query, 3, 8)
                .map_or(-1.0, |hits| hits.len() as f32);
            let votes = map
                .vote_index()
                .map_or(0, |index| index.nearest(&[black_box(3u8); 16], 4, 4).len());
            exact + ivf + votes as f32
        }
        Err(_) => 0.0,
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    black_box(graph_api());
    let keypoints: [Keypoint; N] =
        core::array::from_fn(|i| Keypoint::at(13.0 * i as f32, 7.0 * i as f32, black_box(1.0)));
    let descriptors = [Descriptor([3; 128]); N];
    if let Ok(graph) = Graph::<N>::from_features(ImageSize::new(808, 608), &keypoints, &descriptors)
    {
        let e = gcn_api(&graph);
        black_box(db_api(&[e; 16]));
        black_box(localize_api(black_box(&[0u8; 16]), &graph));
    }
    black_box(pose_api());
    black_box(features_api());
    {}
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
