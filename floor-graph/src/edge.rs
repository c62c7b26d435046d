//! Edge-weight functions between graph nodes.

use crate::GraphError;

/// How the weight `w_ij` of the edge between two nodes follows from their positions.
///
/// The graph is complete and undirected; self-loops are added by the normalisation with
/// weight 1, whatever the function.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum EdgeWeight {
    /// The paper's choice: `w_ij` is the pixel distance between the two keypoints.
    Distance,
    /// `w_ij = exp(-d_ij^2 / (2 sigma^2))`, with `d_ij` the distance in coordinates divided by
    /// the image diagonal (so `sigma = 0.1` is a tenth of the diagonal).
    Gaussian {
        /// Kernel width in diagonal units; finite and positive.
        sigma: f32,
    },
    /// Gaussian weights kept only between k-nearest neighbours, symmetrised: the edge `(i, j)`
    /// exists when `j` is among the `k` nearest of `i` or `i` among the `k` nearest of `j`.
    /// "Among the `k` nearest" means no farther than the `k`-th nearest other node, so ties at
    /// that distance are all kept and the result does not depend on node order.
    Knn {
        /// Neighbours per node; at least 1. At `k >= n - 1` this is the full Gaussian graph.
        k: u16,
        /// Kernel width in diagonal units; finite and positive.
        sigma: f32,
    },
}

impl EdgeWeight {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`GraphError::BadEdgeWeight`] for a `sigma` that is not finite and positive (or so small
    /// that `1 / (2 sigma^2)` overflows) or `k = 0`.
    pub fn validate(&self) -> Result<(), GraphError> {
        // 1 / (2 sigma^2) must be finite too, or coincident nodes would give 0 * inf = NaN.
        let sigma_ok = |s: f32| s.is_finite() && s > 0.0 && (1.0 / (2.0 * s * s)).is_finite();
        let ok = match *self {
            Self::Distance => true,
            Self::Gaussian { sigma } => sigma_ok(sigma),
            Self::Knn { k, sigma } => k >= 1 && sigma_ok(sigma),
        };
        if ok {
            Ok(())
        } else {
            Err(GraphError::BadEdgeWeight)
        }
    }

    /// `1 / (2 sigma^2)` of the Gaussian kinds, `0` for [`EdgeWeight::Distance`].
    pub(crate) fn inv_two_sigma_sq(&self) -> f32 {
        match *self {
            Self::Distance => 0.0,
            Self::Gaussian { sigma } | Self::Knn { sigma, .. } => 1.0 / (2.0 * sigma * sigma),
        }
    }

    /// Whether the function works on coordinates divided by the image diagonal.
    pub(crate) fn normalises_coordinates(&self) -> bool {
        !matches!(self, Self::Distance)
    }
}
