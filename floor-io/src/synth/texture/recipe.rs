//! What each kind of floor is made of: the background it is painted on and its populations
//! of grains.

use super::TextureKind;
use crate::synth::noise::fbm;

/// The grey level of a grain, drawn per grain.
#[derive(Clone, Copy)]
pub(super) enum Tone {
    Range(f64, f64),
    /// Dark range, light range, probability of dark.
    Bimodal((f64, f64), (f64, f64), f64),
}

/// One population of grains: a Poisson process per square cell.
#[derive(Clone, Copy)]
pub(super) struct GrainLayer {
    pub(super) cell: f64,
    pub(super) mean: f64,
    pub(super) r_min: f64,
    pub(super) r_max: f64,
    pub(super) aspect_max: f64,
    pub(super) lobes: f64,
    pub(super) tone: Tone,
    pub(super) opacity: (f64, f64),
    pub(super) shade: f64,
}

/// One millimetre, metres.
const MM: f64 = 1e-3;

/// The grain populations of `kind`, painted in this order.
pub(super) fn layers(kind: TextureKind) -> &'static [GrainLayer] {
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

/// The background the grains are painted on, at world point `(x, y)`. Each noise field has
/// its own tag for [`fbm`]: the kind's hundred plus the field's index (epoxy 100, concrete
/// 200, ... vinyl 700), 900 for the fine detail every kind shares.
pub(super) fn base(kind: TextureKind, seed: u64, x: f64, y: f64, texel: f64) -> f64 {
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
