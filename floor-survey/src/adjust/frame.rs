//! One frame's state in a Gauss-Newton step: its pose in pixels, its perturbation in scaled
//! variables, the floor point of a rectified point and the Jacobians of a correspondence.

use floor_graph::Pose2;

use super::Perturbation;

/// One internal unit of a perturbation variable moves a point this many pixels from the
/// centre by about a pixel (the variables are scaled so).
pub(super) const RHO: f64 = 100.0;

/// Internal (scaled) perturbation variables, in the order scale, perspective x and y,
/// stretch a and c; a freedom of `k` parameters estimates the first `k`.
pub(super) fn to_vars(p: &Perturbation) -> [f64; 5] {
    [
        p.scale * RHO,
        p.perspective[0] * RHO * RHO,
        p.perspective[1] * RHO * RHO,
        p.stretch[0] * RHO,
        p.stretch[1] * RHO,
    ]
}

pub(super) fn from_vars(v: &[f64; 5]) -> Perturbation {
    Perturbation {
        scale: v[0] / RHO,
        perspective: [v[1] / (RHO * RHO), v[2] / (RHO * RHO)],
        stretch: [v[3] / RHO, v[4] / RHO],
    }
}

/// Two residual rows of a frame's `B` variables.
pub(super) type Rows<const B: usize> = [[f64; B]; 2];

pub(super) fn perp(p: [f64; 2]) -> [f64; 2] {
    [-p[1], p[0]]
}

pub(super) fn rotate(yaw: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// Poses in pixel units: `(t / scale, yaw)`.
pub(super) fn to_px(p: &Pose2, scale: f64) -> [f64; 3] {
    [p.x / scale, p.y / scale, p.yaw]
}

/// One frame's state in a step: pose (pixels), rotation, perturbation.
#[derive(Clone, Copy)]
pub(super) struct FrameState {
    t: [f64; 2],
    sin_cos: (f64, f64),
    m: [[f64; 2]; 2],
    p: [f64; 2],
}

impl FrameState {
    pub(super) fn new(x: &[f64; 3], pert: &Perturbation) -> Self {
        Self {
            t: [x[0], x[1]],
            sin_cos: x[2].sin_cos(),
            m: pert.matrix(),
            p: pert.perspective,
        }
    }

    #[inline]
    fn rot(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.sin_cos;
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// The floor point (pixels, map frame) of rectified point `r`.
    #[inline]
    pub(super) fn point(&self, r: [f64; 2]) -> [f64; 2] {
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        let m = &self.m;
        let h = [
            (m[0][0] * r[0] + m[0][1] * r[1]) / d,
            (m[1][0] * r[0] + m[1][1] * r[1]) / d,
        ];
        let rh = self.rot(h);
        [rh[0] + self.t[0], rh[1] + self.t[1]]
    }

    /// The floor point of `r` and its Jacobian with respect to the frame's variables
    /// (`B - 3` perturbation variables, scaled as in [`to_vars`]).
    #[inline]
    pub(super) fn point_jacobian<const B: usize>(&self, r: [f64; 2]) -> ([f64; 2], [[f64; B]; 2]) {
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        let inv = 1.0 / d;
        let m = &self.m;
        let h = [
            (m[0][0] * r[0] + m[0][1] * r[1]) * inv,
            (m[1][0] * r[0] + m[1][1] * r[1]) * inv,
        ];
        let rh = self.rot(h);
        let mut j = [[0.0; B]; 2];
        j[0][0] = 1.0;
        j[1][1] = 1.0;
        j[0][2] = -rh[1];
        j[1][2] = rh[0];
        let mut col = |k: usize, v: [f64; 2]| {
            let rv = self.rot(v);
            j[0][k] = rv[0];
            j[1][k] = rv[1];
        };
        if B > 3 {
            let u = inv / RHO;
            col(3, [r[0] * u, r[1] * u]);
        }
        if B > 5 {
            let u = -inv / (RHO * RHO);
            col(4, [h[0] * r[0] * u, h[1] * r[0] * u]);
            col(5, [h[0] * r[1] * u, h[1] * r[1] * u]);
        }
        if B > 7 {
            let u = inv / RHO;
            col(6, [r[0] * u, -r[1] * u]);
            col(7, [r[1] * u, r[0] * u]);
        }
        ([rh[0] + self.t[0], rh[1] + self.t[1]], j)
    }

    /// The rectified point of this frame that sees floor point `f` (pixels, map frame):
    /// `h^-1(R^T (f - t))`, or `None` beyond the perspective's horizon.
    #[inline]
    pub(super) fn project(&self, f: [f64; 2]) -> Option<[f64; 2]> {
        let (s, c) = self.sin_cos;
        let z = [f[0] - self.t[0], f[1] - self.t[1]];
        let y = [c * z[0] + s * z[1], -s * z[0] + c * z[1]];
        let (r, _) = self.invert(y)?;
        Some(r)
    }

    /// `h^-1(y)` and `(M - y p^T)^-1`.
    #[inline]
    fn invert(&self, y: [f64; 2]) -> Option<([f64; 2], [[f64; 2]; 2])> {
        let m = &self.m;
        let n = [
            [m[0][0] - y[0] * self.p[0], m[0][1] - y[0] * self.p[1]],
            [m[1][0] - y[1] * self.p[0], m[1][1] - y[1] * self.p[1]],
        ];
        let det = n[0][0] * n[1][1] - n[0][1] * n[1][0];
        if !det.is_finite() || det.abs() <= 1e-12 {
            return None;
        }
        let ni = [
            [n[1][1] / det, -n[0][1] / det],
            [-n[1][0] / det, n[0][0] / det],
        ];
        let r = [
            ni[0][0] * y[0] + ni[0][1] * y[1],
            ni[1][0] * y[0] + ni[1][1] * y[1],
        ];
        Some((r, ni))
    }

    /// The residual of observing floor point `f` (with Jacobian `jf`, 2 x B, with respect
    /// to the other frame's variables) at rectified point `b` of this frame, in this frame's
    /// rectified pixels: `e = h^-1(R^T (f - t)) - b`, its Jacobian with respect to the other
    /// frame (`K R^T jf`) and minus its Jacobian with respect to this frame (`K [R^T, perp(y),
    /// dh/dv]`, with `K` the inverse of `h`'s Jacobian at the projection).
    #[inline]
    pub(super) fn reprojection<const B: usize>(
        &self,
        f: [f64; 2],
        jf: &[[f64; B]; 2],
        b: [f64; 2],
    ) -> Option<([f64; 2], Rows<B>, Rows<B>)> {
        let (sn, c) = self.sin_cos;
        let z = [f[0] - self.t[0], f[1] - self.t[1]];
        let y = [c * z[0] + sn * z[1], -sn * z[0] + c * z[1]];
        let (r, ni) = self.invert(y)?;
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        if !d.is_finite() || d <= 0.1 {
            return None;
        }
        // K = D (M - y p^T)^-1; K R^T.
        let k = [[d * ni[0][0], d * ni[0][1]], [d * ni[1][0], d * ni[1][1]]];
        let krt = [
            [k[0][0] * c - k[0][1] * sn, k[0][0] * sn + k[0][1] * c],
            [k[1][0] * c - k[1][1] * sn, k[1][0] * sn + k[1][1] * c],
        ];
        let mut ji = [[0.0; B]; 2];
        for q in 0..B {
            let (a0, a1) = (jf[0][q], jf[1][q]);
            ji[0][q] = krt[0][0] * a0 + krt[0][1] * a1;
            ji[1][q] = krt[1][0] * a0 + krt[1][1] * a1;
        }
        // Columns of [R^T (as dt), perp(y) (as dyaw), dh/dv at r] before K.
        let mut jj = [[0.0; B]; 2];
        let mut col = |q: usize, v: [f64; 2]| {
            jj[0][q] = k[0][0] * v[0] + k[0][1] * v[1];
            jj[1][q] = k[1][0] * v[0] + k[1][1] * v[1];
        };
        col(0, [c, -sn]);
        col(1, [sn, c]);
        col(2, [-y[1], y[0]]);
        let inv = 1.0 / d;
        if B > 3 {
            let u = inv / RHO;
            col(3, [r[0] * u, r[1] * u]);
        }
        if B > 5 {
            let u = -inv / (RHO * RHO);
            col(4, [y[0] * r[0] * u, y[1] * r[0] * u]);
            col(5, [y[0] * r[1] * u, y[1] * r[1] * u]);
        }
        if B > 7 {
            let u = inv / RHO;
            col(6, [r[0] * u, -r[1] * u]);
            col(7, [r[1] * u, r[0] * u]);
        }
        Some(([r[0] - b[0], r[1] - b[1]], ji, jj))
    }
}
