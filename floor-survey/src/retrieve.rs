//! Loop closures by appearance, between parts of a survey that nothing else ties together
//! (a featureless stretch cut the sequence, and the parts' own poses say nothing about where
//! they are relative to each other). Feature voting, as the localizer's retrieval: each of a
//! frame's strongest descriptors votes for the frame of its nearest descriptor among the other
//! parts' frames; the most voted frames are then verified by registration.

use floor_graph::Descriptor;
use floor_pose::matching::distance_squared;
use rayon::prelude::*;

use crate::features::FrameFeatures;

/// Settings of the appearance search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RetrievalConfig {
    /// Descriptors per frame that vote (and that the index holds per frame).
    pub voters: usize,
    /// Frames of each part that search the others (spread evenly over the part).
    pub queries_per_part: usize,
    /// Most-voted frames verified per query.
    pub candidates: usize,
    /// Lowe's ratio for a vote.
    pub ratio: f32,
}

impl Default for RetrievalConfig {
    /// 64 voters, 8 query frames per part, 3 candidates each, ratio 0.8.
    fn default() -> Self {
        Self {
            voters: 64,
            queries_per_part: 8,
            candidates: 3,
            ratio: 0.8,
        }
    }
}

/// Candidate pairs `(query frame, frame of another part)`, most voted first per query.
///
/// `part[i]` is frame `i`'s part (`None` for an unusable frame).
pub fn candidates(
    features: &[Option<&FrameFeatures>],
    part: &[Option<usize>],
    config: &RetrievalConfig,
) -> Vec<(usize, usize)> {
    // The index: each usable frame's strongest descriptors.
    let mut index: Vec<(&Descriptor, usize)> = Vec::new();
    for (i, f) in features.iter().enumerate() {
        if let (Some(f), Some(_)) = (f, part[i]) {
            index.extend(f.descriptors.iter().take(config.voters).map(|d| (d, i)));
        }
    }
    // Query frames: evenly spread over each part.
    let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (i, p) in part.iter().enumerate() {
        if let Some(p) = p {
            members.entry(*p).or_default().push(i);
        }
    }
    let queries: Vec<usize> = members
        .values()
        .flat_map(|m| {
            let step = (m.len() as f64 / config.queries_per_part.max(1) as f64).max(1.0);
            (0..config.queries_per_part.min(m.len()))
                .map(move |k| m[((k as f64 + 0.5) * step) as usize % m.len()])
        })
        .collect();
    let ratio2 = config.ratio * config.ratio;
    let mut out: Vec<(usize, usize)> = queries
        .par_iter()
        .flat_map_iter(|&q| {
            let own = part[q];
            let mut votes: std::collections::HashMap<usize, u32> = Default::default();
            if let Some(f) = features[q] {
                for d in f.descriptors.iter().take(config.voters) {
                    let (mut best, mut second, mut frame) = (u32::MAX, u32::MAX, usize::MAX);
                    for &(t, j) in &index {
                        if part[j] == own {
                            continue;
                        }
                        let dist = distance_squared(d, t);
                        if dist < best {
                            if j != frame {
                                second = best;
                            }
                            best = dist;
                            frame = j;
                        } else if dist < second && j != frame {
                            second = dist;
                        }
                    }
                    if frame != usize::MAX && (best as f32) < ratio2 * second as f32 {
                        *votes.entry(frame).or_default() += 1;
                    }
                }
            }
            let mut ranked: Vec<(u32, usize)> = votes.into_iter().map(|(j, v)| (v, j)).collect();
            ranked.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
            ranked
                .into_iter()
                .take(config.candidates)
                .map(move |(_, j)| (q.min(j), q.max(j)))
        })
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}
