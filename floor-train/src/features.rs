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
use std::io::Read;
use std::path::{Path, PathBuf};

use floor_features::{ImageView, Sift, SiftConfig};
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_io::Dataset;
use rayon::prelude::*;

use crate::Error;

const MAGIC: &[u8; 8] = b"FTFCACHE";
const VERSION: u32 = 1;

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
fn stamp(path: &Path) -> Result<(u64, u64), Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::file(path, e))?;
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
    /// Image loading or SIFT errors; [`Error::File`] if the cache cannot be written.
    pub fn load(&self, dataset: &Dataset) -> Result<(Vec<ImageFeatures>, usize), Error> {
        let file = self.file_for(dataset.root());
        let mut cached = read_cache(&file).unwrap_or_default();
        let frames = dataset.frames();
        let mut stamps = Vec::with_capacity(frames.len());
        for i in 0..frames.len() {
            let path = dataset
                .image_path(i)
                .ok_or_else(|| Error::invalid("frame index out of range"))?;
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
        let computed: Vec<Result<(usize, ImageFeatures), Error>> = missing
            .par_iter()
            .map_init(
                || Sift::new(config),
                |sift, &i| {
                    let sift = sift.as_mut().map_err(|e| Error::Features(*e))?;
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

fn read_cache(path: &Path) -> Option<HashMap<String, Entry>> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .ok()?
        .read_to_end(&mut bytes)
        .ok()?;
    let mut r = Reader {
        bytes: &bytes,
        at: 0,
    };
    if r.take(8)? != MAGIC || r.u32()? != VERSION {
        return None;
    }
    let entries = r.u32()? as usize;
    let mut map = HashMap::with_capacity(entries);
    for _ in 0..entries {
        let len = r.u32()? as usize;
        let name = String::from_utf8(r.take(len)?.to_vec()).ok()?;
        let file_len = r.u64()?;
        let mtime = r.u64()?;
        let n = r.u32()? as usize;
        let mut f = ImageFeatures::default();
        for _ in 0..n {
            let x = r.f32()?;
            let y = r.f32()?;
            let size = r.f32()?;
            let angle = r.f32()?;
            let response = r.f32()?;
            let octave = r.u32()? as i32;
            f.keypoints.push(Keypoint {
                x,
                y,
                size,
                angle,
                response,
                octave,
            });
        }
        for _ in 0..n {
            let d: [u8; DESCRIPTOR_LEN] = r.take(DESCRIPTOR_LEN)?.try_into().ok()?;
            f.descriptors.push(Descriptor(d));
        }
        map.insert(
            name,
            Entry {
                file_len,
                mtime,
                features: f,
            },
        );
    }
    Some(map)
}

fn write_cache(path: &Path, map: &HashMap<String, Entry>) -> Result<(), Error> {
    let mut names: Vec<&String> = map.keys().collect();
    names.sort();
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(names.len() as u32).to_le_bytes());
    for name in names {
        let e = &map[name];
        out.extend_from_slice(&(name.len() as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&e.file_len.to_le_bytes());
        out.extend_from_slice(&e.mtime.to_le_bytes());
        out.extend_from_slice(&(e.features.keypoints.len() as u32).to_le_bytes());
        for k in &e.features.keypoints {
            for v in [k.x, k.y, k.size, k.angle, k.response] {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&k.octave.to_le_bytes());
        }
        for d in &e.features.descriptors {
            out.extend_from_slice(&d.0);
        }
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    }
    floor_io::write_bytes_atomic(path, &out)?;
    Ok(())
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn f32(&mut self) -> Option<f32> {
        Some(f32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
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
    }
}
