//! Writing weights files, and a seeded initialiser for new models.

use rand_core::RngCore;

use floor_graph::container::{ContainerError, Writer, encoded_len};
use floor_graph::wire::CursorMut;

use crate::format::{CONTAINER, MAX_SECTIONS, VERSION_MINOR, code, conf_len, field};
use crate::{FormatError, ModelConfig, Tag, tag};

/// A model to be written as a `.fgcn` file: its configuration, its tensor values in the
/// layout of [`ModelConfig`], and optional extra sections.
///
/// Following smoltcp's `Repr`: [`buffer_len`](Self::buffer_len) says how many bytes
/// [`emit`](Self::emit) writes into the caller's buffer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightsRepr<'a> {
    /// The configuration.
    pub config: ModelConfig,
    /// All tensor values, [`ModelConfig::tensor_len`] of them.
    pub tensors: &'a [f32],
    /// Optional sections written after the required ones (tags must be optional, that is not
    /// start with an ASCII capital, and distinct). Readers that do not know them skip them.
    pub extra: &'a [(Tag, &'a [u8])],
}

impl<'a> WeightsRepr<'a> {
    /// A model without extra sections.
    pub const fn new(config: ModelConfig, tensors: &'a [f32]) -> Self {
        Self {
            config,
            tensors,
            extra: &[],
        }
    }

    fn sections(&self) -> Result<usize, FormatError> {
        let count = self
            .extra
            .len()
            .checked_add(2)
            .ok_or(ContainerError::TooLarge)?;
        if count > MAX_SECTIONS {
            return Err(ContainerError::SectionCount {
                count: u32::try_from(count).unwrap_or(u32::MAX),
            }
            .into());
        }
        Ok(count)
    }

    /// Bytes [`emit`](Self::emit) writes.
    ///
    /// # Errors
    /// [`FormatError::Container`]: [`ContainerError::TooLarge`] if the file would not fit its
    /// 32-bit offsets, [`ContainerError::SectionCount`] for too many extra sections.
    pub fn buffer_len(&self) -> Result<usize, FormatError> {
        self.sections()?;
        Ok(encoded_len(self.layout()?.map(|(_, len)| len))?)
    }

    /// Tags and body lengths of the sections, in file order: `CONF`, `TENS`, the extras.
    fn layout(&self) -> Result<impl Iterator<Item = (Tag, usize)> + '_, FormatError> {
        let tens = self
            .config
            .tensor_len()?
            .checked_mul(4)
            .ok_or(ContainerError::TooLarge)?;
        let conf = conf_len(self.config.layers()).ok_or(ContainerError::TooLarge)?;
        let fixed = [(tag::CONF, conf), (tag::TENS, tens)];
        Ok(fixed
            .into_iter()
            .chain(self.extra.iter().map(|(t, b)| (*t, b.len()))))
    }

    /// Checks the model and writes the file into the start of `buf`; returns its length.
    ///
    /// # Errors
    /// - [`FormatError::BadField`] from [`ModelConfig::validate`];
    /// - [`FormatError::TensorLength`] / [`FormatError::NonFiniteTensor`] for bad tensors;
    /// - [`FormatError::Container`]: [`ContainerError::UnknownRequiredSection`] /
    ///   [`ContainerError::DuplicateSection`] for an extra section with a required or repeated
    ///   tag, [`ContainerError::BufferLength`] for a short buffer, [`ContainerError::TooLarge`].
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, FormatError> {
        self.config.validate()?;
        let expected = self.config.tensor_len()?;
        if self.tensors.len() != expected {
            return Err(FormatError::TensorLength {
                expected,
                found: self.tensors.len(),
            });
        }
        if let Some(index) = self.tensors.iter().position(|v| !v.is_finite()) {
            return Err(FormatError::NonFiniteTensor { index });
        }
        for (i, (tag, _)) in self.extra.iter().enumerate() {
            if tag.is_required() {
                return Err(ContainerError::UnknownRequiredSection { tag: *tag }.into());
            }
            let repeated = self.extra.get(..i).unwrap_or_default().iter();
            if repeated.map(|(t, _)| t).any(|t| t == tag) {
                return Err(ContainerError::DuplicateSection { tag: *tag }.into());
            }
        }
        let (edge_kind, knn_k, sigma) =
            code::edge(self.config.edge_weight).ok_or(FormatError::BadField {
                section: tag::CONF,
                field: "edge_kind",
            })?;
        let len = self.buffer_len()?;
        let given = buf.len();
        let out = buf
            .get_mut(..len)
            .ok_or(ContainerError::BufferLength { needed: len, given })?;
        let mut layout = [(Tag(*b"    "), 0usize); MAX_SECTIONS];
        let mut count = 0;
        for (slot, entry) in layout.iter_mut().zip(self.layout()?) {
            *slot = entry;
            count += 1;
        }
        let layout = layout.get(..count).unwrap_or_default();
        let mut writer = Writer::new(out, &CONTAINER, VERSION_MINOR, layout)?;

        // CONF body.
        let c = &self.config;
        let conf = writer.body_mut(0).ok_or(ContainerError::TooLarge)?;
        {
            use field::conf as f;
            let short = FormatError::short(tag::CONF);
            let layers = u16::try_from(c.layers()).map_err(|_| ContainerError::TooLarge)?;
            f::LAYERS.set(conf, layers).map_err(&short)?;
            f::ACTIVATION
                .set(conf, code::activation(c.activation))
                .map_err(&short)?;
            f::POOLING
                .set(conf, code::pooling(c.pooling))
                .map_err(&short)?;
            f::OUTPUT
                .set(conf, code::output(c.output))
                .map_err(&short)?;
            f::EDGE_KIND.set(conf, edge_kind).map_err(&short)?;
            f::KNN_K.set(conf, knn_k).map_err(&short)?;
            f::SIGMA.set(conf, sigma).map_err(&short)?;
            f::INPUT_SCALE.set(conf, c.input_scale).map_err(&short)?;
            f::TRAINED_NODES
                .set(conf, c.trained_nodes)
                .map_err(&short)?;
            for (i, &w) in c.widths().iter().enumerate() {
                f::WIDTHS.nth(i).set(conf, w).map_err(&short)?;
            }
        }
        let tens = writer.body_mut(1).ok_or(ContainerError::TooLarge)?;
        CursorMut::new(tens)
            .put_all("tensor", self.tensors.iter().copied())
            .map_err(FormatError::short(tag::TENS))?;
        for (i, &(tag, body)) in self.extra.iter().enumerate() {
            let slot = writer.body_mut(2 + i).ok_or(ContainerError::TooLarge)?;
            CursorMut::new(slot)
                .put_bytes("body", body)
                .map_err(FormatError::short(tag))?;
        }
        writer.finish();
        Ok(len)
    }

    /// [`emit`](Self::emit) into a new vector of exactly [`buffer_len`](Self::buffer_len)
    /// bytes.
    ///
    /// # Errors
    /// As [`emit`](Self::emit).
    #[cfg(any(feature = "alloc", test))]
    pub fn to_vec(&self) -> Result<alloc::vec::Vec<u8>, FormatError> {
        let mut buf = alloc::vec![0u8; self.buffer_len()?];
        self.emit(&mut buf)?;
        Ok(buf)
    }
}

/// Fills `tensors` with new weights for `config`, as PyTorch Geometric initialises
/// `GCNConv` (and SimGNN its attention): Glorot-uniform weight matrices
/// (`U(-a, a)`, `a = sqrt(6 / (fan_in + fan_out))`), zero biases.
///
/// Deterministic: the same `rng` state gives the same values on every platform (a uniform
/// in `[0, 1)` is the top 24 bits of `next_u32` times `2^-24`).
///
/// # Errors
/// [`FormatError::TensorLength`] if `tensors` does not hold [`ModelConfig::tensor_len`]
/// values; [`FormatError::BadField`] for a configuration that does not validate.
pub fn init_glorot<R: RngCore + ?Sized>(
    config: &ModelConfig,
    rng: &mut R,
    tensors: &mut [f32],
) -> Result<(), FormatError> {
    config.validate()?;
    let expected = config.tensor_len()?;
    if tensors.len() != expected {
        return Err(FormatError::TensorLength {
            expected,
            found: tensors.len(),
        });
    }
    tensors.fill(0.0);
    let mut glorot = |range: core::ops::Range<usize>, fan_in: usize, fan_out: usize| {
        let a = libm::sqrtf(6.0 / (fan_in + fan_out) as f32);
        for v in tensors.get_mut(range).unwrap_or_default() {
            let u = (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0);
            *v = (2.0 * u - 1.0) * a;
        }
    };
    for l in 0..config.layers() {
        if let (Some(r), Some((i, o))) = (config.weight_range(l), config.layer_dims(l)) {
            glorot(r, i, o);
        }
    }
    if let Some(r) = config.attention_range() {
        let d = config.embedding_len();
        glorot(r, d, d);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Weights;

    /// A counter-based stand-in RNG: enough for a deterministic test, no extra dependency.
    struct Counter(u64);

    impl RngCore for Counter {
        fn next_u32(&mut self) -> u32 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (self.0 >> 32) as u32
        }
        fn next_u64(&mut self) -> u64 {
            u64::from(self.next_u32()) << 32 | u64::from(self.next_u32())
        }
        fn fill_bytes(&mut self, dst: &mut [u8]) {
            for b in dst {
                *b = self.next_u32() as u8;
            }
        }
    }

    #[test]
    fn to_vec_equals_emit() {
        let config = ModelConfig::paper();
        let mut t = alloc::vec![0.0; config.tensor_len().unwrap()];
        init_glorot(&config, &mut Counter(3), &mut t).unwrap();
        let repr = WeightsRepr::new(config, &t);
        let v = repr.to_vec().unwrap();
        let mut buf = alloc::vec![0xAAu8; v.len() + 3];
        assert_eq!(repr.emit(&mut buf), Ok(v.len()));
        assert_eq!(&buf[..v.len()], &v[..]);
        assert_eq!(Weights::parse(&v).unwrap().config(), &config);
    }
}
