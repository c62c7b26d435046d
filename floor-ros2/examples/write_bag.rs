//! Writes a small bag of fixes, frames, odometry and `map -> odom`, and the fixes as TUM,
//! for `scripts/check_bag.py read` to compare with an independent reader (Python rosbags).
//!
//! `cargo run -p floor-ros2 --example write_bag -- OUT_BAG_DIR OUT.tum`

use std::fmt::Write as _;
use std::process::ExitCode;

use floor_graph::Pose2;
use floor_ros2::bag::BagWriter;
use floor_ros2::convert::{BASE_FRAME, ODOM_FRAME, planar_to_pose};
use floor_ros2::msg::{Header, Image, Odometry, PoseWithCovariance, Quaternion, Time};

/// A stamp as TUM's seconds, exact to the nanosecond.
fn tum_stamp(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

fn run(bag_dir: &str, tum_path: &str) -> Result<(), Box<dyn std::error::Error>> {
    let mut bag = BagWriter::create(bag_dir)?;
    let mut tum = String::from("# timestamp x y z qx qy qz qw (base_link in map)\n");
    let t0: i64 = 1_700_000_000_000_000_000;
    for i in 0..40i64 {
        let stamp = t0 + i * 16_666_667 + 123;
        let s = i as f64;
        // Fixes that sweep yaw through the whole circle, including the wrap.
        let fix = Pose2::new(0.5 + 0.01 * s, -0.25 + 0.003 * s * s, -3.0 + 0.16 * s);
        let var = 1e-8 * (1.0 + s);
        let cov = [
            [var, 1e-10, 2e-9],
            [1e-10, 2.0 * var, -3e-9],
            [2e-9, -3e-9, 1e-6],
        ];

        let grey = image::GrayImage::from_fn(16, 12, |x, y| {
            image::Luma([((x * 13 + y * 7 + i as u32 * 3) % 256) as u8])
        });
        bag.write_grey(stamp, "floor_camera", &grey)?;
        if i % 10 == 0 {
            // A colour frame, as a camera driver would publish it.
            let (w, h) = (5u32, 3u32);
            let data: Vec<u8> = (0..w * h * 3).map(|k| (k * 17 % 256) as u8).collect();
            bag.write_image(
                stamp,
                &Image {
                    header: Header {
                        stamp: Time::from_nanos(stamp).ok_or("stamp")?,
                        frame_id: "floor_camera".into(),
                    },
                    height: h,
                    width: w,
                    encoding: "bgr8".into(),
                    is_bigendian: 0,
                    step: w * 3,
                    data,
                },
            )?;
        }
        bag.write_pose(stamp, &fix, &cov)?;

        let odom_pose = Pose2::new(0.1 * s, 0.02 * s, 0.3 - 0.15 * s);
        let odometry = Odometry {
            header: Header {
                stamp: Time::from_nanos(stamp).ok_or("stamp")?,
                frame_id: ODOM_FRAME.into(),
            },
            child_frame_id: BASE_FRAME.into(),
            pose: PoseWithCovariance {
                pose: planar_to_pose(&odom_pose),
                covariance: [0.0; 36],
            },
            ..Odometry::default()
        };
        bag.write("/odom", stamp, &odometry)?;
        bag.write_map_odom(stamp, &fix, &odometry)?;

        let q = Quaternion::from_yaw(fix.yaw);
        writeln!(
            tum,
            "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            tum_stamp(stamp),
            fix.x,
            fix.y,
            0.0,
            q.x,
            q.y,
            q.z,
            q.w
        )?;
    }
    let info = bag.finish()?;
    std::fs::write(tum_path, tum)?;
    println!(
        "{bag_dir}: {} messages on {} topics over {:.3} s",
        info.message_count,
        info.topics.len(),
        info.duration_ns as f64 * 1e-9
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [bag_dir, tum] = args.as_slice() else {
        eprintln!("usage: write_bag OUT_BAG_DIR OUT.tum");
        return ExitCode::from(2);
    };
    match run(bag_dir, tum) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("write_bag: {e}");
            ExitCode::FAILURE
        }
    }
}
