//! Writes `data/` for the firmware: seeded random weights, a small map of a synthetic floor of
//! keypoints, a few query frames with their true poses, and `host-fixes.txt`, the fixes the
//! host computes for those frames with the same code the firmware runs.
//!
//! ```sh
//! cargo run --release -p floor-embedded-host -- data     # regenerate (deterministic)
//! cargo run --release -p floor-embedded-host -- data --check   # only recompute the fixes
//! ```

use std::error::Error;
use std::fmt::Write as _;
use std::path::Path;

use floor_db::{CameraInfo, MapBuilder, MapImage, Quantization};
use floor_embedded_app::{FrameRepr, FramesRepr, Inputs, N, Work, write_fix, write_truth};
use floor_gcn::{
    ModelConfig, Output, Pooling, Scratch as GcnScratch, Weights, WeightsRepr, embed, init_glorot,
};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

/// Half the paper's camera (808 x 608 px) at twice its pixel size: the same footprint.
const WIDTH: u32 = 404;
const HEIGHT: u32 = 304;
const MPP: f64 = 0.000_27;
/// Map: a `GRID x GRID` lattice of images `SPACING` apart.
const GRID: usize = 3;
const SPACING: f64 = 0.03;
/// Features painted on the floor, uniformly over the mapped area and a margin.
const FEATURES: usize = 5000;
const MARGIN: f64 = 0.08;
/// Query frames, each within `OFFSET` metres of a map image, with keypoint noise `NOISE_PX`.
const QUERIES: usize = 4;
const OFFSET: f64 = 0.008;
const NOISE_PX: f64 = 0.05;

fn unit(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

struct Floor {
    points: Vec<([f64; 2], Descriptor, f32)>,
}

impl Floor {
    fn random(rng: &mut Pcg64) -> Self {
        let side = SPACING * (GRID - 1) as f64 + 2.0 * MARGIN;
        let points = (0..FEATURES)
            .map(|_| {
                let p = [unit(rng) * side - MARGIN, unit(rng) * side - MARGIN];
                let mut d = [0u8; 128];
                for b in &mut d {
                    *b = (rng.next_u32() % 120) as u8;
                }
                (p, Descriptor(d), unit(rng) as f32 + 0.01)
            })
            .collect();
        Self { points }
    }

    /// The `N` strongest features a camera at `pose` sees (DESIGN.md's pixel convention:
    /// `[u - cu, -(v - cv)] = R(-yaw) (p - t) / s`).
    fn view(
        &self,
        pose: [f64; 3],
        noise: f64,
        rng: &mut Pcg64,
    ) -> (Vec<Keypoint>, Vec<Descriptor>) {
        let (cu, cv) = (
            (f64::from(WIDTH) - 1.0) / 2.0,
            (f64::from(HEIGHT) - 1.0) / 2.0,
        );
        let (s, c) = pose[2].sin_cos();
        let mut seen: Vec<(Keypoint, Descriptor)> = Vec::new();
        for (p, d, r) in &self.points {
            let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
            let a = (c * dx + s * dy) / MPP;
            let b = (-s * dx + c * dy) / MPP;
            let u = cu + a + noise * (2.0 * unit(rng) - 1.0);
            let v = cv - b + noise * (2.0 * unit(rng) - 1.0);
            let inside = u >= 6.0 && v >= 6.0;
            if inside && u <= f64::from(WIDTH) - 7.0 && v <= f64::from(HEIGHT) - 7.0 {
                seen.push((Keypoint::at(u as f32, v as f32, *r), *d));
            }
        }
        seen.sort_by(|a, b| b.0.response.total_cmp(&a.0.response));
        seen.truncate(N);
        seen.into_iter().unzip()
    }
}

fn weights_file(seed: u64) -> Result<Vec<u8>, Box<dyn Error>> {
    let mut config = ModelConfig::paper();
    config.edge_weight = EdgeWeight::Gaussian { sigma: 0.1 };
    config.pooling = Pooling::Mean;
    config.output = Output::L2;
    let mut tensors = vec![0.0f32; config.tensor_len()?];
    init_glorot(&config, &mut Pcg64::seed_from_u64(seed), &mut tensors)?;
    Ok(WeightsRepr::new(config, &tensors).to_vec()?)
}

fn map_file(floor: &Floor, weights: &[u8], rng: &mut Pcg64) -> Result<Vec<u8>, Box<dyn Error>> {
    let w = Weights::parse(weights)?;
    let camera = CameraInfo {
        width: WIDTH,
        height: HEIGHT,
        metres_per_pixel: MPP,
        mount: [0.0; 3],
    };
    let mut builder = MapBuilder::new(
        camera,
        w.identity(),
        N as u16,
        w.config().embedding_len(),
        Quantization::SymmetricI8,
    )?;
    let mut scratch = Box::new(GcnScratch::<N>::new());
    for i in 0..GRID {
        for j in 0..GRID {
            let yaw = (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI;
            let pose = [i as f64 * SPACING, j as f64 * SPACING, yaw];
            let (kps, descs) = floor.view(pose, 0.0, rng);
            let graph = Box::new(Graph::<N>::from_features(
                ImageSize::new(WIDTH, HEIGHT),
                &kps,
                &descs,
            )?);
            let e = embed(&w, &graph, &mut scratch)?;
            builder.add(&MapImage {
                pose,
                embedding: e.as_slice(),
                keypoints: graph.keypoints(),
                descriptors: graph.descriptors(),
            })?;
        }
    }
    Ok(builder.build()?)
}

fn frames_file(floor: &Floor, rng: &mut Pcg64) -> Result<Vec<u8>, Box<dyn Error>> {
    let mut views = Vec::new();
    for q in 0..QUERIES {
        let cell = q * (GRID * GRID) / QUERIES;
        let (i, j) = (cell / GRID, cell % GRID);
        let truth = [
            i as f64 * SPACING + OFFSET * (2.0 * unit(rng) - 1.0),
            j as f64 * SPACING + OFFSET * (2.0 * unit(rng) - 1.0),
            (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
        ];
        let (kps, descs) = floor.view(truth, NOISE_PX, rng);
        views.push((kps, descs, truth));
    }
    let frames: Vec<FrameRepr<'_>> = views
        .iter()
        .map(|(k, d, t)| FrameRepr {
            keypoints: k,
            descriptors: d,
            truth: Some(*t),
        })
        .collect();
    let repr = FramesRepr {
        image: ImageSize::new(WIDTH, HEIGHT),
        frames: &frames,
    };
    Ok(repr.to_vec()?)
}

/// The transcript the firmware prints for the same files, less its cost lines.
fn host_fixes(weights: &[u8], map: &[u8], frames: &[u8]) -> Result<String, Box<dyn Error>> {
    let inputs = Inputs::new(weights, map, frames).map_err(|e| e.to_string())?;
    let mut work = Box::new(Work::new());
    let mut out = String::new();
    for i in 0..inputs.frames.len() {
        write_truth(&mut out, &inputs.frames, i)?;
        let fix = inputs.locate(i, &mut work);
        write_fix(&mut out, i, &fix)?;
        if let (Ok(f), Some(t)) = (&fix, inputs.frames.truth(i)) {
            let err_mm = ((f.camera_pose.x - t[0]).hypot(f.camera_pose.y - t[1])) * 1e3;
            eprintln!("frame {i}: {:?}, position error {err_mm:.6} mm", f.status);
        }
    }
    Ok(out)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(args.first().map_or("data", String::as_str));
    let check = args.iter().any(|a| a == "--check");
    if !check {
        let mut rng = Pcg64::seed_from_u64(2026);
        let floor = Floor::random(&mut rng);
        let weights = weights_file(5)?;
        let map = map_file(&floor, &weights, &mut rng)?;
        let frames = frames_file(&floor, &mut rng)?;
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("weights.fgcn"), &weights)?;
        std::fs::write(dir.join("map.fmap"), &map)?;
        std::fs::write(dir.join("frames.fqry"), &frames)?;
    }
    let read = |name: &str| std::fs::read(dir.join(name));
    let (weights, map, frames) = (
        read("weights.fgcn")?,
        read("map.fmap")?,
        read("frames.fqry")?,
    );
    let fixes = host_fixes(&weights, &map, &frames)?;
    let mut header = String::new();
    writeln!(
        header,
        "# host fixes (floor-embedded-host), N = {N}; weights {} B, map {} B, frames {} B",
        weights.len(),
        map.len(),
        frames.len()
    )?;
    std::fs::write(dir.join("host-fixes.txt"), header + &fixes)?;
    print!("{fixes}");
    Ok(())
}
