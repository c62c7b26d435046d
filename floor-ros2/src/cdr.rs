//! OMG CDR (XCDR version 1, "plain CDR") as ROS 2 puts it on the wire and in bags.
//!
//! A serialized message is a 4-byte encapsulation header, then the body:
//!
//! ```text
//! 00 01 00 00    representation CDR_LE (0x0001, big-endian on the wire), options 0x0000
//! body ...       every primitive aligned to its own size (1, 2, 4 or 8 bytes), counted from
//!                the first byte after the header; padding bytes are zero
//! ```
//!
//! `string` is a `u32` length that counts the terminating NUL, the bytes, then the NUL;
//! `T[]` is a `u32` element count, then the elements; `T[N]` is the N elements alone; a nested
//! message is its fields in order, with no padding of its own. The writer always writes
//! little-endian; the reader also takes `CDR_BE` (`00 00`), and up to 3 trailing padding bytes
//! (some middleware rounds the payload up to a multiple of 4).

use core::fmt;

/// The encapsulation header the writer puts first: `CDR_LE`, no options.
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The most trailing bytes [`CdrReader::finish`] accepts as the payload's padding.
pub const MAX_TRAILING_PADDING: usize = 3;

/// Why bytes are not a valid CDR message of the expected type.
///
/// `field` names the message field being read (`"header.frame_id"`), `offset` is counted
/// from the start of the input, header included.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer than 4 bytes, or an encapsulation other than `CDR_LE` / `CDR_BE`.
    BadHeader {
        /// The first (up to) 4 bytes, zero-filled.
        found: [u8; 4],
    },
    /// The input ends inside a field.
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Where the field starts (after alignment).
        offset: usize,
        /// Bytes the field needs.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// A string's length prefix is larger than what is left of the input.
    StringLength {
        /// The field being read.
        field: &'static str,
        /// Where the length prefix starts.
        offset: usize,
        /// The length it gives (NUL included).
        len: u32,
        /// Bytes left after the prefix.
        remaining: usize,
    },
    /// A string does not end with its NUL terminator.
    StringNotTerminated {
        /// The field being read.
        field: &'static str,
        /// Where the length prefix starts.
        offset: usize,
    },
    /// A string is not UTF-8 (or holds a NUL before its end).
    StringNotUtf8 {
        /// The field being read.
        field: &'static str,
        /// Where the length prefix starts.
        offset: usize,
    },
    /// A sequence's element count needs more bytes than are left of the input.
    SequenceLength {
        /// The field being read.
        field: &'static str,
        /// Where the count starts.
        offset: usize,
        /// The count it gives.
        count: u32,
        /// Bytes left after the count.
        remaining: usize,
    },
    /// More than [`MAX_TRAILING_PADDING`] bytes follow the message.
    TrailingBytes {
        /// Where the message ended.
        offset: usize,
        /// How many bytes follow it.
        count: usize,
    },
    /// A value a field cannot hold (a `bool` other than 0 or 1).
    BadValue {
        /// The field being read.
        field: &'static str,
        /// Where it starts.
        offset: usize,
    },
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::BadHeader { found } => write!(
                f,
                "CDR encapsulation header {found:02x?} is not CDR_LE [00, 01, 00, 00] or CDR_BE \
                 [00, 00, 00, 00]"
            ),
            Self::Truncated {
                field,
                offset,
                need,
                have,
            } => write!(
                f,
                "CDR field `{field}` at byte {offset} needs {need} bytes, {have} left"
            ),
            Self::StringLength {
                field,
                offset,
                len,
                remaining,
            } => write!(
                f,
                "CDR string `{field}` at byte {offset} claims {len} bytes, {remaining} left"
            ),
            Self::StringNotTerminated { field, offset } => write!(
                f,
                "CDR string `{field}` at byte {offset} does not end with NUL"
            ),
            Self::StringNotUtf8 { field, offset } => write!(
                f,
                "CDR string `{field}` at byte {offset} is not UTF-8 without inner NUL"
            ),
            Self::SequenceLength {
                field,
                offset,
                count,
                remaining,
            } => write!(
                f,
                "CDR sequence `{field}` at byte {offset} claims {count} elements, more than the \
                 {remaining} bytes left can hold"
            ),
            Self::TrailingBytes { offset, count } => write!(
                f,
                "{count} bytes follow the CDR message that ends at byte {offset} (at most \
                 {MAX_TRAILING_PADDING} padding bytes allowed)"
            ),
            Self::BadValue { field, offset } => {
                write!(
                    f,
                    "CDR field `{field}` at byte {offset} holds an invalid value"
                )
            }
        }
    }
}

impl core::error::Error for CdrError {}

/// Builds one serialized message: the header, then the fields in the order they are written.
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the `CDR_LE` header.
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    /// As [`CdrWriter::new`], with room for `capacity` bytes in all.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity.max(HEADER_LE.len()));
        buf.extend_from_slice(&HEADER_LE);
        Self { buf }
    }

    /// Zero padding up to the next multiple of `n` bytes after the header.
    fn align(&mut self, n: usize) {
        let body = self.buf.len() - HEADER_LE.len();
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// A `uint8` (or `byte`, `char`).
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `bool`: one byte, 0 or 1.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// A `uint32`, 4-aligned.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`, 4-aligned.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`, 8-aligned.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A fixed-size `float64[N]`: the elements alone.
    pub fn f64_array(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }

    /// A sequence length prefix.
    ///
    /// # Panics
    /// If `n` does not fit a `u32` (a sequence of 4 Gi elements cannot be a ROS message).
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(u32::try_from(n).expect("CDR sequence longer than u32::MAX"));
    }

    /// A `string`: length with NUL, bytes, NUL.
    ///
    /// # Panics
    /// If the string is 4 GiB or longer.
    pub fn string(&mut self, s: &str) {
        self.sequence_len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A `uint8[]`: count, then the bytes.
    ///
    /// # Panics
    /// If `bytes` is 4 GiB or longer.
    pub fn bytes(&mut self, bytes: &[u8]) {
        self.sequence_len(bytes.len());
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes written so far, header included.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// Whether only the header has been written.
    pub fn is_empty(&self) -> bool {
        self.buf.len() == HEADER_LE.len()
    }

    /// The serialized message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one serialized message field by field; every read checks the bytes left first.
#[derive(Clone, Debug)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    ///
    /// # Errors
    /// [`CdrError::BadHeader`] for fewer than 4 bytes or a representation other than
    /// `CDR_LE` / `CDR_BE` (the options bytes are not checked).
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut found = [0u8; 4];
        let n = data.len().min(4);
        found[..n].copy_from_slice(&data[..n]);
        let big_endian = match (n, found[0], found[1]) {
            (4, 0, 1) => false,
            (4, 0, 0) => true,
            _ => return Err(CdrError::BadHeader { found }),
        };
        Ok(Self {
            data,
            pos: HEADER_LE.len(),
            big_endian,
        })
    }

    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// Skips padding to the next multiple of `n` after the header, then takes `len` bytes.
    fn take(
        &mut self,
        field: &'static str,
        align: usize,
        len: usize,
    ) -> Result<&'a [u8], CdrError> {
        let body = self.pos - HEADER_LE.len();
        let start = self.pos + (align - body % align) % align;
        let have = self.data.len().saturating_sub(start);
        if have < len {
            return Err(CdrError::Truncated {
                field,
                offset: start,
                need: len,
                have,
            });
        }
        self.pos = start + len;
        Ok(&self.data[start..start + len])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(field, N, N)?);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    /// A `uint8`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1, 1)?[0])
    }

    /// A `bool`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`]; [`CdrError::BadValue`] for a byte other than 0 or 1.
    pub fn bool(&mut self, field: &'static str) -> Result<bool, CdrError> {
        let offset = self.pos;
        match self.u8(field)? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(CdrError::BadValue { field, offset }),
        }
    }

    /// A `uint32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    /// An `int32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.array(field)?))
    }

    /// A `float64`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }

    /// A fixed-size `float64[N]`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn f64_array<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// A sequence's element count, checked against the bytes left: each element takes at
    /// least `min_element_size` bytes (0 for elements that may be empty), so an absurd count
    /// is refused before anything is allocated.
    ///
    /// # Errors
    /// [`CdrError::Truncated`], [`CdrError::SequenceLength`].
    pub fn sequence_len(
        &mut self,
        field: &'static str,
        min_element_size: usize,
    ) -> Result<usize, CdrError> {
        let count = self.u32(field)?;
        let offset = self.pos - 4;
        let n = count as usize;
        let remaining = self.remaining();
        if n.checked_mul(min_element_size)
            .is_none_or(|b| b > remaining)
        {
            return Err(CdrError::SequenceLength {
                field,
                offset,
                count,
                remaining,
            });
        }
        Ok(n)
    }

    /// A `string`. A length of 0 (no NUL) is taken as the empty string, as some writers send it.
    ///
    /// # Errors
    /// [`CdrError::Truncated`], [`CdrError::StringLength`], [`CdrError::StringNotTerminated`],
    /// [`CdrError::StringNotUtf8`].
    pub fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let len = self.u32(field)?;
        let offset = self.pos - 4;
        let remaining = self.remaining();
        if len as usize > remaining {
            return Err(CdrError::StringLength {
                field,
                offset,
                len,
                remaining,
            });
        }
        let raw = self.take(field, 1, len as usize)?;
        let Some((&last, text)) = raw.split_last() else {
            return Ok(String::new());
        };
        if last != 0 {
            return Err(CdrError::StringNotTerminated { field, offset });
        }
        match core::str::from_utf8(text) {
            Ok(s) if !s.contains('\0') => Ok(s.to_owned()),
            _ => Err(CdrError::StringNotUtf8 { field, offset }),
        }
    }

    /// A `uint8[]`, borrowed from the input.
    ///
    /// # Errors
    /// [`CdrError::Truncated`], [`CdrError::SequenceLength`].
    pub fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let n = self.sequence_len(field, 1)?;
        self.take(field, 1, n)
    }

    /// Where the next read starts, counted from the start of the input.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Ends the message: at most [`MAX_TRAILING_PADDING`] bytes may follow.
    ///
    /// # Errors
    /// [`CdrError::TrailingBytes`].
    pub fn finish(self) -> Result<(), CdrError> {
        let count = self.remaining();
        if count > MAX_TRAILING_PADDING {
            return Err(CdrError::TrailingBytes {
                offset: self.pos,
                count,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7); // body offset 0
        w.f64(1.0); // padded to body offset 8, i.e. byte 12 of the buffer
        w.u8(9); // body offset 16
        w.u32(5); // padded to body offset 20
        let b = w.into_bytes();
        assert_eq!(b.len(), 4 + 24);
        assert_eq!(&b[..4], &HEADER_LE);
        assert_eq!(b[4], 7);
        assert_eq!(&b[5..12], &[0; 7]);
        assert_eq!(&b[12..20], &1.0f64.to_le_bytes());
        assert_eq!(b[20], 9);
        assert_eq!(&b[21..24], &[0; 3]);
        assert_eq!(&b[24..28], &5u32.to_le_bytes());

        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.0);
        assert_eq!(r.u8("c").unwrap(), 9);
        assert_eq!(r.u32("d").unwrap(), 5);
        r.finish().unwrap();
    }

    #[test]
    fn strings_count_their_nul() {
        let mut w = CdrWriter::new();
        w.string("map");
        w.string("");
        let b = w.into_bytes();
        #[rustfmt::skip]
        let expected = [
            0x00, 0x01, 0x00, 0x00,
            0x04, 0x00, 0x00, 0x00, b'm', b'a', b'p', 0x00, // "map": length 4 with the NUL
            0x01, 0x00, 0x00, 0x00, 0x00,                   // "": length 1, the NUL alone
        ];
        assert_eq!(b, expected);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.string("s").unwrap(), "map");
        assert_eq!(r.string("t").unwrap(), "");
        r.finish().unwrap();
    }

    #[test]
    fn big_endian_input_is_read() {
        #[rustfmt::skip]
        let b = [
            0x00, 0x00, 0x00, 0x00,                         // CDR_BE
            0x00, 0x00, 0x00, 0x2a,                         // 0: u32 42
            0x00, 0x00, 0x00, 0x00,                         // 4: pad to 8
            0x3f, 0xf0, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // 8: f64 1.0
        ];
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32("n").unwrap(), 42);
        assert_eq!(r.f64("x").unwrap(), 1.0);
        r.finish().unwrap();
    }

    #[test]
    fn malformed_input_is_refused() {
        assert!(matches!(
            CdrReader::new(&[0, 1]),
            Err(CdrError::BadHeader {
                found: [0, 1, 0, 0]
            })
        ));
        assert!(matches!(
            CdrReader::new(&[0, 2, 0, 0]),
            Err(CdrError::BadHeader { .. })
        ));
        // A string claiming 4 GiB.
        let b = [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, b'a'];
        let err = CdrReader::new(&b)
            .unwrap()
            .string("header.frame_id")
            .unwrap_err();
        assert_eq!(
            err,
            CdrError::StringLength {
                field: "header.frame_id",
                offset: 4,
                len: u32::MAX,
                remaining: 1
            }
        );
        assert!(err.to_string().contains("header.frame_id"));
        // No terminator, and bytes that are not UTF-8.
        let b = [0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'];
        assert!(matches!(
            CdrReader::new(&b).unwrap().string("s"),
            Err(CdrError::StringNotTerminated { .. })
        ));
        let b = [0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0];
        assert!(matches!(
            CdrReader::new(&b).unwrap().string("s"),
            Err(CdrError::StringNotUtf8 { .. })
        ));
        // A sequence of a billion f64s in 8 bytes.
        let b = [0, 1, 0, 0, 0, 0, 0, 0x40, 0, 0, 0, 0, 0, 0, 0, 0];
        assert!(matches!(
            CdrReader::new(&b).unwrap().sequence_len("data", 8),
            Err(CdrError::SequenceLength { .. })
        ));
        // Truncated f64, with its aligned offset.
        let b = [0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0];
        let mut r = CdrReader::new(&b).unwrap();
        r.u8("a").unwrap();
        assert_eq!(
            r.f64("x"),
            Err(CdrError::Truncated {
                field: "x",
                offset: 12,
                need: 8,
                have: 1
            })
        );
        // Trailing bytes: 3 are padding, 4 are not.
        let b = [0, 1, 0, 0, 1, 0, 0, 0];
        let mut r = CdrReader::new(&b).unwrap();
        r.u8("a").unwrap();
        r.finish().unwrap();
        let b = [0, 1, 0, 0, 1, 0, 0, 0, 0];
        let mut r = CdrReader::new(&b).unwrap();
        r.u8("a").unwrap();
        assert_eq!(
            r.finish(),
            Err(CdrError::TrailingBytes {
                offset: 5,
                count: 4
            })
        );
        // A bool that is neither 0 nor 1.
        let b = [0, 1, 0, 0, 2];
        assert!(matches!(
            CdrReader::new(&b).unwrap().bool("flag"),
            Err(CdrError::BadValue { .. })
        ));
    }
}
