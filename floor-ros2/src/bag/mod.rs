//! rosbag2 bags: a folder with `metadata.yaml` and one MCAP file, as `ros2 bag record -s mcap`
//! leaves it, so `ros2 bag info` / `play`, Foxglove, PlotJuggler and Python `rosbags` read it.
//!
//! The MCAP file follows rosbag2's MCAP storage plugin: profile `ros2`; one schema per message
//! type (name `package/msg/Type`, encoding `ros2msg`, the full definition text); one channel
//! per topic (message encoding `cdr`, metadata `offered_qos_profiles` and `topic_type_hash`);
//! messages with log and publish time = the stamp, sequence 0; chunked (768 KiB),
//! uncompressed, with message indexes, chunk indexes, statistics and summary offsets, so
//! readers seek; a `rosbag2` metadata record holding the bag information. One difference:
//! chunks carry their CRC (rosbag2 turns it off to save time; readers accept both).
//!
//! The folder is written under a hidden temporary name beside the target and renamed on
//! [`BagWriter::finish`]: an interrupted run leaves no half bag under the final name (a
//! dropped writer removes its temporary folder; a killed process leaves it, named
//! `.NAME.PID-N.tmp`).

pub mod metadata;
mod reader;

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use floor_graph::Pose2;
use image::GrayImage;

use crate::convert::{self, ConvertError};
use crate::msg::{Definition, Header, Image, Message, Odometry, Time};
pub use metadata::{BagInfo, TopicInfo};
pub use reader::{BagMessage, read_bag};

/// The fix topic.
pub const POSE_TOPIC: &str = "/floor/pose";
/// The camera frame topic.
pub const IMAGE_TOPIC: &str = "/floor/image";
/// The transform topic (`map -> odom`).
pub const TF_TOPIC: &str = "/tf";

/// Chunk size, as rosbag2's MCAP writer (768 KiB uncompressed).
const CHUNK_SIZE: u64 = 768 * 1024;

/// What can go wrong writing or reading a bag.
#[derive(Debug)]
#[non_exhaustive]
pub enum BagError {
    /// The bag folder exists already (rosbag2 refuses to overwrite one too).
    Exists(PathBuf),
    /// A file or folder could not be created, written, read or renamed.
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        source: io::Error,
    },
    /// The MCAP library refused to write or read.
    Mcap {
        /// The MCAP file.
        path: PathBuf,
        /// What it said.
        source: mcap::McapError,
    },
    /// A stamp before the epoch or after 2038 (a `Time` holds `i32` seconds).
    Stamp(i64),
    /// A topic was written with two message types.
    TopicType {
        /// The topic.
        topic: String,
        /// The type it was created with.
        first: String,
        /// The type written now.
        now: String,
    },
    /// The fix or the odometry cannot become a message.
    Convert(ConvertError),
    /// A message in a bag is not valid CDR of its type.
    Cdr {
        /// The topic.
        topic: String,
        /// The message's log time.
        log_time: u64,
        /// What is wrong.
        source: crate::CdrError,
    },
    /// The path holds no MCAP file (or a folder with more than one).
    NoStorage(PathBuf),
}

impl fmt::Display for BagError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Exists(p) => write!(f, "{} exists already", p.display()),
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Mcap { path, source } => write!(f, "{}: MCAP: {source}", path.display()),
            Self::Stamp(ns) => write!(
                f,
                "stamp {ns} ns is outside 1970..2038, which a bag and a ROS Time cannot hold"
            ),
            Self::TopicType { topic, first, now } => {
                write!(f, "topic {topic} has type {first}, cannot write a {now}")
            }
            Self::Convert(e) => e.fmt(f),
            Self::Cdr {
                topic,
                log_time,
                source,
            } => write!(f, "message on {topic} at {log_time} ns: {source}"),
            Self::NoStorage(p) => write!(f, "{}: no single .mcap file", p.display()),
        }
    }
}

impl std::error::Error for BagError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Mcap { source, .. } => Some(source),
            Self::Convert(e) => Some(e),
            Self::Cdr { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<ConvertError> for BagError {
    fn from(e: ConvertError) -> Self {
        Self::Convert(e)
    }
}

struct Topic {
    name: String,
    definition: &'static Definition,
    channel: u16,
    count: u64,
}

/// Writes a rosbag2 bag folder (see the module docs).
///
/// ```no_run
/// # fn main() -> Result<(), floor_ros2::bag::BagError> {
/// use floor_graph::Pose2;
/// let mut bag = floor_ros2::bag::BagWriter::create("run1")?;
/// let cov = [[1e-8, 0.0, 0.0], [0.0, 1e-8, 0.0], [0.0, 0.0, 1e-6]];
/// bag.write_pose(1_700_000_000_000_000_000, &Pose2::new(1.0, 2.0, 0.5), &cov)?;
/// let info = bag.finish()?; // run1/metadata.yaml, run1/run1_0.mcap
/// # let _ = info; Ok(()) }
/// ```
pub struct BagWriter {
    target: PathBuf,
    tmp: PathBuf,
    file_name: String,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    schemas: BTreeMap<&'static str, u16>,
    topics: Vec<Topic>,
    first_ns: u64,
    last_ns: u64,
}

impl fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BagWriter")
            .field("target", &self.target)
            .field("tmp", &self.tmp)
            .finish_non_exhaustive()
    }
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> BagError + '_ {
    move |source| BagError::Io {
        path: path.to_owned(),
        source,
    }
}

impl BagWriter {
    /// Starts the bag folder `path` (which must not exist); its MCAP file will be
    /// `NAME_0.mcap`, `NAME` the folder's name, as rosbag2 names it.
    ///
    /// # Errors
    /// [`BagError::Exists`]; [`BagError::Io`] if the temporary folder or file cannot be made;
    /// [`BagError::Mcap`] if the header cannot be written.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, BagError> {
        let target = path.as_ref().to_owned();
        if target.exists() {
            return Err(BagError::Exists(target));
        }
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".to_owned());
        // Unique per process and per writer, so two writers never share a folder.
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let tmp = target.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()));
        fs::create_dir(&tmp).map_err(io_err(&tmp))?;
        let file_name = format!("{name}_0.mcap");
        let mcap_path = tmp.join(&file_name);
        let opened = File::create(&mcap_path)
            .map_err(io_err(&mcap_path))
            .and_then(|file| {
                mcap::WriteOptions::new()
                    .profile("ros2")
                    .library(concat!("floor-ros2 ", env!("CARGO_PKG_VERSION")))
                    .compression(None)
                    .chunk_size(Some(CHUNK_SIZE))
                    .create(BufWriter::new(file))
                    .map_err(|source| BagError::Mcap {
                        path: mcap_path.clone(),
                        source,
                    })
            });
        let mcap = match opened {
            Ok(m) => m,
            Err(e) => {
                let _ = fs::remove_dir_all(&tmp);
                return Err(e);
            }
        };
        Ok(Self {
            target,
            tmp,
            file_name,
            mcap: Some(mcap),
            schemas: BTreeMap::new(),
            topics: Vec::new(),
            first_ns: u64::MAX,
            last_ns: 0,
        })
    }

    fn mcap_path(&self) -> PathBuf {
        self.tmp.join(&self.file_name)
    }

    fn mcap_err(&self) -> impl FnOnce(mcap::McapError) -> BagError + '_ {
        move |source| BagError::Mcap {
            path: self.mcap_path(),
            source,
        }
    }

    /// The channel of `topic`, made (with its schema) on first use.
    fn channel(&mut self, topic: &str, def: &'static Definition) -> Result<usize, BagError> {
        if let Some(i) = self.topics.iter().position(|t| t.name == topic) {
            let first = self.topics[i].definition;
            if !core::ptr::eq(first, def) {
                return Err(BagError::TopicType {
                    topic: topic.to_owned(),
                    first: first.ros2_name(),
                    now: def.ros2_name(),
                });
            }
            return Ok(i);
        }
        let path = self.mcap_path();
        let err = |source| BagError::Mcap {
            path: path.clone(),
            source,
        };
        let mcap = self
            .mcap
            .as_mut()
            .ok_or(BagError::NoStorage(path.clone()))?;
        let schema = match self.schemas.get(def.name) {
            Some(&id) => id,
            None => {
                let id = mcap
                    .add_schema(&def.ros2_name(), "ros2msg", def.full_text().as_bytes())
                    .map_err(err)?;
                self.schemas.insert(def.name, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_owned(),
            metadata::OFFERED_QOS_RELIABLE_VOLATILE.to_owned(),
        );
        meta.insert(
            "topic_type_hash".to_owned(),
            def.type_hash().unwrap_or_default().to_owned(),
        );
        let channel = mcap.add_channel(schema, topic, "cdr", &meta).map_err(err)?;
        self.topics.push(Topic {
            name: topic.to_owned(),
            definition: def,
            channel,
            count: 0,
        });
        Ok(self.topics.len() - 1)
    }

    /// Writes an encoded message of type `def` on `topic` at log time `stamp_ns`.
    fn write_raw(
        &mut self,
        topic: &str,
        def: &'static Definition,
        stamp_ns: i64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let t = u64::try_from(stamp_ns).map_err(|_| BagError::Stamp(stamp_ns))?;
        let i = self.channel(topic, def)?;
        let header = mcap::records::MessageHeader {
            channel_id: self.topics[i].channel,
            sequence: 0,
            log_time: t,
            publish_time: t,
        };
        let result = match self.mcap.as_mut() {
            Some(m) => m.write_to_known_channel(&header, data),
            None => return Err(BagError::NoStorage(self.mcap_path())),
        };
        result.map_err(self.mcap_err())?;
        self.topics[i].count += 1;
        self.first_ns = self.first_ns.min(t);
        self.last_ns = self.last_ns.max(t);
        Ok(())
    }

    /// Writes any message on any topic, at log time `stamp_ns` (nanoseconds since the epoch).
    ///
    /// # Errors
    /// [`BagError::Stamp`] for a negative stamp, [`BagError::TopicType`] if the topic has
    /// another type, [`BagError::Mcap`] if writing fails.
    pub fn write<M: Message>(
        &mut self,
        topic: &str,
        stamp_ns: i64,
        msg: &M,
    ) -> Result<(), BagError> {
        self.write_raw(topic, M::DEFINITION, stamp_ns, &msg.to_cdr())
    }

    /// Writes a fix (`base_link` in `map`, the covariance of `(x, y, yaw)`) on
    /// [`POSE_TOPIC`] as [`convert::fix_to_pose_msg`] makes it.
    ///
    /// # Errors
    /// [`BagError::Stamp`] for a stamp outside 1970..2038, [`BagError::Convert`] for a
    /// non-finite fix, [`BagError::Mcap`] if writing fails.
    pub fn write_pose(
        &mut self,
        stamp_ns: i64,
        pose: &Pose2,
        covariance: &[[f64; 3]; 3],
    ) -> Result<(), BagError> {
        let stamp = ros_time(stamp_ns)?;
        let msg = convert::fix_to_pose_msg(stamp, pose, covariance)?;
        self.write(POSE_TOPIC, stamp_ns, &msg)
    }

    /// Writes the `map -> odom` transform on [`TF_TOPIC`] for a fix and the odometry at the
    /// same instant ([`convert::map_odom_tf`]).
    ///
    /// # Errors
    /// As [`BagWriter::write_pose`], and [`BagError::Convert`] for odometry without a yaw.
    pub fn write_map_odom(
        &mut self,
        stamp_ns: i64,
        pose: &Pose2,
        odometry: &Odometry,
    ) -> Result<(), BagError> {
        let stamp = ros_time(stamp_ns)?;
        let msg = convert::map_odom_tf(stamp, pose, odometry)?;
        self.write(TF_TOPIC, stamp_ns, &msg)
    }

    /// Writes a camera frame on [`IMAGE_TOPIC`], as given.
    ///
    /// # Errors
    /// As [`BagWriter::write`].
    pub fn write_image(&mut self, stamp_ns: i64, image: &Image) -> Result<(), BagError> {
        self.write(IMAGE_TOPIC, stamp_ns, image)
    }

    /// Writes an 8-bit grey frame on [`IMAGE_TOPIC`] as `mono8`, stamped `stamp_ns`, in
    /// `frame_id` (the camera's frame).
    ///
    /// # Errors
    /// As [`BagWriter::write_pose`].
    pub fn write_grey(
        &mut self,
        stamp_ns: i64,
        frame_id: &str,
        grey: &GrayImage,
    ) -> Result<(), BagError> {
        let header = Header {
            stamp: ros_time(stamp_ns)?,
            frame_id: frame_id.to_owned(),
        };
        self.write_image(stamp_ns, &crate::image::grey8_to_image(header, grey))
    }

    fn info(&self) -> BagInfo {
        let count: u64 = self.topics.iter().map(|t| t.count).sum();
        let start_ns = if count == 0 { 0 } else { self.first_ns };
        BagInfo {
            file_name: self.file_name.clone(),
            start_ns,
            duration_ns: if count == 0 {
                0
            } else {
                self.last_ns - start_ns
            },
            message_count: count,
            topics: self
                .topics
                .iter()
                .map(|t| TopicInfo {
                    name: t.name.clone(),
                    type_name: t.definition.ros2_name(),
                    type_hash: t.definition.type_hash().unwrap_or_default().to_owned(),
                    message_count: t.count,
                })
                .collect(),
        }
    }

    /// Ends the bag: the `rosbag2` metadata record, the summary and footer, `metadata.yaml`,
    /// both files synced, then the folder renamed to its final name.
    ///
    /// # Errors
    /// [`BagError::Mcap`] or [`BagError::Io`]; the temporary folder is removed.
    pub fn finish(mut self) -> Result<BagInfo, BagError> {
        let info = self.info();
        let result = self.finish_files(&info);
        if result.is_err() {
            let _ = fs::remove_dir_all(&self.tmp);
        }
        result.map(|()| info)
    }

    fn finish_files(&mut self, info: &BagInfo) -> Result<(), BagError> {
        let path = self.mcap_path();
        let mcap_err = |source| BagError::Mcap {
            path: path.clone(),
            source,
        };
        let mut mcap = self.mcap.take().ok_or(BagError::NoStorage(path.clone()))?;
        let mut record = BTreeMap::new();
        record.insert("serialized_metadata".to_owned(), info.to_yaml(0));
        mcap.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".to_owned(),
            metadata: record,
        })
        .map_err(mcap_err)?;
        mcap.finish().map_err(mcap_err)?;
        let file = mcap
            .into_inner()
            .into_inner()
            .map_err(|e| io_err(&path)(e.into_error()))?;
        file.sync_all().map_err(io_err(&path))?;

        let yaml_path = self.tmp.join("metadata.yaml");
        let mut yaml = File::create(&yaml_path).map_err(io_err(&yaml_path))?;
        yaml.write_all(info.metadata_yaml().as_bytes())
            .and_then(|()| yaml.sync_all())
            .map_err(io_err(&yaml_path))?;
        if self.target.exists() {
            return Err(BagError::Exists(self.target.clone()));
        }
        fs::rename(&self.tmp, &self.target).map_err(io_err(&self.target))
    }
}

impl Drop for BagWriter {
    /// An unfinished bag is thrown away with its temporary folder.
    fn drop(&mut self) {
        if let Some(m) = self.mcap.take() {
            drop(m);
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// A ROS time for a bag stamp.
fn ros_time(stamp_ns: i64) -> Result<Time, BagError> {
    if stamp_ns < 0 {
        return Err(BagError::Stamp(stamp_ns));
    }
    Time::from_nanos(stamp_ns).ok_or(BagError::Stamp(stamp_ns))
}
