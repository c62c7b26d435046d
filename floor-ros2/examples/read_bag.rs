//! Reads a bag written by another implementation (`scripts/check_bag.py write`, Python
//! rosbags) with floor-ros2's reader and decoders, and checks it against the expectations
//! that script wrote: fixes and `/initialpose` (stamp exact, pose within 1e-9), odometry, and
//! every frame through `image_to_grey` (mono8 and mono16 exact, colour within half a grey
//! level of the real-valued BT.601 luma).
//!
//! `cargo run -p floor-ros2 --example read_bag -- BAG_DIR EXPECTED_DIR`

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use floor_ros2::convert::{self, pose_msg_to_planar};
use floor_ros2::msg::{Image, Odometry, PoseWithCovarianceStamped, Quaternion};
use floor_ros2::{GreyImage, image_to_grey, read_bag};

type Error = Box<dyn std::error::Error>;

const TOL: f64 = 1e-9;

/// TUM seconds to nanoseconds, exactly: the digits, not a float.
fn tum_ns(s: &str) -> Result<i64, Error> {
    let (sec, frac) = s.split_once('.').unwrap_or((s, ""));
    let frac = format!("{frac:0<9}");
    if frac.len() > 9 {
        return Err(format!("stamp {s} finer than 1 ns").into());
    }
    Ok(sec.parse::<i64>()? * 1_000_000_000 + frac.parse::<i64>()?)
}

fn read_tum(path: &Path) -> Result<BTreeMap<i64, [f64; 7]>, Error> {
    let mut out = BTreeMap::new();
    for line in std::fs::read_to_string(path)?.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() || f[0].starts_with('#') {
            continue;
        }
        let mut v = [0.0; 7];
        for (x, s) in v.iter_mut().zip(&f[1..]) {
            *x = s.parse()?;
        }
        out.insert(tum_ns(f[0])?, v);
    }
    Ok(out)
}

fn close(got: f64, want: f64, what: &str) -> Result<(), Error> {
    if (got - want).abs() <= TOL {
        Ok(())
    } else {
        Err(format!("{what}: {got} vs {want} (tolerance {TOL})").into())
    }
}

/// A planar pose against a TUM row: x, y, z = 0 and the unit quaternion of the yaw.
fn check_pose(x: f64, y: f64, yaw: f64, want: &[f64; 7], what: &str) -> Result<(), Error> {
    let q = Quaternion::from_yaw(yaw);
    // q and -q are the same rotation.
    let sign = if q.w * want[6] + q.z * want[5] < 0.0 {
        -1.0
    } else {
        1.0
    };
    let got = [x, y, 0.0, 0.0, 0.0, sign * q.z, sign * q.w];
    let names = ["x", "y", "z", "qx", "qy", "qz", "qw"];
    for ((g, w), name) in got.iter().zip(want).zip(names) {
        close(*g, *w, &format!("{what} {name}"))?;
    }
    Ok(())
}

fn run(bag: &Path, expected: &Path) -> Result<String, Error> {
    let poses = read_tum(&expected.join("pose.tum"))?;
    let initial = read_tum(&expected.join("initialpose.tum"))?;
    let odoms = read_tum(&expected.join("odom.tum"))?;
    let mut images = BTreeMap::new();
    for line in std::fs::read_to_string(expected.join("images.tsv"))?.lines() {
        let f: Vec<&str> = line.split('\t').collect();
        let grey: Vec<f64> = f[4].split(',').map(str::parse).collect::<Result<_, _>>()?;
        images.insert(f[0].parse::<u64>()?, (f[1].to_owned(), grey));
    }
    let mut counts = BTreeMap::<String, usize>::new();
    for m in read_bag(bag)? {
        *counts.entry(m.topic.clone()).or_default() += 1;
        let what = format!("{} at {}", m.topic, m.log_time);
        match m.topic.as_str() {
            "/floor/pose" | "/initialpose" => {
                let msg = m.decode::<PoseWithCovarianceStamped>()?;
                let p = pose_msg_to_planar(&msg)?;
                let ns = p.stamp.to_nanos();
                if ns as u64 != m.log_time || p.frame_id != "map" {
                    return Err(format!("{what}: stamp {ns} / frame {}", p.frame_id).into());
                }
                let table = if m.topic == "/floor/pose" {
                    &poses
                } else {
                    &initial
                };
                let want = table
                    .get(&ns)
                    .ok_or(format!("{what}: not in the TUM file"))?;
                check_pose(p.pose.x, p.pose.y, p.pose.yaw, want, &what)?;
                close(p.covariance[2][2], 1e-6, &format!("{what} yaw variance"))?;
            }
            "/odom" => {
                let o = m.decode::<Odometry>()?;
                let ns = o.header.stamp.to_nanos();
                let p = convert::pose_to_planar(&o.pose.pose, "odom")?;
                let want = odoms.get(&ns).ok_or(format!("{what}: not in odom.tum"))?;
                check_pose(p.x, p.y, p.yaw, want, &what)?;
                if o.child_frame_id != "base_link" || o.twist.twist.linear.x != 0.5 {
                    return Err(format!("{what}: child frame or twist").into());
                }
            }
            "/floor/image" => {
                let msg = m.decode::<Image>()?;
                let (enc, want) = images
                    .get(&m.log_time)
                    .ok_or(format!("{what}: not in images.tsv"))?;
                let got: Vec<f64> = match image_to_grey(&msg)? {
                    GreyImage::Eight(g) => g.as_raw().iter().map(|&v| f64::from(v)).collect(),
                    GreyImage::Sixteen(g) => g.as_raw().iter().map(|&v| f64::from(v)).collect(),
                };
                let tol = if enc.ends_with('8') && enc != "mono8" {
                    0.5 + 1e-6
                } else {
                    0.0
                };
                if got.len() != want.len() || got.iter().zip(want).any(|(g, w)| (g - w).abs() > tol)
                {
                    return Err(format!("{what} ({enc}): grey {got:?}, expected {want:?}").into());
                }
                *counts.entry(format!("  {enc}")).or_default() += 1;
            }
            other => return Err(format!("unexpected topic {other}").into()),
        }
    }
    let n = |t: &str| counts.get(t).copied().unwrap_or(0);
    if n("/floor/pose") != poses.len()
        || n("/initialpose") != initial.len()
        || n("/odom") != odoms.len()
        || n("/floor/image") != images.len()
    {
        return Err(format!("message counts {counts:?}").into());
    }
    Ok(format!("{counts:?}"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [bag, expected] = args.as_slice() else {
        eprintln!("usage: read_bag BAG_DIR EXPECTED_DIR");
        return ExitCode::from(2);
    };
    match run(Path::new(bag), Path::new(expected)) {
        Ok(counts) => {
            println!("{bag}: every message decodes and matches {expected} within {TOL}: {counts}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("read_bag: MISMATCH: {e}");
            ExitCode::FAILURE
        }
    }
}
