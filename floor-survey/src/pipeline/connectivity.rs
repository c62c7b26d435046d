//! Which frames the links and odometry priors tie together: connected parts, bridges, and
//! first poses along a spanning tree.

use std::collections::VecDeque;

use floor_graph::Pose2;

use crate::adjust::RelativePrior;
use crate::register::Link;

/// Disjoint sets of frames (path halving; the smaller index is a set's root).
pub(super) struct UnionFind(Vec<usize>);

impl UnionFind {
    /// The root of `i`'s set.
    pub(super) fn find(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }

    /// Joins the sets of `a` and `b`.
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb);
        }
    }
}

/// The parts that links and odometry priors tie together.
pub(super) fn parts(n: usize, links: &[Link], odometry: &[RelativePrior]) -> UnionFind {
    let mut uf = UnionFind((0..n).collect());
    for l in links {
        uf.union(l.from, l.to);
    }
    for o in odometry {
        uf.union(o.from, o.to);
    }
    uf
}

/// Poses along a breadth-first spanning tree of the links and odometry priors from `start`.
pub(super) fn spanning_tree(
    n: usize,
    start: usize,
    start_pose: Option<Pose2>,
    links: &[Link],
    odometry: &[RelativePrior],
) -> Vec<Option<Pose2>> {
    // Edges as (other frame, pose of the other frame in this frame).
    let mut adj: Vec<Vec<(usize, Pose2)>> = vec![Vec::new(); n];
    for l in links {
        // relative = T_to^-1 T_from.
        adj[l.to].push((l.from, l.relative));
        adj[l.from].push((l.to, l.relative.inverse()));
    }
    for o in odometry {
        // relative = T_from^-1 T_to.
        adj[o.from].push((o.to, o.relative));
        adj[o.to].push((o.from, o.relative.inverse()));
    }
    let mut poses = vec![None; n];
    poses[start] = Some(start_pose.unwrap_or(Pose2::IDENTITY));
    let mut queue = VecDeque::from([start]);
    while let Some(f) = queue.pop_front() {
        let Some(pf) = poses[f] else { continue };
        for &(g, rel) in &adj[f] {
            if poses[g].is_none() {
                poses[g] = Some(pf.compose(&rel));
                queue.push_back(g);
            }
        }
    }
    poses
}

/// Whether refusing link `k` would cut the pair's frames apart (then it stays).
pub(super) fn bridges(
    k: usize,
    links: &[Link],
    use_link: &[bool],
    odometry: &[RelativePrior],
    n: usize,
) -> bool {
    let mut uf = UnionFind((0..n).collect());
    for (m, l) in links.iter().enumerate() {
        if m != k && use_link[m] {
            uf.union(l.from, l.to);
        }
    }
    for o in odometry {
        uf.union(o.from, o.to);
    }
    uf.find(links[k].from) != uf.find(links[k].to)
}
