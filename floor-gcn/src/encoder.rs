//! The encoder: GCN layers, pooling and output, over caller-provided scratch.

use floor_graph::{GraphError, GraphView, MIN_NODES, NormalizedAdjacency};

use crate::layer::{bias_activation, descriptor_product, feature_product};
use crate::pool::{normalise, pool};
use crate::{Activation, EMBEDDING_CAPACITY, EmbedError, Weights};

/// Adjacency buffer values per node (floor-graph's
/// [`NormalizedAdjacency::FLOATS_PER_NODE`]).
const ADJACENCY: usize = NormalizedAdjacency::FLOATS_PER_NODE;

/// Working memory of [`embed`] for graphs of up to `N` nodes and layers up to `W` wide: two
/// `N x W` `f32` node-feature buffers and the adjacency's buffer (`(8 W + 32) N` bytes;
/// 136 KiB for `Scratch<256>`). A graph of any capacity up to `N` runs in it; the encoder
/// itself is compiled once (see [`embed_rows`]).
///
/// Large: keep one in a `static`, a long-lived struct or a `Box`, not in a deep stack frame.
pub struct Scratch<const N: usize, const W: usize = 64> {
    /// `H W` of the current layer.
    product: [[f32; W]; N],
    /// `Â (H W) + b` (and activation) of the current layer; the last layer's node features.
    features: [[f32; W]; N],
    /// The normalised adjacency's numbers.
    adjacency: [[f32; ADJACENCY]; N],
    /// Rows and columns of `features` that the last [`embed`] filled.
    filled: (usize, usize),
}

impl<const N: usize, const W: usize> Scratch<N, W> {
    /// Zeroed scratch.
    pub const fn new() -> Self {
        const {
            assert!(W >= 1, "a scratch needs at least one column");
            assert!(
                N >= MIN_NODES,
                "a graph needs a capacity of at least MIN_NODES"
            );
        }
        Self {
            product: [[0.0; W]; N],
            features: [[0.0; W]; N],
            adjacency: [[0.0; ADJACENCY]; N],
            filled: (0, 0),
        }
    }

    /// The node features `u_i` of the last layer of the last successful [`embed`] (before
    /// pooling): one row per node, `d` values each (empty before the first call).
    pub fn node_features(&self) -> impl ExactSizeIterator<Item = &[f32]> {
        let (rows, cols) = self.filled;
        self.features
            .get(..rows)
            .unwrap_or_default()
            .iter()
            .map(move |r| r.get(..cols).unwrap_or_default())
    }
}

impl<const N: usize, const W: usize> Default for Scratch<N, W> {
    fn default() -> Self {
        Self::new()
    }
}

/// A graph embedding: at most [`EMBEDDING_CAPACITY`] values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Embedding {
    values: [f32; EMBEDDING_CAPACITY],
    len: usize,
}

impl Embedding {
    /// An embedding holding `values`; `None` if there are more than [`EMBEDDING_CAPACITY`].
    pub fn from_slice(values: &[f32]) -> Option<Self> {
        let mut e = Self {
            values: [0.0; EMBEDDING_CAPACITY],
            len: values.len(),
        };
        e.values.get_mut(..values.len())?.copy_from_slice(values);
        Some(e)
    }

    /// The values.
    pub fn as_slice(&self) -> &[f32] {
        self.values.get(..self.len).unwrap_or_default()
    }

    /// Number of values.
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no values.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Runs the encoder of `weights` on `graph`.
///
/// Per layer `l`: `H_{l+1} = act(Â (H_l W_l) + b_l)` with `Â` the normalised adjacency under
/// the file's edge weight (PyTorch Geometric `GCNConv`), `H_0` the descriptors times the
/// file's input scale, `act` the file's activation after every layer but the last. Then the
/// file's pooling over the graph's `len()` nodes (padding is never read) and its output
/// normalisation.
///
/// No allocation; besides `scratch` it uses about 4 KiB of fixed arrays on the stack.
///
/// # Errors
/// - [`EmbedError::LayerTooWide`] if a layer is wider than `W`;
/// - [`EmbedError::NonFinite`] if the result overflowed (absurdly large weights);
/// - [`EmbedError::Graph`] with `BadMatrix` if the graph has more than `N` nodes, or if the
///   graph layer refuses the adjacency (cannot happen for a checked file, which holds valid
///   edge-weight parameters).
pub fn embed<const N: usize, const W: usize>(
    weights: &Weights<'_>,
    graph: GraphView<'_>,
    scratch: &mut Scratch<N, W>,
) -> Result<Embedding, EmbedError> {
    scratch.filled = (0, 0);
    let Scratch {
        product,
        features,
        adjacency,
        ..
    } = scratch;
    let embedding = embed_rows(
        weights,
        graph,
        product,
        features,
        adjacency.as_flattened_mut(),
    )?;
    scratch.filled = (graph.len(), embedding.len());
    Ok(embedding)
}

/// [`embed`] over buffers the caller lends: `product` and `features` of at least
/// `graph.len()` rows each and `adjacency` of at least
/// [`NormalizedAdjacency::FLOATS_PER_NODE`]` * graph.len()` values (what [`Scratch`] holds),
/// so that the memory can serve other stages before and after. On return
/// `features[..graph.len()]` holds the last layer's node features (their first `d` columns).
/// Same result as [`embed`], bit for bit; rows past `graph.len()` are not touched.
///
/// The encoder proper: compiled once per `W`, for graphs of every capacity.
///
/// # Errors
/// As [`embed`], and [`EmbedError::Graph`] with `BadMatrix` if a buffer is too short.
pub fn embed_rows<const W: usize>(
    weights: &Weights<'_>,
    graph: GraphView<'_>,
    product: &mut [[f32; W]],
    features: &mut [[f32; W]],
    adjacency: &mut [f32],
) -> Result<Embedding, EmbedError> {
    let len = graph.len();
    // Cut to exactly `len` rows once: every loop below then runs over slices of one known
    // length, zipped, so the bounds checks leave the inner loops.
    let rows = |given: usize| {
        EmbedError::Graph(GraphError::BadMatrix {
            needed: len.saturating_mul(W),
            given: given.saturating_mul(W),
        })
    };
    let (product_rows, features_rows) = (product.len(), features.len());
    let product = product.get_mut(..len).ok_or(rows(product_rows))?;
    let features = features.get_mut(..len).ok_or(rows(features_rows))?;
    let config = weights.config();
    for (layer, &width) in config.widths().iter().enumerate().skip(1) {
        if width as usize > W {
            return Err(EmbedError::LayerTooWide {
                layer,
                width: width as usize,
                capacity: W,
            });
        }
    }
    let mut adjacency = NormalizedAdjacency::new(graph, config.edge_weight, adjacency)?;
    let layers = config.layers();
    for l in 0..layers {
        let Some(layer) = weights.layer(l) else {
            break;
        };
        if l == 0 {
            descriptor_product(graph.descriptors(), &layer, config.input_scale, product);
        } else {
            feature_product(features, len, &layer, product);
        }
        adjacency.apply(
            product.as_flattened(),
            features.as_flattened_mut(),
            layer.outputs(),
            W,
        )?;
        let relu = config.activation == Activation::Relu && l + 1 < layers;
        bias_activation(features, len, &layer, relu);
    }
    let d = config.embedding_len();
    let mut values = [0.0f32; EMBEDDING_CAPACITY];
    pool(
        features,
        len,
        d,
        config.pooling,
        weights.attention(),
        &mut values,
    );
    let out = values.get_mut(..d).unwrap_or_default();
    normalise(out, config.output);
    if !out.iter().all(|v| v.is_finite()) {
        return Err(EmbedError::NonFinite);
    }
    Ok(Embedding { values, len: d })
}
