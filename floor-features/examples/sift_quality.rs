//! Repeatability, matching score and sub-pixel error on procedural floor pairs with a known
//! transform, for our SIFT and (if its keypoints were written by `scripts/cv2_eval.py`)
//! OpenCV's.
//!
//! ```text
//! cargo run --release -p floor-features --example sift_quality -- gen DIR     # writes DIR/*.png
//! python3 floor-features/scripts/cv2_eval.py DIR              # optional: DIR/cv2/*.json
//! cargo run --release -p floor-features --example sift_quality -- score DIR  # prints the table
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Photometry, Scene, Warp, evaluate, median, render};
use floor_features::{Descriptor, ImageView, Keypoint, Sift, SiftConfig};
use std::path::Path;

const W: usize = 808;
const H: usize = 608;
const N: usize = 256;
const TOL: f64 = 1.5;

struct Case {
    name: &'static str,
    angle: f64,
    shift: (f64, f64),
    ph: Photometry,
}

fn cases() -> Vec<Case> {
    let p = Photometry::default();
    let mut v: Vec<Case> = [
        0.0, 10.0, 30.0, 45.0, 60.0, 90.0, 120.0, 135.0, 150.0, 180.0,
    ]
    .iter()
    .zip([
        "rot000", "rot010", "rot030", "rot045", "rot060", "rot090", "rot120", "rot135", "rot150",
        "rot180",
    ])
    .map(|(&angle, name)| Case {
        name,
        angle,
        shift: (17.3, -9.6),
        ph: Photometry { seed: 7, ..p },
    })
    .collect();
    v.push(Case {
        name: "blur1.0",
        angle: 0.0,
        shift: (3.25, 1.5),
        ph: Photometry {
            blur_sigma: 1.0,
            ..p
        },
    });
    v.push(Case {
        name: "noise4",
        angle: 0.0,
        shift: (3.25, 1.5),
        ph: Photometry {
            noise_sigma: 4.0,
            seed: 11,
            ..p
        },
    });
    v.push(Case {
        name: "gain0.7",
        angle: 0.0,
        shift: (3.25, 1.5),
        ph: Photometry {
            gain: 0.7,
            offset: 20.0,
            ..p
        },
    });
    v.push(Case {
        name: "mixed37",
        angle: 37.0,
        shift: (-21.7, 12.4),
        ph: Photometry {
            gain: 1.15,
            offset: -10.0,
            noise_sigma: 2.0,
            blur_sigma: 0.6,
            seed: 13,
        },
    });
    v
}

fn scene() -> Scene {
    Scene::for_image(2024, W, H)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (cmd, dir) = match (args.first(), args.get(1)) {
        (Some(c), Some(d)) => (c.as_str(), Path::new(d)),
        _ => return Err("usage: eval gen|score DIR".into()),
    };
    match cmd {
        "gen" => generate(dir),
        "score" => score(dir),
        _ => Err("usage: eval gen|score DIR".into()),
    }
}

fn save(dir: &Path, name: &str, img: Vec<u8>) -> Result<(), Box<dyn std::error::Error>> {
    image::GrayImage::from_raw(W as u32, H as u32, img)
        .ok_or("size")?
        .save(dir.join(format!("{name}.png")))?;
    Ok(())
}

fn generate(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let scene = scene();
    save(
        dir,
        "base",
        render(
            &scene,
            &Warp::identity(W, H),
            W,
            H,
            3,
            &Photometry::default(),
        ),
    )?;
    // The bench's 404x304 image (its own scene, as in benches/sift.rs), for cv2 timings.
    let (w2, h2) = (W / 2, H / 2);
    let small = render(
        &Scene::for_image(2024, w2, h2),
        &Warp::identity(w2, h2),
        w2,
        h2,
        3,
        &Photometry::default(),
    );
    image::GrayImage::from_raw(w2 as u32, h2 as u32, small)
        .ok_or("size")?
        .save(dir.join("base404.png"))?;
    for c in cases() {
        let warp = Warp::new(W, H, c.angle, c.shift);
        save(dir, c.name, render(&scene, &warp, W, H, 3, &c.ph))?;
    }
    Ok(())
}

type Feats = (Vec<Keypoint>, Vec<Descriptor>);
type Source = Box<dyn FnMut(&str) -> Result<Feats, Box<dyn std::error::Error>>>;

fn ours(sift: &mut Sift, path: &Path) -> Result<Feats, Box<dyn std::error::Error>> {
    let img = image::open(path)?.into_luma8();
    let (w, h) = img.dimensions();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    sift.detect_and_compute(ImageView::packed(img.as_raw(), w, h)?, &mut k, &mut d)?;
    Ok((k, d))
}

fn from_json(path: &Path) -> Result<Feats, Box<dyn std::error::Error>> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
    let list = v["keypoints"].as_array().ok_or("no keypoints")?;
    let mut ks = Vec::new();
    let mut ds = Vec::new();
    for e in list {
        let f = |n: &str| e[n].as_f64().unwrap_or(0.0) as f32;
        ks.push(Keypoint {
            x: f("x"),
            y: f("y"),
            size: f("size"),
            angle: f("angle"),
            response: f("response"),
            octave: 0,
        });
        let mut d = [0u8; 128];
        for (o, x) in d
            .iter_mut()
            .zip(e["descriptor"].as_array().ok_or("descriptor")?)
        {
            *o = x.as_f64().unwrap_or(0.0).round().clamp(0.0, 255.0) as u8;
        }
        ds.push(Descriptor(d));
    }
    Ok((ks, ds))
}

fn score(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut methods: Vec<(&str, Source)> = Vec::new();
    let mut up = Sift::new(SiftConfig::default().with_max_features(N))?;
    let mut fast = Sift::new(SiftConfig::fast().with_max_features(N))?;
    let d1 = dir.to_path_buf();
    methods.push((
        "ours",
        Box::new(move |n| ours(&mut up, &d1.join(format!("{n}.png")))),
    ));
    let d2 = dir.to_path_buf();
    methods.push((
        "ours-fast",
        Box::new(move |n| ours(&mut fast, &d2.join(format!("{n}.png")))),
    ));
    // The fast mode at each descriptor stride (1 is OpenCV's every-pixel window).
    for (name, stride) in [("ours-fast, stride 1", 1), ("ours-fast, stride 2", 2)] {
        let mut sift = Sift::new(
            SiftConfig::fast()
                .with_descriptor_stride(stride)
                .with_max_features(N),
        )?;
        let d = dir.to_path_buf();
        methods.push((
            name,
            Box::new(move |n| ours(&mut sift, &d.join(format!("{n}.png")))),
        ));
    }
    if dir.join("cv2/base.json").exists() {
        let d3 = dir.join("cv2");
        methods.push((
            "cv2",
            Box::new(move |n| from_json(&d3.join(format!("{n}.json")))),
        ));
    }
    println!(
        "| pair | method | repeatability | matching score | correct / mutual | median sub-px error (px) | mean (px) |"
    );
    println!("| --- | --- | ---: | ---: | ---: | ---: | ---: |");
    let wa = Warp::identity(W, H);
    for (name, get) in &mut methods {
        let (ka, da) = get("base")?;
        let mut tot = (0.0, 0.0, 0usize);
        for c in cases() {
            let (kb, db) = get(c.name)?;
            let wb = Warp::new(W, H, c.angle, c.shift);
            let mut errs = Vec::new();
            let st = evaluate(&ka, &da, &kb, &db, &wa, &wb, (W, H), TOL, &mut errs);
            println!(
                "| {} | {name} | {:.3} | {:.3} | {} / {} | {:.3} | {:.3} |",
                c.name,
                st.repeatability(),
                st.matching_score(),
                st.correct,
                st.mutual,
                median(&mut errs),
                st.mean_error()
            );
            tot.0 += st.repeatability();
            tot.1 += st.matching_score();
            tot.2 += 1;
        }
        println!(
            "| mean | {name} | {:.3} | {:.3} | | | |",
            tot.0 / tot.2 as f64,
            tot.1 / tot.2 as f64
        );
    }
    Ok(())
}
