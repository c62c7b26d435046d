//! The cell vote: a consensus over many correspondences in about `n log n` instead of the
//! exhaustive search's `n^2`. Each correspondence votes for the floor cell of the camera
//! position it implies, in four grids shifted by half a cell, so that the correct
//! correspondences (whose implied positions lie within a few millimetres of each other) share
//! one cell of one grid whatever the true position. Only the members of the most voted cells
//! are tried as hypotheses; the winner is then refined over every correspondence as the
//! exhaustive search refines its own.

use floor_pose::Pose2;

use super::LandmarkConfig;
use super::hypothesis::{Correspondence, agrees_with, refine, support};

/// Votes per correspondence: one per shifted grid.
pub(crate) const GRIDS: usize = 4;
/// Cells whose members are tried as hypotheses, the most voted first.
const TOP_CELLS: usize = 8;
/// Members of a cell tried as hypotheses (each against the cell's members).
const TRIED_PER_CELL: usize = 24;
/// Bits of the correspondence index in a vote.
const INDEX_BITS: u32 = 16;
/// Bits of each cell coordinate (wrapping: cells `2^21` apart share a key, which the
/// verification over every correspondence sorts out).
const CELL_BITS: u32 = 21;

/// The camera pose most correspondences agree with, as [`super::hypothesis::consensus`]
/// finds it, with the hypotheses drawn from the most voted cells of side `cell_m`; `votes`
/// holds at least `GRIDS * all.len()` keys. `None` below `config.min_consensus`.
pub(crate) fn cell_vote(
    all: &[Correspondence],
    config: &LandmarkConfig,
    cell_m: f64,
    votes: &mut [u64],
) -> Option<(Pose2, usize)> {
    let n = all.len().min(votes.len() / GRIDS).min(1 << INDEX_BITS);
    let all = &all[..n];
    let mask = (1u64 << CELL_BITS) - 1;
    let mut m = 0;
    for (i, c) in all.iter().enumerate() {
        for g in 0..GRIDS as u64 {
            let shift = |bit: u64| if g & bit != 0 { 0.5 } else { 0.0 };
            let ix = libm::floor(c.position[0] / cell_m + shift(1)) as i64 as u64 & mask;
            let iy = libm::floor(c.position[1] / cell_m + shift(2)) as i64 as u64 & mask;
            let cell = (g << (2 * CELL_BITS)) | (ix << CELL_BITS) | iy;
            votes[m] = (cell << INDEX_BITS) | i as u64;
            m += 1;
        }
    }
    let votes = &mut votes[..m];
    votes.sort_unstable();
    // The most voted cells by distinct keypoints: (count, start, end).
    let mut top = [(0usize, 0usize, 0usize); TOP_CELLS];
    let index = |v: u64| (v & ((1 << INDEX_BITS) - 1)) as usize;
    let mut start = 0;
    while start < votes.len() {
        let cell = votes[start] >> INDEX_BITS;
        let mut end = start;
        let mut distinct = 0;
        let mut last = u32::MAX;
        while end < votes.len() && votes[end] >> INDEX_BITS == cell {
            let q = u32::from(all[index(votes[end])].query);
            if q != last {
                distinct += 1;
                last = q;
            }
            end += 1;
        }
        if distinct >= 2 && distinct > top[TOP_CELLS - 1].0 {
            let at = top
                .iter()
                .position(|t| t.0 < distinct)
                .unwrap_or(TOP_CELLS - 1);
            top.copy_within(at..TOP_CELLS - 1, at + 1);
            top[at] = (distinct, start, end);
        }
        start = end;
    }
    // The best hypothesis among the members of those cells, scored on the cell's members.
    let mut best: Option<(usize, usize)> = None;
    for &(count, start, end) in &top {
        if count < config.min_consensus.max(2) || best.is_some_and(|b| count <= b.0) {
            continue;
        }
        let members = &votes[start..end];
        for &hv in members.iter().take(TRIED_PER_CELL) {
            let hi = index(hv);
            let h = &all[hi];
            let (sin, cos) = (libm::sin(h.yaw), libm::cos(h.yaw));
            let mut s = 0;
            let mut last = u32::MAX;
            for &v in members {
                let c = &all[index(v)];
                if u32::from(c.query) != last && agrees_with(c, h.position, sin, cos, h.yaw, config)
                {
                    s += 1;
                    last = u32::from(c.query);
                }
            }
            if best.is_none_or(|b| s > b.0) {
                best = Some((s, hi));
            }
        }
    }
    let (count, h) = best?;
    if count < config.min_consensus.max(2) {
        return None;
    }
    let h = all.get(h)?;
    let mut pose = refine(all, h.position, h.yaw, config)?;
    pose = refine(all, [pose.x, pose.y], pose.yaw, config).unwrap_or(pose);
    let n = support(all, [pose.x, pose.y], pose.yaw, config);
    (n >= config.min_consensus).then_some((pose, n))
}
