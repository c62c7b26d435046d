//! The adjustment with per-frame camera perturbations, on synthetic correspondences made
//! with floor-graph's camera model: frames of a lawn-mower drive seen through a pinhole that
//! tilts and bobs from frame to frame, their truth the floor point under the image centre and
//! the local rotation there (as the simulator defines it).

use floor_graph::random::uniform_f64;
use floor_graph::{Camera, Lens, Mount, Pose2};
use floor_io::synth::captured_truth;
use floor_survey::adjust::{
    AdjustConfig, Anchor, CameraFreedom, Perturbation, Problem, adjust, link_rms_px,
};
use floor_survey::{Link, LinkKind, SurveyError};
use rand_core::RngCore;

const W: u32 = 404;
const H: u32 = 304;
const SCALE: f64 = 0.27e-3;
const FOCAL: f64 = 484.8;

/// A frame: where the camera is (its nadir), how it is tilted and raised, and its truth.
struct Frame {
    nadir: Pose2,
    nominal: Camera,
    perturbed: Camera,
    truth: Pose2,
}

impl Frame {
    fn new(nadir: Pose2, roll: f64, pitch: f64, height_change: f64) -> Self {
        let lens = Lens::pinhole(
            FOCAL,
            FOCAL,
            (f64::from(W) - 1.0) / 2.0,
            (f64::from(H) - 1.0) / 2.0,
        );
        let height = FOCAL * SCALE;
        let level = Mount {
            height,
            roll: 0.0,
            pitch: 0.0,
        };
        let nominal = Camera::real(W, H, lens, level).expect("nominal");
        let mount = Mount {
            height: height * (1.0 + height_change),
            roll,
            pitch,
        };
        let perturbed = Camera::real(W, H, lens, mount).expect("perturbed");
        let truth = captured_truth(&nominal, &perturbed, &nadir).expect("truth");
        Self {
            nadir,
            nominal,
            perturbed,
            truth,
        }
    }

    /// The map-frame floor point (metres) that rectified pixel offset `r` sees.
    fn floor(&self, r: [f64; 2]) -> Option<[f64; 2]> {
        let uv = self.nominal.floor_to_pixel([r[0] * SCALE, r[1] * SCALE])?;
        let q = self.perturbed.pixel_to_floor(uv)?;
        Some(self.nadir.transform_point(q))
    }

    /// The rectified pixel offset that sees map-frame floor point `p`.
    fn see(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let q = self.nadir.inverse().transform_point(p);
        let uv = self.perturbed.floor_to_pixel(q)?;
        let r = self.nominal.pixel_to_floor(uv)?;
        let r = [r[0] / SCALE, r[1] / SCALE];
        (r[0].abs() < 200.0 && r[1].abs() < 150.0).then_some(r)
    }

    /// Where the truth puts rectified point `r`: pixels from the true pose, in its frame.
    fn true_offset(&self, r: [f64; 2]) -> [f64; 2] {
        let p = self
            .truth
            .inverse()
            .transform_point(self.floor(r).expect("floor"));
        [p[0] / SCALE, p[1] / SCALE]
    }
}

/// A small deterministic generator: a 64-bit linear congruential one (Knuth's MMIX constants).
struct Lcg(u64);

impl RngCore for Lcg {
    fn next_u32(&mut self) -> u32 {
        self.next_u64() as u32
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand_core::impls::fill_bytes_via_next(self, dst);
    }
}

impl Lcg {
    /// Uniform in `[-1, 1)`.
    fn next(&mut self) -> f64 {
        uniform_f64(self, -1.0, 1.0)
    }
}

/// Three lanes of ten frames (10 mm apart, lanes 40 mm apart, the middle lane driven back),
/// each frame tilted by up to `tilt_deg` in roll and pitch and raised by up to `height`.
fn drive(tilt_deg: f64, height: f64, seed: u64) -> Vec<Frame> {
    let mut rng = Lcg(seed);
    let tilt = tilt_deg.to_radians();
    let mut frames = Vec::new();
    for lane in 0..3 {
        for k in 0..10 {
            let x = if lane % 2 == 0 { k } else { 9 - k } as f64 * 0.01;
            let yaw = if lane % 2 == 0 {
                0.0
            } else {
                std::f64::consts::PI
            } + 0.02 * rng.next();
            // The drive runs at 30 degrees to the map's x axis.
            let nadir = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_6).compose(&Pose2::new(
                x,
                lane as f64 * 0.04,
                yaw,
            ));
            frames.push(Frame::new(
                nadir,
                tilt * rng.next(),
                tilt * rng.next(),
                height * rng.next(),
            ));
        }
    }
    frames
}

/// Every pair of frames whose centres are within 60 mm, with a grid of correspondences
/// (every 16 px) plus `noise_px` of uniform noise on the `to` points.
fn links(frames: &[Frame], noise_px: f64) -> Vec<Link> {
    let mut rng = Lcg(99);
    let mut out = Vec::new();
    for i in 0..frames.len() {
        for j in i + 1..frames.len() {
            let (a, b) = (&frames[i].truth, &frames[j].truth);
            if (a.x - b.x).hypot(a.y - b.y) > 0.06 {
                continue;
            }
            let mut points = Vec::new();
            for gx in -12..=12 {
                for gy in -9..=9 {
                    let r = [16.0 * f64::from(gx), 16.0 * f64::from(gy)];
                    let Some(p) = frames[i].floor(r) else {
                        continue;
                    };
                    let Some(q) = frames[j].see(p) else { continue };
                    points.push([
                        r,
                        [q[0] + noise_px * rng.next(), q[1] + noise_px * rng.next()],
                    ]);
                }
            }
            if points.len() >= 20 {
                out.push(Link {
                    from: i,
                    to: j,
                    kind: LinkKind::Sequential,
                    relative: b.inverse().compose(a),
                    points,
                    fit_rms_px: 0.0,
                });
            }
        }
    }
    out
}

struct Solved {
    poses: Vec<Pose2>,
    perturbations: Vec<Perturbation>,
}

/// Adjusts from the nadirs (where a rigid registration would put the frames, give or take
/// the tilt's shift), with frame 0 as the origin at its truth when there are no anchors.
fn solve(
    frames: &[Frame],
    links: &[Link],
    anchors: &[usize],
    config: &AdjustConfig,
) -> Result<Solved, SurveyError> {
    let n = frames.len();
    let mut poses: Vec<Pose2> = frames.iter().map(|f| f.nadir).collect();
    poses[0] = frames[0].truth;
    let mut perturbations = vec![Perturbation::NONE; n];
    let active = vec![true; n];
    let use_link = vec![true; links.len()];
    let anchors: Vec<Anchor> = anchors
        .iter()
        .map(|&frame| Anchor {
            frame,
            pose: frames[frame].truth,
            sigma_xy: 1e-9,
            sigma_yaw: 1e-8,
        })
        .collect();
    let problem = Problem {
        scale: SCALE,
        focal_px: FOCAL,
        links,
        use_link: &use_link,
        active: &active,
        fixed: anchors.is_empty().then_some(0),
        anchors: &anchors,
        odometry: &[],
    };
    adjust(&mut poses, &mut perturbations, &problem, config)?;
    Ok(Solved {
        poses,
        perturbations,
    })
}

fn with(freedom: CameraFreedom) -> AdjustConfig {
    AdjustConfig {
        freedom,
        ..AdjustConfig::default()
    }
}

/// Position RMS against the truth after one similarity alignment (the survey's scale is the
/// frames' average height, which no image can tell), metres.
fn similarity_rms(frames: &[Frame], poses: &[Pose2]) -> f64 {
    let n = poses.len() as f64;
    let mean = |p: &mut dyn Iterator<Item = [f64; 2]>| {
        let s = p.fold([0.0, 0.0], |a, q| [a[0] + q[0], a[1] + q[1]]);
        [s[0] / n, s[1] / n]
    };
    let me = mean(&mut poses.iter().map(|p| [p.x, p.y]));
    let mt = mean(&mut frames.iter().map(|f| [f.truth.x, f.truth.y]));
    let pairs: Vec<([f64; 2], [f64; 2])> = poses
        .iter()
        .zip(frames)
        .map(|(p, f)| {
            (
                [p.x - me[0], p.y - me[1]],
                [f.truth.x - mt[0], f.truth.y - mt[1]],
            )
        })
        .collect();
    let (mut sxx, mut sxy, mut saa) = (0.0, 0.0, 0.0);
    for (a, b) in &pairs {
        sxx += a[0] * b[0] + a[1] * b[1];
        sxy += a[0] * b[1] - a[1] * b[0];
        saa += a[0] * a[0] + a[1] * a[1];
    }
    let (k, th) = (sxx.hypot(sxy) / saa, sxy.atan2(sxx));
    let (sn, c) = th.sin_cos();
    let sum: f64 = pairs
        .iter()
        .map(|(a, b)| {
            let q = [k * (c * a[0] - sn * a[1]), k * (sn * a[0] + c * a[1])];
            (q[0] - b[0]).powi(2) + (q[1] - b[1]).powi(2)
        })
        .sum();
    (sum / n).sqrt()
}

#[test]
fn tilted_frames_are_recovered_exactly_with_their_perturbations() {
    let frames = drive(1.5, 0.02, 7);
    let links = links(&frames, 0.0);
    // Four anchors fix the map frame completely (a homography has 8 degrees of freedom), so
    // the priors (made loose) are not needed for the gauge and bias nothing.
    let config = AdjustConfig {
        tilt_sigma_rad: 20f64.to_radians(),
        height_sigma: 0.5,
        ..with(CameraFreedom::Homography)
    };
    let s = solve(&frames, &links, &[0, 9, 20, 29], &config).expect("solve");
    let (mut pos, mut yaw, mut off) = (0.0f64, 0.0f64, 0.0f64);
    for (k, (p, f)) in s.poses.iter().zip(&frames).enumerate() {
        pos = pos.max((p.x - f.truth.x).hypot(p.y - f.truth.y));
        yaw = yaw.max((p.yaw - f.truth.yaw).abs());
        // The perturbation puts every rectified point where the truth has it.
        for r in [
            [-200.0, -150.0],
            [200.0, 150.0],
            [-200.0, 150.0],
            [120.0, -40.0],
        ] {
            let e = s.perturbations[k].apply(r).expect("apply");
            let t = f.true_offset(r);
            off = off.max((e[0] - t[0]).hypot(e[1] - t[1]));
        }
    }
    eprintln!("position {pos:e} m, yaw {yaw:e} rad, offsets {off:e} px");
    assert!(pos < 1e-8, "position off by up to {pos:e} m");
    assert!(yaw < 1e-7, "yaw off by up to {yaw:e} rad");
    assert!(off < 1e-4, "offsets off by up to {off:e} px");
    for l in &links {
        let rms = link_rms_px(l, &s.poses, &s.perturbations, SCALE);
        assert!(rms < 1e-4, "{} - {}: {rms} px", l.from, l.to);
    }
    // The tilts found are the ones the frames had (first order: f |p| = tan(tilt)).
    for (p, f) in s.perturbations.iter().zip(&frames) {
        let (_, mount) = f.perturbed.optics.expect("optics");
        let tilt = mount.roll.tan().hypot(mount.pitch.tan()).atan();
        assert!(
            (p.tilt_rad(FOCAL) - tilt).abs() < 2e-3 * tilt.max(1e-3) + 1e-4,
            "{p:?}"
        );
        assert!(
            (p.scale - (mount.height / (FOCAL * SCALE) - 1.0)).abs() < 1e-3,
            "{p:?}"
        );
    }
}

#[test]
fn without_anchors_the_priors_hold_the_gauge_and_the_tilts_are_taken_out() {
    let frames = drive(0.5, 0.01, 3);
    let links = links(&frames, 0.05);
    let rigid = solve(&frames, &links, &[], &with(CameraFreedom::Rigid)).expect("rigid");
    let tilt = solve(&frames, &links, &[], &with(CameraFreedom::Tilt)).expect("tilt");
    let full = solve(&frames, &links, &[], &with(CameraFreedom::Homography)).expect("full");
    let (r, t, h) = (
        similarity_rms(&frames, &rigid.poses),
        similarity_rms(&frames, &tilt.poses),
        similarity_rms(&frames, &full.poses),
    );
    eprintln!(
        "RMS after a similarity alignment: rigid {:.5} mm, tilt {:.5} mm, homography {:.5} mm",
        r * 1e3,
        t * 1e3,
        h * 1e3
    );
    // Measured 0.071 mm rigid, 0.0003 mm tilt and homography (0.05 px of noise).
    assert!(r > 0.03e-3, "rigid {r}");
    assert!(t < 0.002e-3, "tilt {t}");
    assert!(h < 0.002e-3, "homography {h}");
    // The gauge: the average camera is the nominal one, whatever the frames did.
    for s in [&tilt, &full] {
        let n = s.perturbations.len() as f64;
        let mean_scale: f64 = s.perturbations.iter().map(|p| p.scale).sum::<f64>() / n;
        assert!(mean_scale.abs() < 1e-4, "mean scale {mean_scale}");
        let spread = (s
            .perturbations
            .iter()
            .map(|p| p.scale * p.scale)
            .sum::<f64>()
            / n)
            .sqrt();
        assert!(spread > 3e-3, "the heights were found: {spread}");
    }
    // The rigid adjustment leaves the perturbations alone.
    assert!(rigid.perturbations.iter().all(|p| *p == Perturbation::NONE));
}

#[test]
fn an_ideal_camera_gets_nil_perturbations() {
    let frames = drive(0.0, 0.0, 5);
    let links = links(&frames, 0.0);
    let s = solve(&frames, &links, &[], &with(CameraFreedom::Homography)).expect("solve");
    for (k, (p, f)) in s.poses.iter().zip(&frames).enumerate() {
        let d = (p.x - f.truth.x).hypot(p.y - f.truth.y);
        assert!(d < 1e-9, "frame {k}: {d} m");
    }
    for p in &s.perturbations {
        assert!(
            p.scale.abs() < 1e-9 && p.perspective.iter().all(|v| v.abs() < 1e-12),
            "{p:?}"
        );
    }
}

#[test]
fn bad_input_is_refused() {
    let frames = drive(0.5, 0.01, 3);
    let links = links(&frames, 0.0);
    let n = frames.len();
    let mut poses: Vec<Pose2> = frames.iter().map(|f| f.nadir).collect();
    let active = vec![true; n];
    let use_link = vec![true; links.len()];
    let problem = Problem {
        scale: SCALE,
        focal_px: FOCAL,
        links: &links,
        use_link: &use_link,
        active: &active,
        fixed: Some(0),
        anchors: &[],
        odometry: &[],
    };
    // One perturbation short.
    let mut short = vec![Perturbation::NONE; n - 1];
    let err = adjust(&mut poses, &mut short, &problem, &with(CameraFreedom::Tilt)).unwrap_err();
    assert!(matches!(err, SurveyError::BadConfig(_)), "{err}");
    // A frame tied to nothing: its pose is free whatever the priors on its camera.
    let mut cut = links.clone();
    cut.retain(|l| l.from != 5 && l.to != 5);
    let use_cut = vec![true; cut.len()];
    let loose = Problem {
        links: &cut,
        use_link: &use_cut,
        ..problem
    };
    let mut perts = vec![Perturbation::NONE; n];
    let err = adjust(&mut poses, &mut perts, &loose, &with(CameraFreedom::Tilt)).unwrap_err();
    assert!(matches!(err, SurveyError::Solver(_)), "{err}");
    // Prior widths must be positive.
    for config in [
        floor_survey::SurveyConfig {
            adjust: AdjustConfig {
                tilt_sigma_rad: 0.0,
                ..AdjustConfig::default()
            },
            ..Default::default()
        },
        floor_survey::SurveyConfig {
            adjust: AdjustConfig {
                height_sigma: f64::NAN,
                ..AdjustConfig::default()
            },
            ..Default::default()
        },
        floor_survey::SurveyConfig {
            focal_px: Some(-1.0),
            ..Default::default()
        },
    ] {
        assert!(config.validate().is_err(), "{config:?}");
    }
}
