//! The dense products `H W` of a GCN layer, and bias plus activation after aggregation.
//!
//! Loops run over whole rows of `W` (contiguous little-endian bytes in the file) so the
//! compiler vectorises the inner loop over output columns; zero inputs (frequent in SIFT
//! descriptors and after ReLU) skip their row of `W`.

use floor_graph::Descriptor;

use crate::Layer;

/// `out[n][..o] = scale * sum_i desc[n][i] * W[i][..o]` for every descriptor `n`.
pub(crate) fn descriptor_product<const W: usize>(
    descriptors: &[Descriptor],
    layer: &Layer<'_>,
    scale: f32,
    out: &mut [[f32; W]],
) {
    let outputs = layer.outputs();
    let row_bytes = outputs * 4;
    let weight = layer.weight().as_bytes();
    for (desc, row) in descriptors.iter().zip(out.iter_mut()) {
        let acc = row.get_mut(..outputs).unwrap_or_default();
        acc.fill(0.0);
        for (&d, w_row) in desc.0.iter().zip(weight.chunks_exact(row_bytes)) {
            if d != 0 {
                axpy_le(acc, f32::from(d), w_row);
            }
        }
        for v in acc.iter_mut() {
            *v *= scale;
        }
    }
}

/// `out[n][..o] = sum_i input[n][i] * W[i][..o]` for the first `len` rows.
pub(crate) fn feature_product<const W: usize>(
    input: &[[f32; W]],
    len: usize,
    layer: &Layer<'_>,
    out: &mut [[f32; W]],
) {
    let (inputs, outputs) = (layer.inputs(), layer.outputs());
    let row_bytes = outputs * 4;
    let weight = layer.weight().as_bytes();
    for (x, row) in input.iter().take(len).zip(out.iter_mut()) {
        let acc = row.get_mut(..outputs).unwrap_or_default();
        acc.fill(0.0);
        let x = x.get(..inputs).unwrap_or_default();
        for (&a, w_row) in x.iter().zip(weight.chunks_exact(row_bytes)) {
            if a != 0.0 {
                axpy_le(acc, a, w_row);
            }
        }
    }
}

/// `acc += a * w`, `w` little-endian `f32` bytes.
#[inline(always)]
fn axpy_le(acc: &mut [f32], a: f32, w: &[u8]) {
    for (o, b) in acc.iter_mut().zip(w.chunks_exact(4)) {
        *o += a * f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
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
