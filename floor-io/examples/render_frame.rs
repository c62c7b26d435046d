//! Renders one frame of each procedural floor kind at the paper's camera and saves them as
//! PNG files in the folder given as the first argument (default: the system temp dir).

use floor_io::synth::{CameraSim, ProceduralFloor, TextureKind};
use floor_io::{Camera, Pose2};

fn main() -> Result<(), floor_io::DataError> {
    let dir = std::env::args()
        .nth(1)
        .map_or_else(std::env::temp_dir, Into::into);
    let camera = Camera::PAPER;
    let sim = CameraSim::new(camera);
    let mut rng = rand_pcg::Pcg64::new(1, 2);
    for kind in TextureKind::ALL {
        let floor = ProceduralFloor::new(kind, 7, camera.metres_per_pixel / 2.0)?;
        let t0 = std::time::Instant::now();
        let img = sim.render(&floor, &Pose2::new(0.2, 0.3, 0.5), &mut rng)?;
        let path = dir.join(format!("floor-{kind}.png"));
        floor_io::image::save_png(&path, &img)?;
        println!(
            "{} in {:.0} ms ({} tiles)",
            path.display(),
            t0.elapsed().as_secs_f64() * 1e3,
            floor.tiles_made()
        );
    }
    Ok(())
}
