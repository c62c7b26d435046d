//! TUM trajectory files: `timestamp tx ty tz qx qy qz qw`, `#` comments, planar poses only.

use std::io::Write;
use std::path::Path;

use crate::{DataError, Pose2};

/// One pose of a TUM file with the line it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TumPose {
    /// Seconds.
    pub timestamp: f64,
    /// The pose (`base_link` in `map` for ground truth).
    pub pose: Pose2,
    /// 1-based line number in the file (0 for poses not read from a file).
    pub line: usize,
}

/// Tolerance for the out-of-plane components (`z`, `qx`, `qy`) and the quaternion norm.
pub const PLANAR_TOLERANCE: f64 = 1e-6;

/// Parses the text of a TUM file. `path` is only used in errors.
///
/// # Errors
/// [`DataError::Parse`] for a line without 8 numbers, a non-planar pose or a quaternion that is not
/// unit length; [`DataError::NonFinite`] for NaN or infinite fields.
pub fn parse_tum(path: &Path, text: &str) -> Result<Vec<TumPose>, DataError> {
    const FIELDS: [&str; 8] = ["timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"];
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.trim();
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let mut v = [0.0f64; 8];
        let mut n = 0;
        for tok in content.split_whitespace() {
            if n == 8 {
                return Err(DataError::parse(
                    path,
                    line,
                    "8 numbers `timestamp tx ty tz qx qy qz qw`",
                    content,
                ));
            }
            v[n] = tok.parse::<f64>().map_err(|_| {
                DataError::parse(path, line, format!("a number for `{}`", FIELDS[n]), tok)
            })?;
            if !v[n].is_finite() {
                return Err(DataError::NonFinite {
                    path: path.into(),
                    line,
                    field: FIELDS[n],
                });
            }
            n += 1;
        }
        if n != 8 {
            return Err(DataError::parse(
                path,
                line,
                "8 numbers `timestamp tx ty tz qx qy qz qw`",
                content,
            ));
        }
        let [t, x, y, z, qx, qy, qz, qw] = v;
        if z.abs() > PLANAR_TOLERANCE || qx.abs() > PLANAR_TOLERANCE || qy.abs() > PLANAR_TOLERANCE
        {
            return Err(DataError::parse(
                path,
                line,
                "a planar pose (tz = qx = qy = 0)",
                content,
            ));
        }
        let norm = (qz * qz + qw * qw).sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(DataError::parse(
                path,
                line,
                "a unit quaternion (qz^2 + qw^2 = 1)",
                content,
            ));
        }
        out.push(TumPose {
            timestamp: t,
            pose: Pose2::new(x, y, 2.0 * qz.atan2(qw)),
            line,
        });
    }
    Ok(out)
}

/// Reads and parses a TUM file.
///
/// # Errors
/// [`DataError::Io`] if it cannot be read, else as [`parse_tum`].
pub fn read_tum(path: &Path) -> Result<Vec<TumPose>, DataError> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    parse_tum(path, &text)
}

/// Writes poses as TUM lines (shortest round-trip decimal form).
///
/// # Errors
/// Whatever the writer returns.
pub fn write_tum_lines(
    w: &mut dyn Write,
    poses: impl IntoIterator<Item = (f64, Pose2)>,
) -> std::io::Result<()> {
    for (t, p) in poses {
        let (qz, qw) = (0.5 * p.yaw).sin_cos();
        writeln!(w, "{t} {} {} 0 0 0 {qz} {qw}", p.x, p.y)?;
    }
    Ok(())
}

/// Writes a TUM file atomically.
///
/// # Errors
/// [`DataError::Io`] naming the file.
pub fn write_tum(path: &Path, poses: &[(f64, Pose2)]) -> Result<(), DataError> {
    crate::atomic::write_atomic(path, |w| write_tum_lines(w, poses.iter().copied()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact_in_position() {
        let poses = [
            (0.0, Pose2::new(0.1, -0.2, 0.3)),
            (1.0 / 60.0, Pose2::new(1e-7, 12.5, -3.1)),
        ];
        let mut buf = Vec::new();
        write_tum_lines(&mut buf, poses.iter().copied()).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let back = parse_tum(Path::new("x.tum"), &text).unwrap();
        for ((t, p), b) in poses.iter().zip(&back) {
            assert_eq!(*t, b.timestamp);
            assert_eq!(p.x, b.pose.x);
            assert_eq!(p.y, b.pose.y);
            assert!((p.yaw - b.pose.yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_lines_name_the_line() {
        let p = Path::new("g.tum");
        let cases = [
            "# ok\n0 0 0 0 0 0 0 1\n1 2 3\n",
            "# ok\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 x\n",
            "# ok\n0 0 0 0 0 0 0 1\n1 0 0 0.5 0 0 0 1\n",
            "# ok\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0.5 0.5\n",
            "# ok\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1 9\n",
            "# ok\n0 0 0 0 0 0 0 1\n1 NaN 0 0 0 0 0 1\n",
        ];
        for c in cases {
            let e = parse_tum(p, c).unwrap_err();
            assert_eq!(e.line(), Some(3), "{c:?}: {e}");
            assert!(e.to_string().starts_with("g.tum:3:"), "{e}");
        }
        let e = parse_tum(p, "0 inf 0 0 0 0 0 1\n").unwrap_err();
        assert!(
            matches!(
                e,
                DataError::NonFinite {
                    field: "tx",
                    line: 1,
                    ..
                }
            ),
            "{e}"
        );
    }
}
