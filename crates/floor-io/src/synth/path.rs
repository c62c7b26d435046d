//! Where the camera goes: zig-zag mapping runs, random query poses, smooth trajectories.

use core::f64::consts::PI;

use rand_core::RngCore;

use crate::{Error, Pose2};

/// The paper's mapping density, images per square metre.
pub const PAPER_DENSITY: f64 = 2232.0;

/// An axis-aligned rectangle on the floor, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Area {
    /// Lower x.
    pub x0: f64,
    /// Lower y.
    pub y0: f64,
    /// Upper x.
    pub x1: f64,
    /// Upper y.
    pub y1: f64,
}

impl Area {
    /// The rectangle `[0, w] x [0, h]`.
    pub fn from_size(w: f64, h: f64) -> Self {
        Self {
            x0: 0.0,
            y0: 0.0,
            x1: w,
            y1: h,
        }
    }

    /// Width and height.
    pub fn size(&self) -> [f64; 2] {
        [self.x1 - self.x0, self.y1 - self.y0]
    }

    /// `[x0, y0, x1, y1]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.x0, self.y0, self.x1, self.y1]
    }

    fn validate(&self) -> Result<(), Error> {
        let ok = [self.x0, self.y0, self.x1, self.y1]
            .iter()
            .all(|v| v.is_finite())
            && self.x1 > self.x0
            && self.y1 > self.y0;
        if ok {
            Ok(())
        } else {
            Err(Error::invalid(
                "area must be finite with x1 > x0 and y1 > y0",
            ))
        }
    }
}

/// The grid spacing that gives `density` images per square metre.
pub fn spacing_for_density(density: f64) -> f64 {
    1.0 / density.sqrt()
}

/// A zig-zag (boustrophedon) mapping run: rows along x, `round(size / spacing)` cells per axis
/// (at least one), camera centres at the cell centres, so the grid fills the area exactly with
/// a spacing as close to `spacing` as fits. Yaw follows the direction of travel: 0 on even
/// rows, pi on odd rows.
///
/// # Errors
/// [`Error::InvalidArgument`] for a bad area or spacing, or more than 10^8 poses.
pub fn zigzag(area: &Area, spacing: f64) -> Result<Vec<Pose2>, Error> {
    area.validate()?;
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::invalid("spacing must be finite and > 0"));
    }
    let [w, h] = area.size();
    let nx = ((w / spacing).round() as usize).max(1);
    let ny = ((h / spacing).round() as usize).max(1);
    if nx.saturating_mul(ny) > 100_000_000 {
        return Err(Error::invalid("more than 10^8 mapping poses"));
    }
    let (dx, dy) = (w / nx as f64, h / ny as f64);
    let mut poses = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let y = area.y0 + (j as f64 + 0.5) * dy;
        for k in 0..nx {
            let (i, yaw) = if j % 2 == 0 {
                (k, 0.0)
            } else {
                (nx - 1 - k, PI)
            };
            poses.push(Pose2::new(area.x0 + (i as f64 + 0.5) * dx, y, yaw));
        }
    }
    Ok(poses)
}

fn unit(rng: &mut dyn RngCore) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `n` poses uniform in the area with yaw uniform in `[-pi, pi)` (kidnapped-robot queries).
///
/// # Errors
/// [`Error::InvalidArgument`] for a bad area.
pub fn random_poses(area: &Area, n: usize, rng: &mut dyn RngCore) -> Result<Vec<Pose2>, Error> {
    area.validate()?;
    Ok((0..n)
        .map(|_| {
            let x = area.x0 + unit(rng) * (area.x1 - area.x0);
            let y = area.y0 + unit(rng) * (area.y1 - area.y0);
            Pose2::new(x, y, -PI + 2.0 * PI * unit(rng))
        })
        .collect())
}

/// Timestamps `start + i / rate` for `n` frames.
pub fn timestamps(n: usize, rate_hz: f64, start: f64) -> Vec<f64> {
    (0..n).map(|i| start + i as f64 / rate_hz).collect()
}

fn catmull_rom(p: [[f64; 2]; 4], t: f64) -> [f64; 2] {
    let t2 = t * t;
    let t3 = t2 * t;
    let mut out = [0.0; 2];
    for (k, o) in out.iter_mut().enumerate() {
        *o = 0.5
            * (2.0 * p[1][k]
                + (-p[0][k] + p[2][k]) * t
                + (2.0 * p[0][k] - 5.0 * p[1][k] + 4.0 * p[2][k] - p[3][k]) * t2
                + (-p[0][k] + 3.0 * p[1][k] - 3.0 * p[2][k] + p[3][k]) * t3);
    }
    out
}

/// A smooth random drive through the area: a Catmull-Rom spline through random waypoints,
/// travelled at constant `speed` (m/s), sampled at `rate_hz` for `duration` seconds. Yaw is
/// the direction of travel. Returns `(timestamp, pose)` pairs starting at time 0. The spline
/// may bulge slightly past the area between waypoints, which are kept a tenth of the area
/// away from its edges.
///
/// # Errors
/// [`Error::InvalidArgument`] for a bad area, speed, rate or duration, or over 10^8 frames.
pub fn smooth_trajectory(
    area: &Area,
    duration: f64,
    rate_hz: f64,
    speed: f64,
    rng: &mut dyn RngCore,
) -> Result<Vec<(f64, Pose2)>, Error> {
    area.validate()?;
    for (name, v) in [("duration", duration), ("rate", rate_hz), ("speed", speed)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!("{name} must be finite and > 0")));
        }
    }
    let frames = (duration * rate_hz).floor() as usize + 1;
    if frames > 100_000_000 {
        return Err(Error::invalid("more than 10^8 trajectory frames"));
    }
    let [w, h] = area.size();
    let waypoint = |rng: &mut dyn RngCore| {
        [
            area.x0 + w * (0.1 + 0.8 * unit(rng)),
            area.y0 + h * (0.1 + 0.8 * unit(rng)),
        ]
    };
    let mut pts: Vec<[f64; 2]> = (0..4).map(|_| waypoint(rng)).collect();
    let mut out = Vec::with_capacity(frames);
    let step = speed / rate_hz;
    let mut seg = 0usize;
    let mut t = 0.0f64;
    let mut prev = catmull_rom([pts[0], pts[1], pts[2], pts[3]], 0.0);
    let mut travelled_to_next = 0.0f64;
    out.push((0.0, prev));
    // March along the spline in small parameter steps, emitting a frame every `step` metres.
    while out.len() < frames {
        while seg + 4 > pts.len() {
            pts.push(waypoint(rng));
        }
        t += 0.0005;
        if t >= 1.0 {
            t -= 1.0;
            seg += 1;
            continue;
        }
        let q = [pts[seg], pts[seg + 1], pts[seg + 2], pts[seg + 3]];
        let p = catmull_rom(q, t);
        let d = (p[0] - prev[0]).hypot(p[1] - prev[1]);
        travelled_to_next += d;
        prev = p;
        if travelled_to_next >= step {
            travelled_to_next -= step;
            out.push((0.0, p));
        }
    }
    // Headings from neighbouring samples (central differences), timestamps from the rate.
    let n = out.len();
    let pts: Vec<[f64; 2]> = out.iter().map(|o| o.1).collect();
    Ok((0..n)
        .map(|i| {
            let (a, b) = (pts[i.saturating_sub(1)], pts[(i + 1).min(n - 1)]);
            let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
            (i as f64 / rate_hz, Pose2::new(pts[i][0], pts[i][1], yaw))
        })
        .collect())
}
