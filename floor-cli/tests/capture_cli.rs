//! `floor synth`'s capture effects and floor changes, end to end on a tiny area.

mod common;

use clap::Parser;
use common::synth_in_process as synth;
use floor_io::Dataset;

#[test]
fn capture_effects_are_per_set_and_keep_the_truth_exact() {
    let root = std::env::temp_dir().join(format!("floor-cli-test-capture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (plain, captured) = (root.join("plain"), root.join("captured"));
    synth(&plain, &[]).unwrap();
    synth(
        &captured,
        &[
            "--map-capture",
            "none",
            "--query-capture",
            "tilt=1.5,height=0.02,blur=5,gradient=0.35,hotspot=0.2,jpeg=55-95,debris=0.15",
            "--floor-change",
            "0.1",
        ],
    )
    .unwrap();
    let open = |root: &std::path::Path, set: &str| Dataset::open_map(root.join(set)).unwrap();
    // The map set has no capture and the original floor: the same frames, byte for byte.
    let (m0, m1) = (open(&plain, "map"), open(&captured, "map"));
    for i in 0..m0.len() {
        assert_eq!(m0.load_image(i).unwrap(), m1.load_image(i).unwrap());
        assert_eq!(m0.camera_pose(i), m1.camera_pose(i));
    }
    // The queries are tilted and raised: their truth moved from the nadir by up to
    // h tan(tilt), a few millimetres; the images changed; no lens is listed.
    let (q0, q1) = (open(&plain, "query"), open(&captured, "query"));
    assert!(q1.meta().camera.optics.is_none());
    for i in 0..q0.len() {
        let (a, b) = (q0.camera_pose(i).unwrap(), q1.camera_pose(i).unwrap());
        let moved = (a.x - b.x).hypot(a.y - b.y);
        assert!(moved < 5e-3, "{moved}");
        assert!((a.yaw - b.yaw).abs() < 0.01);
        assert_ne!(q0.load_image(i).unwrap(), q1.load_image(i).unwrap());
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_capture_arguments_are_refused_with_the_key_and_range() {
    let parse = |extra: &[&str]| {
        let mut argv = vec!["floor", "synth", "--out", "x"];
        argv.extend_from_slice(extra);
        floor_cli::Cli::try_parse_from(argv)
            .err()
            .map(|e| e.to_string())
    };
    let e = parse(&["--capture", "tilt=12"]).unwrap();
    assert!(e.contains("tilt") && e.contains("[0, 10)"), "{e}");
    let e = parse(&["--query-capture", "jpeg=20-10"]).unwrap();
    assert!(
        e.contains("jpeg") && e.contains("1 <= LO <= HI <= 100"),
        "{e}"
    );
    let e = parse(&["--map-capture", "sparkle=1"]).unwrap();
    assert!(e.contains("sparkle") && e.contains("moderate"), "{e}");
    let e = parse(&["--capture", "debris=0.9"]).unwrap();
    assert!(e.contains("debris"), "{e}");
    assert!(parse(&["--capture", "moderate,blur=5"]).is_none());
    let e = floor_cli::Cli::try_parse_from(["floor", "demo", "--capture", "height=1"])
        .err()
        .map(|e| e.to_string())
        .unwrap();
    assert!(e.contains("height") && e.contains("[0, 0.2)"), "{e}");
    // Lens terms need a focal length; the floor change is a fraction.
    let dir = std::env::temp_dir().join(format!("floor-cli-test-badcap-{}", std::process::id()));
    let e = synth(&dir, &["--k3", "0.01"]).unwrap_err().to_string();
    assert!(e.contains("--k3") && e.contains("--focal-px"), "{e}");
    let e = synth(&dir, &["--floor-change", "1.5"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("--floor-change"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
