//! `floor run` on a short synthetic trajectory with a kidnap: tracking, relocalization, the
//! run files written as it goes, JSON lines and the rosbag2 output.

mod common;
use common::{TempDir, fails, fast_map, ok, synth_floor};

#[test]
fn a_tracked_trajectory_with_a_kidnap() {
    let dir = TempDir::new("run");
    let root = synth_floor(
        &dir,
        "0.08",
        &[
            "--queries",
            "40",
            "--query-path",
            "trajectory",
            "--speed",
            "0.1",
            "--seed",
            "5",
        ],
    );
    let map = fast_map(&dir, &root);
    // The trajectory's frames, then its first frames again: a jump back in place, not in time.
    let seq = dir.path("seq");
    std::fs::create_dir_all(&seq).unwrap();
    let images = std::fs::read_to_string(format!("{root}/query/images.csv")).unwrap();
    let names: Vec<String> = images
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().to_owned())
        .collect();
    let order: Vec<&String> = names.iter().chain(names.iter().take(10)).collect();
    for (i, name) in order.iter().enumerate() {
        std::fs::copy(
            format!("{root}/query/{name}"),
            seq.join(format!("{i:04}.png")),
        )
        .unwrap();
    }
    let run = dir.join("out");
    let bag = dir.join("bag");
    let stdout = ok(&[
        "run",
        "--map",
        &map,
        "--images",
        seq.to_str().unwrap(),
        "--rate",
        "60",
        "--camera",
        &format!("{root}/query/dataset.toml"),
        "--fast",
        "--json",
        "--mcap",
        &bag,
        "--out",
        &run,
    ]);
    let frames = std::fs::read_to_string(format!("{run}/frames.csv")).unwrap();
    let rows: Vec<Vec<&str>> = frames
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), order.len());
    let mode = |m: &str| rows.iter().filter(|r| r[14] == m).count();
    assert!(mode("tracked") >= 30, "{frames}");
    // The jump back is noticed and the frame placed by a global search.
    assert!(mode("relocalized") >= 1, "{frames}");
    assert_eq!(rows[0][14], "global");
    let placed = rows.iter().filter(|r| r[2] == "ok").count();
    assert!(placed >= order.len() - 1, "{frames}");
    let tum = std::fs::read_to_string(format!("{run}/estimate.tum")).unwrap();
    assert_eq!(tum.lines().count(), placed);
    // One JSON object per frame, in order.
    let json: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(json.len(), order.len());
    assert_eq!(json[0]["mode"], "global");
    assert!(std::path::Path::new(&bag).join("metadata.yaml").is_file());
    // No source, or two, is refused by the argument parser.
    fails(&["run", "--map", &map, "--out", &run]);
    fails(&[
        "run",
        "--map",
        &map,
        "--out",
        &run,
        "--images",
        "a",
        "--dataset",
        "b",
    ]);
}
