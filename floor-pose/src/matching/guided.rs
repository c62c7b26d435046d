//! Guided matching: a predicted transform limits each query to the train keypoints near where
//! it should appear.

use floor_graph::{Descriptor, Keypoint};
use heapless::Vec;

use super::nearest::Nearest;
use super::{Match, MatchConfig, accept, distance_squared};
use crate::PoseError;

/// Where the query's keypoints should appear in the train image, for guided matching: the
/// affine map `[u', v'] = [a u + b v + c, d u + e v + f]` (rows `[a, b, c]`, `[d, e, f]`) from
/// query pixels to train pixels, and how far from that prediction a true match may lie.
///
/// A tracker knows the map image's pose and predicts the frame's: for two ideal cameras the map
/// between their pixels is a rotation and a translation, so the guide is exact up to the
/// prediction's error, which `radius_px` must cover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guide {
    /// Query pixel to train pixel.
    pub affine: [[f64; 3]; 2],
    /// The largest distance, train pixels, between the predicted and the true position.
    pub radius_px: f64,
}

impl Guide {
    /// Where query pixel `(u, v)` is predicted in the train image.
    #[inline]
    pub fn predict(&self, u: f64, v: f64) -> [f64; 2] {
        let [[a, b, c], [d, e, f]] = self.affine;
        [a * u + b * v + c, d * u + e * v + f]
    }

    fn check(&self) -> Result<(), PoseError> {
        let finite = self.affine.iter().flatten().all(|x| x.is_finite());
        if finite && self.radius_px.is_finite() && self.radius_px > 0.0 {
            Ok(())
        } else {
            Err(PoseError::BadParameter(crate::Parameter::Guide))
        }
    }
}

/// Guided matching: as [`match_descriptors_into`](super::match_descriptors_into), but query keypoint `i` is compared only
/// with the train keypoints within `guide.radius_px` of its predicted position
/// ([`Guide::predict`]), so the work is that of the candidates in each window instead of the
/// whole train set. The ratio test compares the two nearest descriptors within the window (a
/// window with one candidate passes it, as a train set of one does), and the mutual check
/// asks the train descriptor's nearest among the queries whose windows hold it: the same
/// tests, restricted to the geometrically possible pairs.
///
/// Exact integer distances; ties to the lower index. Stack: about `8 N` bytes plus the output.
///
/// # Errors
/// [`PoseError::LengthMismatch`] if keypoints and descriptors differ in length on either side;
/// [`PoseError::CapacityExceeded`] if a side holds more than `N` (or than `u16` indexes);
/// [`PoseError::BadParameter`] for a ratio outside `(0, 1]` or a guide that is not finite
/// with a positive radius; [`PoseError::NonFinite`] for a train keypoint off the plane. `out`
/// is then empty.
#[allow(clippy::too_many_arguments)]
pub fn match_guided_into<const N: usize>(
    query: &[Keypoint],
    query_descriptors: &[Descriptor],
    train: &[Keypoint],
    train_descriptors: &[Descriptor],
    guide: &Guide,
    config: &MatchConfig,
    out: &mut Vec<Match, N>,
) -> Result<(), PoseError> {
    out.clear();
    let ratio = config.ratio;
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(PoseError::BadParameter(crate::Parameter::Ratio));
    }
    guide.check()?;
    for (k, d) in [(query, query_descriptors), (train, train_descriptors)] {
        if k.len() != d.len() {
            return Err(PoseError::LengthMismatch {
                left: k.len(),
                right: d.len(),
            });
        }
        if k.len() > N || k.len() > usize::from(u16::MAX) {
            return Err(PoseError::CapacityExceeded {
                found: k.len(),
                capacity: N.min(usize::from(u16::MAX)),
            });
        }
    }
    if let Some(index) = train
        .iter()
        .position(|k| !(k.x.is_finite() && k.y.is_finite()))
    {
        return Err(PoseError::NonFinite { index });
    }
    let m = train.len();
    if query.is_empty() || m == 0 {
        return Ok(());
    }
    // The train keypoints by column, so that each window is a contiguous run of the order.
    let mut order = [0u16; N];
    for (i, o) in order.iter_mut().enumerate().take(m) {
        *o = i as u16;
    }
    let order = &mut order[..m];
    order.sort_unstable_by(|&a, &b| train[usize::from(a)].x.total_cmp(&train[usize::from(b)].x));
    // Per train descriptor: the nearest query among those whose windows hold it.
    let mut col = [(u32::MAX, u32::MAX); N];
    let mut rows = [Nearest::NONE; N];
    let r = guide.radius_px;
    let r2 = r * r;
    for (qi, (k, qd)) in query.iter().zip(query_descriptors).enumerate() {
        let [pu, pv] = guide.predict(f64::from(k.x), f64::from(k.y));
        if !(pu.is_finite() && pv.is_finite()) {
            continue;
        }
        let start = order.partition_point(|&t| f64::from(train[usize::from(t)].x) < pu - r);
        let mut best = Nearest::NONE;
        for &t in &order[start..] {
            let tk = &train[usize::from(t)];
            let du = f64::from(tk.x) - pu;
            if du > r {
                break;
            }
            let dv = f64::from(tk.y) - pv;
            if du * du + dv * dv > r2 {
                continue;
            }
            let d = distance_squared(qd, &train_descriptors[usize::from(t)]);
            let di = d as i32;
            // The window is visited by column, not by index: ties go to the lower index, and
            // a tie at the nearest distance makes it the second nearest too.
            let t32 = u32::from(t);
            if di < best.d1 {
                best = Nearest {
                    d1: di,
                    d2: best.d1,
                    best: t32,
                };
            } else if di == best.d1 {
                best.d2 = di;
                best.best = best.best.min(t32);
            } else if di < best.d2 {
                best.d2 = di;
            }
            let c = &mut col[usize::from(t)];
            if d < c.0 || (d == c.0 && (qi as u32) < c.1) {
                *c = (d, qi as u32);
            }
        }
        rows[qi] = best;
    }
    accept(&rows[..query.len()], |t| col[t as usize].1, config, out);
    Ok(())
}
