//! `floor synth` end to end on a tiny area.

mod common;

use clap::Parser;
use floor_io::Dataset;

#[test]
fn synth_writes_a_map_and_a_query_set() {
    let dir = std::env::temp_dir().join(format!("floor-cli-test-synth-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    common::synth_in_process(
        &dir,
        &[
            "--query-path",
            "trajectory",
            "--read-noise",
            "0.01",
            "--exposure",
            "0.002",
        ],
    )
    .unwrap();
    let map = Dataset::open_map(dir.join("map")).unwrap();
    // round(0.05 * sqrt(2232)) x round(0.03 * sqrt(2232)) = 2 x 1 cells.
    assert_eq!(map.len(), 2);
    assert_eq!(map.meta().camera, floor_io::Camera::HALF);
    map.verify_images().unwrap();
    let query = Dataset::open_map(dir.join("query")).unwrap();
    assert_eq!(query.len(), 3);
    assert!((query.frames()[1].timestamp - 1.0 / 60.0).abs() < 1e-12);
    assert!(floor_cli::disk_usage(&dir).unwrap() > 3 * 100_000);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_refused() {
    assert!(
        floor_cli::Cli::try_parse_from(["floor", "synth", "--out", "x", "--area", "-1"]).is_err()
    );
    assert!(
        floor_cli::Cli::try_parse_from(["floor", "synth", "--out", "x", "--texture", "carpet"])
            .is_err()
    );
    let cli = floor_cli::Cli::try_parse_from([
        "floor",
        "synth",
        "--out",
        "/nonexistent-dir/x",
        "--photo",
        "/nonexistent.png",
        "--quiet",
    ])
    .unwrap();
    let e = floor_cli::run(cli).unwrap_err();
    assert!(e.to_string().contains("--photo-mpp"), "{e}");
}
