//! Procedural floors, the photo floor, the camera simulator's effects, and the paths.

use std::f64::consts::PI;

use floor_io::synth::path::{self, Area, PAPER_DENSITY};
use floor_io::synth::{CameraSim, Floor, Motion, PhotoFloor, ProceduralFloor, TILE, TextureKind};
use floor_io::{Camera, DataError, GrayImage, Pose2};

const HALF: Camera = Camera::HALF;

fn floor(kind: TextureKind, seed: u64) -> ProceduralFloor {
    ProceduralFloor::new(kind, seed, HALF.metres_per_pixel / 2.0).unwrap()
}

fn rng(seed: u64) -> rand_pcg::Pcg64 {
    rand_pcg::Pcg64::new(u128::from(seed), 0xa02b_dbf7_bb3c_0a7a)
}

/// Mean squared central-difference gradient, DN^2.
fn gradient_energy(img: &GrayImage) -> f64 {
    let (w, h) = img.dimensions();
    let mut sum = 0.0;
    let mut n = 0.0;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let p = |x: u32, y: u32| f64::from(img.get_pixel(x, y).0[0]);
            let gx = 0.5 * (p(x + 1, y) - p(x - 1, y));
            let gy = 0.5 * (p(x, y + 1) - p(x, y - 1));
            sum += gx * gx + gy * gy;
            n += 1.0;
        }
    }
    sum / n
}

fn mean(img: &GrayImage) -> f64 {
    img.as_raw().iter().map(|&v| f64::from(v)).sum::<f64>() / img.as_raw().len() as f64
}

fn window(f: &dyn Floor, ix0: i64, iy0: i64, w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0f32; w * h];
    f.read_texels(ix0, iy0, w, h, &mut out).unwrap();
    out
}

#[test]
fn floors_are_deterministic_and_seeded() {
    let a = floor(TextureKind::Concrete, 5);
    let b = floor(TextureKind::Concrete, 5).with_cache_bytes(1);
    // b is read far away first and keeps one tile only: the order of making does not matter.
    let _ = window(&b, 10_000, -7_000, 3, 3);
    let wa = window(&a, -300, 200, 600, 40);
    let wb = window(&b, -300, 200, 600, 40);
    assert_eq!(wa, wb);
    let wc = window(&floor(TextureKind::Concrete, 6), -300, 200, 600, 40);
    let differ = wa
        .iter()
        .zip(&wc)
        .filter(|(x, y)| (*x - *y).abs() > 0.01)
        .count();
    assert!(differ > wa.len() / 2, "{differ}");
    assert!(wa.iter().all(|v| (0.0..=1.0).contains(v)));
}

#[test]
fn tiles_join_without_seams() {
    for kind in TextureKind::ALL {
        let f = floor(kind, 9);
        let t = TILE as i64;
        let w = window(&f, 0, 0, 2 * TILE, 2 * TILE);
        let step = |x: usize| -> f64 {
            (0..2 * TILE)
                .map(|y| f64::from((w[y * 2 * TILE + x + 1] - w[y * 2 * TILE + x]).abs()))
                .sum::<f64>()
        };
        let seam = step(TILE - 1);
        let inside: f64 = (1..t as usize - 2).step_by(7).map(step).sum::<f64>()
            / (1..t as usize - 2).step_by(7).count() as f64;
        let ratio = seam / inside;
        assert!((0.6..1.6).contains(&ratio), "{kind}: seam/inside = {ratio}");
    }
}

/// Extrema of a difference of Gaussians, a cheap stand-in for SIFT's detector.
fn dog_extrema(img: &GrayImage) -> usize {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let src: Vec<f64> = img.as_raw().iter().map(|&v| f64::from(v)).collect();
    let blur = |sigma: f64| {
        let r = (3.0 * sigma).ceil() as isize;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-((i * i) as f64) / (2.0 * sigma * sigma)).exp())
            .collect();
        let s: f64 = k.iter().sum();
        let mut tmp = vec![0.0; w * h];
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                tmp[y * w + x] = k
                    .iter()
                    .enumerate()
                    .map(|(i, kv)| {
                        src[y * w + (x as isize + i as isize - r).clamp(0, w as isize - 1) as usize]
                            * kv
                    })
                    .sum::<f64>()
                    / s;
            }
        }
        for y in 0..h {
            for x in 0..w {
                out[y * w + x] = k
                    .iter()
                    .enumerate()
                    .map(|(i, kv)| {
                        tmp[(y as isize + i as isize - r).clamp(0, h as isize - 1) as usize * w + x]
                            * kv
                    })
                    .sum::<f64>()
                    / s;
            }
        }
        out
    };
    let (a, b) = (blur(1.6), blur(2.0));
    let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
    let mut n = 0;
    for y in 8..h - 8 {
        for x in 8..w - 8 {
            let v = d[y * w + x];
            if v.abs() < 3.0 {
                continue;
            }
            let nb = [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ];
            let all = nb.iter().all(|(dx, dy)| {
                let o = d[(y as isize + dy) as usize * w + (x as isize + dx) as usize];
                if v > 0.0 { v > o } else { v < o }
            });
            if all {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn every_kind_is_rich_in_blobs_at_any_yaw() {
    let sim = CameraSim::new(HALF);
    for kind in TextureKind::ALL {
        let f = floor(kind, 3);
        let a = sim
            .render(&f, &Pose2::new(0.05, 0.02, 0.0), &mut rng(1))
            .unwrap();
        let b = sim
            .render(&f, &Pose2::new(0.05, 0.02, PI / 4.0), &mut rng(1))
            .unwrap();
        let c = sim
            .render(&f, &Pose2::new(0.05, 0.02, 2.0), &mut rng(1))
            .unwrap();
        let (ea, eb, ec) = (
            gradient_energy(&a),
            gradient_energy(&b),
            gradient_energy(&c),
        );
        let blobs = dog_extrema(&a);
        println!(
            "{kind}: mean {:.1} DN, gradient energy {ea:.1} / {eb:.1} / {ec:.1} DN^2, {blobs} DoG extrema",
            mean(&a)
        );
        // Same sharpness at every yaw: no direction-dependent blur or aliasing.
        assert!(
            (eb / ea - 1.0).abs() < 0.1 && (ec / ea - 1.0).abs() < 0.1,
            "{kind}: {ea} {eb} {ec}"
        );
        assert!(blobs > 500, "{kind}: {blobs} DoG extrema");
        // Varied tones.
        let (lo, hi) = a
            .as_raw()
            .iter()
            .fold((255u8, 0u8), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(hi - lo > 100, "{kind}: tones {lo}..{hi}");
    }
}

#[test]
fn effects_change_what_they_should() {
    let f = floor(TextureKind::Epoxy, 4);
    let pose = Pose2::new(0.0, 0.0, 0.3);
    let clean = CameraSim::new(HALF).render(&f, &pose, &mut rng(1)).unwrap();
    let e0 = gradient_energy(&clean);

    let mut sim = CameraSim::new(HALF);
    sim.effects.defocus_sigma_px = 2.0;
    let blurred = sim.render(&f, &pose, &mut rng(1)).unwrap();
    assert!(gradient_energy(&blurred) < 0.5 * e0);
    assert!((mean(&blurred) - mean(&clean)).abs() < 1.0);

    let mut sim = CameraSim::new(HALF);
    sim.effects.read_noise = 0.02;
    sim.effects.shot_noise = 1e-4;
    let n1 = sim.render(&f, &pose, &mut rng(1)).unwrap();
    let n1b = sim.render(&f, &pose, &mut rng(1)).unwrap();
    let n2 = sim.render(&f, &pose, &mut rng(2)).unwrap();
    assert_eq!(n1, n1b);
    assert_ne!(n1, n2);
    let diff: f64 = n1
        .as_raw()
        .iter()
        .zip(clean.as_raw())
        .map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2))
        .sum::<f64>()
        / n1.as_raw().len() as f64;
    // Read noise alone is 5.1 DN; shot noise adds about 1.9 DN at mid grey.
    assert!(
        (4.5..7.0).contains(&diff.sqrt()),
        "noise {} DN",
        diff.sqrt()
    );

    let mut sim = CameraSim::new(HALF);
    sim.effects.gain = 0.5;
    sim.effects.offset = 0.1;
    let g = sim.render(&f, &pose, &mut rng(1)).unwrap();
    assert!((mean(&g) - (0.5 * mean(&clean) + 25.5)).abs() < 1.0);

    let mut sim = CameraSim::new(HALF);
    sim.effects.vignetting = 0.5;
    let v = sim.render(&f, &pose, &mut rng(1)).unwrap();
    let corner = |img: &GrayImage| {
        (0..20)
            .flat_map(|y| (0..20).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(img.get_pixel(x, y).0[0]))
            .sum::<f64>()
    };
    let ratio = corner(&v) / corner(&clean);
    assert!((0.45..0.6).contains(&ratio), "corner ratio {ratio}");

    let mut sim = CameraSim::new(HALF);
    sim.effects.motion = Some(Motion {
        velocity: [1.0, 0.0],
        yaw_rate: 0.0,
        exposure: 2e-3,
    });
    let m = sim.render(&f, &pose, &mut rng(1)).unwrap();
    assert!(gradient_energy(&m) < 0.7 * e0);

    let mut sim = CameraSim::new(HALF);
    sim.effects.vignetting = 2.0;
    assert!(matches!(
        sim.render(&f, &pose, &mut rng(1)),
        Err(DataError::InvalidArgument { .. })
    ));
    assert!(
        CameraSim::new(HALF)
            .render(
                &f,
                &Pose2 {
                    x: f64::NAN,
                    y: 0.0,
                    yaw: 0.0
                },
                &mut rng(1)
            )
            .is_err()
    );
}

#[test]
fn photo_floor_follows_the_pixel_convention() {
    // A smooth photo, 0.5 mm per pixel; camera at the same scale, yaw 0, centred on a texel.
    let photo = GrayImage::from_fn(300, 200, |x, y| {
        let v = 128.0 + 60.0 * (f64::from(x) * 0.07).sin() + 50.0 * (f64::from(y) * 0.05).cos();
        image::Luma([v.round() as u8])
    });
    let f = PhotoFloor::from_image(&photo, 0.5e-3).unwrap();
    let cam = Camera::ideal(41, 31, 0.5e-3);
    // Centre pixel (20, 15) at photo pixel (150, 100): world ((150.5) t, (200 - 1 - 100 + 0.5) t).
    let pose = Pose2::new(150.5 * 0.5e-3, 99.5 * 0.5e-3, 0.0);
    let img = CameraSim::new(cam).render(&f, &pose, &mut rng(1)).unwrap();
    let mut worst = 0i32;
    for v in 0..31 {
        for u in 0..41 {
            let want = i32::from(photo.get_pixel(130 + u, 85 + v).0[0]);
            worst = worst.max((i32::from(img.get_pixel(u, v).0[0]) - want).abs());
        }
    }
    // Box-integrating the bilinear surface blurs slightly; the geometry is exact.
    assert!(worst <= 3, "worst {worst} DN");
    // Refusing a photo too small for the area, and rendering off the photo.
    let e = f.check_covers([0.0, 0.0, 0.2, 0.2], &cam).unwrap_err();
    assert!(matches!(e, DataError::FloorTooSmall { .. }), "{e}");
    f.check_covers([0.05, 0.03, 0.1, 0.07], &cam).unwrap();
    let off = CameraSim::new(cam).render(&f, &Pose2::new(0.0, 0.0, 0.0), &mut rng(1));
    assert!(matches!(off, Err(DataError::FloorTooSmall { .. })));
}

#[test]
fn zigzag_at_the_papers_density() {
    let area = Area::from_size(1.0, 1.0);
    let poses = path::zigzag(&area, path::spacing_for_density(PAPER_DENSITY)).unwrap();
    assert_eq!(poses.len(), 47 * 47);
    assert!(
        poses
            .iter()
            .all(|p| (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y))
    );
    // Along a row, then back.
    assert!((poses[1].x - poses[0].x - 1.0 / 47.0).abs() < 1e-12 && poses[0].yaw == 0.0);
    assert!((poses[47].x - poses[46].x).abs() < 1e-12 && (poses[47].yaw.abs() - PI).abs() < 1e-12);
    assert!(path::zigzag(&area, 0.0).is_err());
    assert!(path::zigzag(&Area::from_size(-1.0, 1.0), 0.1).is_err());
}

#[test]
fn random_queries_and_smooth_trajectories() {
    let area = Area {
        x0: 0.2,
        y0: -0.1,
        x1: 0.5,
        y1: 0.3,
    };
    let q = path::random_poses(&area, 500, &mut rng(3)).unwrap();
    assert!(q.iter().all(|p| p.x >= 0.2
        && p.x < 0.5
        && p.y >= -0.1
        && p.y < 0.3
        && (-PI..PI).contains(&p.yaw)));
    assert!(q.iter().any(|p| p.yaw < -2.5) && q.iter().any(|p| p.yaw > 2.5));
    assert_eq!(q, path::random_poses(&area, 500, &mut rng(3)).unwrap());

    let (rate, speed) = (60.0, 0.5);
    let t = path::smooth_trajectory(&area, 4.0, rate, speed, &mut rng(4)).unwrap();
    assert_eq!(t.len(), 241);
    // Turning radius 0.03 m here: never more than a turning diameter outside.
    assert!(
        t.iter()
            .all(|(_, p)| p.x > 0.14 && p.x < 0.56 && p.y > -0.16 && p.y < 0.36)
    );
    for (i, w) in t.windows(2).enumerate() {
        let (a, b) = (w[0].1, w[1].1);
        assert!((w[1].0 - (i + 1) as f64 / rate).abs() < 1e-12);
        let d = (b.x - a.x).hypot(b.y - a.y);
        assert!(
            (d - speed / rate).abs() < 0.1 * speed / rate,
            "step {i}: {d}"
        );
        let turn = floor_io::wrap_angle(b.yaw - a.yaw).abs();
        assert!(turn < 0.3, "step {i}: turn {turn}");
        // Yaw is the direction of travel.
        let heading = (b.y - a.y).atan2(b.x - a.x);
        assert!(floor_io::wrap_angle(heading - a.yaw).abs() < 0.3);
    }
}

#[test]
fn path_motion_follows_rows_and_skips_turns() {
    let poses = path::zigzag(&Area::from_size(0.1, 0.04), 0.02).unwrap();
    let frames: Vec<(f64, Pose2)> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| (i as f64 / 50.0, *p))
        .collect();
    let m = floor_io::synth::path_motion(&frames, 1e-3);
    // 5 per row at 0.02 m, 50 Hz: 1 m/s along +x on row 0, along -x on row 1, no turning.
    for (i, mi) in m.iter().enumerate() {
        let mi = mi.unwrap();
        let vx = if i < 5 { 1.0 } else { -1.0 };
        assert!(
            (mi.velocity[0] - vx).abs() < 1e-9 && mi.velocity[1].abs() < 1e-9,
            "{i}: {mi:?}"
        );
        assert!(mi.yaw_rate.abs() < 1e-9 && mi.exposure == 1e-3);
    }
    assert!(
        floor_io::synth::path_motion(&frames, 0.0)
            .iter()
            .all(Option::is_none)
    );
}

#[test]
fn the_papers_test_drive_crosses_the_area_both_ways() {
    let area = Area::from_size(1.0, 0.5);
    let poses = path::paper_test_drive(&area, 5, 1001).unwrap();
    assert_eq!(poses.len(), 1001);
    // Inside the area, evenly spaced (the corners cut a step short, never longer).
    let steps: Vec<f64> = poses
        .windows(2)
        .map(|p| (p[1].x - p[0].x).hypot(p[1].y - p[0].y))
        .collect();
    let longest = steps.iter().copied().fold(0.0, f64::max);
    let total = 5.0 * 1.0 + 4.0 * 0.1 + 0.94f64.hypot(0.43) + 5.0 * 0.5 + 4.0 * 0.2;
    assert!((longest - total / 1000.0).abs() < 1e-9, "{longest}");
    for p in &poses {
        assert!(
            (0.0..=1.0).contains(&p.x) && (0.0..=0.5).contains(&p.y),
            "{p:?}"
        );
    }
    // The first half runs along x (yaw 0 or pi), the last frames along y.
    assert!(poses[1].yaw.abs() < 1e-12);
    let last = poses[1000].yaw.abs();
    assert!((last - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{last}");
    // No lane on a mapping grid row: lanes at 0.3/5, 1.3/5, ... of the side.
    assert!((poses[0].y - 0.03).abs() < 1e-12);
    assert!(path::paper_test_drive(&area, 0, 10).is_err());
    assert!(path::paper_test_drive(&area, 5, 0).is_err());
}
