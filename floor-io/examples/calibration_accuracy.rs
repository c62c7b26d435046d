//! The accuracy of chessboard calibration on rendered frames (feature `opencv`): for each
//! frame count, `SEEDS` sessions of tilted frames (15 to 35 degrees) of a 9x6 board of 8 mm
//! squares through a known lens (404 x 304 px, fx 485, k1 -0.04, k2 0.01) with sensor noise,
//! plus one floor frame of the board on the floor (camera at 131 mm, roll 1, pitch -0.6
//! degrees); prints the mean and the worst error of fx, cx, k1, the distortion at the image
//! corner, the mount and the scale (height / fx) over the sessions.
//!
//! `cargo run -p floor-io --features opencv --example calibration_accuracy -- [SEEDS]`

use floor_graph::{Camera, Lens, Mount};
use floor_io::Pose2;
use floor_io::calib::{self, Board, CalibrateOptions, View};
use floor_io::synth::{CameraSim, Chessboard, calibration_views};
use rand_core::SeedableRng;

const W: u32 = 404;
const H: u32 = 304;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: u64 = std::env::args().nth(1).map_or(Ok(5), |s| s.parse())?;
    let lens = Lens {
        k1: -0.04,
        k2: 0.01,
        ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    };
    let height = 485.0 * 0.27e-3;
    let board = Chessboard::new([9, 6], 0.008, [0.1, 0.1])?;
    let cv_board = Board::new([9, 6], 0.008)?;
    let (read_noise, shot_noise, defocus) = (0.01, 1e-4, 0.5);
    let render = |mount: Mount, pose: &Pose2, seed: u64| -> Result<_, floor_io::DataError> {
        let mut sim = CameraSim::new(Camera::ideal(W, H, mount.height / lens.fx));
        sim.camera.optics = Some((lens, mount));
        sim.effects.read_noise = read_noise;
        sim.effects.shot_noise = shot_noise;
        sim.effects.defocus_sigma_px = defocus;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        sim.render(&board, pose, &mut rng)
    };
    let floor_mount = Mount {
        height,
        roll: 1.0f64.to_radians(),
        pitch: -0.6f64.to_radians(),
    };
    let floor_camera = Camera::real(W, H, lens, floor_mount)?;
    let corner = [(0.0 - lens.cx) / lens.fx, (0.0 - lens.cy) / lens.fy];
    println!(
        "read noise {read_noise}, shot noise {shot_noise}, defocus {defocus} px; {seeds} sessions per row; mean | worst"
    );
    println!(
        "| frames | k3 | RMS px | fx % | cx px | k1 | corner distortion px | height mm | roll/pitch deg | scale (height/fx) % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for n in [5usize, 10, 20] {
        for fix_k3 in [false, true] {
            let mut rows: Vec<[f64; 8]> = Vec::new();
            for seed in 1..=seeds {
                let views: Vec<View> =
                    calibration_views(&board, (W, H), &lens, height, [15.0, 35.0], n, seed)?
                        .iter()
                        .enumerate()
                        .map(|(i, (m, p))| -> Result<View, Box<dyn std::error::Error>> {
                            let img = render(*m, p, seed * 1000 + i as u64)?;
                            let corners = calib::find_corners(&img, &cv_board)?
                                .ok_or("board not found in a rendered view")?;
                            Ok(View {
                                path: format!("seed{seed}/view{i}").into(),
                                corners,
                            })
                        })
                        .collect::<Result<_, _>>()?;
                let cal =
                    calib::calibrate(&views, (W, H), &cv_board, &CalibrateOptions { fix_k3 })?;
                let l = cal.lens;
                let pose = board
                    .pose_for(&floor_camera, [lens.cx, lens.cy], 0.1 * seed as f64)
                    .ok_or("no floor pose")?;
                let img = render(floor_mount, &pose, seed * 1000 + 999)?;
                let f =
                    calib::floor_mount(std::path::Path::new("floor"), &img, &l, &cv_board, 0.0)?;
                let (a, b) = (lens.distort(corner), l.distort(corner));
                let tilt = (f.mount.roll - floor_mount.roll)
                    .abs()
                    .max((f.mount.pitch - floor_mount.pitch).abs());
                rows.push([
                    cal.rms_px,
                    (l.fx / lens.fx - 1.0).abs() * 100.0,
                    (l.cx - lens.cx).abs(),
                    (l.k1 - lens.k1).abs(),
                    ((a[0] - b[0]) * lens.fx).hypot((a[1] - b[1]) * lens.fy),
                    (f.mount.height - height).abs() * 1e3,
                    tilt.to_degrees(),
                    ((f.mount.height / l.fx) / (height / lens.fx) - 1.0).abs() * 100.0,
                ]);
            }
            let cell = |k: usize, digits: usize| {
                let mean = rows.iter().map(|r| r[k]).sum::<f64>() / rows.len() as f64;
                let worst = rows.iter().map(|r| r[k]).fold(0.0, f64::max);
                format!("{mean:.digits$} \\| {worst:.digits$}")
            };
            println!(
                "| {n} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                if fix_k3 { "fixed 0" } else { "free" },
                cell(0, 3),
                cell(1, 3),
                cell(2, 2),
                cell(3, 4),
                cell(4, 2),
                cell(5, 3),
                cell(6, 3),
                cell(7, 3)
            );
        }
    }
    Ok(())
}
