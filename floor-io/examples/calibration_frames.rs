//! Renders a chessboard calibration session through a known lens: `N` tilted frames of a
//! 9x6 board of 8 mm squares (`cal_NNN.png`), one frame of it lying on the floor with the
//! camera on its mount (`floor.png`), and the true camera as `truth.toml` (a dataset.toml).
//!
//! `cargo run --release -p floor-io --example calibration_frames -- OUT N SEED [READ_NOISE]`
//! (read noise as a fraction of full scale, default 0.01, with shot noise 1e-4).

use std::path::PathBuf;

use floor_graph::{Camera, Lens, Mount};
use floor_io::synth::{CameraSim, Chessboard, calibration_views};
use floor_io::{DatasetMeta, Pose2};
use rand_core::SeedableRng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err("usage: calibration_frames OUT N SEED [READ_NOISE]".into());
    }
    let out = PathBuf::from(&args[0]);
    let n: usize = args[1].parse()?;
    let seed: u64 = args[2].parse()?;
    let read_noise: f64 = args.get(3).map_or(Ok(0.01), |s| s.parse())?;
    std::fs::create_dir_all(&out)?;
    let (w, h) = (404, 304);
    let lens = Lens {
        k1: -0.04,
        k2: 0.01,
        ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    };
    let height = 485.0 * 0.27e-3;
    let board = Chessboard::new([9, 6], 0.008, [0.1, 0.1])?;
    let render = |mount: Mount, pose: &Pose2, k: u64| -> Result<_, Box<dyn std::error::Error>> {
        let mut sim = CameraSim::new(Camera::ideal(w, h, mount.height / lens.fx));
        sim.camera.optics = Some((lens, mount));
        sim.effects.read_noise = read_noise;
        sim.effects.shot_noise = 1e-4;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(floor_io::synth::frame_seed(seed, k as usize));
        Ok(sim.render(&board, pose, &mut rng)?)
    };
    for (i, (mount, pose)) in
        calibration_views(&board, (w, h), &lens, height, [15.0, 35.0], n, seed)?
            .iter()
            .enumerate()
    {
        let img = render(*mount, pose, i as u64)?;
        floor_io::image::save_png(&out.join(format!("cal_{i:03}.png")), &img)?;
    }
    // The camera on the robot: nearly level.
    let mount = Mount {
        height,
        roll: 1.0f64.to_radians(),
        pitch: -0.6f64.to_radians(),
    };
    let camera = Camera::real(w, h, lens, mount)?;
    let pose = board
        .pose_for(&camera, [lens.cx, lens.cy], 0.2)
        .filter(|p| board.in_view(&camera, p, 2.0))
        .ok_or("the board does not fit the floor frame")?;
    let img = render(mount, &pose, n as u64)?;
    floor_io::image::save_png(&out.join("floor.png"), &img)?;
    let meta = DatasetMeta::new(camera);
    std::fs::write(
        out.join("truth.toml"),
        floor_io::dataset::meta_to_string(&meta),
    )?;
    println!("{} frames and floor.png in {}", n, out.display());
    Ok(())
}
