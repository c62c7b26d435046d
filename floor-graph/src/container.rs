//! The section-table container both floor-loc binary files use (weights `.fgcn`, map `.fmap`).
//!
//! ```text
//! offset  size  field
//! 0       4     magic (per file kind)
//! 4       2     major version (u16 LE)
//! 6       2     minor version (u16 LE)
//! 8       4     section count n (u32 LE), 1..=max_sections
//! 12      4     CRC-32C of bytes 0..12 followed by the section table
//! 16      16 n  section table: { tag [u8; 4], offset u32, len u32, crc32c u32 } per section
//! ...           section bodies, back to back in table order, the first at 16 + 16 n;
//!               the file ends where the last one ends
//! ```
//!
//! A tag whose first byte is an ASCII capital letter names a *required* section; any other
//! names an *optional* one that a reader which does not know it skips. After
//! [`Container::parse`] every section lies inside the file and matches its CRC, so the
//! accessors of the formats built on top cannot go out of bounds. CRCs are not checked under
//! `cfg(fuzzing)`, so fuzzers reach the code behind them.

use core::fmt;

use crc::{CRC_32_ISCSI, Crc};

use crate::wire::{Field, Short};

/// The header and one section-table entry, as [`Field`]s.
mod field {
    use super::Field;

    pub const MAGIC: Field<[u8; 4]> = Field::new("magic", 0);
    pub const MAJOR: Field<u16> = Field::new("major version", 4);
    pub const MINOR: Field<u16> = Field::new("minor version", 6);
    pub const COUNT: Field<u32> = Field::new("section count", 8);
    /// Covers bytes `0..CRC.start()` and the section table.
    pub const CRC: Field<u32> = Field::new("header CRC", 12);

    /// One entry of the section table, relative to its start.
    pub mod entry {
        use super::Field;

        pub const TAG: Field<[u8; 4]> = Field::new("section tag", 0);
        pub const OFFSET: Field<u32> = Field::new("section offset", 4);
        pub const LEN: Field<u32> = Field::new("section length", 8);
        pub const CRC: Field<u32> = Field::new("section CRC", 12);
    }
}

/// Length of the fixed header.
pub const HEADER_LEN: usize = field::CRC.end();
/// Length of one section-table entry.
pub const ENTRY_LEN: usize = field::entry::CRC.end();

const CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// CRC-32C (Castagnoli) of `bytes`, the checksum of every section.
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// A four-byte section tag such as `CONF`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tag(pub [u8; 4]);

impl Tag {
    /// Names the header and section table in errors (not a section).
    pub const HEADER: Self = Self(*b"head");

    /// Whether a reader must understand this section to use the file.
    pub const fn is_required(self) -> bool {
        self.0[0].is_ascii_uppercase()
    }
}

impl fmt::Display for Tag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &b in &self.0 {
            if b.is_ascii_graphic() {
                write!(f, "{}", char::from(b))?;
            } else {
                write!(f, "\\x{b:02x}")?;
            }
        }
        Ok(())
    }
}

/// What kind of file a container holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Format {
    /// The first four bytes.
    pub magic: [u8; 4],
    /// The one major version understood.
    pub major: u16,
    /// Most sections a file may have.
    pub max_sections: usize,
}

/// Why a container was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ContainerError {
    /// The file ends before its header or section table does.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        len: usize,
    },
    /// Wrong magic: not this kind of file.
    BadMagic {
        /// The magic expected.
        expected: [u8; 4],
    },
    /// A major version this reader does not understand.
    UnsupportedVersion {
        /// Major version found.
        major: u16,
        /// Minor version found.
        minor: u16,
    },
    /// The section count is zero or above the format's maximum.
    SectionCount {
        /// Count found.
        count: u32,
    },
    /// The CRC-32C of the header and section table does not match.
    HeaderCrc,
    /// A section does not start where the previous one ends or runs past the end of the file.
    SectionBounds {
        /// The section.
        tag: Tag,
    },
    /// The file goes on after its last section.
    TrailingBytes {
        /// Where the last section ends.
        end: usize,
        /// File length.
        len: usize,
    },
    /// A section's CRC-32C does not match.
    SectionCrc {
        /// The section.
        tag: Tag,
    },
    /// Two sections have the same tag.
    DuplicateSection {
        /// The tag.
        tag: Tag,
    },
    /// A required section this reader does not know.
    UnknownRequiredSection {
        /// The tag.
        tag: Tag,
    },
    /// A section the format needs is absent.
    MissingSection {
        /// The tag.
        tag: Tag,
    },
    /// Sizes overflow the address space or the 32-bit offsets of the format.
    TooLarge,
    /// The output buffer of a writer has the wrong length.
    BufferLength {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        given: usize,
    },
}

impl fmt::Display for ContainerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated { needed, len } => {
                write!(
                    f,
                    "file truncated: {len} bytes, the header and section table need {needed}"
                )
            }
            Self::BadMagic { expected } => write!(f, "not a {} file (wrong magic)", Tag(expected)),
            Self::UnsupportedVersion { major, minor } => {
                write!(f, "unsupported file version {major}.{minor}")
            }
            Self::SectionCount { count } => write!(f, "section count {count} out of range"),
            Self::HeaderCrc => f.write_str("header or section table damaged (CRC mismatch)"),
            Self::SectionBounds { tag } => {
                write!(
                    f,
                    "section {tag} is not where the table says or runs past the end"
                )
            }
            Self::TrailingBytes { end, len } => {
                write!(
                    f,
                    "{} bytes after the last section (ends at {end}, file has {len})",
                    len - end.min(len)
                )
            }
            Self::SectionCrc { tag } => write!(f, "section {tag} damaged (CRC mismatch)"),
            Self::DuplicateSection { tag } => write!(f, "section {tag} appears twice"),
            Self::UnknownRequiredSection { tag } => {
                write!(
                    f,
                    "required section {tag} is not understood by this version"
                )
            }
            Self::MissingSection { tag } => write!(f, "section {tag} is missing"),
            Self::TooLarge => f.write_str("sizes overflow the format's 32-bit offsets"),
            Self::BufferLength { needed, given } => {
                write!(f, "output buffer holds {given} bytes, {needed} needed")
            }
        }
    }
}

impl core::error::Error for ContainerError {}

impl From<Short> for ContainerError {
    /// A header or table field past the end of the file.
    fn from(short: Short) -> Self {
        Self::Truncated {
            needed: short.end(),
            len: short.len,
        }
    }
}

/// One entry of the section table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Entry {
    tag: Tag,
    offset: usize,
    len: usize,
    crc: u32,
}

impl Entry {
    /// Where entry `index` starts (saturating: past any file).
    const fn start(index: usize) -> usize {
        index.saturating_mul(ENTRY_LEN).saturating_add(HEADER_LEN)
    }

    fn read(bytes: &[u8], index: usize) -> Result<Self, Short> {
        use field::entry as e;
        let at = Self::start(index);
        Ok(Self {
            tag: Tag(e::TAG.offset(at).get(bytes)?),
            offset: e::OFFSET.offset(at).get(bytes)? as usize,
            len: e::LEN.offset(at).get(bytes)? as usize,
            crc: e::CRC.offset(at).get(bytes)?,
        })
    }

    /// The body in `bytes`, if it lies inside.
    fn body<'a>(&self, bytes: &'a [u8]) -> Option<&'a [u8]> {
        bytes.get(self.offset..self.offset.checked_add(self.len)?)
    }
}

/// Length of the header plus a table of `count` sections.
fn table_end(count: usize) -> Option<usize> {
    count.checked_mul(ENTRY_LEN)?.checked_add(HEADER_LEN)
}

fn header_crc(bytes: &[u8], table_end: usize) -> u32 {
    let mut digest = CRC32C.digest();
    digest.update(bytes.get(..field::CRC.start()).unwrap_or_default());
    digest.update(bytes.get(HEADER_LEN..table_end).unwrap_or_default());
    digest.finalize()
}

/// A checked container: every section lies in the file, back to back, with a matching CRC.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Container<'a> {
    bytes: &'a [u8],
    minor: u16,
    count: usize,
}

impl<'a> Container<'a> {
    /// Checks the header, the table and every section's bounds and CRC.
    ///
    /// # Errors
    /// The first problem found, as a [`ContainerError`].
    pub fn parse(bytes: &'a [u8], format: &Format) -> Result<Self, ContainerError> {
        let len = bytes.len();
        if len < HEADER_LEN {
            return Err(ContainerError::Truncated {
                needed: HEADER_LEN,
                len,
            });
        }
        if field::MAGIC.get(bytes)? != format.magic {
            return Err(ContainerError::BadMagic {
                expected: format.magic,
            });
        }
        let major = field::MAJOR.get(bytes)?;
        let minor = field::MINOR.get(bytes)?;
        if major != format.major {
            return Err(ContainerError::UnsupportedVersion { major, minor });
        }
        let raw_count = field::COUNT.get(bytes)?;
        let count = raw_count as usize;
        if count == 0 || count > format.max_sections {
            return Err(ContainerError::SectionCount { count: raw_count });
        }
        let table_end = table_end(count).ok_or(ContainerError::TooLarge)?;
        if len < table_end {
            return Err(ContainerError::Truncated {
                needed: table_end,
                len,
            });
        }
        if cfg!(not(fuzzing)) && field::CRC.get(bytes)? != header_crc(bytes, table_end) {
            return Err(ContainerError::HeaderCrc);
        }
        let mut end = table_end;
        for index in 0..count {
            let entry = Entry::read(bytes, index)?;
            let tag = entry.tag;
            let body = entry
                .body(bytes)
                .filter(|_| entry.offset == end)
                .ok_or(ContainerError::SectionBounds { tag })?;
            end = entry.offset + entry.len;
            if cfg!(not(fuzzing)) && crc32c(body) != entry.crc {
                return Err(ContainerError::SectionCrc { tag });
            }
            if (0..index).any(|earlier| Entry::read(bytes, earlier).is_ok_and(|e| e.tag == tag)) {
                return Err(ContainerError::DuplicateSection { tag });
            }
        }
        if end != len {
            return Err(ContainerError::TrailingBytes { end, len });
        }
        Ok(Self {
            bytes,
            minor,
            count,
        })
    }

    /// The minor version.
    pub const fn minor(&self) -> u16 {
        self.minor
    }

    /// The whole file.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// Every section, in table order.
    pub fn sections(&self) -> impl Iterator<Item = (Tag, &'a [u8])> + 'a {
        let bytes = self.bytes;
        (0..self.count).filter_map(move |i| {
            let e = Entry::read(bytes, i).ok()?;
            Some((e.tag, e.body(bytes)?))
        })
    }

    /// The body of the section tagged `tag`, if present.
    pub fn section(&self, tag: Tag) -> Option<&'a [u8]> {
        self.sections()
            .find(|&(t, _)| t == tag)
            .map(|(_, body)| body)
    }

    /// The body of a section the format needs.
    ///
    /// # Errors
    /// [`ContainerError::MissingSection`].
    pub fn require(&self, tag: Tag) -> Result<&'a [u8], ContainerError> {
        self.section(tag)
            .ok_or(ContainerError::MissingSection { tag })
    }

    /// Refuses the file if it has a required section not in `known`.
    ///
    /// # Errors
    /// [`ContainerError::UnknownRequiredSection`] naming it.
    pub fn refuse_unknown_required(&self, known: &[Tag]) -> Result<(), ContainerError> {
        match self
            .sections()
            .find(|(t, _)| t.is_required() && !known.contains(t))
        {
            Some((tag, _)) => Err(ContainerError::UnknownRequiredSection { tag }),
            None => Ok(()),
        }
    }
}

/// Total file length for sections of the given body lengths.
///
/// # Errors
/// [`ContainerError::TooLarge`] if it overflows or an offset would not fit in 32 bits.
pub fn encoded_len(section_lens: impl IntoIterator<Item = usize>) -> Result<usize, ContainerError> {
    let mut count = 0usize;
    let mut bodies = 0usize;
    for len in section_lens {
        count += 1;
        bodies = bodies.checked_add(len).ok_or(ContainerError::TooLarge)?;
    }
    let total = table_end(count)
        .and_then(|t| t.checked_add(bodies))
        .ok_or(ContainerError::TooLarge)?;
    if u32::try_from(total).is_err() {
        return Err(ContainerError::TooLarge);
    }
    Ok(total)
}

/// Writes a container into a caller buffer without allocating: lay out the sections, let the
/// caller fill each body in place, then [`finish`](Self::finish) computes the CRCs.
#[derive(Debug)]
pub struct Writer<'a> {
    out: &'a mut [u8],
    count: usize,
}

impl<'a> Writer<'a> {
    /// Lays out `sections` (tag and body length, in file order) in `out`, which must be exactly
    /// [`encoded_len`] long. Bodies start zeroed.
    ///
    /// # Errors
    /// [`ContainerError::BufferLength`], [`ContainerError::TooLarge`],
    /// [`ContainerError::SectionCount`] or [`ContainerError::DuplicateSection`].
    pub fn new(
        out: &'a mut [u8],
        format: &Format,
        minor: u16,
        sections: &[(Tag, usize)],
    ) -> Result<Self, ContainerError> {
        let needed = encoded_len(sections.iter().map(|&(_, len)| len))?;
        if out.len() != needed {
            return Err(ContainerError::BufferLength {
                needed,
                given: out.len(),
            });
        }
        let count = sections.len();
        if count == 0 || count > format.max_sections {
            return Err(ContainerError::SectionCount {
                count: count as u32,
            });
        }
        for (i, &(tag, _)) in sections.iter().enumerate() {
            if sections[..i].iter().any(|&(t, _)| t == tag) {
                return Err(ContainerError::DuplicateSection { tag });
            }
        }
        out.fill(0);
        field::MAGIC.set(out, format.magic)?;
        field::MAJOR.set(out, format.major)?;
        field::MINOR.set(out, minor)?;
        // Counts and offsets fit in u32: `encoded_len` checked the total.
        field::COUNT.set(out, count as u32)?;
        let mut offset = HEADER_LEN + count * ENTRY_LEN;
        for (i, &(tag, len)) in sections.iter().enumerate() {
            use field::entry as e;
            let at = Entry::start(i);
            e::TAG.offset(at).set(out, tag.0)?;
            e::OFFSET.offset(at).set(out, offset as u32)?;
            e::LEN.offset(at).set(out, len as u32)?;
            offset += len;
        }
        Ok(Self { out, count })
    }

    /// The body of section `index` (in the order given to [`new`](Self::new)), to fill.
    pub fn body_mut(&mut self, index: usize) -> Option<&mut [u8]> {
        let e = Entry::read(self.out, index)
            .ok()
            .filter(|_| index < self.count)?;
        self.out.get_mut(e.offset..e.offset.checked_add(e.len)?)
    }

    /// Computes the section CRCs and the header CRC; returns the file.
    pub fn finish(self) -> &'a [u8] {
        // The layout was written by `new`, so neither the entries nor the CRC fields can be
        // short: nothing to report.
        for i in 0..self.count {
            if let Ok(e) = Entry::read(self.out, i) {
                let crc = crc32c(e.body(self.out).unwrap_or_default());
                let _ = field::entry::CRC.offset(Entry::start(i)).set(self.out, crc);
            }
        }
        let crc = header_crc(self.out, table_end(self.count).unwrap_or(0));
        let _ = field::CRC.set(self.out, crc);
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FORMAT: Format = Format {
        magic: *b"TEST",
        major: 1,
        max_sections: 4,
    };

    fn sample() -> Vec<u8> {
        let layout = [(Tag(*b"AAAA"), 5), (Tag(*b"bbbb"), 0), (Tag(*b"CCCC"), 3)];
        let mut out = vec![0; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
        let mut w = Writer::new(&mut out, &FORMAT, 2, &layout).unwrap();
        w.body_mut(0).unwrap().copy_from_slice(b"hello");
        w.body_mut(2).unwrap().copy_from_slice(b"xyz");
        w.finish();
        out
    }

    #[test]
    fn round_trip() {
        let bytes = sample();
        let c = Container::parse(&bytes, &FORMAT).unwrap();
        assert_eq!(c.minor(), 2);
        assert_eq!(c.section(Tag(*b"AAAA")), Some(&b"hello"[..]));
        assert_eq!(c.section(Tag(*b"bbbb")), Some(&b""[..]));
        assert_eq!(
            c.require(Tag(*b"DDDD")),
            Err(ContainerError::MissingSection { tag: Tag(*b"DDDD") })
        );
        assert_eq!(
            c.refuse_unknown_required(&[Tag(*b"AAAA")]),
            Err(ContainerError::UnknownRequiredSection { tag: Tag(*b"CCCC") })
        );
        assert_eq!(
            c.refuse_unknown_required(&[Tag(*b"AAAA"), Tag(*b"CCCC")]),
            Ok(())
        );
    }

    #[test]
    fn every_truncation_and_bit_flip_is_refused() {
        let bytes = sample();
        for len in 0..bytes.len() {
            assert!(
                Container::parse(&bytes[..len], &FORMAT).is_err(),
                "truncated to {len}"
            );
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            Container::parse(&longer, &FORMAT),
            Err(ContainerError::TrailingBytes {
                end: bytes.len(),
                len: bytes.len() + 1
            })
        );
        for bit in 0..bytes.len() * 8 {
            let mut damaged = bytes.clone();
            damaged[bit / 8] ^= 1 << (bit % 8);
            assert!(
                Container::parse(&damaged, &FORMAT).is_err(),
                "bit {bit} flipped"
            );
        }
    }

    #[test]
    fn writer_refuses_bad_layouts() {
        let mut out = vec![0; 100];
        assert!(matches!(
            Writer::new(&mut out, &FORMAT, 0, &[(Tag(*b"AAAA"), 1)]),
            Err(ContainerError::BufferLength {
                needed: 33,
                given: 100
            })
        ));
        let mut out = vec![0; 48];
        assert_eq!(
            Writer::new(
                &mut out,
                &FORMAT,
                0,
                &[(Tag(*b"AAAA"), 0), (Tag(*b"AAAA"), 0)]
            )
            .unwrap_err(),
            ContainerError::DuplicateSection { tag: Tag(*b"AAAA") }
        );
    }
}
