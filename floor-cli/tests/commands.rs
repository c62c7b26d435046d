//! The `floor` binary end to end on a tiny synthetic floor: synth -> map -> locate -> eval,
//! the inspection commands, and the errors a person gets for bad input.

use std::path::Path;

mod common;
use common::{TempDir, fails, fast_map, floor, map_floor, ok, synth_floor};

#[test]
fn synth_map_locate_eval_on_a_tiny_floor() {
    let dir = TempDir::new("pipeline");
    let root = synth_floor(&dir, "0.05", &["--texture", "asphalt", "--queries", "6"]);
    let map = fast_map(&dir, &root);
    assert!(Path::new(&map).metadata().unwrap().len() > 1000);
    let run = dir.join("run");
    ok(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--out",
        &run,
        "--fast",
        "--quiet",
    ]);
    let frames = std::fs::read_to_string(format!("{run}/frames.csv")).unwrap();
    let mut lines = frames.lines();
    assert_eq!(
        lines.next(),
        Some(
            "timestamp,image,status,x,y,yaw,inliers,neighbours,latency_ms,reason,var_x,var_y,\
             var_yaw,estimator,mode"
        )
    );
    for line in lines.clone() {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 15, "{line}");
        if cells[2] == "ok" {
            // No reason; positive variances of the base_link pose; a global search.
            assert_eq!(cells[9], "");
            for v in &cells[10..13] {
                assert!(v.parse::<f64>().unwrap() > 0.0, "{line}");
            }
            assert_eq!(cells[14], "global");
        } else {
            assert!(!cells[9].is_empty(), "a failure says why: {line}");
            assert_eq!(cells[14], "lost");
        }
    }
    assert_eq!(lines.count(), 6);
    let tum = std::fs::read_to_string(format!("{run}/estimate.tum")).unwrap();
    let oks = frames.lines().filter(|l| l.contains(",ok,")).count();
    assert_eq!(tum.lines().count(), oks);
    for l in tum.lines() {
        let f: Vec<f64> = l.split(' ').map(|v| v.parse().unwrap()).collect();
        assert_eq!(f.len(), 8);
        assert_eq!((f[3], f[4], f[5]), (0.0, 0.0, 0.0));
    }

    let plots = dir.join("plots");
    let json = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--fast",
        "--json",
        "--plots",
        &plots,
        "--quiet",
    ]);
    let rep: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(rep["frames"], 6);
    // Every query overlaps the 2 x 2 map: the pose stage decides, and it is exact here.
    assert!(rep["failure_rate"].as_f64().unwrap() <= 1.0 / 6.0, "{rep}");
    assert!(rep["median_position_mm"].as_f64().unwrap() < 0.5, "{rep}");
    // Axes in mm with ticks, the map's footprint, the colour bar; one marker per localized
    // frame (a filled and an outlined circle each).
    let trajectory = std::fs::read_to_string(format!("{plots}/trajectory.svg")).unwrap();
    assert!(trajectory.starts_with("<svg"));
    for text in [
        "\nx (mm, map frame)\n",
        "\ny (mm, map frame)\n",
        "position error (mm",
        "\nmap image footprints (4)\n",
        "6 query frames: ",
    ] {
        assert!(trajectory.contains(text), "{text} in trajectory.svg");
    }
    let localized = 6 - (rep["failure_rate"].as_f64().unwrap() * 6.0).round() as usize;
    assert_eq!(trajectory.matches("<circle").count(), 2 * localized);
    let errors = std::fs::read_to_string(format!("{plots}/errors.svg")).unwrap();
    assert!(errors.starts_with("<svg"));
    for text in [
        "position error (mm",
        "\nframes per bin\n",
        "median ",
        "p95 ",
    ] {
        assert!(errors.contains(text), "{text} in errors.svg");
    }

    // The quantized embedding search against exact f32 search on the same queries: over the
    // whole 4-image map both rank every image, so recall at the deepest rank agrees.
    let json = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--fast",
        "--json",
        "--index-recall",
        "--quiet",
    ]);
    let rep: serde_json::Value = serde_json::from_str(&json).unwrap();
    let index = &rep["index_recall"];
    assert_eq!(index["queries"], 6, "{rep}");
    assert_eq!(index["quantized"][3], index["exact_f32"][3], "{rep}");
    let same = index["same_top3"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&same), "{rep}");

    let table = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--fast",
        "--baseline",
        "--position",
        "paper",
        "--estimator",
        "homography",
        "--quiet",
    ]);
    assert!(table.contains("| baseline (paper) |"), "{table}");

    // Feature voting and re-ranking against a map with compressed keypoints and cells.
    let small = dir.join("small.fmap");
    map_floor(
        &root,
        &small,
        &[
            "--fast",
            "--compress",
            "24",
            "--keep-keypoints",
            "128",
            "--vote-dims",
            "8",
            "--repeat-radius",
            "2",
            "--cells",
            "0.02",
        ],
    );
    // A repeatability radius must be positive.
    let err = fails(&[
        "map",
        "--dataset",
        &format!("{root}/map"),
        "--out",
        &dir.join("bad.fmap"),
        "--fast",
        "--quiet",
        "--compress",
        "3",
        "--repeat-radius",
        "0",
    ]);
    assert!(err.contains("radius"), "{err}");
    assert!(
        Path::new(&small).metadata().unwrap().len() < Path::new(&map).metadata().unwrap().len()
    );
    let json = ok(&[
        "eval",
        "--map",
        &small,
        "--dataset",
        &format!("{root}/query"),
        "--fast",
        "--json",
        "--retrieval",
        "voting",
        "--rerank",
        "4",
        "--quiet",
    ]);
    let rep: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(rep["failure_rate"].as_f64().unwrap() <= 1.0 / 6.0, "{rep}");
    // Compressed keypoints cannot be re-embedded: the comparison says so.
    let err = fails(&[
        "eval",
        "--map",
        &small,
        "--dataset",
        &format!("{root}/query"),
        "--fast",
        "--index-recall",
        "--quiet",
    ]);
    assert!(err.contains("without --compress"), "{err}");

    // Inspection commands on one of the frames.
    let image = format!("{root}/query/images/000000.png");
    let feats: serde_json::Value =
        serde_json::from_str(&ok(&["features", &image, "--n", "64", "--fast"])).unwrap();
    let kps = feats["keypoints"].as_array().unwrap();
    assert!(!kps.is_empty() && kps.len() <= 64);
    assert_eq!(kps[0]["descriptor"].as_array().unwrap().len(), 128);
    let emb: serde_json::Value =
        serde_json::from_str(&ok(&["embed", &image, "--nodes", "64", "--fast"])).unwrap();
    assert!(emb["nodes"].as_array().unwrap().len() <= 64);
    assert!(!emb["embedding"].as_array().unwrap().is_empty());

    // Errors name the file and the problem.
    let err = fails(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &dir.join("nowhere"),
        "--out",
        &run,
    ]);
    assert!(err.contains("nowhere"), "{err}");
    let broken = dir.join("broken.fmap");
    let mut bytes = std::fs::read(&map).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(&broken, &bytes).unwrap();
    let err = fails(&[
        "eval",
        "--map",
        &broken,
        "--dataset",
        &format!("{root}/query"),
    ]);
    assert!(err.contains("broken.fmap"), "{err}");
    let err = fails(&[
        "map",
        "--dataset",
        &format!("{root}/map"),
        "--nodes",
        "100",
        "--out",
        &map,
    ]);
    assert!(err.contains("--nodes 100"), "{err}");
}

#[test]
fn model_show_lists_options_and_tensors() {
    let text = ok(&["model", "show"]);
    assert!(text.contains("layer widths"), "{text}");
    let json: serde_json::Value = serde_json::from_str(&ok(&["model", "show", "--json"])).unwrap();
    let tensors = json["tensors"].as_array().unwrap();
    assert_eq!(tensors[0]["name"], "layer0.weight");
    assert_eq!(tensors[0]["shape"][0], 128);
    let dir = TempDir::new("model");
    let bad = dir.join("bad.fgcn");
    std::fs::write(&bad, b"FGCN but not really a weights file").unwrap();
    let err = fails(&["model", "show", &bad]);
    assert!(err.contains("bad.fgcn"), "{err}");
}

/// What a user has: a survey drive without truth. `floor map` poses it itself; the truth
/// beside the folder is used only to score the map and the queries after one alignment.
#[test]
fn survey_map_locate_without_ground_truth() {
    let dir = TempDir::new("survey");
    let root = synth_floor(
        &dir,
        "0.1x0.05",
        &[
            "--survey",
            "--queries",
            "12",
            "--read-noise",
            "0.004",
            "--defocus-px",
            "0.3",
            "--exposure",
            "0.0005",
            "--speed",
            "0.3",
        ],
    );
    let survey = format!("{root}/survey");
    assert!(!Path::new(&survey).join("groundtruth.tum").exists());
    let (map, poses, report) = (
        dir.join("map.fmap"),
        dir.join("poses.tum"),
        dir.join("report.json"),
    );
    let out = floor(&[
        "map",
        "--dataset",
        &survey,
        "--out",
        &map,
        "--poses-out",
        &poses,
        "--report",
        &report,
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("frames posed, 0 dropped"), "{stderr}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert!(json["loop_closures"].as_u64().unwrap() > 0, "{json}");
    assert!(json["residual_rms_px"].as_f64().unwrap() < 0.3, "{json}");
    // The map's own poses against the truth kept aside.
    let truth = format!("{root}/survey-truth.tum");
    let aligned = ok(&["align", "--estimate", &poses, "--truth", &truth, "--json"]);
    let aligned: serde_json::Value = serde_json::from_str(&aligned).unwrap();
    assert!(aligned["rms_m"].as_f64().unwrap() < 0.01e-3, "{aligned}");
    // Random-pose queries against the self-built map, scored after the same alignment.
    let eval = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &format!("{root}/query"),
        "--align-poses",
        &poses,
        "--align-truth",
        &truth,
        "--json",
        "--quiet",
    ]);
    let eval: serde_json::Value = serde_json::from_str(&eval).unwrap();
    assert_eq!(eval["failure_rate"].as_f64(), Some(0.0), "{eval}");
    assert!(
        eval["median_position_mm"].as_f64().unwrap() < 0.02,
        "{eval}"
    );
    // Extending: the survey split in two overlapping halves, the second mapped onto the first.
    let csv = std::fs::read_to_string(format!("{survey}/images.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let n = lines.len() - 1;
    let (a, b) = (dir.join("half-a"), dir.join("half-b"));
    for (half, range) in [(&a, 1..=2 * n / 3), (&b, n / 3..=n)] {
        std::fs::create_dir_all(half).unwrap();
        std::fs::copy(
            format!("{survey}/dataset.toml"),
            format!("{half}/dataset.toml"),
        )
        .unwrap();
        let mut rows = vec![lines[0]];
        rows.extend(range.map(|i| lines[i]));
        std::fs::write(format!("{half}/images.csv"), rows.join("\n") + "\n").unwrap();
        std::os::unix::fs::symlink(format!("{survey}/images"), format!("{half}/images")).unwrap();
    }
    let (map_a, map_ab) = (dir.join("a.fmap"), dir.join("ab.fmap"));
    let (poses_a, poses_b) = (dir.join("a.tum"), dir.join("b.tum"));
    ok(&[
        "map",
        "--dataset",
        &a,
        "--out",
        &map_a,
        "--poses-out",
        &poses_a,
        "--quiet",
    ]);
    let out = floor(&[
        "map",
        "--dataset",
        &b,
        "--extend",
        &map_a,
        "--out",
        &map_ab,
        "--poses-out",
        &poses_b,
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stderr.contains("frames localized in the map"),
        "{stderr}"
    );
    // Both halves' poses in one frame: one alignment fits them all.
    let both = dir.join("ab.tum");
    let text =
        std::fs::read_to_string(&poses_a).unwrap() + &std::fs::read_to_string(&poses_b).unwrap();
    std::fs::write(&both, text).unwrap();
    let aligned = ok(&["align", "--estimate", &both, "--truth", &truth, "--json"]);
    let aligned: serde_json::Value = serde_json::from_str(&aligned).unwrap();
    assert!(aligned["max_m"].as_f64().unwrap() < 0.02e-3, "{aligned}");
    // A bad output folder is refused before any work.
    let err = fails(&[
        "map",
        "--dataset",
        &survey,
        "--out",
        &map,
        "--poses-out",
        &dir.join("missing/p.tum"),
    ]);
    assert!(err.contains("does not exist"), "{err}");
}

/// A real camera (k1 = 0.04, focal length 1.2 x width, tilted by 1 and 0.5 degrees):
/// described in `dataset.toml`, its keypoints are rectified and the fixes are as exact as the
/// ideal camera's; hidden (an uncalibrated camera), the tilt alone moves them by millimetres.
#[test]
fn a_calibrated_lens_costs_nothing_and_an_uncalibrated_one_shows() {
    let dir = TempDir::new("lens");
    let mut medians = Vec::new();
    for hide in [false, true] {
        let root = dir.join(if hide { "hidden" } else { "calibrated" });
        let mut args = vec![
            "synth",
            "--out",
            &root,
            "--half",
            "--area",
            "0.05",
            "--queries",
            "6",
            "--seed",
            "3",
            "--focal-px",
            "485",
            "--k1",
            "0.04",
            "--pitch-deg",
            "1.0",
            "--roll-deg",
            "0.5",
            "--quiet",
        ];
        if hide {
            args.push("--hide-lens");
        }
        ok(&args);
        let toml = std::fs::read_to_string(format!("{root}/map/dataset.toml")).unwrap();
        assert_eq!(toml.contains("[camera.lens]"), !hide, "{toml}");
        let map = format!("{root}/m.fmap");
        map_floor(&root, &map, &[]);
        let eval = ok(&[
            "eval",
            "--map",
            &map,
            "--dataset",
            &format!("{root}/query"),
            "--json",
            "--quiet",
        ]);
        let eval: serde_json::Value = serde_json::from_str(&eval).unwrap();
        medians.push(eval["median_position_mm"].as_f64().unwrap());
    }
    assert!(medians[0] < 0.01, "calibrated: {medians:?}");
    assert!(medians[1] > 0.5, "hidden lens: {medians:?}");
}

/// A query camera 3 % coarser than the map's (a recalibrated camera, another height) still
/// localizes, its keypoints rectified into the map's scale; 11 % is refused, naming both.
#[test]
fn a_query_camera_a_few_per_cent_off_the_map_still_localizes() {
    let dir = TempDir::new("scale");
    let (map_set, near, far) = (dir.join("map"), dir.join("near"), dir.join("far"));
    let floor = [
        "--area", "0.05", "--seed", "4", "--texel", "0.000135", "--quiet",
    ];
    let mut args: Vec<&str> = vec!["synth", "--out", &map_set, "--half", "--queries", "0"];
    args.extend(floor);
    ok(&args);
    for (out, mpp) in [(&near, "0.0002781"), (&far, "0.0003")] {
        let mut args: Vec<&str> = vec!["synth", "--out", out, "--width", "404", "--height", "304"];
        args.extend(["--mpp", mpp, "--queries", "8", "--density", "1"]);
        args.extend(floor);
        ok(&args);
    }
    let map = dir.join("m.fmap");
    map_floor(&map_set, &map, &[]);
    let near_query = format!("{near}/query");
    let eval = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &near_query,
        "--json",
        "--quiet",
    ]);
    let eval: serde_json::Value = serde_json::from_str(&eval).unwrap();
    assert_eq!(eval["failure_rate"].as_f64(), Some(0.0), "{eval}");
    assert!(
        eval["median_position_mm"].as_f64().unwrap() < 0.01,
        "{eval}"
    );
    let far_query = format!("{far}/query");
    let err = fails(&["eval", "--map", &map, "--dataset", &far_query, "--quiet"]);
    assert!(
        err.contains("0.00027") && err.contains("0.0003") && err.contains("5.0 %"),
        "{err}"
    );
}

#[test]
fn the_papers_pipeline_runs_against_a_map_of_its_own_model() {
    let dir = TempDir::new("paper");
    let root = synth_floor(
        &dir,
        "0.08",
        &[
            "--texture",
            "epoxy",
            "--queries",
            "8",
            "--query-path",
            "zigzag",
        ],
    );
    let map = dir.join("paper.fmap");
    let query = format!("{root}/query");
    map_floor(&root, &map, &["--paper", "--fast"]);
    let run = dir.join("run");
    let json = ok(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &query,
        "--paper",
        "--fast",
        "--json",
        "--run",
        &run,
        "--quiet",
    ]);
    let rep: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(rep["frames"], 8);
    // Every fix is fused from homographies, and positions are the neighbours' own: never
    // farther from the truth than the map's extent.
    let frames = std::fs::read_to_string(format!("{run}/frames.csv")).unwrap();
    let ok_rows: Vec<&str> = frames.lines().filter(|l| l.contains(",ok,")).collect();
    assert!(!ok_rows.is_empty(), "{frames}");
    for row in &ok_rows {
        assert!(row.contains(",homography,"), "{row}");
    }
    if let Some(median) = rep["median_position_mm"].as_f64() {
        assert!(median < 80.0, "{rep}");
    }

    // The same map without --paper: refused, saying which flag it needs.
    let err = fails(&[
        "locate",
        "--map",
        &map,
        "--dataset",
        &query,
        "--out",
        &dir.join("x"),
    ]);
    assert!(err.contains("pass --paper"), "{err}");
    // --paper fixes the pipeline; a flag that would change it is a usage error.
    let out = floor(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &query,
        "--paper",
        "--retrieval",
        "voting",
    ]);
    assert_eq!(out.status.code(), Some(2));
    // The DBSCAN radius is checked.
    let out = floor(&[
        "eval",
        "--map",
        &map,
        "--dataset",
        &query,
        "--paper",
        "--cluster-mm",
        "-1",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_landmark_map_is_small_and_localizes_through_its_landmarks() {
    let dir = TempDir::new("landmarks");
    let root = synth_floor(
        &dir,
        "0.08",
        &["--queries", "30", "--query-path", "trajectory"],
    );
    let images = dir.join("images.fmap");
    let landmarks = dir.join("landmarks.fmap");
    let query = format!("{root}/query");
    map_floor(&root, &images, &["--fast"]);
    map_floor(&root, &landmarks, &["--fast", "--landmarks-only"]);
    let size = |p: &str| std::fs::metadata(p).unwrap().len();
    assert!(
        size(&landmarks) * 10 < size(&images),
        "{} against {} bytes",
        size(&landmarks),
        size(&images)
    );
    let eval = |map: &str, flags: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "eval",
            "--map",
            map,
            "--dataset",
            &query,
            "--fast",
            "--json",
        ];
        args.extend_from_slice(flags);
        args.push("--quiet");
        serde_json::from_str(&ok(&args)).unwrap()
    };
    // The landmark map needs no flag; the image map with landmarks takes --landmarks.
    let rep = eval(&landmarks, &[]);
    assert_eq!(rep["frames"], 30);
    assert!(rep["success_rate"].as_f64().unwrap() >= 0.875, "{rep}");
    assert!(rep["median_position_mm"].as_f64().unwrap() < 0.05, "{rep}");
    // Tracking: after the first frame every frame is tracked through the landmarks.
    let run = dir.join("run");
    ok(&[
        "run",
        "--map",
        &landmarks,
        "--dataset",
        &query,
        "--fast",
        "--out",
        &run,
    ]);
    let frames = std::fs::read_to_string(format!("{run}/frames.csv")).unwrap();
    let tracked = frames.lines().filter(|l| l.ends_with(",tracked")).count();
    assert!(tracked >= 5, "{frames}");
    // An image map without landmarks is refused by --landmarks, naming the section.
    let err = fails(&[
        "eval",
        "--map",
        &images,
        "--dataset",
        &query,
        "--fast",
        "--landmarks",
        "--quiet",
    ]);
    assert!(err.contains("lmrk"), "{err}");
}
