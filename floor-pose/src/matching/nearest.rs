//! What a matching kernel computes for one query: its nearest and second-nearest train
//! distances and the nearest index; and the kernel signature the target's kernel fills.

use floor_graph::{DESCRIPTOR_LEN, Descriptor};

/// Sum of squares of a descriptor's bytes.
pub(super) fn norm_squared(d: &Descriptor) -> i32 {
    // At most 128 * 255^2 < 2^31.
    d.as_bytes()
        .iter()
        .map(|&x| i32::from(x) * i32::from(x))
        .sum()
}

// 128 * 255^2 fits an i32 with room to spare, so every norm, dot product and distance does.
const _: () = assert!(DESCRIPTOR_LEN as u64 * 255 * 255 <= i32::MAX as u64);

/// The nearest and second-nearest distances of one query, and the nearest index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Nearest {
    pub(super) d1: i32,
    pub(super) d2: i32,
    pub(super) best: u32,
}

impl Nearest {
    pub(super) const NONE: Self = Self {
        d1: i32::MAX,
        d2: i32::MAX,
        best: 0,
    };

    /// Takes `d` at `index`, which must be above every index offered before: the sequential
    /// definition, used by the portable kernel, and the one [`of_row`](Self::of_row) is tested
    /// against.
    #[cfg(any(
        test,
        not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))
    ))]
    #[inline(always)]
    pub(super) fn offer(&mut self, d: i32, index: u32) {
        if d < self.d1 {
            self.d2 = self.d1;
            self.d1 = d;
            self.best = index;
        } else if d < self.d2 {
            self.d2 = d;
        }
    }

    /// Nearest and second nearest over `row`, of which `d1` is the minimum: the lowest index
    /// at `d1`, and as second the smallest distance left after taking out that one (so an
    /// exact tie gives `d2 == d1`).
    ///
    /// One pass of plain reductions (a count, a masked index minimum and a masked minimum),
    /// which vectorise, instead of the data-dependent branches of `offer`.
    #[cfg(any(
        test,
        target_arch = "x86",
        target_arch = "x86_64",
        target_arch = "aarch64"
    ))]
    pub(super) fn of_row(row: &[i32], d1: i32) -> Self {
        let (mut best, mut ties, mut above) = (u32::MAX, 0u32, i32::MAX);
        for (i, &d) in (0u32..).zip(row) {
            best = best.min(if d == d1 { i } else { u32::MAX });
            ties += u32::from(d == d1);
            above = above.min(if d > d1 { d } else { i32::MAX });
        }
        Self {
            d1,
            d2: if ties > 1 { d1 } else { above },
            best,
        }
    }
}

/// A matching kernel. From the query and train sets (both non-empty, at most `N` each) and
/// `train_norms[i] = |train[i]|^2`, it fills per query its [`Nearest`] train descriptor
/// (`rows[..query.len()]`), and per train descriptor its nearest query, ties to the lower
/// query index (`col_query[..train.len()]`). The kernels give bit-identical results.
pub(super) type Scan<const N: usize> =
    fn(&[Descriptor], &[Descriptor], &[i32], &mut [Nearest; N], &mut [u32; N]);
