//! Single-threaded render time of one half-preset frame (tiles cached): the ideal camera,
//! a tilted pinhole (homography) and a tilted lens with distortion (grid).
//!
//! `cargo run --release -p floor-io --example real_render_timing`

use floor_graph::{Lens, Mount};
use floor_io::synth::{CameraSim, ProceduralFloor, TextureKind};
use floor_io::{Camera, Pose2};

fn main() -> Result<(), floor_io::DataError> {
    let cam = Camera::HALF;
    let floor = ProceduralFloor::new(TextureKind::Asphalt, 1, cam.metres_per_pixel / 2.0)?;
    let f = 1.2 * f64::from(cam.width);
    let pinhole = Lens::pinhole(f, f, 201.5, 151.5);
    let mount = Mount {
        height: f * cam.metres_per_pixel,
        roll: 0.01,
        pitch: -0.02,
    };
    let pose = Pose2::new(0.05, 0.05, 0.7);
    for (name, optics) in [
        ("ideal", None),
        ("tilted pinhole", Some((pinhole, mount))),
        (
            "tilted, k1 = 0.04",
            Some((
                Lens {
                    k1: 0.04,
                    ..pinhole
                },
                mount,
            )),
        ),
    ] {
        let mut sim = CameraSim::new(cam);
        sim.camera.optics = optics;
        let mut rng = rand_pcg::Pcg64::new(1, 2);
        sim.render(&floor, &pose, &mut rng)?;
        let reps = 10;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            sim.render(&floor, &pose, &mut rng)?;
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / f64::from(reps);
        println!("{name}: {ms:.1} ms per frame");
    }
    Ok(())
}
