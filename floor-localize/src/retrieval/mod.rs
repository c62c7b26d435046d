//! The first stage of the pipeline: which map images a frame is matched against. One
//! strategy per file, each with the buffers it borrows from the scratch:
//!
//! - `embedding`: the paper's embedding kNN ([`EmbeddingKnn`](crate::EmbeddingKnn)), the
//!   encoder's activation rows.
//! - `voting`: feature voting ([`FeatureVoting`](crate::FeatureVoting)), one row of votes per
//!   node and the decoded PCA basis.
//! - `baseline`: the paper's descriptor scan ([`BaselineScan`](crate::BaselineScan)), none.
//! - `nearest`: the images nearest a pose prior, for tracking ([`Nearest`](crate::Nearest)),
//!   none.

use floor_db::Map;
use floor_graph::GraphView;
use heapless::Vec as HVec;

use crate::error::LocalizeError;
use crate::vocabulary::config::MAX_NEIGHBOURS;
use crate::vocabulary::prior::Prior;

pub(crate) mod baseline;
pub(crate) mod embedding;
pub(crate) mod nearest;
pub(crate) mod voting;

/// Chooses the `k` map images a frame is matched against, best first.
pub trait Retrieval {
    /// The working memory one retrieval borrows: a view of a [`Scratch`](crate::Scratch)
    /// ([`Scratch::encoder`](crate::Scratch::encoder),
    /// [`Scratch::voting`](crate::Scratch::voting)), or `()` for a strategy that needs none.
    type Buffers<'s>;

    /// The (at most) `k` best map images for `graph`, restricted to `prior` if given.
    ///
    /// # Errors
    /// Whatever the strategy's stages refuse (encoder, map search, a missing index).
    fn retrieve(
        &self,
        map: &Map<'_>,
        graph: GraphView<'_>,
        buffers: Self::Buffers<'_>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError>;
}

/// Inserts `(score, image)` into `best`, kept sorted by `before` and at most `k` long.
pub(crate) fn insert_ranked<S: Copy>(
    best: &mut HVec<(S, u32), MAX_NEIGHBOURS>,
    k: usize,
    entry: (S, u32),
    before: impl Fn(&S, &S) -> bool,
) {
    let at = best
        .iter()
        .position(|(s, _)| before(&entry.0, s))
        .unwrap_or(best.len());
    if at < k {
        if best.len() == k {
            best.pop();
        }
        // Capacity is MAX_NEIGHBOURS and `k` is at most that.
        let _ = best.insert(at, entry);
    }
}
