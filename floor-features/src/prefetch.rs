//! Software prefetch of image rows for the window loops (orientation, descriptor), whose
//! rows are a whole image row apart: the hardware prefetchers do not follow that stride,
//! and each new row otherwise waits on a cache miss.

/// Asks the CPU to bring `row` (at most a few cache lines) towards the core, one hint per
/// 64-byte line. A hint only: no effect on results, a no-op on targets without one.
#[inline]
pub(crate) fn prefetch_row(row: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        let mut i = 0;
        while i < row.len() {
            x86::prefetch(&row[i]);
            i += 16;
        }
        if let Some(last) = row.last() {
            x86::prefetch(last);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = row;
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use core::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};

    /// Prefetch hint for the line holding `v`.
    #[inline]
    pub(super) fn prefetch(v: &f32) {
        // SAFETY: `prefetch_sse` needs SSE, which every x86-64 CPU has (it is part of the
        // x86-64 baseline). A prefetch never faults and reads nothing the program sees.
        unsafe { prefetch_sse(v) }
    }

    #[inline]
    #[target_feature(enable = "sse")]
    fn prefetch_sse(v: &f32) {
        // SAFETY: a prefetch never faults, whatever the address (here a live reference).
        // `_mm_prefetch` is an unsafe function in Rust 1.89 (the workspace's minimum) and a
        // safe one in 1.95: the block keeps both building.
        #[allow(unused_unsafe)]
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>((v as *const f32).cast());
        }
    }
}
