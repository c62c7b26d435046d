//! `floor baseline` end to end on a tiny synthetic floor: both pipelines localize the same
//! frames with sane errors, the outputs are written, and bad input is refused.
#![cfg(feature = "opencv")]

use std::path::Path;

mod common;
use common::{TempDir, copy_dir, fast_map, ok, synth_floor};

/// [`common::fails`], and the refusal must not be a panic.
fn fails(args: &[&str]) -> String {
    let stderr = common::fails(args);
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn both_pipelines_localize_and_bad_input_is_refused() {
    let dir = TempDir::new("baseline");
    let root = synth_floor(&dir, "0.05", &["--texture", "asphalt", "--queries", "6"]);
    let (map_set, query) = (format!("{root}/map"), format!("{root}/query"));
    let map = fast_map(&dir, &root);
    let (json, csv) = (dir.join("baseline.json"), dir.join("frames.csv"));
    let base = [
        "baseline",
        "--map",
        &map,
        "--map-dataset",
        &map_set,
        "--fast",
        "--quiet",
    ];
    for retrieval in ["ours", "truth"] {
        let mut args = base.to_vec();
        args.extend([
            "--dataset",
            &query,
            "--retrieval",
            retrieval,
            "--json",
            &json,
            "--frames-csv",
            &csv,
        ]);
        let table = ok(&args);
        assert!(
            table.contains("| ours (floor locate defaults) |"),
            "{table}"
        );
        assert!(table.contains("ours / OpenCV: median position"), "{table}");
        let rep: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(rep["frames"], 6);
        assert_eq!(rep["retrieval"], retrieval);
        for pipeline in ["ours", "opencv"] {
            let p = &rep[pipeline];
            // Every query overlaps the 2 x 2 map: both pose stages place every frame, to a
            // fraction of a millimetre (a pixel is 0.27 mm).
            assert!(p["failure_rate"].as_f64().unwrap() <= 1.0 / 6.0, "{rep}");
            assert!(p["success_rate"].as_f64().unwrap() >= 5.0 / 6.0, "{rep}");
            let median = p["median_position_mm"].as_f64().unwrap();
            assert!(median < 0.5, "{pipeline}: {rep}");
            assert!(p["max_position_mm"].as_f64().unwrap() >= median, "{rep}");
            assert!(p["median_rotation_deg"].as_f64().unwrap() < 0.5, "{rep}");
            assert!(p["median_frame_ms"].as_f64().unwrap() > 0.0, "{rep}");
        }
        let ratio = rep["median_position_ratio"].as_f64().unwrap();
        let want = rep["ours"]["median_position_mm"].as_f64().unwrap()
            / rep["opencv"]["median_position_mm"].as_f64().unwrap();
        assert!((ratio - want).abs() <= 1e-12 * want.abs().max(1.0), "{rep}");
        let frames = std::fs::read_to_string(&csv).unwrap();
        let mut lines = frames.lines();
        assert!(lines.next().unwrap().starts_with(
            "timestamp,image,neighbours,ours_status,ours_position_mm,ours_yaw_deg,ours_ms,opencv_status"
        ));
        assert_eq!(lines.clone().count(), 6);
        for line in lines {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), 13, "{line}");
            assert_eq!(cells[2].split(' ').count(), 3, "k = 3 neighbours: {line}");
        }
    }

    // A query set without ground truth.
    let no_truth = dir.join("no-truth");
    copy_dir(Path::new(&query), Path::new(&no_truth));
    std::fs::remove_file(format!("{no_truth}/groundtruth.tum")).unwrap();
    let mut args = base.to_vec();
    args.extend(["--dataset", &no_truth]);
    let err = fails(&args);
    assert!(err.contains("ground truth"), "{err}");

    // A query camera of another size than the map's.
    let other = dir.join("other-camera");
    copy_dir(Path::new(&query), Path::new(&other));
    let toml = std::fs::read_to_string(format!("{other}/dataset.toml")).unwrap();
    assert!(toml.contains("width = 404"), "{toml}");
    std::fs::write(
        format!("{other}/dataset.toml"),
        toml.replace("width = 404", "width = 400"),
    )
    .unwrap();
    let mut args = base.to_vec();
    args.extend(["--dataset", &other]);
    let err = fails(&args);
    assert!(err.contains("404x304") && err.contains("400x304"), "{err}");

    // The map with another mapping dataset: its images are not the map's.
    let mut args = base.to_vec();
    args[4] = &query;
    args.extend(["--dataset", &query]);
    let err = fails(&args);
    assert!(err.contains("matches no frame"), "{err}");
}
