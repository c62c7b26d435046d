//! Registering frame pairs: one seed per pair, every pair on every core, and the loop-closure
//! candidates that predicted footprints propose.

use floor_graph::Pose2;
use floor_io::Camera;
use rayon::prelude::*;

use super::SurveyConfig;
use crate::features::FrameFeatures;
use crate::register::{Link, LinkKind, Rejection, register};

/// The RANSAC seed of pair `(a, b)` in a survey seeded with `seed` (SplitMix64's finaliser of
/// both), so each pair's registration is the same whatever the order or thread.
fn pair_seed(seed: u64, a: usize, b: usize) -> u64 {
    let mut z = seed ^ ((a as u64) << 32 | b as u64);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

pub(super) fn register_all<'a>(
    pairs: &[(usize, usize)],
    kind: LinkKind,
    feats: &(dyn Fn(usize) -> Option<&'a FrameFeatures> + Sync),
    scale: f64,
    config: &SurveyConfig,
) -> Vec<Result<Link, Rejection>> {
    pairs
        .par_iter()
        .map(|&(i, j)| {
            let (Some(a), Some(b)) = (feats(i), feats(j)) else {
                return Err(Rejection::TooFewMatches);
            };
            register(
                (i, a),
                (j, b),
                kind,
                scale,
                &config.register,
                pair_seed(config.seed, i, j),
            )
        })
        .collect()
}

/// Pairs not yet tried whose predicted footprints overlap enough, the largest overlaps first,
/// at most `loop_max_per_frame` per frame.
pub(super) fn loop_candidates(
    camera: &Camera,
    poses: &[Pose2],
    active: &[bool],
    tried: &std::collections::HashSet<(usize, usize)>,
    config: &SurveyConfig,
) -> Vec<(usize, usize)> {
    let [fw, fh] = camera.footprint();
    let reach = fw.hypot(fh);
    // A grid of cells one footprint diagonal wide: neighbours are in the 3 x 3 cells around.
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    let cell = |p: &Pose2| ((p.x / reach).floor() as i64, (p.y / reach).floor() as i64);
    for (i, p) in poses.iter().enumerate().filter(|(i, _)| active[*i]) {
        grid.entry(cell(p)).or_default().push(i);
    }
    let per_frame: Vec<Vec<(f64, usize, usize)>> = (0..poses.len())
        .into_par_iter()
        .map(|i| {
            if !active[i] {
                return Vec::new();
            }
            let (cx, cy) = cell(&poses[i]);
            let mut found = Vec::new();
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let key = (cx.saturating_add(dx), cy.saturating_add(dy));
                    for &j in grid.get(&key).into_iter().flatten() {
                        if j <= i || tried.contains(&(i, j)) {
                            continue;
                        }
                        let o = camera.overlap(&poses[i], &poses[j]);
                        if o >= config.loop_min_overlap {
                            found.push((o, i, j));
                        }
                    }
                }
            }
            found.sort_by(|a, b| b.0.total_cmp(&a.0));
            found.truncate(config.loop_max_per_frame);
            found
        })
        .collect();
    let mut out: Vec<(usize, usize)> = per_frame
        .into_iter()
        .flatten()
        .map(|(_, i, j)| (i, j))
        .collect();
    out.sort_unstable();
    out
}
