//! A synthetic floor of keypoint features with exact ground truth, seeded random weights and
//! maps of the floor: the fixture that floor-localize's tests and examples, the embedded
//! example's host generator (which writes the firmware's `data/`) and the `localize` fuzz
//! target build on. A dev-only crate (`publish = false`).
//!
//! Everything is drawn from a caller's [`Pcg64`], in a fixed order: the same seed gives the
//! same floor, weights and map bytes. Changing what a function draws changes the embedded
//! example's committed `data/` (regenerate it and say so) and the fuzz target's fixture.
//!
//! ```
//! use floor_fixture::{Floor, map_file, weights_file};
//! use floor_graph::Camera;
//! use rand_core::SeedableRng;
//! use rand_pcg::Pcg64;
//!
//! let mut rng = Pcg64::seed_from_u64(1);
//! let camera = Camera::ideal(160, 120, 0.0005);
//! let floor = Floor::random(&mut rng, 800, 0.14, 0.05);
//! let weights = weights_file(&mut rng)?;
//! let map = map_file::<32>(&floor, &weights, camera, 2, 0.02, &mut rng, |_| {})?;
//! assert_eq!(floor_db::Map::parse(&map.bytes)?.len(), 4);
//! assert_eq!(map.poses[1][..2], [0.0, 0.02]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::error::Error;

use floor_db::{MapBuilder, MapImage, Quantization};
use floor_gcn::{
    ModelConfig, Output, Pooling, Scratch as GcnScratch, Weights, WeightsRepr, embed, init_glorot,
};
use floor_graph::{Camera, Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use rand_core::RngCore;
use rand_pcg::Pcg64;

/// Keypoints closer than this to the image border are not seen (SIFT's border), pixels.
pub const BORDER_PX: f64 = 6.0;

/// A uniform draw from `[0, 1)` with 53 random bits.
pub fn unit(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Features painted on the floor: world position, descriptor, strength.
pub struct Floor {
    /// `(position in metres, descriptor, response)` of every feature.
    pub points: Vec<([f64; 2], Descriptor, f32)>,
}

impl Floor {
    /// `count` features uniformly over `[-margin, extent - margin]^2`, with random
    /// descriptors (bytes below 120) and responses in `[0.01, 1.01)`.
    pub fn random(rng: &mut Pcg64, count: usize, extent: f64, margin: f64) -> Self {
        let points = (0..count)
            .map(|_| {
                let p = [unit(rng) * extent - margin, unit(rng) * extent - margin];
                let mut d = [0u8; 128];
                for b in &mut d {
                    *b = (rng.next_u32() % 120) as u8;
                }
                (p, Descriptor(d), unit(rng) as f32 + 0.01)
            })
            .collect();
        Self { points }
    }

    /// The `strongest` features that `camera` at `pose` (x, y, yaw) sees at least
    /// [`BORDER_PX`] inside the image, strongest first, by the pixel convention of
    /// docs/ARCHITECTURE.md ("Pixels and the ideal camera")
    /// `[u - cu, -(v - cv)] = R(-yaw) (p - t) / s`. Each coordinate is offset by up to
    /// `noise_px` (two draws per feature, seen or not, also when `noise_px` is 0). Each
    /// feature has a fixed orientation on the floor ([`Floor::orientation`]), which the
    /// keypoint's angle gives in the frame (`yaw - orientation`), and a size of
    /// [`KEYPOINT_SIZE_PX`].
    pub fn view(
        &self,
        camera: &Camera,
        pose: [f64; 3],
        noise_px: f64,
        strongest: usize,
        rng: &mut Pcg64,
    ) -> (Vec<Keypoint>, Vec<Descriptor>) {
        let (w, h) = (f64::from(camera.width), f64::from(camera.height));
        let (cu, cv) = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
        let mpp = camera.metres_per_pixel;
        let (s, c) = pose[2].sin_cos();
        let mut seen: Vec<(Keypoint, Descriptor)> = Vec::new();
        for (i, (p, d, r)) in self.points.iter().enumerate() {
            let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
            let a = (c * dx + s * dy) / mpp;
            let b = (-s * dx + c * dy) / mpp;
            let u = cu + a + noise_px * (2.0 * unit(rng) - 1.0);
            let v = cv - b + noise_px * (2.0 * unit(rng) - 1.0);
            let inside = u >= BORDER_PX && v >= BORDER_PX;
            if inside && u <= w - 1.0 - BORDER_PX && v <= h - 1.0 - BORDER_PX {
                let angle = (pose[2] - Self::orientation(i)).rem_euclid(std::f64::consts::TAU);
                let keypoint = Keypoint {
                    size: KEYPOINT_SIZE_PX,
                    angle: angle as f32,
                    ..Keypoint::at(u as f32, v as f32, *r)
                };
                seen.push((keypoint, *d));
            }
        }
        seen.sort_by(|a, b| b.0.response.total_cmp(&a.0.response));
        seen.truncate(strongest);
        seen.into_iter().unzip()
    }
}

impl Floor {
    /// The orientation on the floor (map frame, radians) of feature `i`: spread evenly by the
    /// golden angle, drawn from no generator (so that the floors and maps of a seed are what
    /// they were before features had one).
    pub fn orientation(i: usize) -> f64 {
        let golden = 0.618_033_988_749_894_9;
        ((i as f64 * golden).fract()) * std::f64::consts::TAU
    }
}

/// The size (diameter) of every keypoint of a [`Floor`], pixels.
pub const KEYPOINT_SIZE_PX: f32 = 4.0;

/// A weights file of the paper's widths with Glorot weights drawn from `rng`: Gaussian edges
/// (sigma 0.1), mean pooling, L2-normalised output.
///
/// # Errors
/// The writer's [`floor_gcn::FormatError`] (none for this configuration).
pub fn weights_file(rng: &mut Pcg64) -> Result<Vec<u8>, Box<dyn Error>> {
    let mut config = ModelConfig::paper();
    config.edge_weight = EdgeWeight::Gaussian { sigma: 0.1 };
    config.pooling = Pooling::Mean;
    config.output = Output::L2;
    let mut tensors = vec![0.0f32; config.tensor_len()?];
    init_glorot(&config, rng, &mut tensors)?;
    let repr = WeightsRepr::new(config, &tensors);
    let mut file = vec![0u8; repr.buffer_len()?];
    repr.emit(&mut file)?;
    Ok(file)
}

/// A map file and where its images were taken.
pub struct MapFile {
    /// The `.fmap` bytes.
    pub bytes: Vec<u8>,
    /// Camera pose `[x, y, yaw]` of each image, in map order.
    pub poses: Vec<[f64; 3]>,
}

/// A map of a `grid x grid` lattice of images `spacing` metres apart, from (0, 0) along +y
/// first, each with a random yaw in `[-pi, pi)` and the graph of the `N` strongest features
/// it sees (no noise), int8 embeddings; `configure` chooses the builder's optional sections
/// (vote index, compression) once every image is added (`|_| {}` for none).
///
/// # Errors
/// The first error of parsing `weights`, building a graph, embedding it or building the map.
pub fn map_file<const N: usize>(
    floor: &Floor,
    weights: &[u8],
    camera: Camera,
    grid: usize,
    spacing: f64,
    rng: &mut Pcg64,
    configure: impl FnOnce(&mut MapBuilder),
) -> Result<MapFile, Box<dyn Error>> {
    let w = Weights::parse(weights)?;
    let mut builder = MapBuilder::new(
        camera,
        w.identity(),
        u16::try_from(N)?,
        w.config().embedding_len(),
        Quantization::SymmetricI8,
    )?;
    let mut scratch = Box::new(GcnScratch::<N>::new());
    let mut poses = Vec::with_capacity(grid * grid);
    for i in 0..grid {
        for j in 0..grid {
            let yaw = (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI;
            let pose = [i as f64 * spacing, j as f64 * spacing, yaw];
            let (kps, descs) = floor.view(&camera, pose, 0.0, N, rng);
            let graph = Box::new(Graph::<N>::from_features(
                ImageSize::new(camera.width, camera.height),
                &kps,
                &descs,
            )?);
            let e = embed(&w, graph.view(), &mut scratch)?;
            builder.add(&MapImage {
                pose,
                embedding: e.as_slice(),
                keypoints: graph.keypoints(),
                descriptors: graph.descriptors(),
            })?;
            poses.push(pose);
        }
    }
    configure(&mut builder);
    Ok(MapFile {
        bytes: builder.build()?,
        poses,
    })
}
