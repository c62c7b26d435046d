//! A floor that changed between mapping and query: new marks, dust, missing patches.

use super::Floor;
use super::noise::{HashStream, fbm, gradient_noise, hash_cell};
use crate::DataError;

/// What changed in one altered cell of an [`AlteredFloor`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Change {
    /// New marks: a scuffed, slightly darker area with dark scratches and strokes across it.
    Marks,
    /// Dust: a low-contrast bright haze over the texture.
    Dust,
    /// A missing patch: the texture replaced by a uniform grey with a faint fine grain
    /// (fresh paint, a repair).
    Missing,
}

/// How much of a region an [`AlteredFloor`] changed, as fractions of its area.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AlteredShare {
    /// Every change.
    pub total: f64,
    /// New marks.
    pub marks: f64,
    /// Dust.
    pub dust: f64,
    /// Missing patches.
    pub missing: f64,
}

/// A floor with `fraction` of its area changed, as it may be between mapping and query.
///
/// The floor is cut into cells of [`AlteredFloor::CELL`] metres whose borders are warped by
/// smooth noise (so changes have irregular outlines); each cell is changed with probability
/// `fraction`, into one of the [`Change`]s (marks 40 %, dust 35 %, missing 25 %), a pure
/// function of its position and `seed`: every read, frame and thread sees the same change.
#[derive(Clone, Copy, Debug)]
pub struct AlteredFloor<F> {
    /// The floor as it was mapped.
    pub floor: F,
    /// Expected fraction of the area changed, `[0, 1]`.
    pub fraction: f64,
    /// Seed of where and how it changed.
    pub seed: u64,
}

const TAG_CELL: u64 = 0xA17E_4ED0_0001;
const TAG_WARP_X: u64 = 0xA17E_4ED0_0002;
const TAG_WARP_Y: u64 = 0xA17E_4ED0_0003;
const TAG_DUST: u64 = 0xA17E_4ED0_0004;
const TAG_GRAIN: u64 = 0xA17E_4ED0_0005;
/// The stream of a changed cell's shapes (strokes, blobs), apart from [`TAG_CELL`]'s choice of
/// the change.
const TAG_CELL_SHAPES: u64 = TAG_CELL ^ 0xFF;

impl<F> AlteredFloor<F> {
    /// Side of a change cell, metres.
    pub const CELL: f64 = 0.006;

    /// The change at floor point `p` (metres), if any.
    pub fn change_at(&self, p: [f64; 2]) -> Option<Change> {
        self.cell_at(p).map(|(c, _, _)| c)
    }

    /// The change at `p` and its cell.
    fn cell_at(&self, [x, y]: [f64; 2]) -> Option<(Change, i64, i64)> {
        if self.fraction <= 0.0 {
            return None;
        }
        let c = Self::CELL;
        let wx = x + c * fbm(self.seed, TAG_WARP_X, x, y, 2.0 * c, 2, 0.5);
        let wy = y + c * fbm(self.seed, TAG_WARP_Y, x, y, 2.0 * c, 2, 0.5);
        let (cx, cy) = ((wx / c).floor() as i64, (wy / c).floor() as i64);
        let mut h = HashStream::new(hash_cell(self.seed, TAG_CELL, cx, cy));
        if h.unit() >= self.fraction {
            return None;
        }
        let k = h.unit();
        let change = if k < 0.40 {
            Change::Marks
        } else if k < 0.75 {
            Change::Dust
        } else {
            Change::Missing
        };
        Some((change, cx, cy))
    }

    /// The share of the rectangle `[x0, y0, x1, y1]` (metres) that is changed, measured on
    /// a grid of points `CELL / 8` apart.
    pub fn altered_share(&self, [x0, y0, x1, y1]: [f64; 4]) -> AlteredShare {
        let step = Self::CELL / 8.0;
        let nx = (((x1 - x0) / step).ceil() as usize).max(1);
        let ny = (((y1 - y0) / step).ceil() as usize).max(1);
        let mut counts = [0usize; 3];
        for j in 0..ny {
            for i in 0..nx {
                let p = [
                    x0 + (i as f64 + 0.5) * (x1 - x0) / nx as f64,
                    y0 + (j as f64 + 0.5) * (y1 - y0) / ny as f64,
                ];
                match self.change_at(p) {
                    Some(Change::Marks) => counts[0] += 1,
                    Some(Change::Dust) => counts[1] += 1,
                    Some(Change::Missing) => counts[2] += 1,
                    None => {}
                }
            }
        }
        let n = (nx * ny) as f64;
        AlteredShare {
            total: counts.iter().sum::<usize>() as f64 / n,
            marks: counts[0] as f64 / n,
            dust: counts[1] as f64 / n,
            missing: counts[2] as f64 / n,
        }
    }

    /// The changed brightness of the texel at `p` whose mapped value is `v`.
    fn alter(&self, p: [f64; 2], v: f32) -> f32 {
        let Some((change, cx, cy)) = self.cell_at(p) else {
            return v;
        };
        let v = f64::from(v);
        let c = Self::CELL;
        let mut h = HashStream::new(hash_cell(self.seed, TAG_CELL_SHAPES, cx, cy));
        let out = match change {
            Change::Marks => {
                // 2 to 5 strokes through the cell, 1.5 to 6 mm long, 0.15 to 0.45 mm wide.
                let mut out = 0.85 * v;
                let strokes = 2 + (h.unit() * 4.0) as usize;
                for _ in 0..strokes {
                    let a = [(cx as f64 + h.unit()) * c, (cy as f64 + h.unit()) * c];
                    let angle = h.range(0.0, core::f64::consts::TAU);
                    let len = h.range(1.5e-3, 6e-3);
                    let half_width = 0.5 * h.range(0.15e-3, 0.45e-3);
                    let dark = h.range(0.3, 0.7);
                    let d = [angle.cos(), angle.sin()];
                    let r = [p[0] - a[0], p[1] - a[1]];
                    let along = (r[0] * d[0] + r[1] * d[1]).clamp(0.0, len);
                    let dist = (r[0] - along * d[0]).hypot(r[1] - along * d[1]);
                    if dist < half_width {
                        out *= 1.0 - dark * (1.0 - dist / half_width);
                    }
                }
                out
            }
            Change::Dust => {
                let a = 0.35 + 0.2 * gradient_noise(self.seed, TAG_DUST, p[0] / 2e-3, p[1] / 2e-3);
                v + a * (0.85 - v)
            }
            Change::Missing => {
                let tone = h.range(0.3, 0.7);
                tone + 0.03 * gradient_noise(self.seed, TAG_GRAIN, p[0] / 0.4e-3, p[1] / 0.4e-3)
            }
        };
        out.clamp(0.0, 1.0) as f32
    }
}

impl<F: Floor> Floor for AlteredFloor<F> {
    fn texel_size(&self) -> f64 {
        self.floor.texel_size()
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        self.floor.bounds()
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        if !(self.fraction.is_finite() && (0.0..=1.0).contains(&self.fraction)) {
            return Err(DataError::invalid(format!(
                "altered floor: fraction {} must be in [0, 1]",
                self.fraction
            )));
        }
        self.floor.read_texels(ix0, iy0, w, h, out)?;
        if self.fraction == 0.0 {
            return Ok(());
        }
        let t = self.texel_size();
        for (r, row) in out.chunks_mut(w.max(1)).take(h).enumerate() {
            let y = (iy0 as f64 + r as f64 + 0.5) * t;
            for (c, v) in row.iter_mut().enumerate() {
                let x = (ix0 as f64 + c as f64 + 0.5) * t;
                *v = self.alter([x, y], *v);
            }
        }
        Ok(())
    }
}
