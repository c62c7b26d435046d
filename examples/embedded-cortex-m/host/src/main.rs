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

use floor_embedded_app::{FrameRepr, FramesRepr, Inputs, N, Work, write_fix, write_truth};
use floor_graph::{Camera, ImageSize};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

// The synthetic keypoint floor, shared with floor-localize's tests and the fuzz target.
use floor_fixture::{Floor, map_file, unit, weights_file};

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

/// Where the camera sees the floor from: the map's and the frames' camera.
const CAMERA: Camera = Camera::ideal(WIDTH, HEIGHT, MPP);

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
        let (kps, descs) = floor.view(&CAMERA, truth, NOISE_PX, N, rng);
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
        let side = SPACING * (GRID - 1) as f64 + 2.0 * MARGIN;
        let floor = Floor::random(&mut rng, FEATURES, side, MARGIN);
        let weights = weights_file(&mut Pcg64::seed_from_u64(5))?;
        let map = map_file::<N>(&floor, &weights, CAMERA, GRID, SPACING, &mut rng, |_| {})?.bytes;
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
