//! A chessboard lying on the floor, for rendering calibration frames.

use floor_graph::random::unit_f64;
use floor_graph::{Camera, Lens, Mount};
use rand_core::SeedableRng;

use super::Floor;
use crate::{DataError, Pose2};

/// A chessboard of `corners[0] + 1` by `corners[1] + 1` squares of side `square` metres lying
/// on a white floor, its lower-left corner at `origin` (rounded to the texel grid): the pattern OpenCV's
/// `findChessboardCorners` looks for with pattern size `corners` (inner corners per row and
/// per column). The square at the lower-left corner is black.
///
/// Each square is an exact number of texels (`square / texel`), so with the renderer's
/// bilinear texel surface every edge crosses mid-grey exactly on the square's boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chessboard {
    /// Inner corners along `x` and along `y`.
    pub corners: [u32; 2],
    /// Side of a square, metres.
    pub square: f64,
    /// The board's lower-left corner on the floor, metres.
    pub origin: [f64; 2],
    /// Texels per square side.
    pub texels_per_square: u32,
    /// Brightness of the black squares, `[0, 1]`.
    pub black: f32,
    /// Brightness of the white squares and the floor around the board, `[0, 1]`.
    pub white: f32,
}

impl Chessboard {
    /// A board with `corners` inner corners of `square` metres at `origin`, 16 texels per
    /// square, black 0.1 and white 0.9.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for fewer than 2 inner corners either way, or a square or
    /// origin that is not finite (and the square positive).
    pub fn new(corners: [u32; 2], square: f64, origin: [f64; 2]) -> Result<Self, DataError> {
        let board = Self {
            corners,
            square,
            origin,
            texels_per_square: 16,
            black: 0.1,
            white: 0.9,
        };
        board.validate()?;
        Ok(board)
    }

    fn validate(&self) -> Result<(), DataError> {
        let ok = self.corners.iter().all(|&c| (2..=1000).contains(&c))
            && self.square.is_finite()
            && self.square > 0.0
            && self.origin.iter().all(|v| v.is_finite())
            && (1..=1000).contains(&self.texels_per_square)
            && (0.0..=1.0).contains(&self.black)
            && (0.0..=1.0).contains(&self.white);
        if ok {
            Ok(())
        } else {
            Err(DataError::invalid(
                "chessboard: 2..1000 inner corners each way, a finite square > 0, a finite \
                 origin, 1..1000 texels per square, brightness in [0, 1]",
            ))
        }
    }

    /// The board's size on the floor, metres.
    pub fn size(&self) -> [f64; 2] {
        [
            f64::from(self.corners[0] + 1) * self.square,
            f64::from(self.corners[1] + 1) * self.square,
        ]
    }

    /// The board's centre on the floor, metres.
    pub fn centre(&self) -> [f64; 2] {
        let [w, h] = self.size();
        [self.origin[0] + 0.5 * w, self.origin[1] + 0.5 * h]
    }

    /// Inner corner `(i, j)` (`i` along `x`, `j` along `y`, from the lower-left), metres.
    pub fn corner(&self, i: u32, j: u32) -> [f64; 2] {
        let [ox, oy] = self.texel_origin();
        let t = self.texel_size();
        [
            (ox as f64) * t + f64::from(i + 1) * self.square,
            (oy as f64) * t + f64::from(j + 1) * self.square,
        ]
    }

    /// Every inner corner on the floor, row by row (`j` outer, `i` inner), metres.
    pub fn inner_corners(&self) -> Vec<[f64; 2]> {
        (0..self.corners[1])
            .flat_map(|j| (0..self.corners[0]).map(move |i| (i, j)))
            .map(|(i, j)| self.corner(i, j))
            .collect()
    }

    fn value(&self, ix: i64, iy: i64) -> f32 {
        let n = i64::from(self.texels_per_square);
        let (sx, sy) = (ix.div_euclid(n), iy.div_euclid(n));
        let inside = (0..=i64::from(self.corners[0])).contains(&sx)
            && (0..=i64::from(self.corners[1])).contains(&sy);
        if inside && (sx + sy) % 2 == 0 {
            self.black
        } else {
            self.white
        }
    }

    /// The texel at the board's lower-left corner: `origin` rounded to the texel grid, which
    /// the squares align with ([`corner`](Self::corner) uses the rounded origin).
    fn texel_origin(&self) -> [i64; 2] {
        let t = self.texel_size();
        [
            (self.origin[0] / t).round() as i64,
            (self.origin[1] / t).round() as i64,
        ]
    }
}

impl Floor for Chessboard {
    fn texel_size(&self) -> f64 {
        self.square / f64::from(self.texels_per_square)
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
    ) -> Result<(), DataError> {
        if out.len() < w.saturating_mul(h) {
            return Err(DataError::invalid("texel buffer shorter than the window"));
        }
        self.validate()?;
        // Texel (ix, iy) of the floor is texel (ix - ox, iy - oy) of the board.
        let [ox, oy] = self.texel_origin();
        for (k, row) in out.chunks_mut(w.max(1)).take(h).enumerate() {
            let iy = iy0 + k as i64 - oy;
            for (c, v) in row.iter_mut().enumerate() {
                *v = self.value(ix0 + c as i64 - ox, iy);
            }
        }
        Ok(())
    }
}

impl Chessboard {
    /// The camera pose (of the nadir, floor-graph's convention) at `yaw` that puts the
    /// board's centre at pixel `aim` of `camera`; `None` where that pixel sees no floor.
    pub fn pose_for(&self, camera: &Camera, aim: [f64; 2], yaw: f64) -> Option<Pose2> {
        let c = camera.pixel_to_floor(aim)?;
        let r = Pose2::new(0.0, 0.0, yaw).transform_point(c);
        let b = self.centre();
        Some(Pose2::new(b[0] - r[0], b[1] - r[1], yaw))
    }

    /// Where `camera` at `pose` sees each inner corner, pixels, in
    /// [`inner_corners`](Self::inner_corners)' order; `None` if one is behind the camera.
    pub fn project(&self, camera: &Camera, pose: &Pose2) -> Option<Vec<[f64; 2]>> {
        let inv = pose.inverse();
        self.inner_corners()
            .iter()
            .map(|&p| camera.floor_to_pixel(inv.transform_point(p)))
            .collect()
    }

    /// Whether `camera` at `pose` sees the whole board with half a square of white floor
    /// around it, `margin` pixels inside the image.
    pub fn in_view(&self, camera: &Camera, pose: &Pose2, margin: f64) -> bool {
        let inv = pose.inverse();
        let [w, h] = self.size();
        let (x0, y0) = (
            self.corner(0, 0)[0] - self.square,
            self.corner(0, 0)[1] - self.square,
        );
        let pad = 0.5 * self.square;
        let (cols, rows) = (32, 32);
        // The border of the padded board, sampled (a lens bends straight edges).
        (0..=cols)
            .flat_map(|i| (0..=rows).map(move |j| (i, j)))
            .filter(|&(i, j)| i == 0 || j == 0 || i == cols || j == rows)
            .all(|(i, j)| {
                let p = [
                    x0 - pad + (w + 2.0 * pad) * f64::from(i) / f64::from(cols),
                    y0 - pad + (h + 2.0 * pad) * f64::from(j) / f64::from(rows),
                ];
                camera
                    .floor_to_pixel(inv.transform_point(p))
                    .is_some_and(|uv| {
                        uv[0] >= margin
                            && uv[1] >= margin
                            && uv[0] <= f64::from(camera.width) - 1.0 - margin
                            && uv[1] <= f64::from(camera.height) - 1.0 - margin
                    })
            })
    }
}

/// A calibration session: the mount (tilt `tilt_deg[0]..tilt_deg[1]` degrees in a random
/// direction, at `height` metres) and the pose (random yaw, the board's centre at a random
/// pixel within the middle half of the image) of each of `n` frames that sees the whole
/// `board` through `lens`, drawn from a PCG64 seeded with `seed`.
///
/// # Errors
/// [`DataError::InvalidArgument`] for a bad camera or tilt range, or when 1000 draws in a row
/// do not see the whole board (a board too large for the camera).
pub fn calibration_views(
    board: &Chessboard,
    (width, height_px): (u32, u32),
    lens: &Lens,
    height: f64,
    tilt_deg: [f64; 2],
    n: usize,
    seed: u64,
) -> Result<Vec<(Mount, Pose2)>, DataError> {
    if !(tilt_deg[0].is_finite()
        && tilt_deg[1].is_finite()
        && 0.0 <= tilt_deg[0]
        && tilt_deg[0] <= tilt_deg[1]
        && tilt_deg[1] < 44.0)
    {
        return Err(DataError::invalid(
            "calibration tilts: 0 <= min <= max < 44 degrees",
        ));
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut uniform = move || unit_f64(&mut rng);
    let mut out = Vec::with_capacity(n);
    let mut misses = 0;
    while out.len() < n {
        let tilt = (tilt_deg[0] + (tilt_deg[1] - tilt_deg[0]) * uniform()).to_radians();
        let dir = std::f64::consts::TAU * uniform();
        let mount = Mount {
            height,
            roll: tilt * dir.cos(),
            pitch: tilt * dir.sin(),
        };
        let camera = Camera::real(width, height_px, *lens, mount)
            .map_err(|e| DataError::invalid(format!("calibration camera: {e}")))?;
        let aim = [
            lens.cx + 0.25 * f64::from(width) * (2.0 * uniform() - 1.0),
            lens.cy + 0.25 * f64::from(height_px) * (2.0 * uniform() - 1.0),
        ];
        let yaw = std::f64::consts::TAU * uniform();
        match board.pose_for(&camera, aim, yaw) {
            Some(pose) if board.in_view(&camera, &pose, 2.0) => {
                out.push((mount, pose));
                misses = 0;
            }
            _ => {
                misses += 1;
                if misses >= 1000 {
                    return Err(DataError::invalid(
                        "calibration views: 1000 draws in a row do not see the whole board",
                    ));
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squares_alternate_from_a_black_lower_left() {
        let b = Chessboard::new([3, 2], 0.01, [0.0, 0.0]).unwrap();
        let n = b.texels_per_square as usize;
        let (w, h) = (6 * n, 5 * n);
        let mut out = vec![0f32; w * h];
        // One square of white floor on the left and below.
        b.read_texels(-(n as i64), -(n as i64), w, h, &mut out)
            .unwrap();
        let at = |sx: usize, sy: usize| out[(sy * n + n / 2) * w + sx * n + n / 2];
        assert_eq!(at(0, 0), b.white);
        assert_eq!(at(1, 1), b.black);
        assert_eq!(at(2, 1), b.white);
        assert_eq!(at(2, 2), b.black);
        assert_eq!(at(4, 3), b.white);
        assert_eq!(at(4, 2), b.black);
        assert_eq!(at(5, 3), b.white);
        assert_eq!(at(4, 4), b.white);
        assert_eq!(b.corner(0, 0), [0.01, 0.01]);
        assert_eq!(b.inner_corners().len(), 6);
        assert!(Chessboard::new([1, 5], 0.01, [0.0, 0.0]).is_err());
        assert!(Chessboard::new([9, 6], f64::NAN, [0.0, 0.0]).is_err());
    }
}
