//! `groundtruth.tum` on arbitrary text: parsing never panics, poses are finite with yaw in
//! `[-pi, pi)`, and `write_tum_lines` writes poses that parse back to the same timestamps and
//! positions (exactly) and yaws (within `YAW_TOL`: the yaw goes through a quaternion).
#![no_main]

use std::path::Path;

use floor_io::tum::{parse_tum, write_tum_lines};
use floor_pose::angle_distance;
use libfuzzer_sys::fuzz_target;

const YAW_TOL: f64 = 1e-12;

fuzz_target!(|text: &str| {
    let path = Path::new("groundtruth.tum");
    let Ok(poses) = parse_tum(path, text) else {
        return;
    };
    for p in &poses {
        assert!(p.timestamp.is_finite() && p.pose.is_finite());
        let yaw = p.pose.yaw;
        assert!(
            (-std::f64::consts::PI..std::f64::consts::PI).contains(&yaw),
            "yaw {yaw}"
        );
    }
    let mut out = Vec::new();
    write_tum_lines(&mut out, poses.iter().map(|p| (p.timestamp, p.pose))).expect("to a Vec");
    let written = String::from_utf8(out).expect("the writer writes UTF-8");
    let again = parse_tum(path, &written)
        .unwrap_or_else(|e| panic!("written TUM does not parse: {e}\n{written}"));
    assert_eq!(again.len(), poses.len());
    for (a, p) in again.iter().zip(&poses) {
        assert_eq!(a.timestamp.to_bits(), p.timestamp.to_bits(), "{written}");
        assert_eq!((a.pose.x, a.pose.y), (p.pose.x, p.pose.y), "{written}");
        let d = angle_distance(a.pose.yaw, p.pose.yaw);
        assert!(
            d <= YAW_TOL,
            "yaw {} became {} ({d} rad)",
            p.pose.yaw,
            a.pose.yaw
        );
    }
});
