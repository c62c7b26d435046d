//! Calibration (feature `opencv`) on chessboard frames rendered through a known lens: the
//! corners where floor-graph's camera model puts them, the lens and the mount recovered, and
//! bad input refused.
#![cfg(feature = "opencv")]

use std::path::{Path, PathBuf};

use floor_graph::{Camera, Lens, Mount};
use floor_io::calib::{self, Board, CalibrateOptions, View};
use floor_io::synth::{CameraSim, Chessboard, ProceduralFloor, TextureKind, calibration_views};
use floor_io::{DataError, GrayImage, Pose2};
use rand_core::SeedableRng;

const W: u32 = 404;
const H: u32 = 304;
const HEIGHT: f64 = 485.0 * 0.27e-3;

fn lens() -> Lens {
    Lens {
        k1: -0.04,
        k2: 0.01,
        ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    }
}

fn board() -> Chessboard {
    Chessboard::new([9, 6], 0.008, [0.1, 0.1]).unwrap()
}

fn sim(lens: Lens, mount: Mount, read_noise: f64) -> CameraSim {
    let mut sim = CameraSim::new(Camera::ideal(W, H, mount.height / lens.fx));
    sim.camera.optics = Some((lens, mount));
    sim.effects.read_noise = read_noise;
    sim
}

fn render(floor: &dyn floor_io::synth::Floor, mount: Mount, pose: &Pose2, seed: u64) -> GrayImage {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    sim(lens(), mount, 0.01)
        .render(floor, pose, &mut rng)
        .unwrap()
}

fn camera(mount: Mount) -> Camera {
    Camera::real(W, H, lens(), mount).unwrap()
}

fn cv_board() -> Board {
    Board::new([9, 6], 0.008).unwrap()
}

/// `n` calibration frames, 15 to 35 degrees of tilt.
fn views(n: usize, seed: u64) -> Vec<View> {
    let b = board();
    calibration_views(&b, (W, H), &lens(), HEIGHT, [15.0, 35.0], n, seed)
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, (mount, pose))| {
            let img = render(&b, *mount, pose, seed + i as u64);
            View {
                path: PathBuf::from(format!("view{i}.png")),
                corners: calib::find_corners(&img, &cv_board())
                    .unwrap()
                    .unwrap_or_else(|| panic!("no board in view {i} ({mount:?}, {pose:?})")),
            }
        })
        .collect()
}

#[test]
fn corners_are_found_where_the_camera_model_puts_them() {
    let b = board();
    let (mount, pose) =
        calibration_views(&b, (W, H), &lens(), HEIGHT, [25.0, 30.0], 1, 4).unwrap()[0];
    let cam = camera(mount);
    assert!(b.in_view(&cam, &pose, 2.0));
    let truth = b.project(&cam, &pose).unwrap();
    let found = calib::find_corners(&render(&b, mount, &pose, 1), &cv_board())
        .unwrap()
        .expect("the board is found");
    assert_eq!(found.len(), 54);
    // OpenCV may number the board from either end: compare each corner with the nearest
    // true one.
    let mut worst: f64 = 0.0;
    for p in &found {
        let d = truth
            .iter()
            .map(|q| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(f64::MAX, f64::min);
        worst = worst.max(d);
    }
    eprintln!("worst corner {worst} px from the model's");
    assert!(worst < 0.25, "worst corner {worst} px from the model's");
}

#[test]
fn calibration_recovers_a_known_lens() {
    let v = views(12, 7);
    let cal = calib::calibrate(&v, (W, H), &cv_board(), &CalibrateOptions::default()).unwrap();
    let l = cal.lens;
    let truth = lens();
    eprintln!("{l:?} rms {} px, sigma {:?}", cal.rms_px, cal.sigma);
    assert!(cal.rms_px < 0.1, "rms {} px", cal.rms_px);
    assert_eq!(cal.per_view_px.len(), 12);
    assert!((l.fx / truth.fx - 1.0).abs() < 0.005, "fx {}", l.fx);
    assert!((l.fy / truth.fy - 1.0).abs() < 0.005, "fy {}", l.fy);
    assert!((l.cx - truth.cx).abs() < 1.5, "cx {}", l.cx);
    assert!((l.cy - truth.cy).abs() < 1.5, "cy {}", l.cy);
    assert!((l.k1 - truth.k1).abs() < 0.01, "k1 {}", l.k1);
    // Where it matters: the distortion at the image's edge, in pixels.
    let edge = [(0.0 - truth.cx) / truth.fx, (0.0 - truth.cy) / truth.fy];
    let (a, b) = (truth.distort(edge), l.distort(edge));
    let px = ((a[0] - b[0]) * truth.fx).hypot((a[1] - b[1]) * truth.fy);
    assert!(px < 0.5, "corner distortion off by {px} px");
}

#[test]
fn the_mount_is_recovered_from_a_floor_frame() {
    let b = board();
    // Roll and pitch differ in size and sign, so a swap or a sign error shows.
    let mount = Mount {
        height: HEIGHT,
        roll: 0.05,
        pitch: -0.03,
    };
    let cam = camera(mount);
    let pose = b.pose_for(&cam, [201.5, 151.5], 0.3).unwrap();
    // The board fills most of a level camera's view; a smaller one fits.
    let b = if b.in_view(&cam, &pose, 2.0) {
        b
    } else {
        Chessboard::new([9, 6], 0.007, [0.1, 0.1]).unwrap()
    };
    let pose = b.pose_for(&cam, [201.5, 151.5], 0.3).unwrap();
    assert!(b.in_view(&cam, &pose, 2.0));
    let img = render(&b, mount, &pose, 3);
    let cvb = Board::new([9, 6], b.square).unwrap();
    let got = calib::floor_mount(Path::new("floor.png"), &img, &lens(), &cvb, 0.0).unwrap();
    eprintln!("{got:?}");
    assert!(got.rms_px < 0.1, "{got:?}");
    assert!((got.mount.height - HEIGHT).abs() < 0.3e-3, "{got:?}");
    assert!(
        (got.mount.roll - mount.roll).abs() < 0.2f64.to_radians(),
        "{got:?}"
    );
    assert!(
        (got.mount.pitch - mount.pitch).abs() < 0.2f64.to_radians(),
        "{got:?}"
    );
    // The recovered camera maps every pixel to the floor where the true one does (a sign
    // or axis mix-up in the conversion would move the image corners by millimetres).
    let recovered = Camera::real(W, H, lens(), got.mount).unwrap();
    for uv in [
        [0.0, 0.0],
        [403.0, 0.0],
        [0.0, 303.0],
        [403.0, 303.0],
        [201.5, 151.5],
    ] {
        let (p, q) = (
            cam.pixel_to_floor(uv).unwrap(),
            recovered.pixel_to_floor(uv).unwrap(),
        );
        let d = (p[0] - q[0]).hypot(p[1] - q[1]);
        assert!(d < 0.2e-3, "pixel {uv:?}: {d} m apart");
    }
    // A board 2 mm thick: the camera is 2 mm higher above the floor.
    let thick = calib::floor_mount(Path::new("floor.png"), &img, &lens(), &cvb, 0.002).unwrap();
    assert!((thick.mount.height - got.mount.height - 0.002).abs() < 1e-12);
}

#[test]
fn bad_input_is_refused() {
    let b = board();
    let mount = Mount {
        height: HEIGHT,
        roll: 0.3,
        pitch: 0.1,
    };
    let cam = camera(mount);
    let pose = b.pose_for(&cam, [201.5, 151.5], 1.0).unwrap();
    let img = render(&b, mount, &pose, 5);
    // The wrong board size (6x9 is the same board turned, and is found).
    for corners in [[8, 6], [9, 7], [7, 5]] {
        let wrong = Board::new(corners, 0.008).unwrap();
        assert_eq!(
            calib::find_corners(&img, &wrong).unwrap(),
            None,
            "{corners:?}"
        );
    }
    // No board at all.
    let floor = ProceduralFloor::new(TextureKind::Concrete, 3, 0.135e-3).unwrap();
    let bare = render(&floor, mount, &pose, 6);
    assert_eq!(calib::find_corners(&bare, &cv_board()).unwrap(), None);
    let e =
        calib::floor_mount(Path::new("bare.png"), &bare, &lens(), &cv_board(), 0.0).unwrap_err();
    assert!(matches!(e, DataError::Calibration { .. }), "{e}");
    assert!(e.to_string().contains("bare.png"), "{e}");
    // Too few frames.
    let e = calib::calibrate(
        &views(3, 9),
        (W, H),
        &cv_board(),
        &CalibrateOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 5"), "{e}");
    // A frame with the wrong number of corners.
    let mut v = views(5, 11);
    v[2].corners.pop();
    let e = calib::calibrate(&v, (W, H), &cv_board(), &CalibrateOptions::default()).unwrap_err();
    assert!(e.to_string().contains("view2.png"), "{e}");
    assert!(Board::new([2, 6], 0.008).is_err());
    assert!(Board::new([9, 6], -1.0).is_err());
}
