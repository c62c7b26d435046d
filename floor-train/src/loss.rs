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

/// Squared Euclidean distance.
fn dist2(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Adds `scale * d(|a - b|^2)/da` to `g_a` and its negative to `g_b`.
fn add_dist2_grad(a: &[f32], b: &[f32], scale: f32, g_a: &mut [f32], g_b: &mut [f32]) {
    for ((ga, gb), (x, y)) in g_a.iter_mut().zip(g_b.iter_mut()).zip(a.iter().zip(b)) {
        let g = 2.0 * scale * (x - y);
        *ga += g;
        *gb -= g;
    }
}

/// Triplet ranking loss on squared distances (as NetVLAD's):
/// `L = mean_j max(0, margin + |a - p|^2 - |a - n_j|^2)`; adds the gradients to `g_a`, `g_p`
/// and each `g_n[j]` and returns `L`.
pub fn triplet(
    a: &[f32],
    p: &[f32],
    negatives: &[&[f32]],
    margin: f32,
    g_a: &mut [f32],
    g_p: &mut [f32],
    g_n: &mut [Vec<f32>],
) -> f32 {
    let dp = dist2(a, p);
    let inv = 1.0 / negatives.len().max(1) as f32;
    let mut loss = 0.0;
    for (n, gn) in negatives.iter().zip(g_n.iter_mut()) {
        let h = margin + dp - dist2(a, n);
        if h > 0.0 {
            loss += h * inv;
            add_dist2_grad(a, p, inv, g_a, g_p);
            add_dist2_grad(a, n, -inv, g_a, gn);
        }
    }
    loss
}

/// InfoNCE over one positive and several negatives with logits `-|a - x|^2 / temperature`:
/// `L = -log softmax_p`; adds the gradients and returns `L`.
pub fn infonce(
    a: &[f32],
    p: &[f32],
    negatives: &[&[f32]],
    temperature: f32,
    g_a: &mut [f32],
    g_p: &mut [f32],
    g_n: &mut [Vec<f32>],
) -> f32 {
    let t = temperature.max(1e-6);
    let mut logits = Vec::with_capacity(negatives.len() + 1);
    logits.push(-dist2(a, p) / t);
    logits.extend(negatives.iter().map(|n| -dist2(a, n) / t));
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = logits.iter().map(|l| (l - max).exp()).sum();
    let loss = max + sum.ln() - logits[0];
    // dL/dlogit_j = softmax_j - [j = p]; dlogit_j/d(dist2) = -1/t.
    let soft = |j: usize| (logits[j] - max).exp() / sum;
    add_dist2_grad(a, p, -(soft(0) - 1.0) / t, g_a, g_p);
    for (j, (n, gn)) in negatives.iter().zip(g_n.iter_mut()).enumerate() {
        add_dist2_grad(a, n, -soft(j + 1) / t, g_a, gn);
    }
    loss
}
