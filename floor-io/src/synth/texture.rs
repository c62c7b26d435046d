//! Procedural floors (speckled epoxy, concrete, asphalt-like, terrazzo, granite, rubber,
//! marbled vinyl), made lazily tile by tile and cached, so a square metre at camera resolution never has to sit in memory whole.
//!
//! The floor is a raster of texels (`texel` metres each). Every texel is a pure function of
//! its world position, the kind and the seed: tiles can be made in any order, on any thread,
//! and join without seams. Each tile is made with a margin, low-pass filtered with a Gaussian
//! of one texel (so the raster holds no detail finer than it can represent), then cropped.

use std::collections::{HashMap, VecDeque};
use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::Floor;
use super::noise::{HashStream, fbm, hash_cell};
use crate::Error;

/// Texels per tile side.
pub const TILE: usize = 256;
const MARGIN: usize = 4;
const RAW: usize = TILE + 2 * MARGIN;

/// The kinds of procedural floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum TextureKind {
    /// Speckled epoxy: a smooth mid-grey coat with flecks and chips of several sizes and tones.
    Epoxy,
    /// Concrete: multi-scale mottling, sand, pores and larger aggregate.
    Concrete,
    /// Asphalt-like: dense dark stones in a darker binder with a few bright specks.
    Asphalt,
    /// Terrazzo: large and small marble chips of many tones set in a light, smooth matrix.
    Terrazzo,
    /// Granite tile: interlocking light feldspar, grey quartz and black mica crystals.
    Granite,
    /// Speckled rubber: elongated shreds of dark and bright granules in a mid-grey sheet.
    Rubber,
    /// Marbled sheet vinyl: multi-scale mottled veining with fine flecks and sparse chips.
    Vinyl,
}

impl TextureKind {
    /// Every kind, in a fixed order.
    pub const ALL: [Self; 7] = [
        Self::Epoxy,
        Self::Concrete,
        Self::Asphalt,
        Self::Terrazzo,
        Self::Granite,
        Self::Rubber,
        Self::Vinyl,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Epoxy => "epoxy",
            Self::Concrete => "concrete",
            Self::Asphalt => "asphalt",
            Self::Terrazzo => "terrazzo",
            Self::Granite => "granite",
            Self::Rubber => "rubber",
            Self::Vinyl => "vinyl",
        }
    }
}

impl fmt::Display for TextureKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TextureKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
                Error::invalid(format!(
                    "texture kind {s:?}: expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

#[derive(Clone, Copy)]
enum Tone {
    Range(f64, f64),
    /// Dark range, light range, probability of dark.
    Bimodal((f64, f64), (f64, f64), f64),
}

/// One population of grains: a Poisson process per square cell.
#[derive(Clone, Copy)]
struct GrainLayer {
    cell: f64,
    mean: f64,
    r_min: f64,
    r_max: f64,
    aspect_max: f64,
    lobes: f64,
    tone: Tone,
    opacity: (f64, f64),
    shade: f64,
}

const MM: f64 = 1e-3;

fn layers(kind: TextureKind) -> &'static [GrainLayer] {
    const EPOXY: [GrainLayer; 4] = [
        GrainLayer {
            cell: 1.0 * MM,
            mean: 0.5,
            r_min: 0.12 * MM,
            r_max: 0.3 * MM,
            aspect_max: 1.5,
            lobes: 0.1,
            tone: Tone::Bimodal((0.08, 0.3), (0.75, 0.95), 0.5),
            opacity: (0.6, 1.0),
            shade: 0.0,
        },
        GrainLayer {
            cell: 2.5 * MM,
            mean: 0.8,
            r_min: 0.3 * MM,
            r_max: 0.9 * MM,
            aspect_max: 2.0,
            lobes: 0.15,
            tone: Tone::Range(0.05, 0.95),
            opacity: (0.7, 1.0),
            shade: 0.06,
        },
        GrainLayer {
            cell: 7.0 * MM,
            mean: 0.7,
            r_min: 0.9 * MM,
            r_max: 2.5 * MM,
            aspect_max: 2.2,
            lobes: 0.2,
            tone: Tone::Bimodal((0.1, 0.35), (0.65, 0.9), 0.5),
            opacity: (0.8, 1.0),
            shade: 0.1,
        },
        GrainLayer {
            cell: 0.8 * MM,
            mean: 0.25,
            r_min: 0.1 * MM,
            r_max: 0.2 * MM,
            aspect_max: 1.3,
            lobes: 0.0,
            tone: Tone::Range(0.85, 1.0),
            opacity: (0.5, 0.9),
            shade: 0.0,
        },
    ];
    const CONCRETE: [GrainLayer; 4] = [
        // Sand.
        GrainLayer {
            cell: 0.9 * MM,
            mean: 0.8,
            r_min: 0.1 * MM,
            r_max: 0.3 * MM,
            aspect_max: 1.6,
            lobes: 0.15,
            tone: Tone::Range(0.35, 0.7),
            opacity: (0.3, 0.7),
            shade: 0.0,
        },
        // Aggregate.
        GrainLayer {
            cell: 9.0 * MM,
            mean: 0.9,
            r_min: 1.2 * MM,
            r_max: 4.5 * MM,
            aspect_max: 2.0,
            lobes: 0.25,
            tone: Tone::Range(0.3, 0.75),
            opacity: (0.35, 0.7),
            shade: 0.08,
        },
        // Pores.
        GrainLayer {
            cell: 2.5 * MM,
            mean: 0.45,
            r_min: 0.1 * MM,
            r_max: 0.7 * MM,
            aspect_max: 1.4,
            lobes: 0.1,
            tone: Tone::Range(0.04, 0.2),
            opacity: (0.8, 1.0),
            shade: 0.0,
        },
        // Light fines.
        GrainLayer {
            cell: 1.5 * MM,
            mean: 0.3,
            r_min: 0.15 * MM,
            r_max: 0.4 * MM,
            aspect_max: 1.5,
            lobes: 0.1,
            tone: Tone::Range(0.7, 0.9),
            opacity: (0.4, 0.8),
            shade: 0.0,
        },
    ];
    const ASPHALT: [GrainLayer; 4] = [
        // Dense stones.
        GrainLayer {
            cell: 3.0 * MM,
            mean: 1.6,
            r_min: 0.5 * MM,
            r_max: 2.8 * MM,
            aspect_max: 1.8,
            lobes: 0.25,
            tone: Tone::Range(0.18, 0.55),
            opacity: (0.85, 1.0),
            shade: 0.1,
        },
        // Fine grit.
        GrainLayer {
            cell: 1.0 * MM,
            mean: 0.9,
            r_min: 0.12 * MM,
            r_max: 0.4 * MM,
            aspect_max: 1.5,
            lobes: 0.15,
            tone: Tone::Range(0.1, 0.45),
            opacity: (0.6, 1.0),
            shade: 0.0,
        },
        // Bright specks (quartz).
        GrainLayer {
            cell: 2.0 * MM,
            mean: 0.3,
            r_min: 0.1 * MM,
            r_max: 0.35 * MM,
            aspect_max: 1.4,
            lobes: 0.1,
            tone: Tone::Range(0.75, 0.95),
            opacity: (0.7, 1.0),
            shade: 0.0,
        },
        // Voids.
        GrainLayer {
            cell: 2.5 * MM,
            mean: 0.35,
            r_min: 0.2 * MM,
            r_max: 0.8 * MM,
            aspect_max: 1.8,
            lobes: 0.2,
            tone: Tone::Range(0.0, 0.08),
            opacity: (0.8, 1.0),
            shade: 0.0,
        },
    ];
    const TERRAZZO: [GrainLayer; 3] = [
        // Large chips.
        GrainLayer {
            cell: 6.0 * MM,
            mean: 1.2,
            r_min: 1.0 * MM,
            r_max: 3.5 * MM,
            aspect_max: 1.8,
            lobes: 0.3,
            tone: Tone::Bimodal((0.1, 0.35), (0.55, 0.95), 0.4),
            opacity: (0.9, 1.0),
            shade: 0.05,
        },
        // Medium chips.
        GrainLayer {
            cell: 2.5 * MM,
            mean: 1.0,
            r_min: 0.3 * MM,
            r_max: 1.0 * MM,
            aspect_max: 1.6,
            lobes: 0.25,
            tone: Tone::Range(0.05, 0.95),
            opacity: (0.85, 1.0),
            shade: 0.03,
        },
        // Fine chips.
        GrainLayer {
            cell: 1.0 * MM,
            mean: 0.4,
            r_min: 0.1 * MM,
            r_max: 0.3 * MM,
            aspect_max: 1.4,
            lobes: 0.1,
            tone: Tone::Range(0.2, 0.6),
            opacity: (0.6, 1.0),
            shade: 0.0,
        },
    ];
    const GRANITE: [GrainLayer; 3] = [
        // Feldspar.
        GrainLayer {
            cell: 2.0 * MM,
            mean: 1.8,
            r_min: 0.4 * MM,
            r_max: 1.6 * MM,
            aspect_max: 2.2,
            lobes: 0.15,
            tone: Tone::Range(0.55, 0.85),
            opacity: (0.9, 1.0),
            shade: 0.04,
        },
        // Quartz.
        GrainLayer {
            cell: 1.5 * MM,
            mean: 1.0,
            r_min: 0.3 * MM,
            r_max: 1.0 * MM,
            aspect_max: 1.6,
            lobes: 0.1,
            tone: Tone::Range(0.35, 0.55),
            opacity: (0.7, 0.95),
            shade: 0.0,
        },
        // Mica.
        GrainLayer {
            cell: 1.8 * MM,
            mean: 0.9,
            r_min: 0.2 * MM,
            r_max: 0.8 * MM,
            aspect_max: 2.5,
            lobes: 0.2,
            tone: Tone::Range(0.02, 0.15),
            opacity: (0.9, 1.0),
            shade: 0.0,
        },
    ];
    const RUBBER: [GrainLayer; 2] = [
        // Shreds.
        GrainLayer {
            cell: 1.5 * MM,
            mean: 0.6,
            r_min: 0.3 * MM,
            r_max: 1.0 * MM,
            aspect_max: 3.0,
            lobes: 0.3,
            tone: Tone::Bimodal((0.05, 0.2), (0.8, 1.0), 0.3),
            opacity: (0.9, 1.0),
            shade: 0.0,
        },
        // Fine granules.
        GrainLayer {
            cell: 0.8 * MM,
            mean: 0.3,
            r_min: 0.1 * MM,
            r_max: 0.25 * MM,
            aspect_max: 1.5,
            lobes: 0.1,
            tone: Tone::Range(0.6, 0.9),
            opacity: (0.7, 1.0),
            shade: 0.0,
        },
    ];
    const VINYL: [GrainLayer; 2] = [
        // Fine flecks.
        GrainLayer {
            cell: 1.0 * MM,
            mean: 0.5,
            r_min: 0.08 * MM,
            r_max: 0.2 * MM,
            aspect_max: 1.5,
            lobes: 0.1,
            tone: Tone::Bimodal((0.05, 0.25), (0.85, 1.0), 0.5),
            opacity: (0.6, 1.0),
            shade: 0.0,
        },
        // Sparse chips.
        GrainLayer {
            cell: 3.0 * MM,
            mean: 0.6,
            r_min: 0.2 * MM,
            r_max: 0.6 * MM,
            aspect_max: 1.8,
            lobes: 0.2,
            tone: Tone::Range(0.1, 0.9),
            opacity: (0.8, 1.0),
            shade: 0.0,
        },
    ];
    match kind {
        TextureKind::Epoxy => &EPOXY,
        TextureKind::Concrete => &CONCRETE,
        TextureKind::Asphalt => &ASPHALT,
        TextureKind::Terrazzo => &TERRAZZO,
        TextureKind::Granite => &GRANITE,
        TextureKind::Rubber => &RUBBER,
        TextureKind::Vinyl => &VINYL,
    }
}

/// The background the grains are painted on, at world point `(x, y)`.
fn base(kind: TextureKind, seed: u64, x: f64, y: f64, texel: f64) -> f64 {
    // Wavelengths never below four texels: the raster must be able to hold them.
    let fine = (0.8 * MM).max(4.0 * texel);
    let detail = 0.03 * fbm(seed, 900, x, y, fine, 2, 0.5);
    detail
        + match kind {
            TextureKind::Epoxy => {
                0.55 + 0.06 * fbm(seed, 100, x, y, 40.0 * MM, 3, 0.5)
                    + 0.03 * fbm(seed, 101, x, y, (3.0 * MM).max(4.0 * texel), 2, 0.5)
            }
            TextureKind::Concrete => {
                0.52 + 0.12 * fbm(seed, 200, x, y, 8.0 * MM, 4, 0.6)
                    + 0.06 * fbm(seed, 201, x, y, 90.0 * MM, 3, 0.5)
            }
            TextureKind::Asphalt => 0.12 + 0.04 * fbm(seed, 300, x, y, 4.0 * MM, 3, 0.5),
            TextureKind::Terrazzo => 0.72 + 0.04 * fbm(seed, 400, x, y, 20.0 * MM, 3, 0.5),
            TextureKind::Granite => 0.5 + 0.05 * fbm(seed, 500, x, y, 5.0 * MM, 3, 0.5),
            TextureKind::Rubber => 0.45 + 0.03 * fbm(seed, 600, x, y, 10.0 * MM, 3, 0.5),
            TextureKind::Vinyl => {
                0.55 + 0.4 * fbm(seed, 700, x, y, 6.0 * MM, 4, 0.6)
                    + 0.15 * fbm(seed, 701, x, y, (1.5 * MM).max(4.0 * texel), 3, 0.6)
            }
        }
}

struct Grain {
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

fn make_grain(layer: &GrainLayer, cx: i64, cy: i64, rng: &mut HashStream) -> Grain {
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
fn splat(g: &Grain, buf: &mut [f32], origin: [f64; 2], texel: f64) {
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
fn make_tile(kind: TextureKind, seed: u64, texel: f64, tx: i64, ty: i64) -> Vec<u16> {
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
                let mut rng = HashStream::new(hash_cell(seed, 1000 + li as u64, cx, cy));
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

struct Cache {
    tiles: HashMap<(i64, i64), Arc<Vec<u16>>>,
    order: VecDeque<(i64, i64)>,
}

/// A procedural floor of one kind and seed, unbounded, made tile by tile on demand.
pub struct ProceduralFloor {
    kind: TextureKind,
    seed: u64,
    texel: f64,
    max_tiles: usize,
    cache: Mutex<Cache>,
    made: AtomicUsize,
}

impl fmt::Debug for ProceduralFloor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ProceduralFloor")
            .field("kind", &self.kind)
            .field("seed", &self.seed)
            .field("texel", &self.texel)
            .field("max_tiles", &self.max_tiles)
            .finish_non_exhaustive()
    }
}

/// Default tile cache: 1 GiB, enough for a whole square metre at 0.0675 mm per texel.
pub const DEFAULT_CACHE_BYTES: usize = 1 << 30;

impl ProceduralFloor {
    /// A floor of `kind` made from `seed`, with texels of `texel` metres. For a camera of `s`
    /// metres per pixel use `texel <= s / 2` (the renderer integrates each pixel over the
    /// texels it covers).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless `texel` is finite and between 1 um and 1 mm.
    pub fn new(kind: TextureKind, seed: u64, texel: f64) -> Result<Self, Error> {
        if !(texel.is_finite() && (1e-6..=1e-3).contains(&texel)) {
            return Err(Error::invalid("texel size must be between 1e-6 and 1e-3 m"));
        }
        Ok(Self {
            kind,
            seed,
            texel,
            max_tiles: DEFAULT_CACHE_BYTES / (TILE * TILE * 2),
            cache: Mutex::new(Cache {
                tiles: HashMap::new(),
                order: VecDeque::new(),
            }),
            made: AtomicUsize::new(0),
        })
    }

    /// Bounds the tile cache to about `bytes` (at least one tile); older tiles are dropped
    /// first and made again when needed.
    pub fn with_cache_bytes(mut self, bytes: usize) -> Self {
        self.max_tiles = (bytes / (TILE * TILE * 2)).max(1);
        self
    }

    /// The kind.
    pub fn kind(&self) -> TextureKind {
        self.kind
    }

    /// How many tiles have been made so far (tiles made again after eviction count again).
    pub fn tiles_made(&self) -> usize {
        self.made.load(Ordering::Relaxed)
    }

    fn tile(&self, tx: i64, ty: i64) -> Arc<Vec<u16>> {
        // A poisoned lock only means another thread panicked mid-insert; the map is intact.
        let lock = || {
            self.cache
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
        };
        if let Some(t) = lock().tiles.get(&(tx, ty)) {
            return Arc::clone(t);
        }
        // Made outside the lock: two threads may make the same tile, both get equal data.
        let tile = Arc::new(make_tile(self.kind, self.seed, self.texel, tx, ty));
        self.made.fetch_add(1, Ordering::Relaxed);
        let mut cache = lock();
        if let Some(t) = cache.tiles.get(&(tx, ty)) {
            return Arc::clone(t);
        }
        cache.tiles.insert((tx, ty), Arc::clone(&tile));
        cache.order.push_back((tx, ty));
        while cache.order.len() > self.max_tiles {
            if let Some(old) = cache.order.pop_front() {
                cache.tiles.remove(&old);
            }
        }
        tile
    }
}

impl Floor for ProceduralFloor {
    fn texel_size(&self) -> f64 {
        self.texel
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        None
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), Error> {
        if out.len() < w * h {
            return Err(Error::invalid("texel buffer smaller than w * h"));
        }
        let t = TILE as i64;
        let (ix1, iy1) = (ix0 + w as i64, iy0 + h as i64);
        for ty in iy0.div_euclid(t)..=(iy1 - 1).div_euclid(t) {
            for tx in ix0.div_euclid(t)..=(ix1 - 1).div_euclid(t) {
                let tile = self.tile(tx, ty);
                let (x0, y0) = ((tx * t).max(ix0), (ty * t).max(iy0));
                let (x1, y1) = (((tx + 1) * t).min(ix1), ((ty + 1) * t).min(iy1));
                for y in y0..y1 {
                    let src = ((y - ty * t) * t + (x0 - tx * t)) as usize;
                    let dst = ((y - iy0) as usize) * w + (x0 - ix0) as usize;
                    let n = (x1 - x0) as usize;
                    for (d, s) in out[dst..dst + n].iter_mut().zip(&tile[src..src + n]) {
                        *d = f32::from(*s) * (1.0 / 65535.0);
                    }
                }
            }
        }
        Ok(())
    }
}
