//! What the firmware does, independent of the target: read the embedded query frames, localize
//! each against the embedded map, and print one line per fix. The host generator calls the
//! same functions, so the fixes it records are those of the same code on another CPU.
//!
//! The query-frame file (`.fqry`) the firmware reads is [`frames`]: its parse, length and
//! emit in one module, on floor-graph's `wire`.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[cfg(feature = "alloc")]
extern crate alloc;

use core::fmt;

use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::{Graph, Keypoint};
use floor_localize::{Config, LocalizeError, Localizer, Scratch};
pub use floor_localize::{Fix, Status};
use rand_core::SeedableRng;
use rand_pcg::Pcg32;

pub mod frames;

pub use frames::{FORMAT, FrameRepr, Frames, FramesError, FramesRepr, tag};

/// Graph capacity of the firmware: the paper's best `N`.
pub const N: usize = 256;

/// Why the application stopped.
#[derive(Clone, Copy, Debug)]
#[non_exhaustive]
pub enum AppError {
    /// The weights file was refused.
    Weights(floor_gcn::FormatError),
    /// The map file was refused.
    Map(floor_db::MapError),
    /// The frame file or a frame was refused.
    Frames(FramesError),
    /// The localizer refused its input.
    Localize(LocalizeError),
}

impl fmt::Display for AppError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Map(e) => write!(f, "map: {e}"),
            Self::Frames(e) => write!(f, "{e}"),
            Self::Localize(e) => write!(f, "localize: {e}"),
        }
    }
}

/// The parameters both the firmware and the host use: the localizer's defaults (`k = 3`,
/// rigid fits, refined positions).
pub fn config() -> Config {
    Config::default()
}

/// The RNG of frame `i`: seeded per frame, so every target draws the same RANSAC samples.
pub fn rng(i: usize) -> Pcg32 {
    Pcg32::seed_from_u64(0x5eed_0000 + i as u64)
}

/// Everything the inference path writes while it localizes one frame at capacity `N`.
pub struct Work {
    /// The localizer's scratch (one arena shared by the encoder, voting and the pose stage,
    /// and the decoded PCA basis).
    pub scratch: Scratch<N>,
    /// The frame's graph, built in place.
    pub graph: Graph<N>,
    /// The frame's keypoints, decoded (its descriptors are read from the file in place).
    pub keypoints: [Keypoint; N],
}

impl Work {
    /// Fresh work memory: `const` and all zero bytes, so that a `static` of it lands in
    /// `.bss` and is never built on a stack.
    pub const fn new() -> Self {
        Self {
            scratch: Scratch::new(),
            graph: Graph::new(),
            keypoints: [Keypoint::at(0.0, 0.0, 0.0); N],
        }
    }
}

impl Default for Work {
    fn default() -> Self {
        Self::new()
    }
}

/// Sizes in bytes of the inference path's working memory at capacity `N`, as
/// `(name, bytes)`: the localizer's scratch, one graph, and [`Work`] (both and the decoded
/// keypoints).
pub fn memory_sizes() -> [(&'static str, usize); 3] {
    use core::mem::size_of;
    [
        ("localize_scratch", size_of::<Scratch<N>>()),
        ("graph", size_of::<Graph<N>>()),
        ("work", size_of::<Work>()),
    ]
}

/// The checked inputs.
#[derive(Clone, Copy, Debug)]
pub struct Inputs<'a> {
    /// The localizer over the weights and map.
    pub localizer: Localizer<'a>,
    /// The query frames.
    pub frames: Frames<'a>,
}

impl<'a> Inputs<'a> {
    /// Parses and checks the three files.
    ///
    /// # Errors
    /// The first file refused, with its reason.
    pub fn new(weights: &'a [u8], map: &'a [u8], frames: &'a [u8]) -> Result<Self, AppError> {
        let weights = Weights::parse(weights).map_err(AppError::Weights)?;
        let map = Map::parse(map).map_err(AppError::Map)?;
        let frames = Frames::parse(frames).map_err(AppError::Frames)?;
        let localizer = Localizer::new(weights, map, config()).map_err(AppError::Localize)?;
        Ok(Self { localizer, frames })
    }

    /// Localizes frame `i`: keypoints -> graph -> embedding -> neighbours -> pose.
    ///
    /// # Errors
    /// A frame that does not make a graph, or that the localizer refuses.
    #[inline(never)]
    pub fn locate(&self, i: usize, work: &mut Work) -> Result<Fix, AppError> {
        let bad = AppError::Frames(FramesError::BadOffsets { frame: i });
        let n = self.frames.decode(i, &mut work.keypoints).ok_or(bad)?;
        let descriptors = self.frames.descriptors(i).ok_or(bad)?;
        work.graph
            .rebuild(self.frames.image(), &work.keypoints[..n], descriptors)
            .map_err(|e| AppError::Frames(FramesError::Graph(e)))?;
        self.localizer
            .locate(work.graph.view(), &mut work.scratch, &mut rng(i))
            .map_err(AppError::Localize)
    }
}

impl AppError {
    /// Which input was refused, in one word: what the firmware prints (it links no
    /// `Display` code, see [`print`]).
    pub const fn name(&self) -> &'static str {
        match self {
            Self::Weights(_) => "weights",
            Self::Map(_) => "map",
            Self::Frames(_) => "frames",
            Self::Localize(_) => "localize",
        }
    }
}

/// Numbers as text without `core::fmt`'s formatting machinery: its float printing alone is
/// about 10 KiB of flash, more than everything here. Only [`fmt::Write::write_str`] is used.
pub mod print {
    use core::fmt::{self, Write};

    /// `v` in decimal.
    ///
    /// # Errors
    /// Only those of `out`.
    pub fn uint<W: Write>(out: &mut W, mut v: u64) -> fmt::Result {
        let mut digits = [0u8; 20];
        let mut at = digits.len();
        loop {
            at -= 1;
            digits[at] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        out.write_str(core::str::from_utf8(&digits[at..]).unwrap_or("?"))
    }

    /// `v` as `0x` and eight lower-case hex digits (`{:#010x}`).
    ///
    /// # Errors
    /// Only those of `out`.
    pub fn hex32<W: Write>(out: &mut W, v: u32) -> fmt::Result {
        let mut text = *b"0x00000000";
        for (k, c) in text[2..].iter_mut().enumerate() {
            let nibble = (v >> (28 - 4 * k)) & 0xf;
            *c = b"0123456789abcdef"[nibble as usize];
        }
        out.write_str(core::str::from_utf8(&text).unwrap_or("?"))
    }

    /// `x` with nine decimals, exactly as `{:.9}` prints it (the exact binary value rounded
    /// half to even), for `|x| < 1.8e10`; larger values print as `out-of-range`.
    ///
    /// # Errors
    /// Only those of `out`.
    pub fn fixed9<W: Write>(out: &mut W, x: f64) -> fmt::Result {
        if x.is_nan() {
            return out.write_str("NaN");
        }
        let bits = x.to_bits();
        if x.is_sign_negative() {
            out.write_str("-")?;
        }
        if x.is_infinite() {
            return out.write_str("inf");
        }
        let exp = ((bits >> 52) & 0x7ff) as i32;
        let frac = bits & ((1u64 << 52) - 1);
        let (m, e) = if exp == 0 {
            (frac, -1074)
        } else {
            (frac | 1u64 << 52, exp - 1075)
        };
        // |x| 10^9 = m 10^9 2^e exactly; m 10^9 < 2^83.
        let p = u128::from(m) * 1_000_000_000;
        let scaled = if e >= 0 {
            if e >= 44 {
                return out.write_str("out-of-range");
            }
            p << e
        } else {
            let s = e.unsigned_abs();
            if s >= 100 {
                0
            } else {
                let q = p >> s;
                let r = p & ((1u128 << s) - 1);
                let half = 1u128 << (s - 1);
                q + u128::from(r > half || (r == half && q & 1 == 1))
            }
        };
        let Ok(scaled) = u64::try_from(scaled) else {
            return out.write_str("out-of-range");
        };
        uint(out, scaled / 1_000_000_000)?;
        let mut text = *b".000000000";
        let mut f = scaled % 1_000_000_000;
        for c in text[1..].iter_mut().rev() {
            *c = b'0' + (f % 10) as u8;
            f /= 10;
        }
        out.write_str(core::str::from_utf8(&text).unwrap_or("?"))
    }

    /// `key=` and `x` with nine decimals, after a space.
    pub(crate) fn field9<W: Write>(out: &mut W, key: &str, x: f64) -> fmt::Result {
        out.write_str(" ")?;
        out.write_str(key)?;
        out.write_str("=")?;
        fixed9(out, x)
    }

    /// `key=` and `v`, after a space.
    ///
    /// # Errors
    /// Only those of `out`.
    pub fn field<W: Write>(out: &mut W, key: &str, v: u64) -> fmt::Result {
        out.write_str(" ")?;
        out.write_str(key)?;
        out.write_str("=")?;
        uint(out, v)
    }
}

/// Writes the line that the firmware prints and the host records for frame `i`:
/// `fix <i> ok x=<m> y=<m> yaw=<rad> inliers=<n> used=<n>`, or `fix <i> failed`, or
/// `fix <i> error <input>` ([`AppError::name`]). Nine decimals: a nanometre, a nanoradian.
///
/// # Errors
/// Only those of `out`.
pub fn write_fix<W: fmt::Write>(out: &mut W, i: usize, fix: &Result<Fix, AppError>) -> fmt::Result {
    out.write_str("fix ")?;
    print::uint(out, i as u64)?;
    match fix {
        Ok(f) if f.status == Status::Ok => {
            out.write_str(" ok")?;
            print::field9(out, "x", f.pose.x)?;
            print::field9(out, "y", f.pose.y)?;
            print::field9(out, "yaw", f.pose.yaw)?;
            print::field(out, "inliers", f.inliers as u64)?;
            print::field(out, "used", f.used as u64)?;
        }
        Ok(_) => out.write_str(" failed")?,
        Err(e) => {
            out.write_str(" error ")?;
            out.write_str(e.name())?;
        }
    }
    out.write_str("\n")
}

/// Writes `truth <i> x=<m> y=<m> yaw=<rad>` if frame `i` has a true pose.
///
/// # Errors
/// Only those of `out`.
pub fn write_truth<W: fmt::Write>(out: &mut W, frames: &Frames<'_>, i: usize) -> fmt::Result {
    let Some([x, y, yaw]) = frames.truth(i) else {
        return Ok(());
    };
    out.write_str("truth ")?;
    print::uint(out, i as u64)?;
    print::field9(out, "x", x)?;
    print::field9(out, "y", y)?;
    print::field9(out, "yaw", yaw)?;
    out.write_str("\n")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    extern crate std;
    use std::format;
    use std::string::String;

    use super::print;

    fn fixed9(x: f64) -> String {
        let mut s = String::new();
        print::fixed9(&mut s, x).unwrap();
        s
    }

    #[test]
    fn fixed9_prints_as_core_fmt() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = std::vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            0.0009765625,
            0.0029296875,
            1e-10,
            5e-10,
            4.9999999e-10,
            1e-300,
            5e-324,
            123_456.000_000_000_5,
            1.7e10,
            -0.034424247,
            1.133786591,
        ];
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = f64::from_bits(state);
            if v.is_finite() && v.abs() < 1.7e10 {
                values.push(v);
            }
            // Values in the fixes' range, and dyadic ones whose tenth decimal is a tie.
            values.push((state % 2_000_000_000) as f64 * 1e-9 - 1.0);
            values.push((state % (1 << 20)) as f64 / 1024.0 - 512.0);
        }
        for v in values {
            assert_eq!(fixed9(v), format!("{v:.9}"), "{v:e}");
        }
        assert_eq!(fixed9(f64::NAN), "NaN");
        assert_eq!(fixed9(f64::NEG_INFINITY), "-inf");
        assert_eq!(fixed9(2e10), "out-of-range");
    }

    /// 64-bit FNV-1a.
    fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
        bytes
            .iter()
            .fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
    }

    /// FNV-1a of every value [`Frames`] gives for `data/frames.fqry`, as when this test was
    /// added (before the byte readers moved to `floor_graph::wire`, issue 21).
    const FRAMES_DIGEST: u64 = 0xc5a5_aa5f_5da9_8c6a;

    /// The committed frame file reads to the same values and is written back byte for byte.
    #[test]
    fn the_committed_frame_file_is_unchanged() {
        use super::{FrameRepr, Frames, FramesRepr, N};
        use floor_graph::Keypoint;
        let bytes = include_bytes!("../../data/frames.fqry");
        let frames = Frames::parse(bytes).unwrap();
        let mut h = fnv1a(0xcbf2_9ce4_8422_2325, &frames.len().to_le_bytes());
        h = fnv1a(h, &frames.image().width.to_le_bytes());
        h = fnv1a(h, &frames.image().height.to_le_bytes());
        let mut keypoints = std::vec::Vec::new();
        for i in 0..frames.len() {
            let mut kp = [Keypoint::at(0.0, 0.0, 0.0); N];
            let n = frames.decode(i, &mut kp).unwrap();
            for k in &kp[..n] {
                for v in [k.x, k.y, k.response] {
                    h = fnv1a(h, &v.to_le_bytes());
                }
            }
            for d in frames.descriptors(i).unwrap() {
                h = fnv1a(h, &d.0);
            }
            for v in frames.truth(i).into_iter().flatten() {
                h = fnv1a(h, &v.to_le_bytes());
            }
            keypoints.push(kp[..n].to_vec());
        }
        assert!(
            frames
                .decode(frames.len(), &mut [Keypoint::at(0.0, 0.0, 0.0); N])
                .is_none()
        );
        assert!(frames.truth(frames.len()).is_none());
        assert_eq!(h, FRAMES_DIGEST, "digest {h:#018x}");
        let reprs: std::vec::Vec<FrameRepr<'_>> = (0..frames.len())
            .map(|i| FrameRepr {
                keypoints: &keypoints[i],
                descriptors: frames.descriptors(i).unwrap(),
                truth: frames.truth(i),
            })
            .collect();
        let repr = FramesRepr {
            image: frames.image(),
            frames: &reprs,
        };
        let mut again = std::vec![0; repr.buffer_len().unwrap()];
        repr.emit(&mut again).unwrap();
        assert!(again[..] == bytes[..], "not written back byte for byte");
    }

    #[test]
    fn integers_and_hex() {
        for v in [0u64, 7, 10, 99, 12345, u64::MAX] {
            let mut s = String::new();
            print::uint(&mut s, v).unwrap();
            assert_eq!(s, format!("{v}"));
        }
        let mut s = String::new();
        print::hex32(&mut s, 0xdead_beef).unwrap();
        print::hex32(&mut s, 0x1f).unwrap();
        assert_eq!(s, "0xdeadbeef0x0000001f");
    }
}
