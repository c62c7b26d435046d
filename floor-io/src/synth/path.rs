//! Where the camera goes: zig-zag mapping runs, random query poses, smooth trajectories.

use core::f64::consts::PI;

use floor_graph::random::unit_f64;
use rand_core::RngCore;

use crate::{DataError, Pose2, wrap_angle};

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

    fn validate(&self) -> Result<(), DataError> {
        let ok = [self.x0, self.y0, self.x1, self.y1]
            .iter()
            .all(|v| v.is_finite())
            && self.x1 > self.x0
            && self.y1 > self.y0;
        if ok {
            Ok(())
        } else {
            Err(DataError::invalid(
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
/// [`DataError::InvalidArgument`] for a bad area or spacing, or more than 10^8 poses.
pub fn zigzag(area: &Area, spacing: f64) -> Result<Vec<Pose2>, DataError> {
    let (nx, ny) = zigzag_grid(area, spacing)?;
    let [w, h] = area.size();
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

/// The number of poses [`zigzag`] gives, without making them.
///
/// # Errors
/// As [`zigzag`].
pub fn zigzag_len(area: &Area, spacing: f64) -> Result<usize, DataError> {
    zigzag_grid(area, spacing).map(|(nx, ny)| nx * ny)
}

fn zigzag_grid(area: &Area, spacing: f64) -> Result<(usize, usize), DataError> {
    area.validate()?;
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(DataError::invalid("spacing must be finite and > 0"));
    }
    let [w, h] = area.size();
    let nx = ((w / spacing).round() as usize).max(1);
    let ny = ((h / spacing).round() as usize).max(1);
    if nx.saturating_mul(ny) > 100_000_000 {
        return Err(DataError::invalid("more than 10^8 mapping poses"));
    }
    Ok((nx, ny))
}

/// `n` poses uniform in the area with yaw uniform in `[-pi, pi)` (kidnapped-robot queries).
///
/// # Errors
/// [`DataError::InvalidArgument`] for a bad area.
pub fn random_poses(area: &Area, n: usize, rng: &mut dyn RngCore) -> Result<Vec<Pose2>, DataError> {
    area.validate()?;
    Ok((0..n)
        .map(|_| {
            let x = area.x0 + unit_f64(rng) * (area.x1 - area.x0);
            let y = area.y0 + unit_f64(rng) * (area.y1 - area.y0);
            Pose2::new(x, y, -PI + 2.0 * PI * unit_f64(rng))
        })
        .collect())
}

/// The paper's test drive: the area crossed in a horizontal zig-zag of `lanes` lanes, then in
/// a vertical one, `n` frames evenly spaced along the whole polyline, yaw along the direction
/// of travel. Lanes sit at `(j + 0.3) / lanes` of the area's side, off the mapping grid's rows
/// and columns, so no frame is a map image.
///
/// # Errors
/// [`DataError::InvalidArgument`] for a bad area, `lanes == 0` or `n == 0`.
pub fn paper_test_drive(area: &Area, lanes: usize, n: usize) -> Result<Vec<Pose2>, DataError> {
    area.validate()?;
    if lanes == 0 || n == 0 {
        return Err(DataError::invalid(
            "the test drive needs at least one lane and one frame",
        ));
    }
    let [w, h] = area.size();
    let lane = |j: usize| (j as f64 + 0.3) / lanes as f64;
    // Corner points of the polyline: horizontal lanes along x, then vertical lanes along y.
    let mut corners = Vec::with_capacity(4 * lanes);
    for j in 0..lanes {
        let y = area.y0 + lane(j) * h;
        let (a, b) = if j % 2 == 0 {
            (area.x0, area.x1)
        } else {
            (area.x1, area.x0)
        };
        corners.push([a, y]);
        corners.push([b, y]);
    }
    for j in 0..lanes {
        let x = area.x0 + lane(j) * w;
        let (a, b) = if j % 2 == 0 {
            (area.y0, area.y1)
        } else {
            (area.y1, area.y0)
        };
        corners.push([x, a]);
        corners.push([x, b]);
    }
    let segments: Vec<([f64; 2], [f64; 2], f64)> = corners
        .windows(2)
        .map(|c| (c[0], c[1], (c[1][0] - c[0][0]).hypot(c[1][1] - c[0][1])))
        .filter(|&(_, _, len)| len > 0.0)
        .collect();
    let total: f64 = segments.iter().map(|s| s.2).sum();
    let mut poses = Vec::with_capacity(n);
    let (mut seg, mut start) = (0usize, 0.0f64);
    for i in 0..n {
        let s = if n == 1 {
            0.0
        } else {
            total * i as f64 / (n - 1) as f64
        };
        while seg + 1 < segments.len() && s > start + segments[seg].2 {
            start += segments[seg].2;
            seg += 1;
        }
        let (a, b, len) = segments[seg];
        let t = ((s - start) / len).clamp(0.0, 1.0);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        poses.push(Pose2::new(a[0] + t * dx, a[1] + t * dy, dy.atan2(dx)));
    }
    Ok(poses)
}

/// Timestamps `start + i / rate` for `n` frames.
pub fn timestamps(n: usize, rate_hz: f64, start: f64) -> Vec<f64> {
    (0..n).map(|i| start + i as f64 / rate_hz).collect()
}

/// A smooth random drive through the area at constant `speed` (m/s), sampled at `rate_hz`
/// for `duration` seconds, yaw = direction of travel. The turn rate is a random smooth
/// (Ornstein-Uhlenbeck) process, bounded so the turning radius never drops below
/// `min(0.05 m, a tenth of the area's smaller side)`; near the edges the drive steers back
/// towards the centre, so it may leave the area by about one turning diameter at most.
/// Returns `(timestamp, pose)` pairs starting at time 0.
///
/// # Errors
/// [`DataError::InvalidArgument`] for a bad area, speed, rate or duration, or over 10^8 frames.
pub fn smooth_trajectory(
    area: &Area,
    duration: f64,
    rate_hz: f64,
    speed: f64,
    rng: &mut dyn RngCore,
) -> Result<Vec<(f64, Pose2)>, DataError> {
    area.validate()?;
    for (name, v) in [("duration", duration), ("rate", rate_hz), ("speed", speed)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(DataError::invalid(format!("{name} must be finite and > 0")));
        }
    }
    let frames = (duration * rate_hz).floor() as usize + 1;
    if frames > 100_000_000 {
        return Err(DataError::invalid("more than 10^8 trajectory frames"));
    }
    let [w, h] = area.size();
    let r_min = (0.1 * w.min(h)).min(0.05);
    let omega_max = speed / r_min;
    let centre = [area.x0 + 0.5 * w, area.y0 + 0.5 * h];
    let inner = [0.3 * w, 0.3 * h];
    let mut x = area.x0 + w * (0.2 + 0.6 * unit_f64(rng));
    let mut y = area.y0 + h * (0.2 + 0.6 * unit_f64(rng));
    let mut yaw = -PI + 2.0 * PI * unit_f64(rng);
    let mut omega = 0.0f64;
    // Turn-rate process: correlation time 0.5 s, spread a third of the bound.
    let (tau, spread) = (0.5, omega_max / 3.0);
    const SUB: usize = 16;
    let dt = 1.0 / (rate_hz * SUB as f64);
    let mut out = Vec::with_capacity(frames);
    for i in 0..frames {
        out.push((i as f64 / rate_hz, Pose2::new(x, y, yaw)));
        for _ in 0..SUB {
            let kick =
                (-2.0 * (unit_f64(rng) + 1e-300).ln()).sqrt() * (2.0 * PI * unit_f64(rng)).cos();
            omega += -omega * dt / tau + spread * (2.0 * dt / tau).sqrt() * kick;
            let outside = (x - centre[0]).abs() > inner[0] || (y - centre[1]).abs() > inner[1];
            let turn = if outside {
                let to_centre = (centre[1] - y).atan2(centre[0] - x);
                let err = wrap_angle(to_centre - yaw);
                (4.0 * err * speed / r_min).clamp(-omega_max, omega_max)
            } else {
                omega
            };
            let turn = turn.clamp(-omega_max, omega_max);
            // Exact arc for this sub-step.
            let yaw1 = yaw + turn * dt;
            let mid = yaw + 0.5 * turn * dt;
            x += speed * dt * mid.cos();
            y += speed * dt * mid.sin();
            yaw = wrap_angle(yaw1);
        }
    }
    Ok(out)
}

/// How a survey drive moves: lane spacing, frame spacing, and the slow wobble of a real drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurveyDrive {
    /// Distance between neighbouring lanes, metres.
    pub lane: f64,
    /// Distance driven between frames, metres (on the lanes and in the turns).
    pub step: f64,
    /// Amplitude of the yaw wobble about the lane direction, radians.
    pub wobble: f64,
    /// Amplitude of the sideways wander about the lane's line, metres.
    pub wander: f64,
    /// Distance driven over one wobble period, metres.
    pub wobble_period: f64,
}

impl Default for SurveyDrive {
    /// Lanes 5 cm apart, a frame every centimetre, 1.5 degrees of yaw wobble and 1 mm of
    /// sideways wander over a 0.2 m period.
    fn default() -> Self {
        Self {
            lane: 0.05,
            step: 0.01,
            wobble: 1.5f64.to_radians(),
            wander: 1e-3,
            wobble_period: 0.2,
        }
    }
}

/// A lawn-mower survey drive over `area`: lanes along x, `drive.lane` apart from `y0` up to at
/// most `y1`, driven alternately towards +x and -x and joined by half-circle turns (radius
/// half the lane spacing, outside the area in x), a frame every `drive.step` metres of travel.
/// On the lanes the yaw follows the lane with a slow sinusoidal wobble and the path wanders
/// sideways a little; in the turns the yaw is the direction of travel. Returns each frame's
/// camera pose with the distance driven to it.
///
/// # Errors
/// [`DataError::InvalidArgument`] for a bad area or drive, or more than 10^8 frames.
pub fn survey(area: &Area, drive: &SurveyDrive) -> Result<Vec<(f64, Pose2)>, DataError> {
    area.validate()?;
    let positive = [drive.lane, drive.step, drive.wobble_period]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0);
    let non_negative = [drive.wobble, drive.wander]
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0);
    if !(positive && non_negative) {
        return Err(DataError::invalid(
            "survey lane, step and wobble period must be finite and > 0, wobble and wander >= 0",
        ));
    }
    let [w, h] = area.size();
    let lanes = (h / drive.lane).floor() as usize + 1;
    let per_lane = (w / drive.step).floor() as usize + 1;
    let r = 0.5 * drive.lane;
    // A turn of `intervals` steps of about `step` each, so `intervals - 1` frames inside it.
    let intervals = ((PI * r / drive.step).round() as usize).max(1);
    let per_turn = intervals - 1;
    if lanes.saturating_mul(per_lane + per_turn) > 100_000_000 {
        return Err(DataError::invalid("more than 10^8 survey frames"));
    }
    let phase = |s: f64| (2.0 * PI * s / drive.wobble_period).sin();
    let mut out = Vec::with_capacity(lanes * (per_lane + per_turn));
    let mut travelled = 0.0;
    for lane in 0..lanes {
        let y = area.y0 + lane as f64 * drive.lane;
        let forward = lane % 2 == 0;
        for k in 0..per_lane {
            if k > 0 {
                travelled += drive.step;
            }
            let along = k as f64 * drive.step;
            let x = if forward {
                area.x0 + along
            } else {
                area.x0 + (per_lane - 1) as f64 * drive.step - along
            };
            let heading = if forward { 0.0 } else { PI };
            let p = Pose2::new(
                x,
                y + drive.wander * phase(travelled + 0.37 * drive.wobble_period),
                wrap_angle(heading + drive.wobble * phase(travelled)),
            );
            out.push((travelled, p));
        }
        if lane + 1 == lanes {
            break;
        }
        // The half-circle turn to the next lane, between the lanes' end frames.
        let end_x = if forward {
            area.x0 + (per_lane - 1) as f64 * drive.step
        } else {
            area.x0
        };
        let centre = [end_x, y + r];
        let arc = PI * r / intervals as f64;
        for k in 1..=per_turn {
            let swept = PI * k as f64 / intervals as f64;
            // Forward lanes turn left (counter-clockwise), backward lanes turn right.
            let (phi, heading) = if forward {
                (-PI / 2.0 + swept, swept)
            } else {
                (-PI / 2.0 - swept, PI - swept)
            };
            travelled += arc;
            out.push((
                travelled,
                Pose2::new(
                    centre[0] + r * phi.cos(),
                    centre[1] + r * phi.sin(),
                    wrap_angle(heading),
                ),
            ));
        }
        travelled += arc;
    }
    Ok(out)
}

/// Noise of simulated wheel odometry, per frame-to-frame step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometryNoise {
    /// Relative error of the distance driven (wheel radius, slip), standard deviation.
    pub scale: f64,
    /// Sideways error, metres per step, standard deviation.
    pub lateral: f64,
    /// Yaw error, radians per step, standard deviation.
    pub yaw: f64,
}

impl Default for OdometryNoise {
    /// 1 % of the distance, 0.1 mm sideways and 0.1 degrees of yaw per step.
    fn default() -> Self {
        Self {
            scale: 0.01,
            lateral: 1e-4,
            yaw: 0.1f64.to_radians(),
        }
    }
}

fn gaussian(rng: &mut dyn RngCore) -> f64 {
    (-2.0 * (unit_f64(rng) + 1e-300).ln()).sqrt() * (2.0 * PI * unit_f64(rng)).cos()
}

/// Wheel odometry along `frames`: each step's true relative motion with seeded noise, chained
/// from the identity (the `odom` frame starts at the first frame), so the error grows along
/// the drive as a real robot's does.
pub fn wheel_odometry(
    frames: &[(f64, Pose2)],
    noise: &OdometryNoise,
    rng: &mut dyn RngCore,
) -> Vec<(f64, Pose2)> {
    let mut out = Vec::with_capacity(frames.len());
    let mut odom = Pose2::IDENTITY;
    for (k, &(t, p)) in frames.iter().enumerate() {
        if k > 0 {
            let rel = frames[k - 1].1.inverse().compose(&p);
            let noisy = Pose2::new(
                rel.x * (1.0 + noise.scale * gaussian(rng)),
                rel.y + noise.lateral * gaussian(rng),
                rel.yaw + noise.yaw * gaussian(rng),
            );
            odom = odom.compose(&noisy);
        }
        out.push((t, odom));
    }
    out
}
