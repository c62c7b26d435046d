//! The `.fgcn` weights file: layout constants and the checked zero-copy view.

use crc::{CRC_64_XZ, Crc};
use floor_graph::EdgeWeight;
use floor_graph::container::{Container, ContainerError, Format};
use floor_graph::wire::{Array, Short};

use crate::{Activation, FormatError, MAX_LAYERS, ModelConfig, Output, Pooling, Tag, tag};

/// The first four bytes of every weights file.
pub const MAGIC: [u8; 4] = *b"FGCN";
/// The major version this crate reads and writes; other majors are refused.
pub const VERSION_MAJOR: u16 = 1;
/// The minor version this crate writes; any minor of [`VERSION_MAJOR`] is read (a minor bump
/// only adds optional sections).
pub const VERSION_MINOR: u16 = 0;
/// Most sections a file may have.
pub const MAX_SECTIONS: usize = 32;

/// The container (floor-graph's section table) of weights files.
pub(crate) const CONTAINER: Format = Format {
    magic: MAGIC,
    major: VERSION_MAJOR,
    max_sections: MAX_SECTIONS,
};
const CRC64: Crc<u64> = Crc::<u64>::new(&CRC_64_XZ);

/// The fields, as in the crate docs' format table.
pub(crate) mod field {
    /// The `CONF` section, relative to its start.
    pub mod conf {
        use floor_graph::wire::Field;

        pub const LAYERS: Field<u16> = Field::new("layers", 0);
        pub const ACTIVATION: Field<u8> = Field::new("activation", 2);
        pub const POOLING: Field<u8> = Field::new("pooling", 3);
        pub const OUTPUT: Field<u8> = Field::new("output", 4);
        pub const EDGE_KIND: Field<u8> = Field::new("edge_kind", 5);
        pub const KNN_K: Field<u16> = Field::new("knn_k", 6);
        pub const SIGMA: Field<f32> = Field::new("sigma", 8);
        pub const INPUT_SCALE: Field<f32> = Field::new("input_scale", 12);
        pub const TRAINED_NODES: Field<u32> = Field::new("trained_nodes", 16);
        /// The first of `layers + 1` widths (`WIDTHS.nth(i)`).
        pub const WIDTHS: Field<u32> = Field::new("widths", 20);
    }
}

/// The stable 64-bit identity of a weights file: CRC-64/XZ of all its bytes.
///
/// A map built with one model records this and refuses any other.
pub fn identity(bytes: &[u8]) -> u64 {
    CRC64.checksum(bytes)
}

/// Length of the `CONF` section of a model with `layers` layers.
pub(crate) fn conf_len(layers: usize) -> Option<usize> {
    layers
        .checked_add(1)?
        .checked_mul(4)?
        .checked_add(field::conf::WIDTHS.start())
}

impl FormatError {
    /// A field of `section` past its end.
    pub(crate) fn short(section: crate::Tag) -> impl Fn(Short) -> Self {
        move |short| Self::Truncated { section, short }
    }
}

/// Codes of the enumerations in `CONF`.
pub(crate) mod code {
    use super::*;

    pub fn activation(a: Activation) -> u8 {
        match a {
            Activation::Relu => 0,
            Activation::Identity => 1,
        }
    }
    pub fn pooling(p: Pooling) -> u8 {
        match p {
            Pooling::Attention => 0,
            Pooling::Mean => 1,
        }
    }
    pub fn output(o: Output) -> u8 {
        match o {
            Output::Softmax => 0,
            Output::L2 => 1,
            Output::Identity => 2,
        }
    }
    /// (kind, k, sigma).
    pub fn edge(e: EdgeWeight) -> Option<(u8, u16, f32)> {
        match e {
            EdgeWeight::Distance => Some((0, 0, 0.0)),
            EdgeWeight::Gaussian { sigma } => Some((1, 0, sigma)),
            EdgeWeight::Knn { k, sigma } => Some((2, k, sigma)),
            _ => None,
        }
    }
}

/// A little-endian `f32` array inside a checked file, read without alignment assumptions
/// (a [`floor_graph::wire::Array`] of `f32`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Tensor<'a> {
    values: Array<'a, f32>,
}

impl<'a> Tensor<'a> {
    /// `bytes` as values; `None` unless they are a whole number of `f32`s.
    pub(crate) fn new(bytes: &'a [u8]) -> Option<Self> {
        Some(Self {
            values: Array::new(bytes)?,
        })
    }

    /// Number of values.
    pub const fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether there are no values.
    pub const fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Value `i`, if in range.
    pub fn get(&self, i: usize) -> Option<f32> {
        self.values.get(i)
    }

    /// The values in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f32> + 'a {
        self.values.iter()
    }

    /// Copies the values into `out` (as many as fit) and returns how many were copied.
    pub fn copy_to(&self, out: &mut [f32]) -> usize {
        let mut n = 0;
        for (o, v) in out.iter_mut().zip(self.iter()) {
            *o = v;
            n += 1;
        }
        n
    }

    /// The raw little-endian bytes.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.values.as_bytes()
    }

    /// Values `start..start + len` as a sub-tensor (empty if out of range).
    pub(crate) fn slice(&self, start: usize, len: usize) -> Tensor<'a> {
        Tensor {
            values: self.values.slice(start, len).unwrap_or_default(),
        }
    }
}

impl core::fmt::Debug for Tensor<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Tensor({} values)", self.len())
    }
}

/// The tensors of one GCN layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layer<'a> {
    inputs: usize,
    outputs: usize,
    weight: Tensor<'a>,
    bias: Tensor<'a>,
}

impl<'a> Layer<'a> {
    /// Input width.
    pub const fn inputs(&self) -> usize {
        self.inputs
    }

    /// Output width.
    pub const fn outputs(&self) -> usize {
        self.outputs
    }

    /// The `inputs x outputs` weight matrix, row-major by input.
    pub const fn weight(&self) -> Tensor<'a> {
        self.weight
    }

    /// The bias, `outputs` values.
    pub const fn bias(&self) -> Tensor<'a> {
        self.bias
    }

    /// `W[i][o]`, if in range.
    pub fn weight_at(&self, i: usize, o: usize) -> Option<f32> {
        if o >= self.outputs {
            return None;
        }
        self.weight
            .get(i.checked_mul(self.outputs)?.checked_add(o)?)
    }
}

/// A checked, zero-copy view of a `.fgcn` weights file.
///
/// [`Weights::parse`] checks the whole file once (magic, version, section table, every CRC,
/// every field, every tensor value finite); after that no accessor can panic, and the encoder
/// reads the tensors straight from the bytes.
#[derive(Clone, Copy, PartialEq)]
pub struct Weights<'a> {
    bytes: &'a [u8],
    config: ModelConfig,
    minor: u16,
    tensors: Tensor<'a>,
}

impl<'a> Weights<'a> {
    /// Checks `bytes` and returns the view.
    ///
    /// CRCs are not checked when built with `cfg(fuzzing)`; everything else is.
    ///
    /// # Errors
    /// A [`FormatError`] naming the first problem found: header or table
    /// ([`FormatError::Container`]: `Truncated`, `BadMagic`, `UnsupportedVersion`,
    /// `SectionCount`, `HeaderCrc`, `SectionBounds`, `TrailingBytes`, `SectionCrc`,
    /// `DuplicateSection`, `UnknownRequiredSection`, `MissingSection`), or contents
    /// (`SectionLength`, `BadField`, `NonFiniteTensor`).
    pub fn parse(bytes: &'a [u8]) -> Result<Self, FormatError> {
        let container = Container::parse(bytes, &CONTAINER)?;
        let minor = container.minor();
        let mut conf: Option<&[u8]> = None;
        let mut tens: Option<&[u8]> = None;
        for (tag, body) in container.sections() {
            match tag {
                tag::CONF => conf = Some(body),
                tag::TENS => tens = Some(body),
                tag if tag.is_required() => {
                    return Err(ContainerError::UnknownRequiredSection { tag }.into());
                }
                _ => {}
            }
        }
        let conf = conf.ok_or(ContainerError::MissingSection { tag: tag::CONF })?;
        let tens = tens.ok_or(ContainerError::MissingSection { tag: tag::TENS })?;
        let config = parse_conf(conf)?;

        let expected = config
            .tensor_len()?
            .checked_mul(4)
            .ok_or(ContainerError::TooLarge)?;
        if tens.len() != expected {
            return Err(FormatError::SectionLength {
                tag: tag::TENS,
                expected,
                found: tens.len(),
            });
        }
        // A whole number of `f32`s: its length was just checked.
        let tensors = Tensor::new(tens).ok_or(FormatError::SectionLength {
            tag: tag::TENS,
            expected,
            found: tens.len(),
        })?;
        if let Some(index) = tensors.iter().position(|v| !v.is_finite()) {
            return Err(FormatError::NonFiniteTensor { index });
        }
        Ok(Self {
            bytes,
            config,
            minor,
            tensors,
        })
    }

    /// Same as [`parse`](Self::parse), named after smoltcp's `check`.
    ///
    /// # Errors
    /// As [`parse`](Self::parse).
    pub fn check(bytes: &'a [u8]) -> Result<Self, FormatError> {
        Self::parse(bytes)
    }

    /// The model configuration.
    pub const fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// `(major, minor)` version of the file.
    pub const fn version(&self) -> (u16, u16) {
        (VERSION_MAJOR, self.minor)
    }

    /// The whole file.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The file's stable identity, [`identity`] of its bytes.
    pub fn identity(&self) -> u64 {
        identity(self.bytes)
    }

    /// Every tensor value, in the layout of [`ModelConfig`].
    pub const fn tensors(&self) -> Tensor<'a> {
        self.tensors
    }

    /// Layer `l` (from 0), if it exists.
    pub fn layer(&self, l: usize) -> Option<Layer<'a>> {
        let (inputs, outputs) = self.config.layer_dims(l)?;
        let w = self.config.weight_range(l)?;
        let b = self.config.bias_range(l)?;
        Some(Layer {
            inputs,
            outputs,
            weight: self.tensors.slice(w.start, w.len()),
            bias: self.tensors.slice(b.start, b.len()),
        })
    }

    /// The attention matrix `W_att` (`d x d`, row-major), for attention pooling.
    pub fn attention(&self) -> Option<Tensor<'a>> {
        let r = self.config.attention_range()?;
        Some(self.tensors.slice(r.start, r.len()))
    }

    /// The body of the section tagged `tag` (known or not), if present.
    pub fn section(&self, tag: Tag) -> Option<&'a [u8]> {
        // The bytes were checked by `parse`, so this cannot fail.
        let container = Container::parse(self.bytes, &CONTAINER).ok()?;
        container.section(tag)
    }
}

impl core::fmt::Debug for Weights<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Weights")
            .field("version", &self.version())
            .field("len", &self.bytes.len())
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

fn parse_conf(conf: &[u8]) -> Result<ModelConfig, FormatError> {
    use field::conf as f;
    let bad = |field| FormatError::BadField {
        section: tag::CONF,
        field,
    };
    let short = FormatError::short(tag::CONF);
    let layers = f::LAYERS
        .get(conf)
        .map_err(|_| FormatError::SectionLength {
            tag: tag::CONF,
            expected: f::WIDTHS.start(),
            found: conf.len(),
        })? as usize;
    if !(1..=MAX_LAYERS).contains(&layers) {
        return Err(bad("layers"));
    }
    let expected = conf_len(layers).ok_or(ContainerError::TooLarge)?;
    if conf.len() != expected {
        return Err(FormatError::SectionLength {
            tag: tag::CONF,
            expected,
            found: conf.len(),
        });
    }
    // Every field below lies inside the length just checked; a short read is still an
    // error naming the field, never a default.
    let activation = match f::ACTIVATION.get(conf).map_err(&short)? {
        0 => Activation::Relu,
        1 => Activation::Identity,
        _ => return Err(bad("activation")),
    };
    let pooling = match f::POOLING.get(conf).map_err(&short)? {
        0 => Pooling::Attention,
        1 => Pooling::Mean,
        _ => return Err(bad("pooling")),
    };
    let output = match f::OUTPUT.get(conf).map_err(&short)? {
        0 => Output::Softmax,
        1 => Output::L2,
        2 => Output::Identity,
        _ => return Err(bad("output")),
    };
    let k = f::KNN_K.get(conf).map_err(&short)?;
    let sigma = f::SIGMA.get(conf).map_err(&short)?;
    let edge_weight = match f::EDGE_KIND.get(conf).map_err(&short)? {
        0 if k == 0 && sigma.to_bits() == 0 => EdgeWeight::Distance,
        1 if k == 0 => EdgeWeight::Gaussian { sigma },
        2 => EdgeWeight::Knn { k, sigma },
        0 | 1 => return Err(bad("knn_k/sigma")),
        _ => return Err(bad("edge_kind")),
    };
    if edge_weight.validate().is_err() {
        return Err(bad("knn_k/sigma"));
    }
    let mut widths = [0u32; MAX_LAYERS + 1];
    for (i, w) in widths.iter_mut().take(layers + 1).enumerate() {
        *w = f::WIDTHS.nth(i).get(conf).map_err(&short)?;
    }
    let mut config = ModelConfig::from_raw_widths(widths.get(..=layers).unwrap_or_default())?;
    config.activation = activation;
    config.pooling = pooling;
    config.output = output;
    config.edge_weight = edge_weight;
    config.trained_nodes = f::TRAINED_NODES.get(conf).map_err(&short)?;
    config.input_scale = f::INPUT_SCALE.get(conf).map_err(&short)?;
    config.validate()?;
    Ok(config)
}
