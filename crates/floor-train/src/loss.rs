//! The contrastive loss of Hadsell, Chopra and LeCun (2006).

/// `L = y d^2 / 2 + (1 - y) max(0, margin - d)^2 / 2` with `d = |a - b|`; adds
/// `dL/da` to `g_a` and `dL/db` to `g_b` (times `scale`) and returns `L`.
pub fn contrastive(
    a: &[f32],
    b: &[f32],
    similar: bool,
    margin: f32,
    scale: f32,
    g_a: &mut [f32],
    g_b: &mut [f32],
) -> f32 {
    let d2: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let d = d2.sqrt();
    let (loss, factor) = if similar {
        (0.5 * d2, 1.0)
    } else if d < margin {
        // dL/dd = -(margin - d); dd/da = (a - b) / d.
        let f = if d > 1e-12 { -(margin - d) / d } else { 0.0 };
        (0.5 * (margin - d) * (margin - d), f)
    } else {
        (0.0, 0.0)
    };
    if factor != 0.0 {
        for ((ga, gb), (x, y)) in g_a.iter_mut().zip(g_b.iter_mut()).zip(a.iter().zip(b)) {
            let g = scale * factor * (x - y);
            *ga += g;
            *gb -= g;
        }
    }
    loss
}
