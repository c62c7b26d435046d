//! The camera: which floor point each pixel sees.
//!
//! The **ideal** camera (docs/ARCHITECTURE.md, "Pixels and the ideal camera") looks straight
//! down with no lens distortion: pixel `(u, v)` sees the floor offset `s [u - c_u, -(v - c_v)]`
//! from the image centre `c`, with `s` metres per pixel. A **real** camera adds pinhole
//! intrinsics (`fx, fy, cx, cy`), OpenCV's lens distortion (`k1, k2, p1, p2, k3`) and its
//! mount: the height of the centre of projection above the floor and the roll and pitch of the
//! optical axis away from the floor normal.
//!
//! Offsets are in the camera's floor frame: `+x` along the image's `+u` axis, `+y` against
//! its `+v` axis, metres, from the **nadir**, the floor point straight below the centre of
//! projection (for the ideal camera, the floor point under the image centre). The nadir, not
//! the point under the optical axis, is the camera's position on the floor: a tilt of the
//! camera moves where the axis meets the floor (by `h tan(tilt)`, millimetres) but not where
//! the camera is. Likewise the yaw is that of the level frame (the camera frame with roll and
//! pitch removed), so a tilt does not turn the pose.

use core::fmt;

use crate::Pose2;

/// The fraction of a query's footprint a map image must cover to count as a relevant answer
/// ([`Camera::is_relevant`]).
pub const RELEVANT_OVERLAP: f64 = 0.5;
/// OpenCV's pinhole intrinsics and lens distortion (`k1, k2, p1, p2, k3`), pixels. With the
/// `serde` feature the distortion terms default to 0 when absent.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Lens {
    /// Focal length along `u`, pixels.
    pub fx: f64,
    /// Focal length along `v`, pixels.
    pub fy: f64,
    /// Principal point `u`, pixels.
    pub cx: f64,
    /// Principal point `v`, pixels.
    pub cy: f64,
    /// Radial distortion, `r^2` term.
    #[cfg_attr(feature = "serde", serde(default))]
    pub k1: f64,
    /// Radial distortion, `r^4` term.
    #[cfg_attr(feature = "serde", serde(default))]
    pub k2: f64,
    /// Tangential distortion.
    #[cfg_attr(feature = "serde", serde(default))]
    pub p1: f64,
    /// Tangential distortion.
    #[cfg_attr(feature = "serde", serde(default))]
    pub p2: f64,
    /// Radial distortion, `r^6` term.
    #[cfg_attr(feature = "serde", serde(default))]
    pub k3: f64,
}

impl Lens {
    /// A distortion-free pinhole lens.
    pub const fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            fx,
            fy,
            cx,
            cy,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        }
    }

    /// Distorts normalised image coordinates (OpenCV's model).
    pub fn distort(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        [
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        ]
    }

    /// Undoes [`distort`](Self::distort) by Newton's method on the 2 x 2 Jacobian; `None` if
    /// it does not converge to 1e-12 within 20 steps, or converges beyond the radius where
    /// the radial distortion folds back on itself (outside the lens's usable field, where a
    /// distorted point has a second, false preimage).
    pub fn undistort(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        let p = self.undistort_newton(d)?;
        let r2 = p[0] * p[0] + p[1] * p[1];
        // d(r radial(r)) / dr: positive inside the usable field.
        let slope = 1.0 + r2 * (3.0 * self.k1 + r2 * (5.0 * self.k2 + r2 * 7.0 * self.k3));
        (slope > 0.0).then_some(p)
    }

    fn undistort_newton(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        if !(d[0].is_finite() && d[1].is_finite()) {
            return None;
        }
        let mut p = d;
        for _ in 0..20 {
            let f = self.distort(p);
            let e = [f[0] - d[0], f[1] - d[1]];
            if e[0] * e[0] + e[1] * e[1] < 1e-24 {
                return Some(p);
            }
            let j = self.jacobian(p);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(det.is_finite() && libm::fabs(det) > 1e-12) {
                return None;
            }
            p[0] -= (j[1][1] * e[0] - j[0][1] * e[1]) / det;
            p[1] -= (-j[1][0] * e[0] + j[0][0] * e[1]) / det;
        }
        let f = self.distort(p);
        let e = [f[0] - d[0], f[1] - d[1]];
        (e[0] * e[0] + e[1] * e[1] < 1e-20).then_some(p)
    }

    /// The Jacobian of [`distort`](Self::distort) at `p`.
    fn jacobian(&self, [x, y]: [f64; 2]) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r2)
        let dr = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        [
            [
                radial + 2.0 * x * x * dr + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
                2.0 * x * y * dr + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            ],
            [
                2.0 * x * y * dr + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
                radial + 2.0 * y * y * dr + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
            ],
        ]
    }

    fn is_finite(&self) -> bool {
        [
            self.fx, self.fy, self.cx, self.cy, self.k1, self.k2, self.p1, self.p2, self.k3,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// Where the camera sits: height of the centre of projection above the floor, and the tilt
/// of the optical axis (roll about the image's `u` axis, then pitch about its `v` axis).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Mount {
    /// Metres.
    pub height: f64,
    /// Radians.
    pub roll: f64,
    /// Radians.
    pub pitch: f64,
}

/// What is wrong with a camera description.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CameraError {
    /// Width or height is zero.
    EmptyImage,
    /// The scale is not finite and positive.
    BadScale,
    /// A lens parameter is not finite, or a focal length is not positive.
    BadLens,
    /// The height is not finite and positive, or a tilt is not finite or 45 degrees or more.
    BadMount,
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::EmptyImage => "camera width and height must be at least 1 px",
            Self::BadScale => "metres per pixel must be finite and > 0",
            Self::BadLens => "lens: fx, fy must be finite and > 0, every other value finite",
            Self::BadMount => {
                "mount: height must be finite and > 0, roll and pitch finite and below 45 degrees"
            }
        })
    }
}

impl core::error::Error for CameraError {}

/// A camera: image size, scale, and optionally a lens and a mount (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Metres on the floor per pixel at the image centre (for a real camera, `height / fx`).
    pub metres_per_pixel: f64,
    /// The lens and the mount of a real camera; `None` for the ideal one.
    pub optics: Option<(Lens, Mount)>,
}

impl Camera {
    /// The ideal camera.
    pub const fn ideal(width: u32, height: u32, metres_per_pixel: f64) -> Self {
        Self {
            width,
            height,
            metres_per_pixel,
            optics: None,
        }
    }

    /// A real camera; its scale is `mount.height / lens.fx`.
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn real(width: u32, height: u32, lens: Lens, mount: Mount) -> Result<Self, CameraError> {
        let camera = Self {
            width,
            height,
            metres_per_pixel: mount.height / lens.fx,
            optics: Some((lens, mount)),
        };
        camera.validate()?;
        Ok(camera)
    }

    /// Checks every field.
    ///
    /// # Errors
    /// The first [`CameraError`] that applies.
    pub fn validate(&self) -> Result<(), CameraError> {
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::EmptyImage);
        }
        if let Some((lens, mount)) = &self.optics {
            if !(lens.is_finite() && lens.fx > 0.0 && lens.fy > 0.0) {
                return Err(CameraError::BadLens);
            }
            let limit = core::f64::consts::FRAC_PI_4;
            let ok = mount.height.is_finite()
                && mount.height > 0.0
                && libm::fabs(mount.roll) < limit
                && libm::fabs(mount.pitch) < limit;
            if !ok {
                return Err(CameraError::BadMount);
            }
        }
        if !(self.metres_per_pixel.is_finite() && self.metres_per_pixel > 0.0) {
            return Err(CameraError::BadScale);
        }
        Ok(())
    }

    /// The image centre `((W-1)/2, (H-1)/2)`, pixels.
    pub fn centre(&self) -> [f64; 2] {
        [
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
        ]
    }

    /// The floor offset (metres, camera floor frame, from the nadir) that pixel `(u, v)` sees;
    /// `None` where the lens model does not invert or the ray misses the floor.
    pub fn pixel_to_floor(&self, [u, v]: [f64; 2]) -> Option<[f64; 2]> {
        let Some((lens, mount)) = &self.optics else {
            let [cu, cv] = self.centre();
            let s = self.metres_per_pixel;
            return Some([s * (u - cu), -s * (v - cv)]);
        };
        let [x, y] = lens.undistort([(u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy])?;
        // The ray in the level frame (z straight down to the floor, x along +u, y along +v).
        let d = tilt(mount, [x, y, 1.0]);
        if d[2] <= 1e-9 {
            return None;
        }
        let t = mount.height / d[2];
        Some([t * d[0], -(t * d[1])])
    }

    /// The pixel that sees floor offset `p` (inverse of [`pixel_to_floor`](Self::pixel_to_floor));
    /// `None` for a point behind the camera.
    pub fn floor_to_pixel(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let Some((lens, mount)) = &self.optics else {
            let [cu, cv] = self.centre();
            let s = self.metres_per_pixel;
            return Some([cu + p[0] / s, cv - p[1] / s]);
        };
        let r = untilt(mount, [p[0], -p[1], mount.height]);
        if r[2] <= 1e-12 {
            return None;
        }
        let [x, y] = lens.distort([r[0] / r[2], r[1] / r[2]]);
        Some([lens.cx + lens.fx * x, lens.cy + lens.fy * y])
    }
}

impl Camera {
    /// Where pixel `uv` of a frame taken at camera pose `pose` lies on the floor, in the frame
    /// `pose` is in: [`pixel_to_floor`](Self::pixel_to_floor) carried by the pose. For the
    /// ideal camera `t + R(yaw) s [u - c_u, -(v - c_v)]`.
    pub fn pixel_to_world(&self, pose: &Pose2, uv: [f64; 2]) -> Option<[f64; 2]> {
        self.pixel_to_floor(uv).map(|p| pose.transform_point(p))
    }

    /// The pixel of a frame at `pose` that shows world point `p` (the inverse of
    /// [`pixel_to_world`](Self::pixel_to_world)); `None` as
    /// [`floor_to_pixel`](Self::floor_to_pixel).
    pub fn world_to_pixel(&self, pose: &Pose2, p: [f64; 2]) -> Option<[f64; 2]> {
        let (s, c) = libm::sincos(pose.yaw);
        let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
        self.floor_to_pixel([c * dx + s * dy, -s * dx + c * dy])
    }

    /// Where the ideal camera of the same size and scale, level at the nadir, would see what
    /// pixel `(u, v)` sees: the pixel position with the lens and the tilt taken out, so that
    /// every later stage can treat the frame as ideal. The identity for the ideal camera;
    /// `None` where [`pixel_to_floor`](Self::pixel_to_floor) is.
    pub fn rectify(&self, uv: [f64; 2]) -> Option<[f64; 2]> {
        if self.optics.is_none() {
            return Some(uv);
        }
        self.rectify_to(self.metres_per_pixel, uv)
    }

    /// As [`rectify`](Self::rectify), into an ideal camera of the same size at another scale
    /// (a map's, when this camera's differs from it by a few per cent).
    pub fn rectify_to(&self, metres_per_pixel: f64, uv: [f64; 2]) -> Option<[f64; 2]> {
        let p = self.pixel_to_floor(uv)?;
        Camera::ideal(self.width, self.height, metres_per_pixel).floor_to_pixel(p)
    }

    /// The paper's camera: 808 x 608 px at 0.135 mm per pixel, ideal.
    pub const PAPER: Self = Self::ideal(808, 608, 0.135e-3);

    /// Half the paper's resolution over the same footprint: 404 x 304 px at 0.27 mm per
    /// pixel, ideal.
    pub const HALF: Self = Self::ideal(404, 304, 0.27e-3);

    /// The footprint on the floor at the camera's scale, `(width, height)` in metres.
    pub fn footprint(&self) -> [f64; 2] {
        [
            f64::from(self.width) * self.metres_per_pixel,
            f64::from(self.height) * self.metres_per_pixel,
        ]
    }

    /// The corners of the footprint of the ideal camera of this size and scale at `pose`,
    /// counter-clockwise, in `pose`'s frame (pixel squares span `-0.5 .. W - 0.5`). This is
    /// the footprint a map image covers: the map's keypoints are in the ideal camera.
    pub fn footprint_corners(&self, pose: &Pose2) -> [[f64; 2]; 4] {
        let ideal = Self::ideal(self.width, self.height, self.metres_per_pixel);
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        let [cu, cv] = ideal.centre();
        let s = self.metres_per_pixel;
        // +v is -y, so this order is counter-clockwise.
        [
            [-0.5, h - 0.5],
            [w - 0.5, h - 0.5],
            [w - 0.5, -0.5],
            [-0.5, -0.5],
        ]
        .map(|[u, v]| pose.transform_point([s * (u - cu), -s * (v - cv)]))
    }

    /// Whether the map image at `map` is a relevant answer for the query at `query`: it
    /// covers at least [`RELEVANT_OVERLAP`] of the query's footprint (the retrieval relevance
    /// of docs/ARCHITECTURE.md, "Retrieval", that every recall figure uses).
    pub fn is_relevant(&self, query: &Pose2, map: &Pose2) -> bool {
        self.overlap(query, map) >= RELEVANT_OVERLAP
    }

    /// The fraction of the footprint at `a` that the footprint at `b` also covers, in
    /// `[0, 1]`, exact (the two rectangles of [`footprint_corners`](Self::footprint_corners)
    /// clipped against each other).
    pub fn overlap(&self, a: &Pose2, b: &Pose2) -> f64 {
        let [fw, fh] = self.footprint();
        let (dx, dy) = (a.x - b.x, a.y - b.y);
        if dx * dx + dy * dy >= fw * fw + fh * fh || fw * fh <= 0.0 {
            return 0.0;
        }
        let clip = self.footprint_corners(b);
        // Sutherland-Hodgman: a convex polygon clipped by each edge of a convex one stays
        // convex and gains at most one vertex per edge, so 4 + 4 vertices bound it.
        let mut poly = [[0.0; 2]; 8];
        poly[..4].copy_from_slice(&self.footprint_corners(a));
        let mut len = 4;
        for i in 0..4 {
            let (e0, e1) = (clip[i], clip[(i + 1) % 4]);
            let side =
                |p: [f64; 2]| (e1[0] - e0[0]) * (p[1] - e0[1]) - (e1[1] - e0[1]) * (p[0] - e0[0]);
            let input = poly;
            let mut out = 0;
            for j in 0..len {
                let cur = input[j];
                let prev = input[(j + len - 1) % len];
                let (sc, sp) = (side(cur), side(prev));
                if (sc >= 0.0) != (sp >= 0.0) && out < poly.len() {
                    let t = sp / (sp - sc);
                    poly[out] = [
                        prev[0] + t * (cur[0] - prev[0]),
                        prev[1] + t * (cur[1] - prev[1]),
                    ];
                    out += 1;
                }
                if sc >= 0.0 && out < poly.len() {
                    poly[out] = cur;
                    out += 1;
                }
            }
            len = out;
            if len == 0 {
                return 0.0;
            }
        }
        let twice_area: f64 = (0..len)
            .map(|i| {
                let (p, q) = (poly[i], poly[(i + 1) % len]);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum();
        (0.5 * twice_area / (fw * fh)).clamp(0.0, 1.0)
    }

    /// Whether `uv` lies inside the image, `[0, W - 1] x [0, H - 1]`.
    pub fn contains(&self, uv: [f64; 2]) -> bool {
        uv[0] >= 0.0
            && uv[1] >= 0.0
            && uv[0] <= f64::from(self.width) - 1.0
            && uv[1] <= f64::from(self.height) - 1.0
    }
}

/// `R_pitch R_roll r`: camera frame to level frame.
fn tilt(mount: &Mount, r: [f64; 3]) -> [f64; 3] {
    let (sr, cr) = libm::sincos(mount.roll);
    let (sp, cp) = libm::sincos(mount.pitch);
    // Roll about x.
    let a = [r[0], cr * r[1] - sr * r[2], sr * r[1] + cr * r[2]];
    // Pitch about y.
    [cp * a[0] + sp * a[2], a[1], -sp * a[0] + cp * a[2]]
}

/// The inverse of [`tilt`].
fn untilt(mount: &Mount, d: [f64; 3]) -> [f64; 3] {
    let (sr, cr) = libm::sincos(mount.roll);
    let (sp, cp) = libm::sincos(mount.pitch);
    let a = [cp * d[0] - sp * d[2], d[1], sp * d[0] + cp * d[2]];
    [a[0], cr * a[1] + sr * a[2], -sr * a[1] + cr * a[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The half preset's footprint seen through a 1.2 x width focal length.
    fn real(k1: f64, roll: f64, pitch: f64) -> Camera {
        let lens = Lens {
            k1,
            k2: 0.01,
            p1: 2e-4,
            p2: -1e-4,
            k3: 0.0,
            ..Lens::pinhole(485.0, 485.0, 201.5, 151.5)
        };
        Camera::real(
            404,
            304,
            lens,
            Mount {
                height: 485.0 * 0.27e-3,
                roll,
                pitch,
            },
        )
        .unwrap()
    }

    #[test]
    fn the_ideal_camera_is_designs_formula() {
        let c = Camera::ideal(404, 304, 0.27e-3);
        let p = c.pixel_to_floor([10.0, 300.0]).unwrap();
        assert_eq!(p, [0.27e-3 * (10.0 - 201.5), -0.27e-3 * (300.0 - 151.5)]);
        assert_eq!(c.floor_to_pixel(p).unwrap(), [10.0, 300.0]);
    }

    #[test]
    fn a_level_pinhole_at_the_centre_is_the_ideal_camera() {
        let c = Camera::real(
            404,
            304,
            Lens::pinhole(485.0, 485.0, 201.5, 151.5),
            Mount {
                height: 485.0 * 0.27e-3,
                roll: 0.0,
                pitch: 0.0,
            },
        )
        .unwrap();
        let ideal = Camera::ideal(404, 304, c.metres_per_pixel);
        for uv in [[0.0, 0.0], [403.0, 303.0], [17.25, 250.5]] {
            let (a, b) = (
                c.pixel_to_floor(uv).unwrap(),
                ideal.pixel_to_floor(uv).unwrap(),
            );
            assert!((a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15);
        }
    }

    #[test]
    fn pixels_round_trip_through_the_floor_with_distortion_and_tilt() {
        for (k1, roll, pitch) in [
            (0.04, 0.026, -0.02),
            (-0.04, -0.026, 0.026),
            (0.0, 0.0, 0.0),
        ] {
            let c = real(k1, roll, pitch);
            for u in (0..404).step_by(31) {
                for v in (0..304).step_by(29) {
                    let uv = [f64::from(u), f64::from(v)];
                    let p = c.pixel_to_floor(uv).unwrap();
                    let back = c.floor_to_pixel(p).unwrap();
                    assert!((back[0] - uv[0]).abs() < 1e-8 && (back[1] - uv[1]).abs() < 1e-8);
                }
            }
        }
    }

    #[test]
    fn tilt_moves_the_axis_point_but_not_the_nadir() {
        let pitch = 1.5f64.to_radians();
        let c = real(0.0, 0.0, pitch);
        // The optical axis meets the floor h tan(pitch) ahead of the nadir, which the camera
        // sees fx tan(pitch) pixels from the principal point.
        let axis = c.pixel_to_floor([201.5, 151.5]).unwrap();
        let h = 485.0 * 0.27e-3;
        assert!((axis[0] - h * pitch.tan()).abs() < 1e-6, "{axis:?}");
        let nadir = c.floor_to_pixel([0.0, 0.0]).unwrap();
        assert!(
            (nadir[0] - (201.5 - 485.0 * pitch.tan())).abs() < 0.2,
            "{nadir:?}"
        );
    }

    #[test]
    fn world_frame_convention() {
        let cam = Camera::ideal(5, 3, 0.5);
        assert_eq!(cam.centre(), [2.0, 1.0]);
        // Yaw 0: +u is +x, +v is -y.
        let p = Pose2::new(10.0, 20.0, 0.0);
        assert_eq!(cam.pixel_to_world(&p, [2.0, 1.0]), Some([10.0, 20.0]));
        assert_eq!(cam.pixel_to_world(&p, [4.0, 1.0]), Some([11.0, 20.0]));
        assert_eq!(cam.pixel_to_world(&p, [2.0, 0.0]), Some([10.0, 20.5]));
        // Yaw pi/2: +u points to +y.
        let q = Pose2::new(0.0, 0.0, core::f64::consts::FRAC_PI_2);
        let w = cam.pixel_to_world(&q, [4.0, 1.0]).unwrap();
        assert!(w[0].abs() < 1e-12 && (w[1] - 1.0).abs() < 1e-12);
        let back = cam.world_to_pixel(&q, w).unwrap();
        assert!((back[0] - 4.0).abs() < 1e-12 && (back[1] - 1.0).abs() < 1e-12);
        // Through a lens and a tilt too.
        let real = real(0.04, 0.01, -0.02);
        let pose = Pose2::new(0.3, -0.2, 2.0);
        let w = real.pixel_to_world(&pose, [17.0, 250.0]).unwrap();
        let back = real.world_to_pixel(&pose, w).unwrap();
        assert!((back[0] - 17.0).abs() < 1e-8 && (back[1] - 250.0).abs() < 1e-8);
    }

    #[test]
    fn bad_descriptions_are_refused() {
        let lens = Lens::pinhole(485.0, 485.0, 201.5, 151.5);
        let mount = Mount {
            height: 0.13,
            roll: 0.0,
            pitch: 0.0,
        };
        assert_eq!(
            Camera::ideal(0, 10, 1e-4).validate(),
            Err(CameraError::EmptyImage)
        );
        assert_eq!(
            Camera::ideal(10, 10, f64::NAN).validate(),
            Err(CameraError::BadScale)
        );
        let bad_lens = Lens { fx: -1.0, ..lens };
        assert_eq!(
            Camera::real(10, 10, bad_lens, mount),
            Err(CameraError::BadLens)
        );
        let tilted = Mount {
            pitch: 1.0,
            ..mount
        };
        assert_eq!(
            Camera::real(10, 10, lens, tilted),
            Err(CameraError::BadMount)
        );
        // Barrel distortion so strong that no ray lands this far out.
        assert_eq!(Lens { k1: -1.0, ..lens }.undistort([3.0, 3.0]), None);
    }

    #[test]
    fn pixel_convention_matches_design() {
        let cam = Camera::ideal(5, 3, 0.001);
        // Yaw 0: +u is +x, +v is -y; the centre pixel (2, 1) is at the pose.
        let pose = Pose2::new(1.0, 2.0, 0.0);
        assert_eq!(cam.pixel_to_world(&pose, [2.0, 1.0]).unwrap(), [1.0, 2.0]);
        let p = cam.pixel_to_world(&pose, [4.0, 2.0]).unwrap();
        assert!((p[0] - 1.002).abs() < 1e-12 && (p[1] - 1.999).abs() < 1e-12);
        // Yaw 90 degrees: +u points to +y.
        let pose = Pose2::new(0.0, 0.0, core::f64::consts::FRAC_PI_2);
        let p = cam.pixel_to_world(&pose, [3.0, 1.0]).unwrap();
        assert!(p[0].abs() < 1e-12 && (p[1] - 0.001).abs() < 1e-12);
        let back = cam.world_to_pixel(&pose, p).unwrap();
        assert!((back[0] - 3.0).abs() < 1e-9 && (back[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn overlap_of_shifted_and_rotated_footprints() {
        let cam = Camera::HALF;
        let [fw, fh] = cam.footprint();
        let a = Pose2::new(0.3, 0.2, 0.4);
        assert!((cam.overlap(&a, &a) - 1.0).abs() < 1e-12);
        // Shifted by a quarter of the width along the image's +u axis: three quarters seen.
        let (s, c) = a.yaw.sin_cos();
        let b = Pose2::new(a.x + 0.25 * fw * c, a.y + 0.25 * fw * s, a.yaw);
        assert!(
            (cam.overlap(&a, &b) - 0.75).abs() < 1e-9,
            "{}",
            cam.overlap(&a, &b)
        );
        // Far apart: nothing.
        assert_eq!(cam.overlap(&a, &Pose2::new(a.x + 2.0 * fw, a.y, 0.0)), 0.0);
        // Same centre, rotated by 90 degrees: the central fh x fh square of a (fh < fw).
        let r = Pose2::new(a.x, a.y, a.yaw + core::f64::consts::FRAC_PI_2);
        let expect = fh * fh / (fw * fh);
        assert!((cam.overlap(&a, &r) - expect).abs() < 1e-9);
        // Against a dense point count at a random-ish pose.
        let q = Pose2::new(a.x + 0.3 * fw, a.y - 0.2 * fh, a.yaw + 0.7);
        let n = 400;
        let mut inside = 0;
        for i in 0..n {
            for j in 0..n {
                let u = (f64::from(i) + 0.5) / f64::from(n) * f64::from(cam.width) - 0.5;
                let v = (f64::from(j) + 0.5) / f64::from(n) * f64::from(cam.height) - 0.5;
                let [pu, pv] = cam
                    .world_to_pixel(&q, cam.pixel_to_world(&a, [u, v]).unwrap())
                    .unwrap();
                if (-0.5..f64::from(cam.width) - 0.5).contains(&pu)
                    && (-0.5..f64::from(cam.height) - 0.5).contains(&pv)
                {
                    inside += 1;
                }
            }
        }
        let counted = f64::from(inside) / f64::from(n * n);
        assert!(
            (cam.overlap(&a, &q) - counted).abs() < 0.01,
            "{} vs {counted}",
            cam.overlap(&a, &q)
        );
    }
}
