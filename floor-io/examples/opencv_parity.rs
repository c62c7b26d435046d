//! The pure-Rust stages beside OpenCV on the same inputs, one thread, as markdown tables:
//! SIFT speed at 808x608 and 404x304 (256 keypoints), SIFT repeatability / matching score /
//! sub-pixel error on procedural floor pairs, and the robust 2-D fits (model error, inliers,
//! time) on the same correspondences.
//!
//! ```text
//! cargo run --release -p floor-io --features opencv --example opencv_parity [-- --reps 30]
//! ```
//! Timings interleave the two implementations frame by frame so that load changes hit both.

#[path = "../../floor-features/tests/common/mod.rs"]
mod scene;

use std::time::Instant;

use floor_features::{ImageView, Sift, SiftConfig};
use floor_graph::{Descriptor, Keypoint};
use floor_io::GrayImage;
use floor_io::cv::{self, CvRansac, OpenCvSift, OpenCvSiftConfig};
use floor_pose::{HomographyEstimator, RansacConfig, SimilarityEstimator, Transform2, ransac};
use rand_core::SeedableRng;
use scene::{Photometry, Scene, Warp, evaluate, median, render};

#[path = "../tests/fits/mod.rs"]
mod fits;
use fits::{correspondences, grid_error, pairs};

type Feats = (Vec<Keypoint>, Vec<Descriptor>);
type DataError = Box<dyn std::error::Error>;
type Detector<'a> = Box<dyn FnMut(&GrayImage) -> Result<Feats, DataError> + 'a>;

const N: usize = 256;

fn ours(sift: &mut Sift, img: &GrayImage) -> Result<Feats, DataError> {
    let (mut k, mut d) = (Vec::new(), Vec::new());
    let view = ImageView::packed(img.as_raw(), img.width(), img.height())?;
    sift.detect_and_compute(view, &mut k, &mut d)?;
    Ok((k, d))
}

fn theirs(sift: &mut OpenCvSift, img: &GrayImage) -> Result<Feats, DataError> {
    let (mut k, mut d) = (Vec::new(), Vec::new());
    sift.detect_and_compute(img, &mut k, &mut d)?;
    Ok((k, d))
}

fn image(w: usize, h: usize, warp: &Warp, ph: &Photometry, scene: &Scene) -> GrayImage {
    GrayImage::from_raw(w as u32, h as u32, render(scene, warp, w, h, 3, ph))
        .unwrap_or_else(|| GrayImage::new(w as u32, h as u32))
}

fn ms(v: &mut [f64]) -> String {
    format!("{:.2} ms", median(v) * 1e3)
}

fn main() -> Result<(), DataError> {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(30);
    cv::single_thread()?;
    println!(
        "OpenCV {} (one thread), {reps} frames per cell, median wall time\n",
        cv::version()
    );
    let mut up = Sift::new(SiftConfig::default().with_max_features(N))?;
    let mut fast = Sift::new(SiftConfig::fast().with_max_features(N))?;
    let mut ocv = OpenCvSift::new(OpenCvSiftConfig {
        nfeatures: N as u32,
        ..Default::default()
    })?;

    println!("| SIFT, 256 keypoints | ours, fast | ours, upsampled | OpenCV (upsampled) |");
    println!("| --- | ---: | ---: | ---: |");
    for (w, h) in [(808, 608), (404, 304)] {
        let scene = Scene::for_image(2024, w, h);
        let img = image(w, h, &Warp::identity(w, h), &Photometry::default(), &scene);
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..reps {
            let t = Instant::now();
            ours(&mut fast, &img)?;
            a.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            ours(&mut up, &img)?;
            b.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            theirs(&mut ocv, &img)?;
            c.push(t.elapsed().as_secs_f64());
        }
        println!(
            "| {w}x{h} | {} | {} | {} |",
            ms(&mut a),
            ms(&mut b),
            ms(&mut c)
        );
    }

    let (w, h) = (808, 608);
    let scene = Scene::for_image(2024, w, h);
    let wa = Warp::identity(w, h);
    let base = image(w, h, &wa, &Photometry::default(), &scene);
    let cases: Vec<(String, Warp, Photometry)> = [0.0, 10.0, 30.0, 45.0, 60.0, 90.0, 135.0, 180.0]
        .iter()
        .enumerate()
        .map(|(i, &angle)| {
            (
                format!("rot {angle:.0}"),
                Warp::new(w, h, angle, (17.3, -9.6)),
                Photometry {
                    seed: 7 + i as u64,
                    ..Photometry::default()
                },
            )
        })
        .chain([
            (
                "blur 1.0".to_owned(),
                Warp::new(w, h, 0.0, (3.25, 1.5)),
                Photometry {
                    blur_sigma: 1.0,
                    ..Photometry::default()
                },
            ),
            (
                "noise 4".to_owned(),
                Warp::new(w, h, 0.0, (3.25, 1.5)),
                Photometry {
                    noise_sigma: 4.0,
                    seed: 11,
                    ..Photometry::default()
                },
            ),
            (
                "gain 0.7 + 20".to_owned(),
                Warp::new(w, h, 0.0, (3.25, 1.5)),
                Photometry {
                    gain: 0.7,
                    offset: 20.0,
                    ..Photometry::default()
                },
            ),
        ])
        .collect();
    println!(
        "\n| 808x608 pair | ours: repeatability / matching score / median sub-px error | ours, fast | OpenCV |"
    );
    println!("| --- | ---: | ---: | ---: |");
    let mut methods: [(Detector<'_>, [f64; 2]); 3] = [
        (Box::new(|i| ours(&mut up, i)), [0.0; 2]),
        (Box::new(|i| ours(&mut fast, i)), [0.0; 2]),
        (Box::new(|i| theirs(&mut ocv, i)), [0.0; 2]),
    ];
    let bases: Vec<Feats> = methods
        .iter_mut()
        .map(|(f, _)| f(&base))
        .collect::<Result<_, _>>()?;
    for (name, wb, ph) in &cases {
        let img = image(w, h, wb, ph, &scene);
        let mut row = format!("| {name} |");
        for ((f, sum), (ka, da)) in methods.iter_mut().zip(&bases) {
            let (kb, db) = f(&img)?;
            let mut errs = Vec::new();
            let st = evaluate(ka, da, &kb, &db, &wa, wb, (w, h), 1.5, &mut errs);
            row += &format!(
                " {:.3} / {:.3} / {:.3} px |",
                st.repeatability(),
                st.matching_score(),
                median(&mut errs)
            );
            sum[0] += st.repeatability();
            sum[1] += st.matching_score();
        }
        println!("{row}");
    }
    let n = cases.len() as f64;
    let mut row = "| mean |".to_owned();
    for (_, sum) in &methods {
        row += &format!(" {:.3} / {:.3} |", sum[0] / n, sum[1] / n);
    }
    println!("{row}");

    estimators(reps)
}

fn estimators(reps: usize) -> Result<(), DataError> {
    println!(
        "\n| 200 pairs, 0.3 px noise | outliers | ours: error / inliers / time | OpenCV: error / inliers / time |"
    );
    println!("| --- | ---: | ---: | ---: |");
    let sim = |p: [f64; 2]| {
        let (s, c) = 0.7f64.sin_cos();
        let k = 1.02;
        [
            k * (c * p[0] - s * p[1]) + 35.0,
            k * (s * p[0] + c * p[1]) - 20.0,
        ]
    };
    let hm = [[1.01, 0.05, 12.0], [-0.04, 0.98, -7.0], [2e-5, -1e-5, 1.0]];
    let hom = move |p: [f64; 2]| {
        let z = hm[2][0] * p[0] + hm[2][1] * p[1] + hm[2][2];
        [
            (hm[0][0] * p[0] + hm[0][1] * p[1] + hm[0][2]) / z,
            (hm[1][0] * p[0] + hm[1][1] * p[1] + hm[1][2]) / z,
        ]
    };
    for (kind, truth) in [
        (
            "similarity / estimateAffinePartial2D",
            &sim as &dyn Fn([f64; 2]) -> [f64; 2],
        ),
        ("homography / findHomography", &hom),
    ] {
        for outliers in [0.0, 0.3, 0.6] {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
            let (src, dst) = pairs(&mut rng, truth, 200, outliers);
            let corr = correspondences(&src, &dst);
            let (mut t_ours, mut t_cv) = (Vec::new(), Vec::new());
            let (mut ours_fit, mut cv_fit) = (None, None);
            for _ in 0..reps {
                let t = Instant::now();
                let f = if kind.starts_with("sim") {
                    ransac(
                        &SimilarityEstimator::new(0.5, 2.0)?,
                        &corr,
                        &RansacConfig::default(),
                        &mut rng,
                    )
                    .map(|f| {
                        (
                            grid_error(&|p| f.model.apply(p).unwrap_or([f64::NAN; 2]), truth),
                            f.inliers,
                        )
                    })
                } else {
                    ransac(
                        &HomographyEstimator,
                        &corr,
                        &RansacConfig::default(),
                        &mut rng,
                    )
                    .map(|f| {
                        (
                            grid_error(&|p| f.model.apply(p).unwrap_or([f64::NAN; 2]), truth),
                            f.inliers,
                        )
                    })
                };
                t_ours.push(t.elapsed().as_secs_f64());
                ours_fit = f.ok();
                let t = Instant::now();
                let c = if kind.starts_with("sim") {
                    cv::estimate_affine_partial_2d(&src, &dst, &CvRansac::default())?
                } else {
                    cv::find_homography(&src, &dst, &CvRansac::default())?
                };
                t_cv.push(t.elapsed().as_secs_f64());
                cv_fit = c.map(|c| (grid_error(&|p| c.apply(p), truth), c.inliers));
            }
            let show = |f: Option<(f64, usize)>, t: &mut Vec<f64>| match f {
                Some((e, n)) => format!("{e:.3} px / {n} / {:.0} µs", median(t) * 1e6),
                None => "failed".to_owned(),
            };
            println!(
                "| {kind} | {:.0}% | {} | {} |",
                outliers * 100.0,
                show(ours_fit, &mut t_ours),
                show(cv_fit, &mut t_cv)
            );
        }
    }
    println!(
        "\nerror: largest distance between the fitted and the true transform over an 800x600 grid"
    );
    Ok(())
}
