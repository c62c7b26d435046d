//! Views of one buffer as a slice of another plain type: working memory that pipeline stages
//! with disjoint lifetimes share (the encoder's activations, later the matcher's descriptors).

use core::mem::{align_of, size_of};

use crate::{Descriptor, Keypoint};

mod sealed {
    pub trait Sealed {}
}

/// Plain old data: `Copy`, no padding, no pointers, and every bit pattern is a valid value,
/// so that any initialised bytes may be read as it. Sealed: implemented here for the types
/// the pipeline shares buffers between, and for arrays of them.
///
/// # Safety
/// Implementors must meet the conditions above.
pub unsafe trait Plain: Copy + sealed::Sealed {}

macro_rules! plain {
    ($($t:ty),*) => {$(
        impl sealed::Sealed for $t {}
        // SAFETY: primitive integers and floats: no padding, every bit pattern valid.
        unsafe impl Plain for $t {}
    )*};
}
plain!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);

impl sealed::Sealed for Descriptor {}
// SAFETY: `#[repr(transparent)]` over `[u8; 128]`.
unsafe impl Plain for Descriptor {}

impl sealed::Sealed for Keypoint {}
// SAFETY: `#[repr(C)]` with five `f32` and one `i32`: 24 bytes, 4-aligned, no padding.
unsafe impl Plain for Keypoint {}
const _: () = assert!(size_of::<Keypoint>() == 24 && align_of::<Keypoint>() == 4);

impl<T: Plain, const K: usize> sealed::Sealed for [T; K] {}
// SAFETY: an array of plain values has no padding between elements and every bit pattern of
// each element is valid.
unsafe impl<T: Plain, const K: usize> Plain for [T; K] {}

/// `a` seen as a slice of `B`: as many whole `B` as its bytes hold, or an empty slice if `a`
/// is not aligned for `B` (never, when `B`'s alignment divides `A`'s).
pub fn cast_slice<A: Plain, B: Plain>(a: &[A]) -> &[B] {
    let bytes = core::mem::size_of_val(a);
    let ptr = a.as_ptr().cast::<B>();
    if size_of::<B>() == 0 || ptr.align_offset(align_of::<B>()) != 0 {
        return &[];
    }
    // SAFETY: `ptr` is aligned for `B` (checked), the `len` values of `B` lie within the
    // `bytes` initialised bytes of `a`, every bit pattern is a valid `B` (`Plain`), and the
    // result borrows `a` immutably for its lifetime.
    unsafe { core::slice::from_raw_parts(ptr, bytes / size_of::<B>()) }
}

/// `a` seen as a mutable slice of `B`, as [`cast_slice`]. Writes through it are writes of
/// `a`'s bytes: any bit pattern they leave is a valid `A` (`Plain`).
pub fn cast_slice_mut<A: Plain, B: Plain>(a: &mut [A]) -> &mut [B] {
    let bytes = core::mem::size_of_val(a);
    let ptr = a.as_mut_ptr().cast::<B>();
    if size_of::<B>() == 0 || ptr.align_offset(align_of::<B>()) != 0 {
        return &mut [];
    }
    // SAFETY: as in `cast_slice`; `a` is borrowed mutably for the result's lifetime, so the
    // result is the only access to these bytes, and any bytes written leave valid `A`s.
    unsafe { core::slice::from_raw_parts_mut(ptr, bytes / size_of::<B>()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The safe reference: the same bytes, copied out by value.
    fn bytes_of_f32(a: &[f32]) -> std::vec::Vec<u8> {
        a.iter().flat_map(|v| v.to_ne_bytes()).collect()
    }

    #[test]
    fn views_agree_with_byte_copies() {
        let words: std::vec::Vec<f32> = (0..100).map(|i| i as f32 * 1.5 - 7.0).collect();
        let bytes = bytes_of_f32(&words);
        let descs: &[Descriptor] = cast_slice(&words);
        assert_eq!(descs.len(), 3);
        for (d, chunk) in descs.iter().zip(bytes.chunks_exact(128)) {
            assert_eq!(&d.0[..], chunk);
        }
        let u: &[u32] = cast_slice(&words);
        assert_eq!(u.len(), 100);
        assert!(u.iter().zip(&words).all(|(a, b)| *a == b.to_bits()));
        let kps: &[Keypoint] = cast_slice(&words);
        assert_eq!(kps.len(), 16);
        assert_eq!(kps[1].x, words[6]);
        assert_eq!(kps[1].octave, words[11].to_bits() as i32);
    }

    #[test]
    fn writes_land_in_the_buffer_and_misalignment_gives_nothing() {
        let mut words = [0.0f32; 64];
        {
            let descs: &mut [Descriptor] = cast_slice_mut(&mut words);
            descs[1].0[0..4].copy_from_slice(&1.0f32.to_ne_bytes());
        }
        assert_eq!(words[32], 1.0);
        let rows: &mut [[u32; 8]] = cast_slice_mut(&mut words);
        assert_eq!(rows.len(), 8);
        rows[0][0] = 2.5f32.to_bits();
        assert_eq!(words[0], 2.5);
        let words = [7u32; 3];
        let bytes: &[u8] = cast_slice(&words);
        assert_eq!(bytes.len(), 12);
        let shifted: &[u32] = cast_slice(&bytes[1..]);
        assert!(shifted.is_empty());
        let whole: &[u32] = cast_slice(&bytes[4..]);
        assert_eq!(whole, &[7, 7]);
    }
}
