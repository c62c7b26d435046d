//! What a weights file records about the model: layer widths and the choices around them.

use core::ops::Range;

use floor_graph::{DESCRIPTOR_LEN, EdgeWeight, MIN_NODES};

use floor_graph::container::ContainerError;

use crate::{FormatError, tag};

/// Most GCN layers a model may have.
pub const MAX_LAYERS: usize = 8;
/// Widest layer a model may have.
pub const MAX_WIDTH: usize = 4096;
/// Widest embedding (output of the last layer) a model may have; the capacity of
/// [`Embedding`](crate::Embedding).
pub const EMBEDDING_CAPACITY: usize = 128;

/// The nonlinearity after every GCN layer but the last.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Activation {
    /// `max(x, 0)` (the paper).
    Relu,
    /// None: the layers stay linear.
    Identity,
}

/// How node features become one graph vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Pooling {
    /// SimGNN attention (the paper): `c = tanh(mean_i(u_i) W_att)`, `a_i = sigmoid(u_i . c)`,
    /// `h = sum_i a_i u_i`, with a learned `d x d` matrix `W_att`.
    Attention,
    /// `h = mean_i(u_i)`.
    Mean,
}

/// What is applied to the pooled vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Output {
    /// Softmax over the dimensions (the paper).
    Softmax,
    /// Division by the Euclidean norm (the zero vector stays zero), as PyTorch's
    /// `F.normalize` with `eps = 1e-12`.
    L2,
    /// Nothing: the pooled vector itself.
    Identity,
}

floor_graph::named_enum!(Activation, "activation", [Relu => "relu", Identity => "identity"]);
floor_graph::named_enum!(Pooling, "pooling", [Attention => "attention", Mean => "mean"]);
floor_graph::named_enum!(Output, "output", [Softmax => "softmax", L2 => "l2", Identity => "identity"]);

/// Everything a weights file records except the tensor values.
///
/// Tensors follow one fixed layout, all `f32`: for each layer `l` its weight matrix
/// (`widths[l] x widths[l + 1]`, row-major by input, so `W[i][o]` is at `i * widths[l + 1] + o`)
/// then its bias (`widths[l + 1]`); then, for attention pooling, `W_att` (`d x d`, row-major,
/// `c_o = tanh(sum_i m_i W_att[i][o])`, `d` the last width). [`weight_range`],
/// [`bias_range`] and [`attention_range`] give the ranges.
///
/// [`weight_range`]: Self::weight_range
/// [`bias_range`]: Self::bias_range
/// [`attention_range`]: Self::attention_range
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelConfig {
    widths: [u32; MAX_LAYERS + 1],
    layers: usize,
    /// Nonlinearity between layers.
    pub activation: Activation,
    /// Pooling.
    pub pooling: Pooling,
    /// Output normalisation.
    pub output: Output,
    /// Edge-weight function of the graphs the model was trained on (and must be run on).
    pub edge_weight: EdgeWeight,
    /// Graph capacity `N` the model was trained with (informative; [`embed`](crate::embed)
    /// runs on any capacity).
    pub trained_nodes: u32,
    /// Factor from descriptor bytes to input features (OpenCV scales SIFT by 512, so `1/512`
    /// gives back its floating-point descriptor).
    pub input_scale: f32,
}

impl ModelConfig {
    /// The default layer widths `128 -> 64 -> 32 -> 16`.
    pub const DEFAULT_WIDTHS: [usize; 4] = [DESCRIPTOR_LEN, 64, 32, 16];

    /// The paper's model: default widths, ReLU, attention pooling, softmax output,
    /// pixel-distance edges, `N = 256`, input scale `1/512`.
    pub const fn paper() -> Self {
        Self {
            widths: [128, 64, 32, 16, 0, 0, 0, 0, 0],
            layers: 3,
            activation: Activation::Relu,
            pooling: Pooling::Attention,
            output: Output::Softmax,
            edge_weight: EdgeWeight::Distance,
            trained_nodes: 256,
            input_scale: 1.0 / 512.0,
        }
    }

    /// The paper's model with other layer widths: `widths[0]` is the descriptor length (128),
    /// one GCN layer per following entry.
    ///
    /// # Errors
    /// [`FormatError::BadField`] (`CONF`, `widths`) for fewer than 2 or more than
    /// `MAX_LAYERS + 1` entries, a first entry other than 128, a width of 0 or above
    /// [`MAX_WIDTH`], or a last width above [`EMBEDDING_CAPACITY`].
    pub fn with_widths(widths: &[usize]) -> Result<Self, FormatError> {
        let bad = FormatError::BadField {
            section: tag::CONF,
            field: "widths",
        };
        if widths.len() < 2 || widths.len() > MAX_LAYERS + 1 {
            return Err(bad);
        }
        let mut config = Self::paper();
        config.widths = [0; MAX_LAYERS + 1];
        for (slot, &w) in config.widths.iter_mut().zip(widths) {
            *slot = u32::try_from(w).map_err(|_| bad)?;
        }
        config.layers = widths.len() - 1;
        config.check_widths()?;
        Ok(config)
    }

    /// Builds a configuration from raw widths (for the parser).
    pub(crate) fn from_raw_widths(widths: &[u32]) -> Result<Self, FormatError> {
        let mut config = Self::paper();
        config.widths = [0; MAX_LAYERS + 1];
        for (slot, &w) in config.widths.iter_mut().zip(widths) {
            *slot = w;
        }
        config.layers = widths.len().saturating_sub(1).min(MAX_LAYERS);
        config.check_widths()?;
        Ok(config)
    }

    fn check_widths(&self) -> Result<(), FormatError> {
        let bad = FormatError::BadField {
            section: tag::CONF,
            field: "widths",
        };
        let widths = self.widths();
        let ok = (1..=MAX_LAYERS).contains(&self.layers)
            && widths.first() == Some(&(DESCRIPTOR_LEN as u32))
            && widths.iter().all(|&w| (1..=MAX_WIDTH as u32).contains(&w))
            && widths
                .last()
                .is_some_and(|&w| w as usize <= EMBEDDING_CAPACITY);
        if ok { Ok(()) } else { Err(bad) }
    }

    /// The layer widths, input first: `layers() + 1` entries.
    pub fn widths(&self) -> &[u32] {
        self.widths.get(..=self.layers).unwrap_or_default()
    }

    /// Number of GCN layers.
    pub const fn layers(&self) -> usize {
        self.layers
    }

    /// Width of the embedding (the last layer's output).
    pub fn embedding_len(&self) -> usize {
        self.widths().last().map_or(0, |&w| w as usize)
    }

    /// Checks every field: widths, the edge-weight parameters, `trained_nodes >= 3`, and a
    /// finite positive input scale.
    ///
    /// # Errors
    /// [`FormatError::BadField`] naming the first bad field.
    pub fn validate(&self) -> Result<(), FormatError> {
        self.check_widths()?;
        let bad = |field| FormatError::BadField {
            section: tag::CONF,
            field,
        };
        if self.edge_weight.validate().is_err() {
            return Err(bad("edge_weight"));
        }
        if (self.trained_nodes as usize) < MIN_NODES {
            return Err(bad("trained_nodes"));
        }
        if !(self.input_scale.is_finite() && self.input_scale > 0.0) {
            return Err(bad("input_scale"));
        }
        Ok(())
    }

    /// Number of `f32` tensor values the model has.
    ///
    /// # Errors
    /// [`ContainerError::TooLarge`] if the count overflows `usize`.
    pub fn tensor_len(&self) -> Result<usize, FormatError> {
        let mut total = 0usize;
        for pair in self.widths().windows(2) {
            if let [i, o] = *pair {
                let layer = (i as usize)
                    .checked_mul(o as usize)
                    .and_then(|w| w.checked_add(o as usize));
                total = layer
                    .and_then(|l| total.checked_add(l))
                    .ok_or(ContainerError::TooLarge)?;
            }
        }
        if self.pooling == Pooling::Attention {
            let d = self.embedding_len();
            total = d
                .checked_mul(d)
                .and_then(|a| total.checked_add(a))
                .ok_or(ContainerError::TooLarge)?;
        }
        Ok(total)
    }

    /// Where layer `l`'s (from 0) weight matrix lies in the tensor values; `None` past the last
    /// layer or on overflow.
    pub fn weight_range(&self, l: usize) -> Option<Range<usize>> {
        let start = self.layer_start(l)?;
        let (i, o) = self.layer_dims(l)?;
        Some(start..start.checked_add(i.checked_mul(o)?)?)
    }

    /// Where layer `l`'s (from 0) bias lies in the tensor values; `None` past the last layer or
    /// on overflow.
    pub fn bias_range(&self, l: usize) -> Option<Range<usize>> {
        let w = self.weight_range(l)?;
        let (_, o) = self.layer_dims(l)?;
        Some(w.end..w.end.checked_add(o)?)
    }

    /// Where `W_att` lies in the tensor values; `None` for mean pooling or on overflow.
    pub fn attention_range(&self) -> Option<Range<usize>> {
        if self.pooling != Pooling::Attention {
            return None;
        }
        let start = self.layer_start(self.layers)?;
        let d = self.embedding_len();
        Some(start..start.checked_add(d.checked_mul(d)?)?)
    }

    /// (inputs, outputs) of layer `l`.
    pub(crate) fn layer_dims(&self, l: usize) -> Option<(usize, usize)> {
        if l >= self.layers {
            return None;
        }
        let i = *self.widths.get(l)? as usize;
        let o = *self.widths.get(l + 1)? as usize;
        Some((i, o))
    }

    /// Offset of layer `l`'s weights (or of `W_att` for `l = layers`).
    fn layer_start(&self, l: usize) -> Option<usize> {
        if l > self.layers {
            return None;
        }
        let mut start = 0usize;
        for k in 0..l {
            let (i, o) = self.layer_dims(k)?;
            start = start.checked_add(i.checked_mul(o)?.checked_add(o)?)?;
        }
        Some(start)
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self::paper()
    }
}

#[cfg(test)]
mod name_tests {
    use super::*;

    /// Every value has a word (the exhaustive matches fail to compile when a value is added)
    /// and the word parses back to it.
    #[test]
    fn every_choice_has_a_word_that_parses_back() {
        fn check<T>(value: T)
        where
            T: Copy + PartialEq + core::fmt::Debug + core::fmt::Display + core::str::FromStr,
            T::Err: core::fmt::Debug,
        {
            let word = value.to_string();
            assert_ne!(word, "?", "{value:?} has no word");
            assert_eq!(word.parse::<T>().unwrap(), value);
        }
        for a in [Activation::Relu, Activation::Identity] {
            match a {
                Activation::Relu | Activation::Identity => check(a),
            }
        }
        for p in [Pooling::Attention, Pooling::Mean] {
            match p {
                Pooling::Attention | Pooling::Mean => check(p),
            }
        }
        for o in [Output::Softmax, Output::L2, Output::Identity] {
            match o {
                Output::Softmax | Output::L2 | Output::Identity => check(o),
            }
        }
        let e = "max".parse::<Pooling>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown pooling; expected one of attention, mean"
        );
    }
}
