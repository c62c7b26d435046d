//! Every single-bit flip and every truncation of a small valid weights file is refused, and
//! the error names the problem: the damaged section for a flip in a section body, the header
//! for a flip in the header or section table, and the section cut short for a truncation.

use floor_gcn::{
    ContainerError, FormatError, MAGIC, MAX_SECTIONS, ModelConfig, Tag, VERSION_MAJOR, Weights,
    WeightsRepr,
};
use floor_graph::container::{Container, Format};

/// A two-layer model (128 -> 4 -> 2): a complete file of about 2 KB.
fn small_weights() -> Vec<u8> {
    let config = ModelConfig::with_widths(&[128, 4, 2]).expect("valid widths");
    let len = config.tensor_len().expect("sizes fit");
    let tensors: Vec<f32> = (0..len)
        .map(|i| ((i * 37 % 101) as f32 - 50.0) / 64.0)
        .collect();
    let repr = WeightsRepr::new(config, &tensors);
    let mut file = vec![0u8; repr.buffer_len().expect("sizes fit")];
    repr.emit(&mut file).expect("emits");
    file
}

/// `(tag, start, end)` of every section, in file order, and where the section table ends.
fn layout(bytes: &[u8]) -> (Vec<(Tag, usize, usize)>, usize) {
    let format = Format {
        magic: MAGIC,
        major: VERSION_MAJOR,
        max_sections: MAX_SECTIONS,
    };
    let container = Container::parse(bytes, &format).expect("valid container");
    let base = bytes.as_ptr() as usize;
    let sections: Vec<_> = container
        .sections()
        .map(|(tag, body)| {
            let start = body.as_ptr() as usize - base;
            (tag, start, start + body.len())
        })
        .collect();
    let table_end = 16 + 16 * sections.len();
    (sections, table_end)
}

#[test]
fn the_sample_is_valid() {
    let bytes = small_weights();
    let weights = Weights::parse(&bytes).expect("the unchanged file parses");
    assert_eq!(weights.config().embedding_len(), 2);
}

#[test]
fn every_bit_flip_is_refused_naming_where() {
    let bytes = small_weights();
    let (sections, table_end) = layout(&bytes);
    let mut flipped = bytes.clone();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            flipped[i] ^= 1 << bit;
            let err = Weights::parse(&flipped).expect_err("a flipped bit must be refused");
            flipped[i] ^= 1 << bit;
            if i < table_end {
                assert!(
                    matches!(
                        err,
                        FormatError::Container(ContainerError::BadMagic { .. })
                            | FormatError::Container(ContainerError::UnsupportedVersion { .. })
                            | FormatError::Container(ContainerError::SectionCount { .. })
                            | FormatError::Container(ContainerError::Truncated { .. })
                            | FormatError::Container(ContainerError::HeaderCrc)
                    ),
                    "byte {i} bit {bit} (header): {err:?}"
                );
                assert!(err.to_string().starts_with("weights file: "), "{err}");
            } else {
                let &(tag, ..) = sections
                    .iter()
                    .find(|&&(_, start, end)| (start..end).contains(&i))
                    .expect("sections cover the file after the table");
                assert_eq!(
                    err,
                    FormatError::Container(ContainerError::SectionCrc { tag }),
                    "byte {i} bit {bit}"
                );
                assert!(err.to_string().contains(&tag.to_string()), "{err}");
            }
        }
    }
}

#[test]
fn every_truncation_is_refused_naming_the_cut_section() {
    let bytes = small_weights();
    let (sections, table_end) = layout(&bytes);
    for len in 0..bytes.len() {
        let err = Weights::parse(&bytes[..len]).expect_err("a truncated file must be refused");
        if len < table_end {
            assert!(
                matches!(
                    err,
                    FormatError::Container(ContainerError::Truncated { .. })
                ),
                "length {len}: {err:?}"
            );
            assert!(err.to_string().contains("truncated"), "{err}");
        } else {
            let &(tag, ..) = sections
                .iter()
                .find(|&&(_, _, end)| end > len)
                .expect("some section runs past the cut");
            assert_eq!(
                err,
                FormatError::Container(ContainerError::SectionBounds { tag }),
                "length {len}"
            );
            assert!(err.to_string().contains(&tag.to_string()), "{err}");
        }
    }
}
