//! The dense products `H W` of a GCN layer, and bias plus activation after aggregation.
//!
//! The product is register-blocked: [`ROWS`] nodes times [`COLS`] output columns accumulate
//! in fixed-size local arrays (8 AVX registers) while the loop runs down the inputs, so each
//! row segment of `W` (read straight from the file's little-endian bytes) is loaded once per
//! [`ROWS`] nodes and the inner loops have constant trip counts that the compiler unrolls and
//! vectorises. Columns past the last whole block and nodes past the last whole group take a
//! plain loop.
//!
//! Both products are compiled for the best instruction set the CPU has
//! ([`floor_graph::cpu::dispatch`]: 8-wide AVX on x86-64-v3); plain multiplies and adds, so
//! the results are the same on every CPU.

use floor_graph::cpu::{Isa, Kernel, dispatch};
use floor_graph::wire::values;
use floor_graph::{DESCRIPTOR_LEN, Descriptor};

use crate::Layer;

/// Nodes per register block.
const ROWS: usize = 4;
/// Output columns per register block.
const COLS: usize = 16;

/// `out[n][..o] = sum_i (scale * desc[n][i]) * W[i][..o]` for every descriptor `n`.
pub(crate) fn descriptor_product<const W: usize>(
    descriptors: &[Descriptor],
    layer: &Layer<'_>,
    scale: f32,
    out: &mut [[f32; W]],
) {
    dispatch(Product {
        input: Input::Descriptors(descriptors, scale),
        layer,
        out,
    });
}

/// `out[n][..o] = sum_i input[n][i] * W[i][..o]` for the first `len` rows.
pub(crate) fn feature_product<const W: usize>(
    input: &[[f32; W]],
    len: usize,
    layer: &Layer<'_>,
    out: &mut [[f32; W]],
) {
    dispatch(Product {
        input: Input::Features(input, len),
        layer,
        out,
    });
}

/// What a [`Product`] multiplies by the layer's weights.
enum Input<'a, const W: usize> {
    /// Descriptors times a scale.
    Descriptors(&'a [Descriptor], f32),
    /// The first rows of a feature matrix.
    Features(&'a [[f32; W]], usize),
}

/// [`descriptor_product`] or [`feature_product`] as a [`Kernel`].
struct Product<'a, 'l, const W: usize> {
    input: Input<'a, W>,
    layer: &'a Layer<'l>,
    out: &'a mut [[f32; W]],
}

impl<const W: usize> Kernel for Product<'_, '_, W> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) {
        match self.input {
            Input::Descriptors(d, scale) => descriptor_product_body(d, self.layer, scale, self.out),
            Input::Features(x, len) => feature_product_body(x, len, self.layer, self.out),
        }
    }
}

#[inline(always)]
fn descriptor_product_body<const W: usize>(
    descriptors: &[Descriptor],
    layer: &Layer<'_>,
    scale: f32,
    out: &mut [[f32; W]],
) {
    let inputs = layer.inputs().min(DESCRIPTOR_LEN);
    let weight = layer.weight().as_bytes();
    let outputs = layer.outputs();
    let mut x = [[0.0f32; DESCRIPTOR_LEN]; ROWS];
    for (descs, rows) in descriptors.chunks(ROWS).zip(out.chunks_mut(ROWS)) {
        for (xr, d) in x.iter_mut().zip(descs) {
            for (v, &b) in xr.iter_mut().zip(&d.0) {
                *v = f32::from(b) * scale;
            }
        }
        if descs.len() == ROWS {
            block::<ROWS, DESCRIPTOR_LEN, W>(&x, inputs, weight, outputs, rows);
        } else {
            for (xr, row) in x.chunks(1).zip(rows.chunks_mut(1)).take(descs.len()) {
                block::<1, DESCRIPTOR_LEN, W>(xr, inputs, weight, outputs, row);
            }
        }
    }
}

#[inline(always)]
fn feature_product_body<const W: usize>(
    input: &[[f32; W]],
    len: usize,
    layer: &Layer<'_>,
    out: &mut [[f32; W]],
) {
    let weight = layer.weight().as_bytes();
    let (inputs, outputs) = (layer.inputs(), layer.outputs());
    let input = input.get(..len).unwrap_or_default();
    for (x, rows) in input.chunks(ROWS).zip(out.chunks_mut(ROWS)) {
        if x.len() == ROWS {
            block::<ROWS, W, W>(x, inputs, weight, outputs, rows);
        } else {
            for (xr, row) in x.chunks(1).zip(rows.chunks_mut(1)) {
                block::<1, W, W>(xr, inputs, weight, outputs, row);
            }
        }
    }
}

/// `out[r][..outputs] = sum_i x[r][i] * W[i][..outputs]` for `r < R`, `W` as little-endian
/// bytes, `inputs x outputs` row-major. Does nothing if a slice is too short (the callers
/// pass checked sizes).
#[inline(always)]
fn block<const R: usize, const XS: usize, const W: usize>(
    x: &[[f32; XS]],
    inputs: usize,
    weight: &[u8],
    outputs: usize,
    out: &mut [[f32; W]],
) {
    let (Some(x), Some(out)) = (x.get(..R), out.get_mut(..R)) else {
        return;
    };
    let inputs = inputs.min(XS);
    let outputs = outputs.min(W);
    let row_bytes = outputs * 4;
    if row_bytes == 0 || weight.len() < inputs * row_bytes {
        return;
    }
    let mut c0 = 0;
    while c0 + COLS <= outputs {
        let mut acc = [[0.0f32; COLS]; R];
        let segments = weight
            .chunks_exact(row_bytes)
            .take(inputs)
            .filter_map(|w_row| w_row.get(c0 * 4..(c0 + COLS) * 4));
        for (i, segment) in segments.enumerate() {
            let mut w = [0.0f32; COLS];
            for (v, b) in w.iter_mut().zip(values::<f32>(segment)) {
                *v = b;
            }
            for (acc_r, x_r) in acc.iter_mut().zip(x.iter()) {
                let a = x_r.get(i).copied().unwrap_or(0.0);
                for (s, &wk) in acc_r.iter_mut().zip(&w) {
                    *s += a * wk;
                }
            }
        }
        for (row, acc_r) in out.iter_mut().zip(&acc) {
            if let Some(dst) = row.get_mut(c0..c0 + COLS) {
                dst.copy_from_slice(acc_r);
            }
        }
        c0 += COLS;
    }
    if c0 < outputs {
        for (row, x_r) in out.iter_mut().zip(x.iter()) {
            let dst = row.get_mut(c0..outputs).unwrap_or_default();
            dst.fill(0.0);
            for (&a, w_row) in x_r.iter().take(inputs).zip(weight.chunks_exact(row_bytes)) {
                axpy_le(dst, a, w_row.get(c0 * 4..).unwrap_or_default());
            }
        }
    }
}

/// `acc += a * w`, `w` little-endian `f32` bytes.
#[inline(always)]
fn axpy_le(acc: &mut [f32], a: f32, w: &[u8]) {
    for (o, w) in acc.iter_mut().zip(values::<f32>(w)) {
        *o += a * w;
    }
}

/// `rows[n][..o] += b`, then ReLU if `relu`, for the first `len` rows.
pub(crate) fn bias_activation<const W: usize>(
    rows: &mut [[f32; W]],
    len: usize,
    layer: &Layer<'_>,
    relu: bool,
) {
    let outputs = layer.outputs();
    let bias = layer.bias().as_bytes();
    for row in rows.iter_mut().take(len) {
        let acc = row.get_mut(..outputs).unwrap_or_default();
        axpy_le(acc, 1.0, bias);
        if relu {
            for v in acc.iter_mut() {
                *v = v.max(0.0);
            }
        }
    }
}
