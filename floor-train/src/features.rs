//! SIFT features of every image of a dataset, cached on disk.
//!
//! One cache file per (dataset folder, SIFT configuration): the file name is a hash of the
//! canonical folder path, the configuration and the cache format version, and every entry is
//! keyed by the image's path inside the folder plus its byte length and modification time, so
//! an image that changes is recomputed and a different configuration never reads stale
//! features. The file is little-endian binary:
//!
//! ```text
//! magic "FTFCACHE" | u32 version | u32 entries
//! entry: u32 path_len | path bytes | u64 file_len | u64 mtime_ns | u32 n
//!        n x (x, y, size, angle, response: f32; octave: i32) | n x 128 descriptor bytes
//! ```

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use floor_features::{ImageView, Sift, SiftConfig};
use floor_graph::wire::{Cursor, CursorMut, Short};
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_io::Dataset;
use rayon::prelude::*;

use crate::TrainError;

const MAGIC: [u8; 8] = *b"FTFCACHE";
const VERSION: u32 = 1;
/// Magic, version, entry count.
const HEADER_LEN: usize = 8 + 4 + 4;
/// An entry without a path or keypoints.
const MIN_ENTRY_LEN: usize = 4 + 8 + 8 + 4;
/// Five `f32` and the `i32` octave.
const KEYPOINT_LEN: usize = 24;

/// The keypoints and descriptors SIFT found in one image (all of them, in detector order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImageFeatures {
    /// Keypoints.
    pub keypoints: Vec<Keypoint>,
    /// One descriptor per keypoint.
    pub descriptors: Vec<Descriptor>,
}

/// Where cached features live, and the SIFT configuration they are computed with.
#[derive(Clone, Debug)]
pub struct FeatureCache {
    dir: PathBuf,
    sift: SiftConfig,
}

/// 64-bit FNV-1a: a stable hash for cache file names (the standard library's is not stable).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Length and modification time (ns since the epoch) of a file: the freshness stamp.
fn stamp(path: &Path) -> Result<(u64, u64), TrainError> {
    let meta = std::fs::metadata(path).map_err(|e| TrainError::file(path, e))?;
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    Ok((meta.len(), mtime))
}

struct Entry {
    file_len: u64,
    mtime: u64,
    features: ImageFeatures,
}

impl FeatureCache {
    /// A cache in `dir` (created when first written) for features computed with `sift`.
    pub fn new(dir: impl Into<PathBuf>, sift: SiftConfig) -> Self {
        Self {
            dir: dir.into(),
            sift,
        }
    }

    /// The SIFT configuration.
    pub fn sift(&self) -> SiftConfig {
        self.sift
    }

    /// The cache file for the dataset folder `root`.
    pub fn file_for(&self, root: &Path) -> PathBuf {
        let canonical = root.canonicalize().unwrap_or_else(|_| root.to_path_buf());
        let key = format!("{}|{:?}|v{VERSION}", canonical.display(), self.sift);
        self.dir.join(format!("{:016x}.ffc", fnv1a(key.as_bytes())))
    }

    /// Features of every frame of `dataset`, in frame order: read from the cache where fresh,
    /// computed (on all cores) and written back otherwise. Returns them and how many frames
    /// had to be computed.
    ///
    /// # Errors
    /// Image loading or SIFT errors; [`TrainError::File`] if the cache cannot be written.
    pub fn load(&self, dataset: &Dataset) -> Result<(Vec<ImageFeatures>, usize), TrainError> {
        let file = self.file_for(dataset.root());
        // A cache that cannot be read (first run, damaged, another version) is computed again.
        let mut cached = read_cache(&file).unwrap_or_default();
        let frames = dataset.frames();
        let mut stamps = Vec::with_capacity(frames.len());
        for i in 0..frames.len() {
            let path = dataset
                .image_path(i)
                .ok_or_else(|| TrainError::invalid("frame index out of range"))?;
            stamps.push(stamp(&path)?);
        }
        let missing: Vec<usize> = (0..frames.len())
            .filter(|&i| {
                cached
                    .get(&frames[i].image)
                    .is_none_or(|e| (e.file_len, e.mtime) != stamps[i])
            })
            .collect();
        let config = self.sift;
        let computed: Vec<Result<(usize, ImageFeatures), TrainError>> = missing
            .par_iter()
            .map_init(
                || Sift::new(config),
                |sift, &i| {
                    let sift = sift.as_mut().map_err(|e| TrainError::Features(*e))?;
                    let image = dataset.load_image(i)?;
                    let (w, h) = image.dimensions();
                    let view = ImageView::new(image.as_raw().as_slice(), w, h, w as usize)?;
                    let mut f = ImageFeatures::default();
                    sift.detect_and_compute(view, &mut f.keypoints, &mut f.descriptors)?;
                    Ok((i, f))
                },
            )
            .collect();
        let fresh = computed.len();
        for r in computed {
            let (i, features) = r?;
            let (file_len, mtime) = stamps[i];
            cached.insert(
                frames[i].image.clone(),
                Entry {
                    file_len,
                    mtime,
                    features,
                },
            );
        }
        if fresh > 0 {
            write_cache(&file, &cached)?;
        }
        let out = frames
            .iter()
            .map(|f| {
                cached
                    .get(&f.image)
                    .map(|e| e.features.clone())
                    .unwrap_or_default()
            })
            .collect();
        Ok((out, fresh))
    }
}

/// Why a cache file was not used.
#[derive(Debug)]
enum Refused {
    /// It could not be read (typically: not written yet).
    Read(std::io::Error),
    /// Another kind of file, or another version of the format.
    Header,
    /// A field runs past the end of the file.
    Short(Short),
    /// An image path that is not UTF-8.
    Name,
}

impl From<Short> for Refused {
    fn from(short: Short) -> Self {
        Self::Short(short)
    }
}

impl fmt::Display for Refused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "feature cache: {e}"),
            Self::Header => f.write_str("feature cache: not a version 1 cache"),
            Self::Short(short) => write!(f, "feature cache truncated: {short}"),
            Self::Name => f.write_str("feature cache: an image path is not UTF-8"),
        }
    }
}

fn read_cache(path: &Path) -> Result<HashMap<String, Entry>, Refused> {
    parse_cache(&std::fs::read(path).map_err(Refused::Read)?)
}

fn parse_cache(bytes: &[u8]) -> Result<HashMap<String, Entry>, Refused> {
    let mut r = Cursor::new(bytes);
    if r.read::<[u8; 8]>("magic")? != MAGIC || r.read::<u32>("version")? != VERSION {
        return Err(Refused::Header);
    }
    let entries = r.read::<u32>("entry count")? as usize;
    // The count is the file's word: no more room reserved than the bytes can hold.
    let mut map = HashMap::with_capacity(entries.min(bytes.len() / MIN_ENTRY_LEN));
    for _ in 0..entries {
        let len = r.read::<u32>("path length")? as usize;
        let name = std::str::from_utf8(r.take("path", len)?).map_err(|_| Refused::Name)?;
        let file_len = r.read::<u64>("file length")?;
        let mtime = r.read::<u64>("modification time")?;
        let n = r.read::<u32>("keypoint count")? as usize;
        let mut f = ImageFeatures::default();
        for _ in 0..n {
            f.keypoints.push(Keypoint {
                x: r.read("keypoint x")?,
                y: r.read("keypoint y")?,
                size: r.read("keypoint size")?,
                angle: r.read("keypoint angle")?,
                response: r.read("keypoint response")?,
                octave: r.read("keypoint octave")?,
            });
        }
        for _ in 0..n {
            f.descriptors
                .push(Descriptor(r.read::<[u8; DESCRIPTOR_LEN]>("descriptor")?));
        }
        map.insert(
            name.to_string(),
            Entry {
                file_len,
                mtime,
                features: f,
            },
        );
    }
    Ok(map)
}

/// Bytes [`emit_cache`] writes for `map`.
fn cache_len(map: &HashMap<String, Entry>) -> usize {
    let entry = |(name, e): (&String, &Entry)| {
        let n = e.features.keypoints.len();
        4 + name.len()
            + 8
            + 8
            + 4
            + n * KEYPOINT_LEN
            + e.features.descriptors.len() * DESCRIPTOR_LEN
    };
    HEADER_LEN + map.iter().map(entry).sum::<usize>()
}

/// Writes the cache of `map` into `out`, [`cache_len`] bytes, entries by image path.
fn emit_cache(map: &HashMap<String, Entry>, out: &mut [u8]) -> Result<(), Short> {
    let mut names: Vec<&String> = map.keys().collect();
    names.sort();
    let mut w = CursorMut::new(out);
    w.put("magic", MAGIC)?;
    w.put("version", VERSION)?;
    w.put("entry count", names.len() as u32)?;
    for name in names {
        let e = &map[name];
        w.put("path length", name.len() as u32)?;
        w.put_bytes("path", name.as_bytes())?;
        w.put("file length", e.file_len)?;
        w.put("modification time", e.mtime)?;
        w.put("keypoint count", e.features.keypoints.len() as u32)?;
        for k in &e.features.keypoints {
            w.put_all("keypoint", [k.x, k.y, k.size, k.angle, k.response])?;
            w.put("keypoint octave", k.octave)?;
        }
        for d in &e.features.descriptors {
            w.put("descriptor", d.0)?;
        }
    }
    Ok(())
}

fn write_cache(path: &Path, map: &HashMap<String, Entry>) -> Result<(), TrainError> {
    let mut out = vec![0; cache_len(map)];
    emit_cache(map, &mut out).map_err(|e| TrainError::invalid(format!("feature cache: {e}")))?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| TrainError::file(dir, e))?;
    }
    floor_io::write_bytes_atomic(path, &out)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two images, one without keypoints: the cache holds both.
    fn sample() -> HashMap<String, Entry> {
        let keypoints = (0..3)
            .map(|i| Keypoint {
                x: 10.5 + i as f32,
                y: -0.25 * i as f32,
                size: 3.0,
                angle: 1.25,
                response: 0.01 * (i + 1) as f32,
                octave: i - 1,
            })
            .collect();
        let descriptors = (0..3u8)
            .map(|i| Descriptor(core::array::from_fn(|j| (j as u8).wrapping_mul(i + 3))))
            .collect();
        let mut map = HashMap::new();
        map.insert(
            "a/img 1.png".to_string(),
            Entry {
                file_len: 123_456,
                mtime: 1_700_000_000_123_456_789,
                features: ImageFeatures {
                    keypoints,
                    descriptors,
                },
            },
        );
        map.insert(
            "b.png".to_string(),
            Entry {
                file_len: 7,
                mtime: u64::MAX,
                features: ImageFeatures::default(),
            },
        );
        map
    }

    fn same(a: &HashMap<String, Entry>, b: &HashMap<String, Entry>) -> bool {
        a.len() == b.len()
            && a.iter().all(|(k, e)| {
                b.get(k).is_some_and(|f| {
                    (e.file_len, e.mtime, &e.features) == (f.file_len, f.mtime, &f.features)
                })
            })
    }

    const GOLDEN: &[u8] = include_bytes!("../tests/data/features.ffc");

    /// `tests/data/features.ffc` was written by `write_cache` before the readers moved to
    /// `floor_graph::wire` (issue 21): still written byte for byte, and read to the same
    /// entries.
    #[test]
    fn the_cache_format_is_unchanged() {
        let dir = std::env::temp_dir().join(format!("floor-train-cache-{}", std::process::id()));
        let path = dir.join("sample.ffc");
        write_cache(&path, &sample()).unwrap();
        let written = std::fs::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            written == GOLDEN,
            "the cache is no longer written byte for byte"
        );
        let golden =
            std::env::temp_dir().join(format!("floor-train-golden-{}.ffc", std::process::id()));
        std::fs::write(&golden, GOLDEN).unwrap();
        let read = read_cache(&golden);
        std::fs::remove_file(&golden).unwrap();
        assert!(same(&read.unwrap(), &sample()));
        assert_eq!(cache_len(&sample()), GOLDEN.len());
    }

    /// A truncated cache is refused naming the field that was cut (and then computed again),
    /// never read as zeros.
    #[test]
    fn a_truncated_cache_names_the_field() {
        for len in 0..GOLDEN.len() {
            match parse_cache(&GOLDEN[..len]).map(|m| m.len()) {
                Err(Refused::Short(short)) => assert_eq!(short.len, len),
                other => panic!("{len} bytes: {other:?}"),
            }
        }
        let Err(e) = parse_cache(&GOLDEN[..GOLDEN.len() - 1]) else {
            panic!("read");
        };
        assert_eq!(
            e.to_string(),
            "feature cache truncated: `keypoint count` (bytes 532..536) runs past the end of 535 bytes"
        );
        let mut other = GOLDEN.to_vec();
        other[8] = 2;
        assert!(matches!(parse_cache(&other), Err(Refused::Header)));
    }
}
