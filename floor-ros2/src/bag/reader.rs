//! Reading a bag back: every message with its topic and type, in file order.

use std::fs;
use std::path::{Path, PathBuf};

use super::BagError;
use crate::msg::Message;

/// One message of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagMessage {
    /// The topic.
    pub topic: String,
    /// The schema name (`geometry_msgs/msg/PoseWithCovarianceStamped`), empty without one.
    pub type_name: String,
    /// Log time, nanoseconds.
    pub log_time: u64,
    /// The CDR bytes.
    pub data: Vec<u8>,
}

impl BagMessage {
    /// Whether the message is of type `M` (by schema name).
    pub fn is<M: Message>(&self) -> bool {
        self.type_name == M::DEFINITION.ros2_name()
    }

    /// Decodes the message as `M`.
    ///
    /// # Errors
    /// [`BagError::Cdr`] naming the topic, the log time and the field.
    pub fn decode<M: Message>(&self) -> Result<M, BagError> {
        M::from_cdr(&self.data).map_err(|source| BagError::Cdr {
            topic: self.topic.clone(),
            log_time: self.log_time,
            source,
        })
    }
}

/// The MCAP file of a bag folder (its only `*.mcap`), or `path` itself if it is a file.
fn storage_file(path: &Path) -> Result<PathBuf, BagError> {
    if path.is_file() {
        return Ok(path.to_owned());
    }
    let io = |source| BagError::Io {
        path: path.to_owned(),
        source,
    };
    let mut found = Vec::new();
    for entry in fs::read_dir(path).map_err(io)? {
        let p = entry.map_err(io)?.path();
        if p.extension().is_some_and(|e| e == "mcap") {
            found.push(p);
        }
    }
    match <[PathBuf; 1]>::try_from(found) {
        Ok([p]) => Ok(p),
        Err(_) => Err(BagError::NoStorage(path.to_owned())),
    }
}

/// Every message of the bag folder (or MCAP file) at `path`, in file order.
///
/// # Errors
/// [`BagError::Io`], [`BagError::NoStorage`], or [`BagError::Mcap`] for a file the MCAP
/// reader refuses (bad magic, truncated records, bad CRCs, compressed chunks: this build reads
/// uncompressed chunks only).
pub fn read_bag(path: impl AsRef<Path>) -> Result<Vec<BagMessage>, BagError> {
    let file = storage_file(path.as_ref())?;
    let bytes = fs::read(&file).map_err(|source| BagError::Io {
        path: file.clone(),
        source,
    })?;
    let mcap_err = |source| BagError::Mcap {
        path: file.clone(),
        source,
    };
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let m = m.map_err(mcap_err)?;
        out.push(BagMessage {
            topic: m.channel.topic.clone(),
            type_name: m
                .channel
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            log_time: m.log_time,
            data: m.data.into_owned(),
        });
    }
    Ok(out)
}
