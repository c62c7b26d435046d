//! `dataset.toml`: the camera, its lens and its mount on the robot.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::FORMAT;
use crate::{Camera, DataError, Pose2};
use floor_graph::{Lens, Mount};

/// What `dataset.toml` says: the camera and its mount on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DatasetMeta {
    /// Image size, scale and, for a real camera, its lens (`[camera.lens]`) and its height,
    /// roll and pitch above the floor (`[camera.mount]`'s `height`, `roll`, `pitch`).
    pub camera: Camera,
    /// `T_base_camera`: the camera's pose in the robot's `base_link` frame.
    pub mount: Pose2,
}

impl DatasetMeta {
    /// A camera mounted at the robot's origin (identity mount).
    pub fn new(camera: Camera) -> Self {
        Self {
            camera,
            mount: Pose2::IDENTITY,
        }
    }

    /// The camera pose for a `base_link` pose: `base * mount`.
    pub fn camera_pose(&self, base: &Pose2) -> Pose2 {
        base.compose(&self.mount)
    }

    /// The `base_link` pose for a camera pose: `camera * mount^-1`.
    pub fn base_pose(&self, camera: &Pose2) -> Pose2 {
        camera.compose(&self.mount.inverse())
    }
}

#[derive(Serialize, Deserialize)]
struct MetaToml {
    format: String,
    camera: CameraToml,
}

#[derive(Serialize, Deserialize)]
struct CameraToml {
    width: u32,
    height: u32,
    meters_per_pixel: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lens: Option<Lens>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mount: Option<MountToml>,
}

#[derive(Serialize, Deserialize)]
struct MountToml {
    #[serde(default)]
    x: f64,
    #[serde(default)]
    y: f64,
    #[serde(default)]
    yaw: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    height: Option<f64>,
    #[serde(default)]
    roll: f64,
    #[serde(default)]
    pitch: f64,
}

/// How far `meters_per_pixel` may differ from a lens's `height / fx` (relative).
pub const SCALE_TOLERANCE: f64 = 1e-3;

fn line_of_offset(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn line_of_key(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map_or(0, |i| i + 1)
}

/// Parses the text of `dataset.toml`. `path` is only used in errors.
///
/// # Errors
/// [`DataError::UnknownFormat`] for another `format`; [`DataError::Parse`] for TOML errors, missing
/// keys and out-of-range values; [`DataError::NonFinite`] for a non-finite scale or mount.
pub fn parse_meta(path: &Path, text: &str) -> Result<DatasetMeta, DataError> {
    // The format is checked first, so a future format gets the right message.
    if let Ok(table) = text.parse::<toml::Table>() {
        match table.get("format") {
            Some(toml::Value::String(f)) if f == FORMAT => {}
            Some(other) => {
                let found = other
                    .as_str()
                    .map_or_else(|| other.to_string(), str::to_owned);
                return Err(DataError::UnknownFormat {
                    path: path.into(),
                    line: line_of_key(text, "format"),
                    found,
                });
            }
            None => {
                return Err(DataError::parse(
                    path,
                    1,
                    format!("a key `format = \"{FORMAT}\"`"),
                    text.lines().next().unwrap_or(""),
                ));
            }
        }
    }
    let raw: MetaToml = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(1, |s| line_of_offset(text, s.start));
        let found = text.lines().nth(line - 1).unwrap_or("").trim();
        DataError::parse(
            path,
            line,
            format!("valid dataset.toml ({})", e.message()),
            found,
        )
    })?;
    let c = &raw.camera;
    for (key, value) in [("width", c.width), ("height", c.height)] {
        if value == 0 {
            return Err(DataError::parse(
                path,
                line_of_key(text, key),
                format!("camera {key} of at least 1 px"),
                "0",
            ));
        }
    }
    if !c.meters_per_pixel.is_finite() {
        return Err(DataError::NonFinite {
            path: path.into(),
            line: line_of_key(text, "meters_per_pixel"),
            field: "meters_per_pixel",
        });
    }
    if c.meters_per_pixel <= 0.0 {
        return Err(DataError::parse(
            path,
            line_of_key(text, "meters_per_pixel"),
            "meters_per_pixel > 0",
            &c.meters_per_pixel.to_string(),
        ));
    }
    let mount = match &c.mount {
        None => Pose2::IDENTITY,
        Some(m) => {
            let fields = [
                ("x", m.x),
                ("y", m.y),
                ("yaw", m.yaw),
                ("roll", m.roll),
                ("pitch", m.pitch),
                ("height", m.height.unwrap_or(0.0)),
            ];
            for (field, v) in fields {
                if !v.is_finite() {
                    return Err(DataError::NonFinite {
                        path: path.into(),
                        line: line_of_key(text, field),
                        field,
                    });
                }
            }
            Pose2::new(m.x, m.y, m.yaw)
        }
    };
    let optics = parse_optics(path, text, c)?;
    let camera = Camera {
        optics,
        ..Camera::ideal(c.width, c.height, c.meters_per_pixel)
    };
    Ok(DatasetMeta { camera, mount })
}

/// The lens and the mount's height, roll and pitch, checked against the scale.
fn parse_optics(
    path: &Path,
    text: &str,
    c: &CameraToml,
) -> Result<Option<(Lens, Mount)>, DataError> {
    let tilted = c
        .mount
        .as_ref()
        .is_some_and(|m| m.roll != 0.0 || m.pitch != 0.0 || m.height.is_some());
    let Some(l) = &c.lens else {
        if tilted {
            return Err(DataError::parse(
                path,
                line_of_key(text, "height").max(line_of_key(text, "roll")),
                "a [camera.lens] section with the mount's height, roll or pitch",
                "no [camera.lens]",
            ));
        }
        return Ok(None);
    };
    let lens = *l;
    let fields = [
        ("fx", l.fx),
        ("fy", l.fy),
        ("cx", l.cx),
        ("cy", l.cy),
        ("k1", l.k1),
        ("k2", l.k2),
        ("p1", l.p1),
        ("p2", l.p2),
        ("k3", l.k3),
    ];
    for (field, v) in fields {
        if !v.is_finite() {
            return Err(DataError::NonFinite {
                path: path.into(),
                line: line_of_key(text, field),
                field,
            });
        }
    }
    let m = c.mount.as_ref();
    // Without a height, the scale gives it: the centre of projection is fx * scale above the
    // floor.
    let height = m
        .and_then(|m| m.height)
        .unwrap_or(l.fx * c.meters_per_pixel);
    let mount = Mount {
        height,
        roll: m.map_or(0.0, |m| m.roll),
        pitch: m.map_or(0.0, |m| m.pitch),
    };
    let camera = Camera::real(c.width, c.height, lens, mount).map_err(|e| {
        DataError::parse(
            path,
            line_of_key(text, "fx"),
            e.to_string(),
            "[camera.lens]",
        )
    })?;
    let relative = (camera.metres_per_pixel - c.meters_per_pixel).abs() / c.meters_per_pixel;
    if relative > SCALE_TOLERANCE {
        return Err(DataError::parse(
            path,
            line_of_key(text, "meters_per_pixel"),
            format!(
                "meters_per_pixel = mount height / fx = {} (within {SCALE_TOLERANCE} of it)",
                camera.metres_per_pixel
            ),
            &c.meters_per_pixel.to_string(),
        ));
    }
    Ok(Some((lens, mount)))
}

/// Reads `dataset.toml`.
///
/// # Errors
/// [`DataError::Io`] if it cannot be read, else as [`parse_meta`].
pub fn read_meta(path: &Path) -> Result<DatasetMeta, DataError> {
    let text = fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    parse_meta(path, &text)
}

/// The text of `dataset.toml` for `meta`.
pub fn meta_to_string(meta: &DatasetMeta) -> String {
    let optics = meta.camera.optics;
    let raw = MetaToml {
        format: FORMAT.to_owned(),
        camera: CameraToml {
            width: meta.camera.width,
            height: meta.camera.height,
            meters_per_pixel: meta.camera.metres_per_pixel,
            lens: optics.map(|(l, _)| l),
            mount: (meta.mount != Pose2::IDENTITY || optics.is_some()).then_some(MountToml {
                x: meta.mount.x,
                y: meta.mount.y,
                yaw: meta.mount.yaw,
                height: optics.map(|(_, m)| m.height),
                roll: optics.map_or(0.0, |(_, m)| m.roll),
                pitch: optics.map_or(0.0, |(_, m)| m.pitch),
            }),
        },
    };
    // Serialising these plain fields cannot fail; fall back to a hand-written form anyway.
    toml::to_string(&raw).unwrap_or_else(|_| {
        format!(
            "format = \"{FORMAT}\"\n\n[camera]\nwidth = {}\nheight = {}\nmeters_per_pixel = {}\n",
            meta.camera.width, meta.camera.height, meta.camera.metres_per_pixel
        )
    })
}
