//! Planar poses and the camera model of DESIGN.md.
pub use floor_graph::{Pose2, wrap_angle};
/// The camera of a dataset: image size and scale on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Metres on the floor per pixel.
    pub meters_per_pixel: f64,
}

impl CameraModel {
    /// The paper's camera: 808 x 608 px at 0.135 mm per pixel.
    pub const PAPER: Self = Self {
        width: 808,
        height: 608,
        meters_per_pixel: 0.135e-3,
    };

    /// Half the paper's resolution over the same footprint: 404 x 304 px at 0.27 mm per pixel.
    pub const HALF: Self = Self {
        width: 404,
        height: 304,
        meters_per_pixel: 0.27e-3,
    };

    /// The image centre `((W-1)/2, (H-1)/2)`, pixels.
    pub fn centre(&self) -> [f64; 2] {
        [
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
        ]
    }

    /// The footprint on the floor, `(width, height)` in metres.
    pub fn footprint(&self) -> [f64; 2] {
        [
            f64::from(self.width) * self.meters_per_pixel,
            f64::from(self.height) * self.meters_per_pixel,
        ]
    }

    /// Where pixel `(u, v)` lies on the floor for a camera at `pose`:
    /// `p = t + R(yaw) * s * [u - c_u, -(v - c_v)]^T`.
    pub fn pixel_to_floor(&self, pose: &Pose2, u: f64, v: f64) -> [f64; 2] {
        let [cu, cv] = self.centre();
        let s = self.meters_per_pixel;
        pose.transform_point([s * (u - cu), -s * (v - cv)])
    }

    /// The pixel `(u, v)` that sees floor point `p` from a camera at `pose` (inverse of
    /// [`pixel_to_floor`](Self::pixel_to_floor)).
    pub fn floor_to_pixel(&self, pose: &Pose2, p: [f64; 2]) -> [f64; 2] {
        let [cu, cv] = self.centre();
        let s = self.meters_per_pixel;
        let q = pose.inverse().transform_point(p);
        [cu + q[0] / s, cv - q[1] / s]
    }

    /// The footprint's corners on the floor for a camera at `pose`, counter-clockwise.
    pub fn footprint_corners(&self, pose: &Pose2) -> [[f64; 2]; 4] {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        // Pixel squares span -0.5 .. W - 0.5; +v is -y, so this order is counter-clockwise.
        [
            self.pixel_to_floor(pose, -0.5, h - 0.5),
            self.pixel_to_floor(pose, w - 0.5, h - 0.5),
            self.pixel_to_floor(pose, w - 0.5, -0.5),
            self.pixel_to_floor(pose, -0.5, -0.5),
        ]
    }

    /// The fraction of the footprint of a camera at `a` that a camera at `b` also sees, in
    /// `[0, 1]` (exact: the two rectangles are clipped against each other). DESIGN.md's
    /// retrieval relevance is `overlap(query, map image) >= 0.5`.
    pub fn overlap(&self, a: &Pose2, b: &Pose2) -> f64 {
        let pa = self.footprint_corners(a);
        let [fw, fh] = self.footprint();
        let (dx, dy) = (a.x - b.x, a.y - b.y);
        if dx * dx + dy * dy >= fw * fw + fh * fh || fw * fh <= 0.0 {
            return 0.0;
        }
        let clip = self.footprint_corners(b);
        // Sutherland-Hodgman: a convex polygon clipped by each edge of a convex one stays
        // convex and has at most 4 + 4 vertices.
        let mut poly: Vec<[f64; 2]> = pa.to_vec();
        for i in 0..4 {
            let (e0, e1) = (clip[i], clip[(i + 1) % 4]);
            let side =
                |p: [f64; 2]| (e1[0] - e0[0]) * (p[1] - e0[1]) - (e1[1] - e0[1]) * (p[0] - e0[0]);
            let input = std::mem::take(&mut poly);
            for (j, &cur) in input.iter().enumerate() {
                let prev = input[(j + input.len() - 1) % input.len()];
                let (sc, sp) = (side(cur), side(prev));
                if (sc >= 0.0) != (sp >= 0.0) {
                    let t = sp / (sp - sc);
                    poly.push([
                        prev[0] + t * (cur[0] - prev[0]),
                        prev[1] + t * (cur[1] - prev[1]),
                    ]);
                }
                if sc >= 0.0 {
                    poly.push(cur);
                }
            }
            if poly.is_empty() {
                return 0.0;
            }
        }
        let twice_area: f64 = (0..poly.len())
            .map(|i| {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum();
        (0.5 * twice_area / (fw * fh)).clamp(0.0, 1.0)
    }

    /// Checks that the sizes are positive and the scale is finite and positive.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`](crate::Error::InvalidArgument) naming the bad field.
    pub fn validate(&self) -> Result<(), crate::Error> {
        if self.width == 0 || self.height == 0 {
            return Err(crate::Error::invalid(
                "camera width and height must be at least 1 px",
            ));
        }
        if !(self.meters_per_pixel.is_finite() && self.meters_per_pixel > 0.0) {
            return Err(crate::Error::invalid(
                "camera meters_per_pixel must be finite and > 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), -PI);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn compose_inverse_is_identity() {
        let p = Pose2::new(0.3, -1.2, 2.9);
        let q = p.compose(&p.inverse());
        assert!(q.x.abs() < 1e-12 && q.y.abs() < 1e-12 && q.yaw.abs() < 1e-12);
    }

    #[test]
    fn pixel_convention_matches_design() {
        let cam = CameraModel {
            width: 5,
            height: 3,
            meters_per_pixel: 0.001,
        };
        // Yaw 0: +u is +x, +v is -y; the centre pixel (2, 1) is at the pose.
        let pose = Pose2::new(1.0, 2.0, 0.0);
        assert_eq!(cam.pixel_to_floor(&pose, 2.0, 1.0), [1.0, 2.0]);
        let p = cam.pixel_to_floor(&pose, 4.0, 2.0);
        assert!((p[0] - 1.002).abs() < 1e-12 && (p[1] - 1.999).abs() < 1e-12);
        // Yaw 90 degrees: +u points to +y.
        let pose = Pose2::new(0.0, 0.0, PI / 2.0);
        let p = cam.pixel_to_floor(&pose, 3.0, 1.0);
        assert!(p[0].abs() < 1e-12 && (p[1] - 0.001).abs() < 1e-12);
        let back = cam.floor_to_pixel(&pose, p);
        assert!((back[0] - 3.0).abs() < 1e-9 && (back[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn overlap_of_shifted_and_rotated_footprints() {
        let cam = CameraModel::HALF;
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
                let [pu, pv] = cam.floor_to_pixel(&q, cam.pixel_to_floor(&a, u, v));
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
