//! The propagation kernels of [`NormalizedAdjacency`](crate::NormalizedAdjacency): `out = Â x`
//! row blocks, register-blocked, compiled per [`Isa`].

use crate::cpu::Isa;

/// Output rows per register block of [`propagate_rows`].
pub(crate) const ROW_BLOCK: usize = 4;
/// Output columns per register block of [`propagate_rows`]: two AVX registers.
const COL_BLOCK: usize = 16;

/// `rows[r][..cols] = sum_{j < len} block[r][j] * input[j][..cols]` for the (at most)
/// [`ROW_BLOCK`] rows of `rows` (row `r` at `r * stride`; a row past the end of `rows`, as
/// in the last block of a graph whose length is not a multiple of [`ROW_BLOCK`], is computed
/// from zero coefficients and not written).
///
/// A register block of [`ROW_BLOCK`] x [`COL_BLOCK`] accumulators (8 AVX registers) runs
/// down the input rows: each loaded input segment is used by four output rows, so the input
/// is streamed a quarter as often as row by row, and the eight independent accumulators keep
/// both floating-point units busy. Each sum runs over `j` in order.
#[inline(always)]
pub(crate) fn propagate_rows<I: Isa>(
    rows: &mut [f32],
    block: &[&mut [f32]; ROW_BLOCK],
    len: usize,
    input: &[f32],
    cols: usize,
    stride: usize,
    isa: I,
) {
    let mut c0 = 0;
    while c0 + COL_BLOCK <= cols {
        propagate_block::<COL_BLOCK, I>(rows, block, len, input, stride, c0, isa);
        c0 += COL_BLOCK;
    }
    while c0 + 8 <= cols {
        propagate_block::<8, I>(rows, block, len, input, stride, c0, isa);
        c0 += 8;
    }
    while c0 < cols {
        propagate_block::<1, I>(rows, block, len, input, stride, c0, isa);
        c0 += 1;
    }
}

#[inline(always)]
fn propagate_block<const C: usize, I: Isa>(
    rows: &mut [f32],
    block: &[&mut [f32]; ROW_BLOCK],
    len: usize,
    input: &[f32],
    stride: usize,
    c0: usize,
    isa: I,
) {
    let mut acc = [[0.0f32; C]; ROW_BLOCK];
    let [b0, b1, b2, b3] = block;
    let coefficients = b0[..len]
        .iter()
        .zip(&b1[..len])
        .zip(&b2[..len])
        .zip(&b3[..len]);
    for ((((&w0, &w1), &w2), &w3), x) in coefficients.zip(input.chunks_exact(stride)) {
        // Always `Some`: `c0 + C <= cols <= stride`.
        let Some(x) = x
            .get(c0..c0 + C)
            .and_then(|x| <&[f32; C]>::try_from(x).ok())
        else {
            continue;
        };
        for (acc, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
            for (a, &v) in acc.iter_mut().zip(x) {
                *a = isa.mul_add(w, v, *a);
            }
        }
    }
    for (r, acc) in acc.iter().enumerate() {
        if let Some(out) = rows.get_mut(r * stride + c0..r * stride + c0 + C) {
            out.copy_from_slice(acc);
        }
    }
}

/// `out = sum_j row[j] * input[j]` over the first `out.len()` columns.
///
/// Columns go in blocks whose accumulators stay in registers for the whole sum, and four
/// coefficients are taken at a time into separate accumulators, so that the multiply-adds of
/// one block do not wait on each other: enough independent chains to keep both FMA units of
/// an x86-64-v3 core busy even at 8 columns.
#[inline(always)]
pub(crate) fn accumulate_row<I: Isa>(
    out: &mut [f32],
    row: &[f32],
    input: &[f32],
    stride: usize,
    isa: I,
) {
    let cols = out.len();
    let mut c0 = 0;
    while c0 + 32 <= cols {
        accumulate_block::<32, I>(out, row, input, stride, c0, isa);
        c0 += 32;
    }
    while c0 + 16 <= cols {
        accumulate_block::<16, I>(out, row, input, stride, c0, isa);
        c0 += 16;
    }
    while c0 + 8 <= cols {
        accumulate_block::<8, I>(out, row, input, stride, c0, isa);
        c0 += 8;
    }
    while c0 < cols {
        accumulate_block::<1, I>(out, row, input, stride, c0, isa);
        c0 += 1;
    }
}

/// Coefficients taken at a time, each into its own accumulator.
const UNROLL: usize = 4;

#[inline(always)]
fn accumulate_block<const C: usize, I: Isa>(
    out: &mut [f32],
    row: &[f32],
    input: &[f32],
    stride: usize,
    c0: usize,
    isa: I,
) {
    // Always `Some` where called: `c0 + C <= cols <= stride` and `input` holds `N` rows.
    #[inline(always)]
    fn block<const C: usize>(x: &[f32], at: usize) -> Option<&[f32; C]> {
        x.get(at..at + C)
            .and_then(|x| <&[f32; C]>::try_from(x).ok())
    }
    let mut acc = [[0.0f32; C]; UNROLL];
    let rows = input.chunks_exact(stride * UNROLL);
    let full = row.len() / UNROLL;
    for (w, x) in row.chunks_exact(UNROLL).zip(rows) {
        for (u, (acc, &w)) in acc.iter_mut().zip(w).enumerate() {
            let Some(x) = block::<C>(x, u * stride + c0) else {
                continue;
            };
            for (a, &v) in acc.iter_mut().zip(x) {
                *a = isa.mul_add(w, v, *a);
            }
        }
    }
    let tail = input.get(full * UNROLL * stride..).unwrap_or_default();
    for (u, &w) in row
        .get(full * UNROLL..)
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let Some(x) = block::<C>(tail, u * stride + c0) else {
            continue;
        };
        for (a, &v) in acc[0].iter_mut().zip(x) {
            *a = isa.mul_add(w, v, *a);
        }
    }
    let [a0, a1, a2, a3] = acc;
    if let Some(out) = out.get_mut(c0..c0 + C) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = (a0[k] + a1[k]) + (a2[k] + a3[k]);
        }
    }
}
