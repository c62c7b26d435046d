//! One tile of a procedural floor: background, grains layer by layer, Gaussian low-pass.

use super::grain::{make_grain, splat};
use super::recipe::{base, layers};
use super::{MARGIN, RAW, TILE, TextureKind};
use crate::synth::noise::{HashStream, hash_cell};

/// The hash salt of the grain cells of layer 0; layer `i`'s cells use `GRAIN_SALT + i`.
const GRAIN_SALT: u64 = 1000;

/// The low-pass kernel, a Gaussian of one texel sampled at `-3..=3` texels.
const BLUR: [f32; 7] = {
    // exp(-k^2 / 2) for k = -3..=3, normalised.
    let w = [
        0.011_108_996,
        0.135_335_28,
        0.606_530_66,
        1.0,
        0.606_530_66,
        0.135_335_28,
        0.011_108_996,
    ];
    let sum = 2.506_837_9;
    [
        w[0] / sum,
        w[1] / sum,
        w[2] / sum,
        w[3] / sum,
        w[4] / sum,
        w[5] / sum,
        w[6] / sum,
    ]
};

/// Makes one tile: `TILE x TILE` texels quantised to `u16`.
pub(super) fn make_tile(kind: TextureKind, seed: u64, texel: f64, tx: i64, ty: i64) -> Vec<u16> {
    let ix0 = tx * TILE as i64 - MARGIN as i64;
    let iy0 = ty * TILE as i64 - MARGIN as i64;
    let origin = [(ix0 as f64 + 0.5) * texel, (iy0 as f64 + 0.5) * texel];
    let mut raw = vec![0f32; RAW * RAW];
    for j in 0..RAW {
        let y = origin[1] + j as f64 * texel;
        for i in 0..RAW {
            let x = origin[0] + i as f64 * texel;
            raw[j * RAW + i] = base(kind, seed, x, y, texel) as f32;
        }
    }
    let extent = [
        origin[0] + (RAW - 1) as f64 * texel,
        origin[1] + (RAW - 1) as f64 * texel,
    ];
    for (li, layer) in layers(kind).iter().enumerate() {
        let reach = layer.r_max * layer.aspect_max.sqrt() * (1.0 + 2.0 * layer.lobes) + 2.0 * texel;
        let cx0 = ((origin[0] - reach) / layer.cell).floor() as i64;
        let cx1 = ((extent[0] + reach) / layer.cell).floor() as i64;
        let cy0 = ((origin[1] - reach) / layer.cell).floor() as i64;
        let cy1 = ((extent[1] + reach) / layer.cell).floor() as i64;
        // Global row-major cell order: overlapping grains are painted in the same order in
        // every tile.
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                let mut rng = HashStream::new(hash_cell(seed, GRAIN_SALT + li as u64, cx, cy));
                for _ in 0..rng.poisson(layer.mean) {
                    let g = make_grain(layer, cx, cy, &mut rng);
                    splat(&g, &mut raw, origin, texel);
                }
            }
        }
    }
    // Separable Gaussian, sigma one texel; the margin absorbs the kernel.
    let mut tmp = vec![0f32; TILE * RAW];
    for j in 0..RAW {
        for i in 0..TILE {
            let start = j * RAW + i + MARGIN - 3;
            let row = &raw[start..start + 7];
            tmp[j * TILE + i] = row.iter().zip(BLUR).map(|(a, w)| a * w).sum();
        }
    }
    let mut out = vec![0u16; TILE * TILE];
    for j in 0..TILE {
        for i in 0..TILE {
            let v: f32 = (0..7)
                .map(|k| tmp[(j + MARGIN - 3 + k) * TILE + i] * BLUR[k])
                .sum();
            out[j * TILE + i] = (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
        }
    }
    out
}
