//! Golden encodings worked out by hand from the CDR rules, round trips, malformed input.

use super::*;
use proptest::prelude::*;

/// The 8 little-endian bytes of an `f64`, spelled out in the tables below as hex.
const F_1_5: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xf8, 0x3f]; // 1.5  = 0x3ff8_0000_0000_0000
const F_M2: [u8; 8] = [0, 0, 0, 0, 0, 0, 0x00, 0xc0]; // -2.0 = 0xc000_0000_0000_0000
const F_1: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xf0, 0x3f]; // 1.0  = 0x3ff0_0000_0000_0000
const F_Q: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xd0, 0x3f]; // 0.25 = 0x3fd0_0000_0000_0000
const F_0: [u8; 8] = [0; 8];

fn pose_msg(frame_id: &str) -> PoseWithCovarianceStamped {
    let mut covariance = [0.0; 36];
    covariance[0] = 0.25; // (x, x)
    covariance[35] = 1.0; // (yaw, yaw)
    PoseWithCovarianceStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: frame_id.into(),
        },
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: 1.5,
                    y: -2.0,
                    z: 0.0,
                },
                orientation: Quaternion::IDENTITY,
            },
            covariance,
        },
    }
}

#[test]
fn pose_with_covariance_stamped_golden() {
    // Offsets are body offsets (after the 4-byte header); f64 sit on multiples of 8.
    let mut e: Vec<u8> = vec![0x00, 0x01, 0x00, 0x00]; // CDR_LE, no options
    e.extend([0x01, 0, 0, 0]); //  0: header.stamp.sec = 1
    e.extend([0x02, 0, 0, 0]); //  4: header.stamp.nanosec = 2
    e.extend([0x04, 0, 0, 0]); //  8: frame_id length 4 (3 chars + NUL)
    e.extend(*b"map\0"); //        12: "map", NUL; ends at 16, already 8-aligned
    e.extend(F_1_5); //            16: position.x
    e.extend(F_M2); //             24: position.y
    e.extend(F_0); //              32: position.z
    e.extend(F_0); //              40: orientation.x
    e.extend(F_0); //              48: orientation.y
    e.extend(F_0); //              56: orientation.z
    e.extend(F_1); //              64: orientation.w
    e.extend(F_Q); //              72: covariance[0]
    for _ in 1..35 {
        e.extend(F_0); //          80..352: covariance[1..35]
    }
    e.extend(F_1); //             352: covariance[35]; body is 360 bytes
    assert_eq!(e.len(), 4 + 360);
    let m = pose_msg("map");
    assert_eq!(m.to_cdr(), e);
    assert_eq!(PoseWithCovarianceStamped::from_cdr(&e).unwrap(), m);

    // "odom" (length 5) ends the string at body 17: 7 zero bytes pad position.x to 24.
    let b = pose_msg("odom").to_cdr();
    assert_eq!(&b[4 + 8..4 + 17], &[5, 0, 0, 0, b'o', b'd', b'o', b'm', 0]);
    assert_eq!(&b[4 + 17..4 + 24], &[0; 7]);
    assert_eq!(&b[4 + 24..4 + 32], &F_1_5);
    assert_eq!(b.len(), 4 + 368);
}

#[test]
fn image_golden() {
    let m = Image {
        header: Header {
            stamp: Time {
                sec: 10,
                nanosec: 0,
            },
            frame_id: "cam".into(),
        },
        height: 2,
        width: 3,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 3,
        data: vec![1, 2, 3, 4, 5, 6],
    };
    #[rustfmt::skip]
    let e = [
        0x00, 0x01, 0x00, 0x00,                         // CDR_LE
        0x0a, 0, 0, 0,                                  //  0: stamp.sec = 10
        0, 0, 0, 0,                                     //  4: stamp.nanosec = 0
        0x04, 0, 0, 0, b'c', b'a', b'm', 0,             //  8: frame_id "cam"
        0x02, 0, 0, 0,                                  // 16: height = 2
        0x03, 0, 0, 0,                                  // 20: width = 3
        0x06, 0, 0, 0, b'm', b'o', b'n', b'o', b'8', 0, // 24: encoding "mono8", ends at 34
        0x00,                                           // 34: is_bigendian (1-aligned)
        0x00,                                           // 35: pad step to 36
        0x03, 0, 0, 0,                                  // 36: step = 3
        0x06, 0, 0, 0,                                  // 40: data length 6
        1, 2, 3, 4, 5, 6,                               // 44: data; body is 50 bytes
    ];
    assert_eq!(m.to_cdr(), e);
    assert_eq!(Image::from_cdr(&e).unwrap(), m);
}

#[test]
fn tf_message_golden() {
    let m = TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "map".into(),
            },
            child_frame_id: "odom".into(),
            transform: Transform {
                translation: Point {
                    x: 1.5,
                    y: -2.0,
                    z: 0.0,
                },
                rotation: Quaternion::IDENTITY,
            },
        }],
    };
    let mut e: Vec<u8> = vec![0x00, 0x01, 0x00, 0x00];
    e.extend([0x01, 0, 0, 0]); //                     0: one transform
    e.extend([0x01, 0, 0, 0]); //                     4: stamp.sec
    e.extend([0x02, 0, 0, 0]); //                     8: stamp.nanosec
    e.extend([0x04, 0, 0, 0]); //                    12: frame_id length
    e.extend(*b"map\0"); //                          16
    e.extend([0x05, 0, 0, 0]); //                    20: child_frame_id length
    e.extend(*b"odom\0"); //                         24..29
    e.extend([0, 0, 0]); //                          29: pad to 32
    for f in [F_1_5, F_M2, F_0, F_0, F_0, F_0, F_1] {
        e.extend(f); //                              32..88: translation, rotation
    }
    assert_eq!(e.len(), 4 + 88);
    assert_eq!(m.to_cdr(), e);
    assert_eq!(TfMessage::from_cdr(&e).unwrap(), m);
}

#[test]
fn odometry_layout() {
    let m = Odometry {
        header: Header {
            stamp: Time { sec: 3, nanosec: 4 },
            frame_id: "odom".into(),
        },
        child_frame_id: "base_link".into(),
        ..Odometry::default()
    };
    let b = m.to_cdr();
    // 0 stamp, 8 "odom" (to 17), 20 "base_link" (length 10, to 34), 40 pose (7 f64),
    // 96 covariance (36), 384 twist (6), 432 covariance (36): 720 bytes of body.
    assert_eq!(b.len(), 4 + 720);
    assert_eq!(&b[4 + 20..4 + 24], &[10, 0, 0, 0]);
    assert_eq!(&b[4 + 34..4 + 40], &[0; 6]);
    assert_eq!(&b[4 + 88..4 + 96], &F_1); // pose.orientation.w
    assert_eq!(Odometry::from_cdr(&b).unwrap(), m);
}

#[test]
fn middleware_padding_is_accepted_and_more_is_not() {
    let mut b = pose_msg("odom").to_cdr();
    b.extend([0, 0, 0]);
    assert!(PoseWithCovarianceStamped::from_cdr(&b).is_ok());
    b.push(0);
    assert!(matches!(
        PoseWithCovarianceStamped::from_cdr(&b),
        Err(CdrError::TrailingBytes { count: 4, .. })
    ));
}

#[test]
fn every_prefix_is_refused() {
    type Refused = fn(&[u8]) -> bool;
    let messages: Vec<(Vec<u8>, Refused)> = vec![
        (pose_msg("map").to_cdr(), |b| {
            PoseWithCovarianceStamped::from_cdr(b).is_err()
        }),
        (image_msg(5, 3).to_cdr(), |b| Image::from_cdr(b).is_err()),
        (Odometry::default().to_cdr(), |b| {
            Odometry::from_cdr(b).is_err()
        }),
        (
            TfMessage {
                transforms: vec![TransformStamped::default(); 2],
            }
            .to_cdr(),
            |b| TfMessage::from_cdr(b).is_err(),
        ),
    ];
    for (bytes, refused) in messages {
        for n in 0..bytes.len() {
            assert!(
                refused(&bytes[..n]),
                "prefix of {n} of {} bytes",
                bytes.len()
            );
        }
    }
}

#[test]
fn absurd_lengths_are_refused_before_allocating() {
    let mut b = image_msg(4, 4).to_cdr();
    // The data length at body 40, as in the golden test (frame "cam", encoding "mono8").
    b[4 + 40..4 + 44].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        Image::from_cdr(&b),
        Err(CdrError::SequenceLength {
            field: "data",
            count: u32::MAX,
            ..
        })
    ));
    let mut b = TfMessage::default().to_cdr();
    b[4..8].copy_from_slice(&0x4000_0000u32.to_le_bytes());
    assert!(matches!(
        TfMessage::from_cdr(&b),
        Err(CdrError::SequenceLength {
            field: "transforms",
            ..
        })
    ));
    let mut b = pose_msg("map").to_cdr();
    b[4 + 8..4 + 12].copy_from_slice(&1000u32.to_le_bytes());
    let err = PoseWithCovarianceStamped::from_cdr(&b).unwrap_err();
    assert!(matches!(
        err,
        CdrError::StringLength {
            field: "header.frame_id",
            len: 1000,
            ..
        }
    ));
}

fn image_msg(w: u32, h: u32) -> Image {
    Image {
        header: Header {
            stamp: Time {
                sec: 10,
                nanosec: 0,
            },
            frame_id: "cam".into(),
        },
        height: h,
        width: w,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: w,
        data: (0..w * h).map(|i| i as u8).collect(),
    }
}

#[test]
fn yaw_quaternion_round_trip() {
    for i in -40..40 {
        let yaw = f64::from(i) * 0.0785;
        let q = Quaternion::from_yaw(yaw);
        assert!((q.yaw().unwrap() - yaw).abs() < 1e-14, "{yaw}");
        // A scaled quaternion has the same yaw.
        let s = Quaternion {
            x: q.x * 3.0,
            y: q.y * 3.0,
            z: q.z * 3.0,
            w: q.w * 3.0,
        };
        assert!((s.yaw().unwrap() - yaw).abs() < 1e-14);
    }
    assert_eq!(
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0
        }
        .yaw(),
        None
    );
    assert_eq!(
        Quaternion {
            x: f64::NAN,
            ..Quaternion::IDENTITY
        }
        .yaw(),
        None
    );
}

#[test]
fn time_from_nanos() {
    assert_eq!(
        Time::from_nanos(1_500_000_000),
        Some(Time {
            sec: 1,
            nanosec: 500_000_000
        })
    );
    assert_eq!(
        Time::from_nanos(-1),
        Some(Time {
            sec: -1,
            nanosec: 999_999_999
        })
    );
    assert_eq!(Time::from_nanos(i64::MAX), None);
    let t = Time::from_nanos(1_700_000_000_123_456_789).unwrap();
    assert_eq!(t.to_nanos(), 1_700_000_000_123_456_789);
}

fn string() -> impl Strategy<Value = String> {
    "[a-z_/]{0,12}"
}

fn header() -> impl Strategy<Value = Header> {
    (any::<i32>(), 0u32..1_000_000_000, string()).prop_map(|(sec, nanosec, frame_id)| Header {
        stamp: Time { sec, nanosec },
        frame_id,
    })
}

fn pose() -> impl Strategy<Value = Pose> {
    prop::array::uniform7(any::<f64>()).prop_map(|v| Pose {
        position: Point {
            x: v[0],
            y: v[1],
            z: v[2],
        },
        orientation: Quaternion {
            x: v[3],
            y: v[4],
            z: v[5],
            w: v[6],
        },
    })
}

fn cov() -> impl Strategy<Value = [f64; 36]> {
    prop::collection::vec(any::<f64>(), 36).prop_map(|v| {
        let mut a = [0.0; 36];
        a.copy_from_slice(&v);
        a
    })
}

/// Encoding what was decoded gives the same bytes: holds for NaN payloads too.
fn reencodes<M: Message>(m: &M) -> Result<(), TestCaseError> {
    let b = m.to_cdr();
    let back = M::from_cdr(&b).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(back.to_cdr(), b);
    Ok(())
}

proptest! {
    #[test]
    fn pose_round_trips(header in header(), pose in pose(), covariance in cov()) {
        reencodes(&PoseWithCovarianceStamped {
            header,
            pose: PoseWithCovariance { pose, covariance },
        })?;
    }

    #[test]
    fn odometry_round_trips(header in header(), child in string(), pose in pose(),
                            c1 in cov(), c2 in cov(), t in prop::array::uniform6(any::<f64>())) {
        reencodes(&Odometry {
            header,
            child_frame_id: child,
            pose: PoseWithCovariance { pose, covariance: c1 },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Point { x: t[0], y: t[1], z: t[2] },
                    angular: Point { x: t[3], y: t[4], z: t[5] },
                },
                covariance: c2,
            },
        })?;
    }

    #[test]
    fn image_round_trips(header in header(), encoding in string(), big in any::<u8>(),
                         (w, h, step) in (0u32..9, 0u32..9, 0u32..30),
                         data in prop::collection::vec(any::<u8>(), 0..80)) {
        let m = Image { header, height: h, width: w, encoding, is_bigendian: big, step, data };
        reencodes(&m)?;
        prop_assert_eq!(Image::from_cdr(&m.to_cdr()).unwrap(), m);
    }

    #[test]
    fn tf_round_trips(items in prop::collection::vec((header(), string(), pose()), 0..4)) {
        let transforms = items
            .into_iter()
            .map(|(header, child_frame_id, p)| TransformStamped {
                header,
                child_frame_id,
                transform: Transform { translation: p.position, rotation: p.orientation },
            })
            .collect();
        reencodes(&TfMessage { transforms })?;
    }

    /// Arbitrary bytes never panic any decoder.
    #[test]
    fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = PoseWithCovarianceStamped::from_cdr(&bytes);
        let _ = Image::from_cdr(&bytes);
        let _ = Odometry::from_cdr(&bytes);
        let _ = TfMessage::from_cdr(&bytes);
        let _ = TransformStamped::from_cdr(&bytes);
    }

    /// A valid message with bytes overwritten decodes or fails, never panics; a failure
    /// names a field or the header.
    #[test]
    fn corrupted_messages_never_panic(
        at in prop::collection::vec((0usize..400, any::<u8>()), 1..6),
    ) {
        for mut b in [image_msg(7, 3).to_cdr(), pose_msg("odom").to_cdr(),
                      Odometry::default().to_cdr()] {
            let n = b.len();
            for &(i, v) in &at {
                b[i % n] = v;
            }
            if let Err(e) = Image::from_cdr(&b) {
                prop_assert!(!e.to_string().is_empty());
            }
            let _ = PoseWithCovarianceStamped::from_cdr(&b);
            let _ = Odometry::from_cdr(&b);
        }
    }
}
