//! `floor calibrate` end to end on rendered frames: the chessboard calibration written into a
//! dataset.toml (with `--features opencv`), its refusals, and the scale check on a straight
//! drive of known length.

use std::path::Path;

use floor_graph::{Camera, Lens, Mount};
use floor_io::synth::{CameraSim, Chessboard, ProceduralFloor, TextureKind};
use floor_io::{DatasetMeta, Pose2};
use rand_core::SeedableRng;

mod common;
use common::{TempDir, floor};

const W: u32 = 404;
const H: u32 = 304;

fn lens() -> Lens {
    Lens {
        k1: -0.04,
        ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    }
}

fn sim(mount: Mount) -> CameraSim {
    let mut sim = CameraSim::new(Camera::ideal(W, H, mount.height / lens().fx));
    sim.camera.optics = Some((lens(), mount));
    sim.effects.read_noise = 0.01;
    sim
}

/// Renders `n` calibration frames and a floor frame (camera at 131 mm, roll 1, pitch -0.6
/// degrees) into `dir`; returns the floor frame's mount.
#[cfg_attr(not(feature = "opencv"), allow(dead_code))]
fn calibration_session(dir: &Path, n: usize) -> Mount {
    let board = Chessboard::new([9, 6], 0.008, [0.1, 0.1]).unwrap();
    let height = 485.0 * 0.27e-3;
    let views =
        floor_io::synth::calibration_views(&board, (W, H), &lens(), height, [15.0, 35.0], n, 3)
            .unwrap();
    for (i, (mount, pose)) in views.iter().enumerate() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(i as u64);
        let img = sim(*mount).render(&board, pose, &mut rng).unwrap();
        floor_io::image::save_png(&dir.join(format!("cal_{i:02}.png")), &img).unwrap();
    }
    let mount = Mount {
        height,
        roll: 1.0f64.to_radians(),
        pitch: -0.6f64.to_radians(),
    };
    let camera = Camera::real(W, H, lens(), mount).unwrap();
    let pose = board.pose_for(&camera, [201.5, 151.5], 0.2).unwrap();
    assert!(board.in_view(&camera, &pose, 2.0));
    let mut rng = rand_pcg::Pcg64::seed_from_u64(99);
    let img = sim(mount).render(&board, &pose, &mut rng).unwrap();
    floor_io::image::save_png(&dir.join("floor.png"), &img).unwrap();
    mount
}

#[cfg(feature = "opencv")]
#[test]
fn calibrate_writes_the_camera_block_and_keeps_the_rest() {
    let dir = TempDir::new("write");
    let frames = dir.path("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let truth = calibration_session(&frames, 8);
    // The floor frame lives beside the calibration frames' folder, not in it.
    std::fs::rename(frames.join("floor.png"), dir.path("floor.png")).unwrap();
    let toml = dir.path("dataset.toml");
    std::fs::write(
        &toml,
        "format = \"floor-dataset/1\"\nnote = \"kept\"\n[camera]\nwidth = 404\nheight = 304\n\
         meters_per_pixel = 0.00025\n[camera.mount]\nx = 0.01\ny = -0.02\nyaw = 0.1\n",
    )
    .unwrap();
    let out = floor(&[
        "calibrate",
        "--images",
        &dir.join("frames"),
        "--board",
        "9x6",
        "--square-mm",
        "8",
        "--floor-frame",
        &dir.join("floor.png"),
        "--write",
        &dir.join("dataset.toml"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("RMS reprojection error"), "{stderr}");
    assert!(stderr.contains("worst frames"), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.starts_with("[camera]"), "{stdout}");
    let meta: DatasetMeta = floor_io::dataset::read_meta(&toml).unwrap();
    let (l, m) = meta.camera.optics.unwrap();
    assert!((l.fx / 485.0 - 1.0).abs() < 0.005, "{l:?}");
    assert!((l.k1 + 0.04).abs() < 0.01, "{l:?}");
    assert!((m.height - truth.height).abs() < 0.5e-3, "{m:?}");
    assert!((m.roll - truth.roll).abs() < 0.2f64.to_radians(), "{m:?}");
    assert!((m.pitch - truth.pitch).abs() < 0.2f64.to_radians(), "{m:?}");
    let mpp = meta.camera.metres_per_pixel;
    assert!((mpp / 0.27e-3 - 1.0).abs() < 0.005, "{mpp}");
    assert_eq!(meta.mount, Pose2::new(0.01, -0.02, 0.1));
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.contains("note = \"kept\""), "{text}");
    // The same frames by a pattern, without --write: the block is printed only.
    let out = floor(&[
        "calibrate",
        "--images",
        &dir.join("frames/cal_0?.png"),
        "--square-mm",
        "8",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("[camera.lens]"));
}

#[cfg(feature = "opencv")]
#[test]
fn calibrate_refuses_bad_input_naming_the_file() {
    let dir = TempDir::new("bad");
    std::fs::create_dir_all(dir.path("empty")).unwrap();
    let fails = |args: &[&str]| {
        let out = floor(args);
        assert!(!out.status.success(), "floor {args:?} should fail");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let e = fails(&[
        "calibrate",
        "--images",
        &dir.join("empty"),
        "--square-mm",
        "8",
    ]);
    assert!(e.contains("empty") && e.contains("no image files"), "{e}");
    // Frames without a board.
    let bare = dir.path("bare");
    std::fs::create_dir_all(&bare).unwrap();
    let concrete = ProceduralFloor::new(TextureKind::Concrete, 1, 0.135e-3).unwrap();
    for i in 0..2 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(i);
        let mount = Mount {
            height: 0.13,
            roll: 0.0,
            pitch: 0.0,
        };
        let img = sim(mount)
            .render(&concrete, &Pose2::new(0.1 * i as f64, 0.0, 0.0), &mut rng)
            .unwrap();
        floor_io::image::save_png(&bare.join(format!("f{i}.png")), &img).unwrap();
    }
    let e = fails(&[
        "calibrate",
        "--images",
        &dir.join("bare"),
        "--square-mm",
        "8",
    ]);
    assert!(e.contains("f1.png: no 9x6 chessboard"), "{e}");
    assert!(e.contains("found in 0 of 2 frames"), "{e}");
    // The wrong board size on real board frames.
    let frames = dir.path("frames");
    std::fs::create_dir_all(&frames).unwrap();
    calibration_session(&frames, 5);
    let e = fails(&[
        "calibrate",
        "--images",
        &dir.join("frames"),
        "--board",
        "8x6",
        "--square-mm",
        "8",
    ]);
    assert!(e.contains("no 8x6 chessboard"), "{e}");
    let e = fails(&[
        "calibrate",
        "--images",
        &dir.join("frames"),
        "--board",
        "9",
        "--square-mm",
        "8",
    ]);
    assert!(e.contains("COLSxROWS"), "{e}");
    // A floor frame without the board.
    let e = fails(&[
        "calibrate",
        "--images",
        &dir.join("frames"),
        "--square-mm",
        "8",
        "--floor-frame",
        &dir.join("bare/f0.png"),
    ]);
    assert!(
        e.contains("f0.png") && e.contains("no 9x6 chessboard"),
        "{e}"
    );
}

#[cfg(not(feature = "opencv"))]
#[test]
fn chessboard_calibration_says_it_needs_opencv() {
    let out = floor(&["calibrate", "--images", "/tmp", "--square-mm", "8"]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--features opencv"), "{e}");
}

/// A straight drive of `frames` frames 1 cm apart along x (with a little yaw wobble), its
/// dataset.toml saying `mpp` metres per pixel; the truth is 0.27 mm per pixel.
fn straight_drive(dir: &Path, frames: usize, mpp: f64) -> f64 {
    let floor = ProceduralFloor::new(TextureKind::Concrete, 5, 0.135e-3).unwrap();
    let poses: Vec<(f64, Pose2, Option<floor_io::synth::Motion>)> = (0..frames)
        .map(|k| {
            let s = k as f64 * 0.01;
            let yaw = 0.02 * (s * 30.0).sin();
            (k as f64 * 0.02, Pose2::new(0.05 + s, 0.05, yaw), None)
        })
        .collect();
    let sim = CameraSim::new(Camera::HALF);
    floor_io::synth::render_survey(dir, &sim, &floor, &poses, Pose2::IDENTITY, 1, &|| {}).unwrap();
    let meta = DatasetMeta::new(Camera {
        metres_per_pixel: mpp,
        ..Camera::HALF
    });
    std::fs::write(
        dir.join("dataset.toml"),
        floor_io::dataset::meta_to_string(&meta),
    )
    .unwrap();
    let (a, b) = (poses[0].1, poses[frames - 1].1);
    (b.x - a.x).hypot(b.y - a.y)
}

#[test]
fn the_scale_check_finds_a_wrong_scale_on_a_straight_drive() {
    let dir = TempDir::new("scale");
    // The dataset says 2 % too much.
    let t = std::time::Instant::now();
    let length = straight_drive(&dir.path("drive"), 21, 0.27e-3 * 1.02);
    eprintln!("render {:.1} s", t.elapsed().as_secs_f64());
    let t = std::time::Instant::now();
    let out = floor(&[
        "calibrate",
        "--check-scale",
        &dir.join("drive"),
        "--length",
        &length.to_string(),
    ]);
    eprintln!("check-scale {:.1} s", t.elapsed().as_secs_f64());
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let number_after = |key: &str| -> f64 {
        let rest = &stdout[stdout
            .find(key)
            .unwrap_or_else(|| panic!("{key}: {stdout}"))
            + key.len()..];
        rest.split_whitespace().next().unwrap().parse().unwrap()
    };
    let ratio = number_after("ratio measured / given = ");
    let corrected = number_after("corrected meters_per_pixel = ");
    assert!((ratio - 1.02).abs() < 0.001, "{stdout}");
    assert!((corrected / 0.27e-3 - 1.0).abs() < 0.001, "{stdout}");
    // No length, a bad length, no dataset.
    assert!(
        !floor(&["calibrate", "--check-scale", &dir.join("drive")])
            .status
            .success()
    );
    let out = floor(&[
        "calibrate",
        "--check-scale",
        &dir.join("drive"),
        "--length=-1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("'--length <LENGTH>'") && stderr.contains("greater than 0"),
        "{stderr}"
    );
    assert_eq!(out.status.code(), Some(2), "a bad value is a usage error");
    let out = floor(&[
        "calibrate",
        "--check-scale",
        &dir.join("nothing"),
        "--length",
        "1",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing"));
}
