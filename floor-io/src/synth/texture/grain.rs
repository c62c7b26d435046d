//! One grain: drawn from its layer's recipe, then painted into a tile's raw raster.

use super::RAW;
use super::recipe::{GrainLayer, Tone};
use crate::synth::noise::HashStream;

/// One grain in world coordinates: an ellipse with two lobes, its tone, opacity and shading.
pub(super) struct Grain {
    x: f64,
    y: f64,
    ra: f64,
    rb: f64,
    cos: f64,
    sin: f64,
    l2: (f64, f64),
    l3: (f64, f64),
    tone: f64,
    opacity: f64,
    shade: (f64, f64),
}

pub(super) fn make_grain(layer: &GrainLayer, cx: i64, cy: i64, rng: &mut HashStream) -> Grain {
    let x = (cx as f64 + rng.unit()) * layer.cell;
    let y = (cy as f64 + rng.unit()) * layer.cell;
    // Log-uniform radius: many small grains, few large ones.
    let r = layer.r_min * (layer.r_max / layer.r_min).powf(rng.unit());
    let aspect = rng.range(1.0, layer.aspect_max).sqrt();
    let angle = rng.range(0.0, core::f64::consts::PI);
    let (sin, cos) = angle.sin_cos();
    let lobe = |rng: &mut HashStream| {
        let amp = layer.lobes * rng.unit();
        let (s, c) = rng.range(0.0, core::f64::consts::TAU).sin_cos();
        (amp * c, amp * s)
    };
    let l2 = lobe(rng);
    let l3 = lobe(rng);
    let tone = match layer.tone {
        Tone::Range(a, b) => rng.range(a, b),
        Tone::Bimodal(dark, light, p) => {
            if rng.unit() < p {
                rng.range(dark.0, dark.1)
            } else {
                rng.range(light.0, light.1)
            }
        }
    };
    let opacity = rng.range(layer.opacity.0, layer.opacity.1);
    let shade = (
        layer.shade * rng.range(-1.0, 1.0),
        layer.shade * rng.range(-1.0, 1.0),
    );
    Grain {
        x,
        y,
        ra: r * aspect,
        rb: r / aspect,
        cos,
        sin,
        l2,
        l3,
        tone,
        opacity,
        shade,
    }
}

/// Paints one grain into a raw tile whose texel (0, 0) has world centre `origin`.
pub(super) fn splat(g: &Grain, buf: &mut [f32], origin: [f64; 2], texel: f64) {
    let lobe_max = 1.0 + g.l2.0.hypot(g.l2.1) + g.l3.0.hypot(g.l3.1);
    let reach = g.ra.max(g.rb) * lobe_max + 2.0 * texel;
    let i0 = (((g.x - reach - origin[0]) / texel).floor().max(0.0)) as usize;
    let j0 = (((g.y - reach - origin[1]) / texel).floor().max(0.0)) as usize;
    let i1 = ((g.x + reach - origin[0]) / texel).ceil();
    let j1 = ((g.y + reach - origin[1]) / texel).ceil();
    if i1 < 0.0 || j1 < 0.0 {
        return;
    }
    let i1 = (i1 as usize).min(RAW - 1);
    let j1 = (j1 as usize).min(RAW - 1);
    let r_geo = (g.ra * g.rb).sqrt();
    for j in j0..=j1 {
        let dy = origin[1] + j as f64 * texel - g.y;
        for i in i0..=i1 {
            let dx = origin[0] + i as f64 * texel - g.x;
            let qa = (g.cos * dx + g.sin * dy) / g.ra;
            let qb = (-g.sin * dx + g.cos * dy) / g.rb;
            let rho = (qa * qa + qb * qb).sqrt();
            if rho > lobe_max + 2.0 * texel / r_geo {
                continue;
            }
            let f = if rho > 1e-9 {
                let (c, s) = (qa / rho, qb / rho);
                let (c2, s2) = (c * c - s * s, 2.0 * c * s);
                let (c3, s3) = (c * (4.0 * c * c - 3.0), s * (3.0 - 4.0 * s * s));
                1.0 + g.l2.0 * c2 - g.l2.1 * s2 + g.l3.0 * c3 - g.l3.1 * s3
            } else {
                1.0
            };
            let d = (rho - f) * r_geo;
            let cover = (0.5 - d / texel).clamp(0.0, 1.0);
            if cover > 0.0 {
                let tone = g.tone + g.shade.0 * qa + g.shade.1 * qb;
                let v = &mut buf[j * RAW + i];
                *v += ((tone as f32) - *v) * (cover * g.opacity) as f32;
            }
        }
    }
}
