//! The SIMD matching kernel (x86, aarch64): tiles of queries by the whole train set, dot
//! products in 16-bit multiply-adds.

use floor_graph::cpu::{Isa, Kernel, dispatch};
use floor_graph::{DESCRIPTOR_LEN, Descriptor};

use super::nearest::{Nearest, norm_squared};

/// `i16` lanes of one 256-bit vector: the chunk the dot-product kernel works in.
const LANES_I16: usize = 16;
/// Chunks per descriptor.
const CHUNKS: usize = DESCRIPTOR_LEN / LANES_I16;
/// Query descriptors per kernel call.
const KERNEL_QUERIES: usize = 4;
/// Query descriptors per tile: their distances to the whole train set are computed
/// before the tile's rows and columns are scanned. Each widened train pair serves the
/// whole tile.
pub(super) const TILE_QUERIES: usize = 2 * KERNEL_QUERIES;

const _: () = assert!(DESCRIPTOR_LEN.is_multiple_of(LANES_I16));

/// A descriptor widened to `i16`, the operand type of the 16-bit multiply-add.
pub(super) type Wide = [i16; DESCRIPTOR_LEN];

pub(super) fn widen_into(d: &Descriptor, out: &mut Wide) {
    for (o, &b) in out.iter_mut().zip(d.as_bytes()) {
        *o = i16::from(b);
    }
}

/// `acc[k] += a[2k] b[2k] + a[2k+1] b[2k+1]` over one 16-lane chunk: exactly the
/// operation of `vpmaddwd` (AVX2, in the x86-64-v3 compilation) followed by a 32-bit add, and written in its shape
/// so that the compiler emits it. Wrapping adds: no overflow check in the hot loop (none
/// can happen, the sums are bounded by the assertion on `DESCRIPTOR_LEN`).
#[inline(always)]
fn madd(acc: &mut [i32; 8], a: &[i16; LANES_I16], b: &[i16; LANES_I16]) {
    for (k, s) in acc.iter_mut().enumerate() {
        let pair = i32::from(a[2 * k]) * i32::from(b[2 * k])
            + i32::from(a[2 * k + 1]) * i32::from(b[2 * k + 1]);
        *s = s.wrapping_add(pair);
    }
}

/// The 4 x 2 dot products of four query and two train descriptors (all widened).
///
/// A register block: per 16-lane chunk, six loads feed eight multiply-adds into eight
/// accumulators, so each loaded chunk is used two or four times (14 of the 16 vector
/// registers). Out of line, so that the kernel is compiled on its own (inlined into the
/// scan, the compiler's register allocation and instruction choice were worse): the scan
/// calls it through [`Isa::call`], compiled for the scan's instruction set.
#[cfg(test)]
pub(super) fn dots_4x2(q: &[Wide; KERNEL_QUERIES], t: &[Wide; 2]) -> [[i32; 2]; KERNEL_QUERIES] {
    floor_graph::cpu::Baseline.call(Dots4x2 { q, t })
}

/// [`dots_4x2`] as a [`Kernel`].
struct Dots4x2<'a> {
    q: &'a [Wide; KERNEL_QUERIES],
    t: &'a [Wide; 2],
}

impl Kernel for Dots4x2<'_> {
    type Output = [[i32; 2]; KERNEL_QUERIES];

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) -> Self::Output {
        dots_4x2_body(self.q, self.t)
    }
}

#[inline(always)]
fn dots_4x2_body(q: &[Wide; KERNEL_QUERIES], t: &[Wide; 2]) -> [[i32; 2]; KERNEL_QUERIES] {
    let mut acc = [[[0i32; 8]; 2]; KERNEL_QUERIES];
    for c in 0..CHUNKS {
        let at = c * LANES_I16;
        let chunk = |w: &Wide| -> [i16; LANES_I16] { core::array::from_fn(|k| w[at + k]) };
        let (t0, t1) = (chunk(&t[0]), chunk(&t[1]));
        for (acc_r, q_r) in acc.iter_mut().zip(q) {
            let a = chunk(q_r);
            madd(&mut acc_r[0], &a, &t0);
            madd(&mut acc_r[1], &a, &t1);
        }
    }
    acc.map(|r| r.map(|lanes| lanes.iter().fold(0i32, |s, &v| s.wrapping_add(v))))
}

/// See [`Scan`](super::Scan). Compiled for the best instruction set this CPU has
/// ([`floor_graph::cpu::dispatch`]: AVX2's 16-lane `vpmaddwd` on x86-64-v3); the
/// results are the same exact integers on every CPU.
pub(super) fn scan<const N: usize>(
    query: &[Descriptor],
    train: &[Descriptor],
    train_norms: &[i32],
    row_best: &mut [Nearest; N],
    col_query: &mut [u32; N],
) {
    dispatch(ScanKernel {
        query,
        train,
        train_norms,
        row_best,
        col_query,
    });
}

/// [`scan`] as a [`Kernel`].
struct ScanKernel<'a, const N: usize> {
    query: &'a [Descriptor],
    train: &'a [Descriptor],
    train_norms: &'a [i32],
    row_best: &'a mut [Nearest; N],
    col_query: &'a mut [u32; N],
}

impl<const N: usize> Kernel for ScanKernel<'_, N> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        scan_with(
            isa,
            self.query,
            self.train,
            self.train_norms,
            self.row_best,
            self.col_query,
        );
    }
}

/// [`scan`] compiled for `isa`.
#[inline(always)]
fn scan_with<const N: usize, I: Isa>(
    isa: I,
    query: &[Descriptor],
    train: &[Descriptor],
    train_norms: &[i32],
    row_best: &mut [Nearest; N],
    col_query: &mut [u32; N],
) {
    let m = train.len();
    // Ties to the lower query index: tiles and their rows are scanned in query order.
    let mut col_distance = [i32::MAX; N];
    let mut tile = [[0i32; N]; TILE_QUERIES];
    let mut wide_query = [[[0i16; DESCRIPTOR_LEN]; KERNEL_QUERIES]; 2];
    let mut wide_train = [[0i16; DESCRIPTOR_LEN]; 2];
    for (tile_index, queries) in query.chunks(TILE_QUERIES).enumerate() {
        let q0 = tile_index * TILE_QUERIES;
        // Rows past the last query stay zero; their distances are never read.
        for (w, q) in wide_query
            .as_flattened_mut()
            .iter_mut()
            .zip(queries.iter().map(Some).chain(core::iter::repeat(None)))
        {
            match q {
                Some(q) => widen_into(q, w),
                None => w.fill(0),
            }
        }
        let mut ti = 0;
        while ti < m {
            let pair = &train[ti..m.min(ti + 2)];
            widen_into(&pair[0], &mut wide_train[0]);
            match pair.get(1) {
                Some(t) => widen_into(t, &mut wide_train[1]),
                None => wide_train[1].fill(0),
            }
            for (half, wq) in wide_query.iter().enumerate() {
                let dots = isa.call(Dots4x2 {
                    q: wq,
                    t: &wide_train,
                });
                let rows = &mut tile[half * KERNEL_QUERIES..(half + 1) * KERNEL_QUERIES];
                for (row, d) in rows.iter_mut().zip(dots) {
                    for (slot, v) in row[ti..].iter_mut().zip(d).take(pair.len()) {
                        *slot = v;
                    }
                }
            }
            ti += 2;
        }
        for (r, (row, q)) in tile.iter_mut().zip(queries).enumerate() {
            let qi = q0 + r;
            let qn = norm_squared(q);
            let row = &mut row[..m];
            let mut d1 = i32::MAX;
            let columns = col_distance.iter_mut().zip(col_query.iter_mut());
            for ((d, &tn), (cd, cq)) in row.iter_mut().zip(train_norms).zip(columns) {
                *d = (qn + tn) - 2 * *d;
                d1 = d1.min(*d);
                if *d < *cd {
                    *cd = *d;
                    *cq = qi as u32;
                }
            }
            row_best[qi] = Nearest::of_row(row, d1);
        }
    }
}
