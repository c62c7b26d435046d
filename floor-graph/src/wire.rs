//! Checked little-endian fields: the one byte reader and writer of every floor-loc binary file
//! (the [`container`](crate::container), floor-db's map, floor-gcn's weights, floor-train's
//! feature cache, the embedded example's frame file).
//!
//! In the style of smoltcp's `wire`: each format keeps a `mod field` table of named offsets
//! next to the parse, length and emit code of its section, and every access is checked, so a
//! short buffer is always the same error, [`Short`], naming the field (never a silent 0 and
//! never a panic).
//!
//! - [`Field<T>`]: a value of type `T` at a fixed offset of a section, for field tables:
//!   `pub const COUNT: Field<u32> = Field::new("count", 8);`, then `COUNT.get(bytes)?` and
//!   `COUNT.set(out, n)?`.
//! - [`Array<T>`]: a run of values (a table), zero-copy and without alignment assumptions;
//!   [`Array::get`] gives `None` past its end.
//! - [`Cursor`] and [`CursorMut`]: values, byte runs and arrays one after the other, for
//!   sections (and files) laid out back to back.
//!
//! Values ([`Value`]) are `u8`, `u16`, `u32`, `u64`, `i32`, `f32`, `f64` and byte arrays
//! `[u8; N]` (tags, magics, descriptors). `no_std`, no allocation, no `unsafe`.
#![forbid(unsafe_code)]

use core::fmt;
use core::marker::PhantomData;
use core::ops::Range;

mod sealed {
    pub trait Sealed {}
}

/// A value stored little-endian in [`WIDTH`](Self::WIDTH) bytes.
pub trait Value: Copy + sealed::Sealed {
    /// Bytes it takes.
    const WIDTH: usize;
    /// The value of exactly `WIDTH` bytes (`None` for another length).
    fn decode(bytes: &[u8]) -> Option<Self>;
    /// Writes the value into exactly `WIDTH` bytes (`None` for another length).
    fn encode(self, out: &mut [u8]) -> Option<()>;
    /// The whole values at the start of `bytes`, in order (see [`values`]).
    fn values(bytes: &[u8]) -> impl ExactSizeIterator<Item = Self> + '_;
}

macro_rules! little_endian {
    ($($t:ty),*) => {$(
        impl sealed::Sealed for $t {}
        impl Value for $t {
            const WIDTH: usize = core::mem::size_of::<$t>();
            #[inline(always)]
            fn decode(bytes: &[u8]) -> Option<Self> {
                Some(<$t>::from_le_bytes(bytes.try_into().ok()?))
            }
            #[inline(always)]
            fn encode(self, out: &mut [u8]) -> Option<()> {
                let out: &mut [u8; core::mem::size_of::<$t>()] = out.try_into().ok()?;
                *out = self.to_le_bytes();
                Some(())
            }
            #[inline(always)]
            fn values(bytes: &[u8]) -> impl ExactSizeIterator<Item = Self> + '_ {
                let (whole, _) = bytes.as_chunks::<{ core::mem::size_of::<$t>() }>();
                whole.iter().map(|b| <$t>::from_le_bytes(*b))
            }
        }
    )*};
}
little_endian!(u8, u16, u32, u64, i32, f32, f64);

impl<const N: usize> sealed::Sealed for [u8; N] {}
/// Byte arrays of `N > 0` bytes (tags, magics, descriptors).
impl<const N: usize> Value for [u8; N] {
    const WIDTH: usize = N;
    #[inline(always)]
    fn decode(bytes: &[u8]) -> Option<Self> {
        bytes.try_into().ok()
    }
    #[inline(always)]
    fn encode(self, out: &mut [u8]) -> Option<()> {
        let out: &mut [u8; N] = out.try_into().ok()?;
        *out = self;
        Some(())
    }
    #[inline(always)]
    fn values(bytes: &[u8]) -> impl ExactSizeIterator<Item = Self> + '_ {
        bytes.as_chunks::<N>().0.iter().copied()
    }
}

/// A field that does not fit in the bytes it was read from (or written to): the one error
/// of a short read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Short {
    /// What the field is.
    pub field: &'static str,
    /// Its first byte.
    pub start: usize,
    /// Its length in bytes.
    pub width: usize,
    /// Bytes there are.
    pub len: usize,
}

impl Short {
    /// Where the field would end (saturating).
    pub const fn end(&self) -> usize {
        self.start.saturating_add(self.width)
    }
}

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` (bytes {}..{}) runs past the end of {} bytes",
            self.field,
            self.start,
            self.end(),
            self.len
        )
    }
}

impl core::error::Error for Short {}

/// `bytes[start..start + width]`, or [`Short`] naming `field`.
#[inline(always)]
fn span<'a>(
    field: &'static str,
    bytes: &'a [u8],
    start: usize,
    width: usize,
) -> Result<&'a [u8], Short> {
    let short = Short {
        field,
        start,
        width,
        len: bytes.len(),
    };
    let end = start.checked_add(width).ok_or(short)?;
    bytes.get(start..end).ok_or(short)
}

/// The mutable `bytes[start..start + width]`, or [`Short`] naming `field`.
#[inline(always)]
fn span_mut<'a>(
    field: &'static str,
    bytes: &'a mut [u8],
    start: usize,
    width: usize,
) -> Result<&'a mut [u8], Short> {
    let short = Short {
        field,
        start,
        width,
        len: bytes.len(),
    };
    let end = start.checked_add(width).ok_or(short)?;
    bytes.get_mut(start..end).ok_or(short)
}

/// A named value of type `T` at a fixed byte offset: one entry of a format's field table.
#[derive(Debug)]
pub struct Field<T> {
    name: &'static str,
    start: usize,
    value: PhantomData<T>,
}

impl<T> Clone for Field<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Field<T> {}

impl<T> PartialEq for Field<T> {
    fn eq(&self, other: &Self) -> bool {
        (self.name, self.start) == (other.name, other.start)
    }
}
impl<T> Eq for Field<T> {}

impl<T: Value> Field<T> {
    /// The field `name` at byte `start`.
    pub const fn new(name: &'static str, start: usize) -> Self {
        Self {
            name,
            start,
            value: PhantomData,
        }
    }

    /// Its name (as errors give it).
    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// Its first byte.
    pub const fn start(&self) -> usize {
        self.start
    }

    /// The byte after it (saturating): where the next field can start.
    pub const fn end(&self) -> usize {
        self.start.saturating_add(T::WIDTH)
    }

    /// Its bytes.
    pub const fn range(&self) -> Range<usize> {
        self.start..self.end()
    }

    /// The same field in a record that starts at byte `base` (saturating).
    pub const fn offset(&self, base: usize) -> Self {
        Self::new(self.name, base.saturating_add(self.start))
    }

    /// Value `i` of a run of values that starts with this field (offsets saturate, so a
    /// value past any buffer is a [`Short`] when read).
    pub const fn nth(&self, i: usize) -> Self {
        Self::new(
            self.name,
            i.saturating_mul(T::WIDTH).saturating_add(self.start),
        )
    }

    /// The value in `bytes`.
    ///
    /// # Errors
    /// [`Short`] if `bytes` ends before the field does.
    #[inline(always)]
    pub fn get(&self, bytes: &[u8]) -> Result<T, Short> {
        let b = span(self.name, bytes, self.start, T::WIDTH)?;
        T::decode(b).ok_or(Short {
            field: self.name,
            start: self.start,
            width: T::WIDTH,
            len: bytes.len(),
        })
    }

    /// Writes `value` into `bytes`.
    ///
    /// # Errors
    /// [`Short`] if `bytes` ends before the field does.
    #[inline(always)]
    pub fn set(&self, bytes: &mut [u8], value: T) -> Result<(), Short> {
        let len = bytes.len();
        let b = span_mut(self.name, bytes, self.start, T::WIDTH)?;
        value.encode(b).ok_or(Short {
            field: self.name,
            start: self.start,
            width: T::WIDTH,
            len,
        })
    }
}

/// Values of type `T` back to back, little-endian, read in place (any alignment). Arrays
/// compare by their bytes.
pub struct Array<'a, T> {
    /// A whole number of values (checked by the constructors).
    bytes: &'a [u8],
    value: PhantomData<T>,
}

impl<T> Clone for Array<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Array<'_, T> {}

impl<T> PartialEq for Array<'_, T> {
    fn eq(&self, other: &Self) -> bool {
        self.bytes == other.bytes
    }
}
impl<T> Eq for Array<'_, T> {}

impl<T> fmt::Debug for Array<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Array({} bytes)", self.bytes.len())
    }
}

impl<T> Default for Array<'_, T> {
    fn default() -> Self {
        Self {
            bytes: &[],
            value: PhantomData,
        }
    }
}

impl<'a, T: Value> Array<'a, T> {
    /// `bytes` as values; `None` unless it holds a whole number of them.
    pub fn new(bytes: &'a [u8]) -> Option<Self> {
        (T::WIDTH > 0 && bytes.len().is_multiple_of(T::WIDTH)).then_some(Self {
            bytes,
            value: PhantomData,
        })
    }

    /// Number of values.
    pub const fn len(&self) -> usize {
        match self.bytes.len().checked_div(T::WIDTH) {
            Some(n) => n,
            None => 0,
        }
    }

    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Value `i`, `None` past the end.
    #[inline(always)]
    pub fn get(&self, i: usize) -> Option<T> {
        let start = i.checked_mul(T::WIDTH)?;
        T::decode(self.bytes.get(start..start.checked_add(T::WIDTH)?)?)
    }

    /// The values in order.
    #[inline(always)]
    pub fn iter(&self) -> impl ExactSizeIterator<Item = T> + use<'a, T> {
        values(self.bytes)
    }

    /// Values `start..start + count`, `None` past the end.
    #[inline(always)]
    pub fn slice(&self, start: usize, count: usize) -> Option<Self> {
        let from = start.checked_mul(T::WIDTH)?;
        let to = from.checked_add(count.checked_mul(T::WIDTH)?)?;
        Some(Self {
            bytes: self.bytes.get(from..to)?,
            value: PhantomData,
        })
    }

    /// The raw little-endian bytes.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }
}

/// The whole values at the start of `bytes`, in order (a partial value at the end is not
/// one): for kernels over rows already cut to size.
#[inline(always)]
pub fn values<T: Value>(bytes: &[u8]) -> impl ExactSizeIterator<Item = T> + '_ {
    T::values(bytes)
}

/// Reads values, byte runs and arrays one after the other.
#[derive(Clone, Copy, Debug)]
pub struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    /// A cursor at the start of `bytes`.
    pub const fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// Bytes read so far.
    pub const fn position(&self) -> usize {
        self.at
    }

    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        self.bytes.get(self.at..).unwrap_or_default()
    }

    /// The next `n` bytes.
    ///
    /// # Errors
    /// [`Short`] naming `field` if fewer remain; the cursor does not move.
    #[inline(always)]
    pub fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], Short> {
        let b = span(field, self.bytes, self.at, n)?;
        self.at += n;
        Ok(b)
    }

    /// The next value.
    ///
    /// # Errors
    /// [`Short`] naming `field` if it does not fit; the cursor does not move.
    #[inline(always)]
    pub fn read<T: Value>(&mut self, field: &'static str) -> Result<T, Short> {
        let value = Field::<T>::new(field, self.at).get(self.bytes)?;
        self.at += T::WIDTH;
        Ok(value)
    }

    /// The next `count` values, as an array.
    ///
    /// # Errors
    /// [`Short`] naming `field` if they do not fit; the cursor does not move.
    pub fn array<T: Value>(
        &mut self,
        field: &'static str,
        count: usize,
    ) -> Result<Array<'a, T>, Short> {
        let n = count.checked_mul(T::WIDTH).ok_or(Short {
            field,
            start: self.at,
            width: usize::MAX,
            len: self.bytes.len(),
        })?;
        let bytes = self.take(field, n)?;
        Ok(Array {
            bytes,
            value: PhantomData,
        })
    }
}

/// Writes values and byte runs one after the other into a buffer.
#[derive(Debug)]
pub struct CursorMut<'a> {
    bytes: &'a mut [u8],
    at: usize,
}

impl<'a> CursorMut<'a> {
    /// A cursor at the start of `bytes`.
    pub const fn new(bytes: &'a mut [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// Bytes written so far.
    pub const fn position(&self) -> usize {
        self.at
    }

    /// Writes `bytes` next.
    ///
    /// # Errors
    /// [`Short`] naming `field` if they do not fit; nothing is written.
    #[inline(always)]
    pub fn put_bytes(&mut self, field: &'static str, bytes: &[u8]) -> Result<(), Short> {
        span_mut(field, self.bytes, self.at, bytes.len())?.copy_from_slice(bytes);
        self.at += bytes.len();
        Ok(())
    }

    /// Writes `value` next.
    ///
    /// # Errors
    /// [`Short`] naming `field` if it does not fit; nothing is written.
    #[inline(always)]
    pub fn put<T: Value>(&mut self, field: &'static str, value: T) -> Result<(), Short> {
        Field::<T>::new(field, self.at).set(self.bytes, value)?;
        self.at += T::WIDTH;
        Ok(())
    }

    /// Writes every value of `values` next.
    ///
    /// # Errors
    /// [`Short`] naming `field` at the first that does not fit.
    pub fn put_all<T: Value>(
        &mut self,
        field: &'static str,
        values: impl IntoIterator<Item = T>,
    ) -> Result<(), Short> {
        values.into_iter().try_for_each(|v| self.put(field, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    mod field {
        use super::Field;
        pub const TAG: Field<[u8; 4]> = Field::new("tag", 0);
        pub const COUNT: Field<u16> = Field::new("count", TAG.end());
        pub const SCALE: Field<f64> = Field::new("scale", COUNT.end());
        pub const ROWS: Field<u32> = Field::new("rows", SCALE.end());
    }

    #[test]
    fn fields_read_and_write_little_endian() {
        let mut b = [0u8; 18];
        field::TAG.set(&mut b, *b"ABCD").unwrap();
        field::COUNT.set(&mut b, 0x0102).unwrap();
        field::SCALE.set(&mut b, -1.5).unwrap();
        field::ROWS.set(&mut b, 0x0a0b_0c0d).unwrap();
        assert_eq!(&b[..6], b"ABCD\x02\x01");
        assert_eq!(&b[14..], [0x0d, 0x0c, 0x0b, 0x0a]);
        assert_eq!(field::SCALE.get(&b), Ok(-1.5));
        assert_eq!(field::COUNT.range(), 4..6);
        assert_eq!(field::ROWS.nth(1).start(), 18);
        assert_eq!(
            field::ROWS.nth(1).get(&b),
            Err(Short {
                field: "rows",
                start: 18,
                width: 4,
                len: 18
            })
        );
    }

    #[test]
    fn every_short_read_and_write_is_the_same_error() {
        let b = [7u8; 17];
        let short = field::ROWS.get(&b).unwrap_err();
        assert_eq!(
            short,
            Short {
                field: "rows",
                start: 14,
                width: 4,
                len: 17
            }
        );
        assert_eq!(
            short.to_string(),
            "`rows` (bytes 14..18) runs past the end of 17 bytes"
        );
        let mut out = [0u8; 3];
        assert_eq!(field::COUNT.set(&mut out, 1).unwrap_err().field, "count");
        assert_eq!(out, [0; 3]);
        let far = Field::<u64>::new("far", usize::MAX - 2);
        assert_eq!(far.get(&b).unwrap_err().end(), usize::MAX);
        assert!(far.nth(usize::MAX).get(&b).is_err());
        let mut c = Cursor::new(&b);
        assert_eq!(c.read::<u16>("a"), Ok(0x0707));
        assert_eq!(c.take("b", 16).unwrap_err().field, "b");
        assert_eq!(c.position(), 2);
        assert!(c.array::<u32>("c", usize::MAX).is_err());
        assert_eq!(c.array::<u32>("c", 3).unwrap().len(), 3);
        assert_eq!(c.rest(), &[7u8; 3][..]);
    }

    #[test]
    fn arrays_and_cursors() {
        let mut b = [0u8; 20];
        let mut w = CursorMut::new(&mut b);
        w.put("n", 3u32).unwrap();
        w.put_all("v", [1.0f32, -2.0, 0.5]).unwrap();
        w.put_bytes("tail", &[9; 4]).unwrap();
        assert_eq!(w.position(), 20);
        assert_eq!(w.put("more", 1u8).unwrap_err().start, 20);
        let mut r = Cursor::new(&b);
        let n = r.read::<u32>("n").unwrap() as usize;
        let v = r.array::<f32>("v", n).unwrap();
        assert_eq!(v.iter().collect::<Vec<_>>(), [1.0, -2.0, 0.5]);
        assert_eq!((v.len(), v.get(2), v.get(3)), (3, Some(0.5), None));
        assert_eq!(v.slice(1, 2).unwrap().get(0), Some(-2.0));
        assert!(v.slice(2, 2).is_none());
        assert_eq!(r.take("tail", 4), Ok(&[9u8; 4][..]));
        assert!(Array::<u16>::new(&b[..3]).is_none());
        assert_eq!(Array::<u16>::new(&b[..4]).unwrap().len(), 2);
        assert_eq!(values::<u16>(&b[..5]).count(), 2);
    }
}
