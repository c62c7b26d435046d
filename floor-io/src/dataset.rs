//! The dataset folder (docs/formats.md, "The dataset folder"): `dataset.toml`, `images.csv`,
//! `groundtruth.tum`, `images/`.

use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::atomic::StagedDir;
use crate::tum::{TumPose, read_tum, write_tum};
use crate::{Camera, Error, Pose2};
use floor_graph::{Lens, Mount};

/// The `format` value of `dataset.toml` this crate reads and writes.
pub const FORMAT: &str = "floor-dataset/1";
/// Images and poses are joined when their timestamps differ by at most this, seconds.
pub const TIMESTAMP_TOLERANCE: f64 = 1e-6;
/// File names inside a dataset folder.
pub const META_FILE: &str = "dataset.toml";
/// The image list.
pub const IMAGES_FILE: &str = "images.csv";
/// The ground truth (`base_link` in `map`).
pub const GROUNDTRUTH_FILE: &str = "groundtruth.tum";
/// The folder the writer puts images in.
pub const IMAGES_DIR: &str = "images";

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
/// [`Error::UnknownFormat`] for another `format`; [`Error::Parse`] for TOML errors, missing
/// keys and out-of-range values; [`Error::NonFinite`] for a non-finite scale or mount.
pub fn parse_meta(path: &Path, text: &str) -> Result<DatasetMeta, Error> {
    // The format is checked first, so a future format gets the right message.
    if let Ok(table) = text.parse::<toml::Table>() {
        match table.get("format") {
            Some(toml::Value::String(f)) if f == FORMAT => {}
            Some(other) => {
                let found = other
                    .as_str()
                    .map_or_else(|| other.to_string(), str::to_owned);
                return Err(Error::UnknownFormat {
                    path: path.into(),
                    line: line_of_key(text, "format"),
                    found,
                });
            }
            None => {
                return Err(Error::parse(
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
        Error::parse(
            path,
            line,
            format!("valid dataset.toml ({})", e.message()),
            found,
        )
    })?;
    let c = &raw.camera;
    for (key, value) in [("width", c.width), ("height", c.height)] {
        if value == 0 {
            return Err(Error::parse(
                path,
                line_of_key(text, key),
                format!("camera {key} of at least 1 px"),
                "0",
            ));
        }
    }
    if !c.meters_per_pixel.is_finite() {
        return Err(Error::NonFinite {
            path: path.into(),
            line: line_of_key(text, "meters_per_pixel"),
            field: "meters_per_pixel",
        });
    }
    if c.meters_per_pixel <= 0.0 {
        return Err(Error::parse(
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
                    return Err(Error::NonFinite {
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
fn parse_optics(path: &Path, text: &str, c: &CameraToml) -> Result<Option<(Lens, Mount)>, Error> {
    let tilted = c
        .mount
        .as_ref()
        .is_some_and(|m| m.roll != 0.0 || m.pitch != 0.0 || m.height.is_some());
    let Some(l) = &c.lens else {
        if tilted {
            return Err(Error::parse(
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
            return Err(Error::NonFinite {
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
        Error::parse(
            path,
            line_of_key(text, "fx"),
            e.to_string(),
            "[camera.lens]",
        )
    })?;
    let relative = (camera.metres_per_pixel - c.meters_per_pixel).abs() / c.meters_per_pixel;
    if relative > SCALE_TOLERANCE {
        return Err(Error::parse(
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
/// [`Error::Io`] if it cannot be read, else as [`parse_meta`].
pub fn read_meta(path: &Path) -> Result<DatasetMeta, Error> {
    let text = fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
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

/// One row of `images.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageRow {
    /// Seconds.
    pub timestamp: f64,
    /// Path relative to the dataset folder, as written.
    pub image: String,
    /// 1-based line in `images.csv`.
    pub line: usize,
}

fn is_relative_inside(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Parses `images.csv` (header `timestamp,image`). `path` is only used in errors.
///
/// # Errors
/// [`Error::Parse`] for a wrong header, a row without two fields, a bad timestamp or an image
/// path that is absolute or leaves the folder; [`Error::NonFinite`];
/// [`Error::DuplicateTimestamp`].
pub fn parse_images_csv(path: &Path, text: &str) -> Result<Vec<ImageRow>, Error> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut rows = Vec::new();
    let mut header_seen = false;
    for rec in reader.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(1, |p| p.line() as usize);
            Error::parse(path, line, "a CSV row", &e.to_string())
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let joined = rec.iter().collect::<Vec<_>>().join(",");
        if !header_seen {
            if rec.len() != 2 || &rec[0] != "timestamp" || &rec[1] != "image" {
                return Err(Error::parse(
                    path,
                    line,
                    "the header `timestamp,image`",
                    &joined,
                ));
            }
            header_seen = true;
            continue;
        }
        if rec.len() == 1 && rec[0].is_empty() {
            continue;
        }
        if rec.len() != 2 {
            return Err(Error::parse(
                path,
                line,
                "2 fields `timestamp,image`",
                &joined,
            ));
        }
        let timestamp: f64 = rec[0]
            .parse()
            .map_err(|_| Error::parse(path, line, "a timestamp in seconds", &rec[0]))?;
        if !timestamp.is_finite() {
            return Err(Error::NonFinite {
                path: path.into(),
                line,
                field: "timestamp",
            });
        }
        if !is_relative_inside(&rec[1]) {
            return Err(Error::parse(
                path,
                line,
                "an image path relative to the dataset folder",
                &rec[1],
            ));
        }
        rows.push(ImageRow {
            timestamp,
            image: rec[1].to_owned(),
            line,
        });
    }
    if !header_seen {
        return Err(Error::parse(path, 1, "the header `timestamp,image`", ""));
    }
    check_unique(path, rows.iter().map(|r| (r.timestamp, r.line)))?;
    Ok(rows)
}

/// Fails on the first pair of timestamps within [`TIMESTAMP_TOLERANCE`].
fn check_unique(path: &Path, items: impl Iterator<Item = (f64, usize)>) -> Result<(), Error> {
    let mut v: Vec<(f64, usize)> = items.collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for w in v.windows(2) {
        if w[1].0 - w[0].0 <= TIMESTAMP_TOLERANCE {
            let (first, second) = if w[0].1 < w[1].1 {
                (w[0], w[1])
            } else {
                (w[1], w[0])
            };
            return Err(Error::DuplicateTimestamp {
                path: path.into(),
                line: second.1,
                first_line: first.1,
                timestamp: second.0,
            });
        }
    }
    Ok(())
}

/// Writes `images.csv` rows to `w`.
///
/// # Errors
/// Whatever the writer returns.
pub fn write_images_csv_lines<'a>(
    w: &mut dyn Write,
    rows: impl IntoIterator<Item = (f64, &'a str)>,
) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(["timestamp", "image"])?;
    for (t, image) in rows {
        csv.write_record([t.to_string().as_str(), image])?;
    }
    csv.flush()
}

/// One frame of a dataset: an image row joined with its pose.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRecord {
    /// Seconds.
    pub timestamp: f64,
    /// Image path relative to the dataset folder.
    pub image: String,
    /// `base_link` in `map`, if the ground truth has this timestamp.
    pub pose: Option<Pose2>,
    /// 1-based line in `images.csv` (0 for frames not read from a file).
    pub line: usize,
}

/// A dataset folder, read: its metadata and frames in `images.csv` order.
#[derive(Clone, Debug)]
pub struct Dataset {
    root: PathBuf,
    meta: DatasetMeta,
    frames: Vec<FrameRecord>,
    has_groundtruth: bool,
}

/// Finds the pose with a timestamp within [`TIMESTAMP_TOLERANCE`] of `t` in a sorted list.
fn find_pose(sorted: &[TumPose], t: f64) -> Option<Pose2> {
    let i = sorted.partition_point(|p| p.timestamp < t - TIMESTAMP_TOLERANCE);
    sorted
        .get(i)
        .filter(|p| (p.timestamp - t).abs() <= TIMESTAMP_TOLERANCE)
        .map(|p| p.pose)
}

impl Dataset {
    /// Opens a dataset folder of any kind; `groundtruth.tum` is optional and images without a
    /// pose get `None`. Image files must exist; their contents are checked when loaded (or by
    /// [`verify_images`](Self::verify_images)).
    ///
    /// # Errors
    /// Any [`Error`] about `dataset.toml`, `images.csv`, `groundtruth.tum` or a missing image.
    pub fn open(root: impl AsRef<Path>) -> Result<Self, Error> {
        Self::open_inner(root.as_ref(), false)
    }

    /// Opens a map set: `groundtruth.tum` is required and every image needs a pose.
    ///
    /// # Errors
    /// As [`open`](Self::open), plus [`Error::Io`] for a missing `groundtruth.tum` and
    /// [`Error::MissingPose`] for an image without a pose.
    pub fn open_map(root: impl AsRef<Path>) -> Result<Self, Error> {
        Self::open_inner(root.as_ref(), true)
    }

    fn open_inner(root: &Path, map: bool) -> Result<Self, Error> {
        let meta = read_meta(&root.join(META_FILE))?;
        let csv_path = root.join(IMAGES_FILE);
        let text = fs::read_to_string(&csv_path).map_err(|e| Error::io(&csv_path, e))?;
        let rows = parse_images_csv(&csv_path, &text)?;
        let gt_path = root.join(GROUNDTRUTH_FILE);
        let poses = if map || gt_path.exists() {
            let mut p = read_tum(&gt_path)?;
            check_unique(&gt_path, p.iter().map(|q| (q.timestamp, q.line)))?;
            p.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
            Some(p)
        } else {
            None
        };
        let mut frames = Vec::with_capacity(rows.len());
        for row in rows {
            if !root.join(&row.image).is_file() {
                return Err(Error::MissingImage {
                    path: csv_path.clone(),
                    line: row.line,
                    image: row.image,
                });
            }
            let pose = poses.as_deref().and_then(|p| find_pose(p, row.timestamp));
            if map && pose.is_none() {
                return Err(Error::MissingPose {
                    path: csv_path.clone(),
                    line: row.line,
                    timestamp: row.timestamp,
                });
            }
            frames.push(FrameRecord {
                timestamp: row.timestamp,
                image: row.image,
                pose,
                line: row.line,
            });
        }
        Ok(Self {
            root: root.to_owned(),
            meta,
            frames,
            has_groundtruth: poses.is_some(),
        })
    }

    /// The dataset folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Camera and mount.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// The frames in `images.csv` order.
    pub fn frames(&self) -> &[FrameRecord] {
        &self.frames
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Whether the folder has a `groundtruth.tum`.
    pub fn has_groundtruth(&self) -> bool {
        self.has_groundtruth
    }

    /// The full path of frame `i`'s image, or `None` if out of range.
    pub fn image_path(&self, i: usize) -> Option<PathBuf> {
        self.frames.get(i).map(|f| self.root.join(&f.image))
    }

    /// The camera pose of frame `i` (`base_link` pose times the mount), if it has one.
    pub fn camera_pose(&self, i: usize) -> Option<Pose2> {
        self.frames.get(i)?.pose.map(|p| self.meta.camera_pose(&p))
    }

    /// Loads frame `i`'s image as 8-bit grey and checks its size against the camera.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for `i` out of range; [`Error::Io`], [`Error::Image`],
    /// [`Error::ImageSize`] naming the image file.
    pub fn load_image(&self, i: usize) -> Result<GrayImage, Error> {
        let path = self
            .image_path(i)
            .ok_or_else(|| Error::invalid(format!("frame index {i} >= {}", self.len())))?;
        crate::image::load_grey_sized(&path, (self.meta.camera.width, self.meta.camera.height))
    }

    /// Checks that the folder is one write, cheaply (headers, a listing and modification
    /// times, no decoding): every image's size matches the camera
    /// ([`verify_images`](Self::verify_images)), and the folder is not what an interrupted
    /// older writer left (it wrote straight into the folder, images first): `images/` holding
    /// writer-named images (`NNNNNN.png`) that `images.csv` does not list while some listed
    /// image is newer than `images.csv`. A hand-made index over a subset of the images (written
    /// after them) passes.
    ///
    /// # Errors
    /// [`Error::UnlistedImages`]; as [`verify_images`](Self::verify_images).
    pub fn verify_folder(&self) -> Result<(), Error> {
        let dir = self.root.join(IMAGES_DIR);
        if let Ok(entries) = fs::read_dir(&dir) {
            let listed: std::collections::HashSet<&str> = self
                .frames
                .iter()
                .filter_map(|f| f.image.strip_prefix("images/"))
                .collect();
            let mut found = 0;
            let mut example = None;
            for entry in entries {
                let name = entry.map_err(|e| Error::io(&dir, e))?.file_name();
                let name = name.to_string_lossy();
                let writer_named = name.len() == 10
                    && name.ends_with(".png")
                    && name[..6].bytes().all(|b| b.is_ascii_digit());
                if writer_named {
                    found += 1;
                    if example.is_none() && !listed.contains(name.as_ref()) {
                        example = Some(format!("{IMAGES_DIR}/{name}"));
                    }
                }
            }
            if let Some(example) = example
                && self.an_image_is_newer_than_the_index()
            {
                return Err(Error::UnlistedImages {
                    path: dir,
                    listed: listed.len(),
                    found,
                    example,
                });
            }
        }
        self.verify_images()
    }

    /// Whether a listed image was modified after `images.csv` (the writer writes it last but
    /// for `dataset.toml`); `false` where times cannot be read.
    fn an_image_is_newer_than_the_index(&self) -> bool {
        let modified = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
        let Some(index) = modified(&self.root.join(IMAGES_FILE)) else {
            return false;
        };
        self.frames
            .iter()
            .any(|f| modified(&self.root.join(&f.image)).is_some_and(|t| t > index))
    }

    /// Reads every image's header and checks its size (cheaper than decoding them all).
    ///
    /// # Errors
    /// The first [`Error::Image`] or [`Error::ImageSize`].
    pub fn verify_images(&self) -> Result<(), Error> {
        let expected = (self.meta.camera.width, self.meta.camera.height);
        for f in &self.frames {
            let path = self.root.join(&f.image);
            let found = crate::image::image_size(&path)?;
            if found != expected {
                return Err(Error::ImageSize {
                    path,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}

/// Writes a dataset folder: images as they come (from any thread), then the text files,
/// all into a hidden sibling folder that replaces the target only when it is complete.
///
/// Until [`finish`](Self::finish) (or [`FinishedDataset::commit`]) the target is untouched:
/// an existing dataset there stays whole whatever happens to the write (an error, a panic,
/// Ctrl-C), and is then replaced whole, so the folder is never a mix of two writes. The
/// target may be missing, empty, or a dataset folder (only `dataset.toml`, `images.csv`,
/// `groundtruth.tum`, `odometry.tum` and `images/`); anything else in it is refused, as the
/// replacement deletes the old folder with everything in it.
#[derive(Debug)]
pub struct DatasetWriter {
    staged: StagedDir,
    meta: DatasetMeta,
    records: Vec<FrameRecord>,
}

/// The entries a dataset folder may hold (the writer replaces such a folder whole).
pub const DATASET_ENTRIES: [&str; 5] = [
    META_FILE,
    IMAGES_FILE,
    GROUNDTRUTH_FILE,
    ODOMETRY_FILE,
    IMAGES_DIR,
];

/// Wheel odometry beside `images.csv` (optional; floor-survey reads it).
pub const ODOMETRY_FILE: &str = "odometry.tum";

/// Refuses an existing `root` that holds anything a dataset folder does not.
fn check_replaceable(root: &Path) -> Result<(), Error> {
    let entries = match fs::read_dir(root) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        // Not a folder (or unreadable): StagedDir names it.
        Err(_) => return Ok(()),
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(root, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !DATASET_ENTRIES.contains(&name.as_str()) {
            return Err(Error::NotADatasetFolder {
                path: root.to_owned(),
                entry: name,
            });
        }
    }
    Ok(())
}

impl DatasetWriter {
    /// Starts writing the dataset folder `root`: creates its hidden temporary sibling (and
    /// `root`'s parent folders). `root` itself is not touched until the commit.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a bad camera or a `root` that is a file;
    /// [`Error::NotADatasetFolder`] for a `root` holding other files; [`Error::Io`] if a
    /// folder cannot be made.
    pub fn create(root: impl AsRef<Path>, meta: DatasetMeta) -> Result<Self, Error> {
        meta.camera.validate()?;
        if !meta.mount.is_finite() {
            return Err(Error::invalid("camera mount must be finite"));
        }
        let root = root.as_ref();
        check_replaceable(root)?;
        let staged = StagedDir::create(root)?;
        let images = staged.path().join(IMAGES_DIR);
        fs::create_dir_all(&images).map_err(|e| Error::io(&images, e))?;
        Ok(Self {
            staged,
            meta,
            records: Vec::new(),
        })
    }

    /// The relative image path the writer uses for frame number `index`.
    pub fn image_name(index: usize) -> String {
        format!("{IMAGES_DIR}/{index:06}.png")
    }

    /// The dataset folder (where the dataset goes at the commit).
    pub fn root(&self) -> &Path {
        self.staged.target()
    }

    /// The hidden folder being written, to add files of one's own before the commit.
    pub fn staging_path(&self) -> &Path {
        self.staged.path()
    }

    /// Saves an image under `rel` (relative to the folder) into the temporary folder, synced
    /// to disk; callable from many threads at once.
    ///
    /// # Errors
    /// [`Error::ImageSize`] if the image does not match the camera; [`Error::Io`].
    pub fn save_image(&self, rel: &str, img: &GrayImage) -> Result<(), Error> {
        let path = self.root().join(rel);
        let expected = (self.meta.camera.width, self.meta.camera.height);
        if img.dimensions() != expected {
            return Err(Error::ImageSize {
                path,
                expected,
                found: img.dimensions(),
            });
        }
        if !is_relative_inside(rel) {
            return Err(Error::invalid(format!(
                "image path {rel:?} must be relative to the dataset folder"
            )));
        }
        let staged = self.staged.path().join(rel);
        // Subfolders one by one below the temporary folder, never the folder itself: once
        // it has been removed (an interruption), writing must fail, not make it again.
        let mut dir = self.staged.path().to_owned();
        let parents: Vec<_> = Path::new(rel)
            .parent()
            .into_iter()
            .flat_map(Path::components)
            .collect();
        for part in parents {
            dir.push(part);
            match fs::create_dir(&dir) {
                Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
                    return Err(Error::io(&dir, e));
                }
                _ => {}
            }
        }
        let bytes = crate::image::encode_png(&path, img)?;
        crate::atomic::write_synced(&staged, &bytes)
    }

    /// Records a frame whose image is (or will be) at `rel`. `pose` is `base_link` in `map`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a non-finite timestamp or pose.
    pub fn push(&mut self, timestamp: f64, rel: &str, pose: Option<Pose2>) -> Result<(), Error> {
        if !timestamp.is_finite() || pose.is_some_and(|p| !p.is_finite()) {
            return Err(Error::invalid(format!(
                "frame {rel:?}: timestamp and pose must be finite"
            )));
        }
        self.records.push(FrameRecord {
            timestamp,
            image: rel.to_owned(),
            pose,
            line: 0,
        });
        Ok(())
    }

    /// Saves the image as the next numbered frame and records it.
    ///
    /// # Errors
    /// As [`save_image`](Self::save_image) and [`push`](Self::push).
    pub fn add_frame(
        &mut self,
        timestamp: f64,
        img: &GrayImage,
        pose: Option<Pose2>,
    ) -> Result<(), Error> {
        let rel = Self::image_name(self.records.len());
        self.save_image(&rel, img)?;
        self.push(timestamp, &rel, pose)
    }

    /// Writes `images.csv`, `groundtruth.tum` (if any frame has a pose) and `dataset.toml`,
    /// puts the folder in place (replacing an existing one) and reopens it.
    ///
    /// # Errors
    /// As [`finish_uncommitted`](Self::finish_uncommitted) and
    /// [`FinishedDataset::commit`].
    pub fn finish(self) -> Result<Dataset, Error> {
        self.finish_uncommitted()?.commit()
    }

    /// Writes the text files and checks the folder, but leaves it hidden: for a caller that
    /// puts several outputs in place together, or adds files first.
    ///
    /// # Errors
    /// [`Error::DuplicateTimestamp`] (naming `images.csv` and 1-based frame numbers) if two
    /// frames share a timestamp; [`Error::Io`]; anything [`Dataset::open`] finds.
    pub fn finish_uncommitted(self) -> Result<FinishedDataset, Error> {
        let dir = self.staged.path();
        let csv_path = dir.join(IMAGES_FILE);
        check_unique(
            &self.root().join(IMAGES_FILE),
            self.records
                .iter()
                .enumerate()
                .map(|(i, r)| (r.timestamp, i + 2)),
        )?;
        crate::atomic::write_atomic(&csv_path, |w| {
            write_images_csv_lines(
                w,
                self.records.iter().map(|r| (r.timestamp, r.image.as_str())),
            )
        })?;
        let poses: Vec<(f64, Pose2)> = self
            .records
            .iter()
            .filter_map(|r| r.pose.map(|p| (r.timestamp, p)))
            .collect();
        if !poses.is_empty() {
            write_tum(&dir.join(GROUNDTRUTH_FILE), &poses)?;
        }
        let meta_path = dir.join(META_FILE);
        crate::atomic::write_bytes_atomic(&meta_path, meta_to_string(&self.meta).as_bytes())?;
        Dataset::open(dir)?;
        Ok(FinishedDataset {
            staged: self.staged,
        })
    }
}

/// A dataset folder written completely but not yet in place (see
/// [`DatasetWriter::finish_uncommitted`]); dropped uncommitted, it is deleted.
#[derive(Debug)]
pub struct FinishedDataset {
    staged: StagedDir,
}

impl FinishedDataset {
    /// The hidden folder, to add or change files before the commit.
    pub fn path(&self) -> &Path {
        self.staged.path()
    }

    /// Where the folder goes.
    pub fn target(&self) -> &Path {
        self.staged.target()
    }

    /// Puts the folder in place, replacing an existing one whole, and opens it there.
    ///
    /// # Errors
    /// [`Error::Io`] (the target is then as it was); anything [`Dataset::open`] finds.
    pub fn commit(self) -> Result<Dataset, Error> {
        let target = self.staged.target().to_owned();
        self.staged.commit()?;
        Dataset::open(target)
    }
}
