//! The robust loss of the correspondence residuals.

/// The iteratively reweighted least-squares weight of a residual of length `norm` pixels under
/// a Huber loss of threshold `huber_px`: 1 up to the threshold, `huber_px / norm` beyond, so a
/// far residual pulls with a constant force instead of one that grows with its length.
#[inline]
pub(super) fn huber_weight(norm: f64, huber_px: f64) -> f64 {
    if norm <= huber_px {
        1.0
    } else {
        huber_px / norm
    }
}
