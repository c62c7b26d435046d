//! Per-frame capture effects, their exact ground truth, and floors changed between mapping
//! and query.

mod temp_dir;

use floor_graph::{Camera, Lens, Mount};
use floor_io::synth::{
    AlteredFloor, CameraSim, Capture, Change, Floor, FrameCapture, ProceduralFloor, TextureKind,
    captured_truth, default_optics, frame_seed, render_dataset,
};
use floor_io::{DataError, Dataset, GrayImage, Pose2};
use rand_core::SeedableRng;

const HALF: Camera = Camera::HALF;

fn asphalt() -> ProceduralFloor {
    ProceduralFloor::new(TextureKind::Asphalt, 3, HALF.metres_per_pixel / 2.0).unwrap()
}

fn rng(seed: u64) -> rand_pcg::Pcg64 {
    rand_pcg::Pcg64::seed_from_u64(seed)
}

/// A uniform floor of brightness `value`, with bright Gaussian dots (sigma 0.5 mm).
struct Dots {
    value: f32,
    dots: Vec<[f64; 2]>,
}

impl Floor for Dots {
    fn texel_size(&self) -> f64 {
        HALF.metres_per_pixel / 2.0
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        None
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        let t = self.texel_size();
        let k = -0.5 / (0.5e-3f64).powi(2);
        for (r, row) in out.chunks_mut(w).take(h).enumerate() {
            let y = (iy0 as f64 + r as f64 + 0.5) * t;
            for (c, v) in row.iter_mut().enumerate() {
                let x = (ix0 as f64 + c as f64 + 0.5) * t;
                let dot: f64 = self
                    .dots
                    .iter()
                    .map(|d| (k * ((x - d[0]).powi(2) + (y - d[1]).powi(2))).exp())
                    .sum();
                *v = self.value + 0.8 * dot as f32;
            }
        }
        Ok(())
    }
}

/// The intensity-weighted centroid above the background of the `r`-pixel window around `at`.
fn centroid(img: &GrayImage, at: [f64; 2], r: i64) -> [f64; 2] {
    let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
    for v in at[1] as i64 - r..=at[1] as i64 + r {
        for u in at[0] as i64 - r..=at[0] as i64 + r {
            let x = (f64::from(img.get_pixel(u as u32, v as u32).0[0]) - 26.0).max(0.0);
            s += x;
            su += x * u as f64;
            sv += x * v as f64;
        }
    }
    [su / s, sv / s]
}

fn mean_abs_diff(a: &GrayImage, b: &GrayImage) -> f64 {
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs())
        .sum::<f64>()
        / a.as_raw().len() as f64
}

fn mean_cols(img: &GrayImage, cols: std::ops::Range<u32>) -> f64 {
    let mut s = 0.0;
    let mut n = 0.0;
    for y in 0..img.height() {
        for x in cols.clone() {
            s += f64::from(img.get_pixel(x, y).0[0]);
            n += 1.0;
        }
    }
    s / n
}

/// Mean squared central difference along `u` and along `v`, DN^2.
fn directional_energy(img: &GrayImage) -> (f64, f64) {
    let (w, h) = img.dimensions();
    let p = |x: u32, y: u32| f64::from(img.get_pixel(x, y).0[0]);
    let (mut eu, mut ev, mut n) = (0.0, 0.0, 0.0);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            eu += (0.5 * (p(x + 1, y) - p(x - 1, y))).powi(2);
            ev += (0.5 * (p(x, y + 1) - p(x, y - 1))).powi(2);
            n += 1.0;
        }
    }
    (eu / n, ev / n)
}

#[test]
fn no_capture_reproduces_todays_frames_byte_for_byte() {
    let f = asphalt();
    let pose = Pose2::new(0.01, -0.02, 0.7);
    let lens = Lens {
        k1: -0.04,
        p1: 2e-4,
        ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
    };
    let mount = Mount {
        height: 485.0 * HALF.metres_per_pixel,
        roll: 0.01,
        pitch: 0.0,
    };
    for optics in [None, Some((lens, mount))] {
        let mut sim = CameraSim::new(HALF);
        sim.camera.optics = optics;
        sim.effects.read_noise = 0.01;
        let today = sim.render(&f, &pose, &mut rng(5)).unwrap();
        // Zero ranges draw a frame capture that changes nothing, whatever the seed.
        let none = Capture::NONE.draw(9, 4, HALF.width, HALF.height);
        assert!(!none.is_geometric() && none.debris == 0.0 && none.jpeg_quality.is_none());
        let (img, truth) = sim.render_captured(&f, &pose, &none, &mut rng(5)).unwrap();
        assert_eq!(img, today);
        assert_eq!(truth, pose);
        let (img, truth) = sim
            .render_captured(&f, &pose, &FrameCapture::NONE, &mut rng(5))
            .unwrap();
        assert_eq!(img, today);
        assert_eq!(truth, pose);
    }
    // The dataset renderer with no capture writes what `render` gives with the frame seed.
    let dir = temp_dir::TempDir::new("capture-none");
    let mut sim = CameraSim::new(HALF);
    sim.effects.read_noise = 0.01;
    let frames = [(0.0, pose), (0.1, Pose2::new(0.02, 0.0, -1.0))];
    let set = render_dataset(dir.path(), &sim, &f, &frames, Pose2::IDENTITY, 11, &|| {}).unwrap();
    for (i, (_, p)) in frames.iter().enumerate() {
        let mut r = rand_pcg::Pcg64::seed_from_u64(frame_seed(11, i));
        assert_eq!(
            set.load_image(i).unwrap(),
            sim.render(&f, p, &mut r).unwrap()
        );
        assert_eq!(set.camera_pose(i).unwrap(), *p);
    }
}

#[test]
fn draws_are_deterministic_within_their_ranges() {
    let c: Capture = "tilt=1.5,height=0.02,blur=5,gradient=0.35,hotspot=0.2,jpeg=55-95,debris=0.15"
        .parse()
        .unwrap();
    let a = c.draw(3, 17, 404, 304);
    assert_eq!(a, c.draw(3, 17, 404, 304));
    assert_ne!(a, c.draw(3, 18, 404, 304));
    assert_ne!(a, c.draw(4, 17, 404, 304));
    let (mut roll, mut height, mut blur, mut q) = (0f64, 0f64, 0f64, (100u8, 0u8));
    for i in 0..2000 {
        let d = c.draw(1, i, 404, 304);
        assert!(d.roll.abs() <= 1.5f64.to_radians() && d.pitch.abs() <= 1.5f64.to_radians());
        assert!(d.height_change.abs() <= 0.02 && d.gradient.abs() <= 0.35);
        assert!(d.spot_peak <= 0.2 && d.debris <= 0.15);
        let len = d.blur[0].hypot(d.blur[1]);
        assert!(len <= 5.0 + 1e-12);
        let quality = d.jpeg_quality.unwrap();
        assert!((55..=95).contains(&quality));
        roll = roll.max(d.roll.abs());
        height = height.max(d.height_change.abs());
        blur = blur.max(len);
        q = (q.0.min(quality), q.1.max(quality));
    }
    // The ranges are used to their ends.
    assert!(roll > 0.98 * 1.5f64.to_radians() && height > 0.0196 && blur > 4.9);
    assert_eq!(q, (55, 95));
    // Turning one effect off leaves the others' draws alone.
    let no_blur = Capture { blur_px: 0.0, ..c }.draw(3, 17, 404, 304);
    assert_eq!((no_blur.roll, no_blur.debris_seed), (a.roll, a.debris_seed));
    assert_eq!(no_blur.blur, [0.0, 0.0]);
}

#[test]
fn each_effect_changes_the_image_as_intended() {
    let f = asphalt();
    let pose = Pose2::new(0.0, 0.0, 0.4);
    let sim = CameraSim::new(HALF);
    let render = |c: &FrameCapture| sim.render_captured(&f, &pose, c, &mut rng(1)).unwrap().0;
    let clean = render(&FrameCapture::NONE);
    let (eu0, ev0) = directional_energy(&clean);

    // Motion blur along u smooths along u much more than along v; deterministic.
    let blur = FrameCapture {
        blur: [5.0, 0.0],
        ..FrameCapture::NONE
    };
    let b = render(&blur);
    assert_eq!(b, render(&blur));
    let (eu, ev) = directional_energy(&b);
    assert!(
        eu < 0.45 * eu0 && ev / ev0 > 1.5 * eu / eu0,
        "{eu}/{eu0} {ev}/{ev0}"
    );
    // ... and along v the other way round.
    let (eu, ev) = directional_energy(&render(&FrameCapture {
        blur: [0.0, 5.0],
        ..FrameCapture::NONE
    }));
    assert!(
        ev < 0.45 * ev0 && eu / eu0 > 1.5 * ev / ev0,
        "{eu}/{eu0} {ev}/{ev0}"
    );

    // An illumination gradient of +-30 % along +u.
    let g = render(&FrameCapture {
        gradient: 0.3,
        gradient_dir: 0.0,
        ..FrameCapture::NONE
    });
    let ratio = |img: &GrayImage| mean_cols(img, 0..40) / mean_cols(img, 364..404);
    let expected = (1.0 - 0.3 * 0.9) / (1.0 + 0.3 * 0.9) * ratio(&clean);
    assert!(
        (ratio(&g) - expected).abs() < 0.02,
        "{} vs {expected}",
        ratio(&g)
    );

    // A hot spot brightens its centre by its peak and leaves the far corner alone.
    let h = render(&FrameCapture {
        spot_centre: [100.0, 80.0],
        spot_radius: 30.0,
        spot_peak: 0.3,
        ..FrameCapture::NONE
    });
    let at = |img: &GrayImage, x: u32, y: u32| f64::from(img.get_pixel(x, y).0[0]);
    let lift = at(&h, 100, 80) - at(&clean, 100, 80);
    assert!(
        (lift - 0.3 * 255.0).abs() < 3.0 || at(&h, 100, 80) == 255.0,
        "{lift}"
    );
    assert_eq!(at(&h, 400, 300), at(&clean, 400, 300));

    // JPEG: lower quality, larger change.
    let jpeg = |q| {
        render(&FrameCapture {
            jpeg_quality: Some(q),
            ..FrameCapture::NONE
        })
    };
    let (d55, d95) = (
        mean_abs_diff(&jpeg(55), &clean),
        mean_abs_diff(&jpeg(95), &clean),
    );
    assert!(d95 > 0.1 && d55 > 1.5 * d95 && d55 < 10.0, "{d55} {d95}");

    // Tilt and height change move the view.
    let t = render(&FrameCapture {
        roll: 1.5f64.to_radians(),
        height_change: 0.02,
        ..FrameCapture::NONE
    });
    assert!(mean_abs_diff(&t, &clean) > 5.0);
}

#[test]
fn debris_covers_the_drawn_fraction_of_the_view() {
    let grey = Dots {
        value: 0.5,
        dots: Vec::new(),
    };
    let sim = CameraSim::new(HALF);
    let pose = Pose2::IDENTITY;
    let clean = sim.render(&grey, &pose, &mut rng(1)).unwrap();
    for (seed, fraction) in [(1u64, 0.15), (2, 0.03), (3, 0.4)] {
        let c = FrameCapture {
            debris: fraction,
            debris_seed: seed,
            ..FrameCapture::NONE
        };
        let img = sim
            .render_captured(&grey, &pose, &c, &mut rng(1))
            .unwrap()
            .0;
        let covered = img
            .as_raw()
            .iter()
            .zip(clean.as_raw())
            .filter(|(a, b)| (f64::from(**a) - f64::from(**b)).abs() > 0.2 * 255.0)
            .count() as f64
            / img.as_raw().len() as f64;
        assert!(
            (covered - fraction).abs() < 0.1 * fraction + 0.003,
            "seed {seed}: {covered} of {fraction}"
        );
        assert_ne!(
            img,
            sim.render_captured(
                &grey,
                &pose,
                &FrameCapture {
                    debris_seed: seed + 10,
                    ..c
                },
                &mut rng(1)
            )
            .unwrap()
            .0
        );
    }
}

#[test]
fn a_tilted_raised_frame_sees_its_truth_at_the_image_centre() {
    let pose = Pose2::new(0.02, -0.01, 0.9);
    let sim = CameraSim::new(HALF);
    let c = FrameCapture {
        roll: 1.5f64.to_radians(),
        pitch: -1.2f64.to_radians(),
        height_change: 0.02,
        ..FrameCapture::NONE
    };
    let probe = Dots {
        value: 0.1,
        dots: Vec::new(),
    };
    let (_, truth) = sim.render_captured(&probe, &pose, &c, &mut rng(1)).unwrap();
    let moved = (truth.x - pose.x).hypot(truth.y - pose.y);
    // h tan(tilt): the reference pixel's floor point is millimetres from the nadir.
    assert!(moved > 2e-3 && moved < 5e-3, "{moved}");
    // Dots at the truth and 6 mm along its +x and +y axes.
    let dots = [[0.0, 0.0], [6e-3, 0.0], [0.0, 6e-3]].map(|p| truth.transform_point(p));
    let floor = Dots {
        value: 0.1,
        dots: dots.to_vec(),
    };
    let (img, _) = sim.render_captured(&floor, &pose, &c, &mut rng(1)).unwrap();
    let centre = HALF.centre();
    let at = centroid(&img, centre, 8);
    assert!(
        (at[0] - centre[0]).abs() < 0.05 && (at[1] - centre[1]).abs() < 0.05,
        "{at:?} vs {centre:?}"
    );
    let px = 6e-3 / HALF.metres_per_pixel;
    let ax = centroid(&img, [centre[0] + px, centre[1]], 8);
    let ay = centroid(&img, [centre[0], centre[1] - px], 8);
    // The truth's axes run along +u and -v (to 0.05 degrees).
    let ang_x = (ax[1] - at[1]).atan2(ax[0] - at[0]);
    let ang_y = (at[0] - ay[0]).atan2(at[1] - ay[1]);
    assert!(ang_x.abs().to_degrees() < 0.05, "{}", ang_x.to_degrees());
    assert!(ang_y.abs().to_degrees() < 0.05, "{}", ang_y.to_degrees());
    // The scale is 2 % smaller for a camera 2 % higher.
    let scale = (ax[0] - at[0]).hypot(ax[1] - at[1]) / px;
    assert!((scale - 1.0 / 1.02).abs() < 0.003, "{scale}");
}

#[test]
fn truth_is_the_floor_point_under_the_reference_pixel() {
    let pose = Pose2::new(-0.3, 0.2, -2.0);
    // A real nominal camera with distortion and a fixed tilt: its reference pixel is where
    // it sees the nadir, not the image centre.
    let lens = Lens {
        k1: -0.04,
        k2: 0.01,
        p1: 3e-4,
        p2: -2e-4,
        k3: 0.001,
        ..Lens::pinhole(485.0, 485.0, 200.0, 153.0)
    };
    let mount = Mount {
        height: 485.0 * HALF.metres_per_pixel,
        roll: 0.01,
        pitch: -0.008,
    };
    let nominal = Camera::real(HALF.width, HALF.height, lens, mount).unwrap();
    let (dl, dm) = default_optics(HALF.width, HALF.height, HALF.metres_per_pixel);
    let ideal = Camera::ideal(HALF.width, HALF.height, HALF.metres_per_pixel);
    for nominal in [nominal, ideal] {
        let (lens, mount) = nominal.optics.unwrap_or((dl, dm));
        // An unperturbed camera measures its pose.
        let same = Camera {
            optics: Some((lens, mount)),
            ..nominal
        };
        let t = captured_truth(&nominal, &same, &pose).unwrap();
        assert!(
            (t.x - pose.x).abs() < 1e-12 && (t.y - pose.y).abs() < 1e-12,
            "{t:?}"
        );
        assert!((t.yaw - pose.yaw).abs() < 1e-9, "{t:?}");
        let c = FrameCapture {
            roll: -0.02,
            pitch: 0.015,
            height_change: -0.018,
            ..FrameCapture::NONE
        };
        let perturbed = Camera {
            optics: Some((lens, c.mount(&mount))),
            ..nominal
        };
        let t = captured_truth(&nominal, &perturbed, &pose).unwrap();
        let reference = nominal.floor_to_pixel([0.0, 0.0]).unwrap();
        let seen = perturbed
            .floor_to_pixel(pose.inverse().transform_point([t.x, t.y]))
            .unwrap();
        assert!(
            (seen[0] - reference[0]).abs() < 1e-9 && (seen[1] - reference[1]).abs() < 1e-9,
            "{seen:?} vs {reference:?}"
        );
        // The level, distortion-free stand-in's reference pixel is the image centre.
        if nominal.optics.is_none() {
            assert_eq!(reference, HALF.centre());
        }
    }
}

#[test]
fn altered_floors_change_about_the_requested_fraction_the_same_way_every_read() {
    let base = asphalt();
    let altered = AlteredFloor {
        floor: &base,
        fraction: 0.1,
        seed: 5,
    };
    let share = altered.altered_share([0.0, 0.0, 0.4, 0.4]);
    assert!((share.total - 0.1).abs() < 0.02, "{share:?}");
    for part in [share.marks, share.dust, share.missing] {
        assert!(part > 0.01, "{share:?}");
    }
    assert!((share.marks + share.dust + share.missing - share.total).abs() < 1e-12);
    // The same texels from two overlapping windows, and twice.
    let read = |ix0: i64, iy0: i64, w: usize, h: usize| {
        let mut out = vec![0f32; w * h];
        altered.read_texels(ix0, iy0, w, h, &mut out).unwrap();
        out
    };
    let a = read(1000, 2000, 600, 400);
    assert_eq!(a, read(1000, 2000, 600, 400));
    let b = read(1300, 2100, 600, 400);
    for r in 0..300 {
        assert_eq!(
            a[(r + 100) * 600 + 300..(r + 101) * 600],
            b[r * 600..r * 600 + 300]
        );
    }
    // The texels that differ from the mapped floor are the changed ones.
    let (w, h) = (1500, 1500);
    let mut orig = vec![0f32; w * h];
    base.read_texels(0, 0, w, h, &mut orig).unwrap();
    let changed = read(0, 0, w, h);
    let t = base.texel_size();
    let (mut differ, mut inside, mut agree) = (0usize, 0usize, 0usize);
    for (k, (o, c)) in orig.iter().zip(&changed).enumerate() {
        let p = [((k % w) as f64 + 0.5) * t, ((k / w) as f64 + 0.5) * t];
        let is_changed = altered.change_at(p).is_some();
        let differs = (o - c).abs() > 1e-3;
        differ += usize::from(differs);
        inside += usize::from(is_changed);
        agree += usize::from(differs == is_changed);
    }
    let n = (w * h) as f64;
    assert!(agree as f64 / n > 0.99, "{agree} of {n}");
    assert!((inside as f64 / n - 0.1).abs() < 0.04, "{inside} {differ}");
    // No change at 0; an invalid fraction is refused.
    let none = AlteredFloor {
        fraction: 0.0,
        ..altered
    };
    let mut out = vec![0f32; 100];
    none.read_texels(0, 0, 10, 10, &mut out).unwrap();
    assert_eq!(out, orig_window(&base));
    assert!(none.change_at([0.01, 0.01]).is_none());
    let bad = AlteredFloor {
        fraction: 1.5,
        ..altered
    };
    assert!(bad.read_texels(0, 0, 10, 10, &mut out).is_err());
    assert!(matches!(
        AlteredFloor {
            fraction: 1.0,
            ..altered
        }
        .change_at([0.1, 0.1]),
        Some(Change::Marks | Change::Dust | Change::Missing)
    ));
}

fn orig_window(f: &dyn Floor) -> Vec<f32> {
    let mut out = vec![0f32; 100];
    f.read_texels(0, 0, 10, 10, &mut out).unwrap();
    out
}

#[test]
fn capture_specs_parse_and_refuse_clearly() {
    let c: Capture =
        "tilt=1.5, height=0.02,blur=5,gradient=0.35,hotspot=0.2,jpeg=55-95,debris=0.15"
            .parse()
            .unwrap();
    assert_eq!(c.tilt_deg, 1.5);
    assert_eq!(c.jpeg, Some((55, 95)));
    assert_eq!(c.to_string().parse::<Capture>().unwrap(), c);
    assert_eq!("none".parse::<Capture>().unwrap(), Capture::NONE);
    assert_eq!(Capture::NONE.to_string(), "none");
    assert_eq!("moderate".parse::<Capture>().unwrap(), Capture::MODERATE);
    let m: Capture = "moderate,blur=5,jpeg=off".parse().unwrap();
    assert_eq!(m.blur_px, 5.0);
    assert_eq!(m.jpeg, None);
    assert_eq!(m.tilt_deg, Capture::MODERATE.tilt_deg);
    assert_eq!("jpeg=70".parse::<Capture>().unwrap().jpeg, Some((70, 70)));
    for (spec, words) in [
        ("", &["empty"][..]),
        ("tilt=12", &["tilt", "[0, 10)"]),
        ("tilt=-1", &["tilt", "[0, 10)"]),
        ("height=0.3", &["height", "[0, 0.2)"]),
        ("blur=abc", &["blur", "pixels"]),
        ("gradient=nan", &["gradient"]),
        ("hotspot=2", &["hotspot", "[0, 1]"]),
        ("debris=0.95", &["debris", "[0, 0.9)"]),
        ("jpeg=0-50", &["jpeg", "1 <= LO <= HI <= 100"]),
        ("jpeg=90-80", &["jpeg", "1 <= LO <= HI <= 100"]),
        ("jpeg=300", &["jpeg"]),
        ("tint=3", &["\"tint\"", "tilt=DEG"]),
        ("gentle", &["\"gentle\"", "moderate"]),
    ] {
        let e = spec.parse::<Capture>().unwrap_err().to_string();
        for w in words {
            assert!(e.contains(w), "{spec:?}: {e}");
        }
    }
    assert!(
        Capture {
            tilt_deg: f64::INFINITY,
            ..Capture::NONE
        }
        .validate()
        .is_err()
    );
}

#[test]
fn a_captured_dataset_writes_the_truths() {
    let dir = temp_dir::TempDir::new("capture-set");
    let f = asphalt();
    let mut sim = CameraSim::new(HALF);
    sim.capture = "tilt=1.5,height=0.02,blur=3,jpeg=60-90".parse().unwrap();
    let frames: Vec<_> = (0..3)
        .map(|i| {
            (
                f64::from(i) * 0.1,
                Pose2::new(0.01 * f64::from(i), 0.0, 0.3),
                None,
            )
        })
        .collect();
    let render = |d: &std::path::Path| {
        floor_io::synth::render_captured_frames(
            d,
            &sim,
            &f,
            &frames,
            Pose2::IDENTITY,
            7,
            true,
            &|| {},
        )
        .unwrap()
    };
    let (set, truths) = render(dir.path());
    let again = temp_dir::TempDir::new("capture-set-again");
    let (set2, truths2) = render(again.path());
    assert_eq!(truths, truths2);
    let set = Dataset::open_map(set.root()).unwrap();
    // A level pinhole stand-in is the ideal camera: no lens in dataset.toml.
    assert!(set.meta().camera.optics.is_none());
    for (i, (_, p, _)) in frames.iter().enumerate() {
        assert_eq!(set.load_image(i).unwrap(), set2.load_image(i).unwrap());
        let t = set.camera_pose(i).unwrap();
        let moved = (t.x - p.x).hypot(t.y - p.y);
        assert!(moved > 1e-5 && moved < 5e-3, "{moved}");
        assert!((t.x - truths[i].x).abs() < 1e-6 && (t.y - truths[i].y).abs() < 1e-6);
    }
}
