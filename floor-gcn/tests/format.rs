//! The `.fgcn` file: layout as documented, round trips, and every kind of damage refused with
//! an error naming it.

mod common;

use common::*;
use crc::{CRC_32_ISCSI, Crc};
use floor_gcn::{
    Activation, ContainerError, FormatError, ModelConfig, Output, Pooling, Tag, Weights,
    WeightsRepr, identity, tag,
};
use floor_graph::EdgeWeight;
use proptest::prelude::*;

const CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// An independent writer of the documented layout: header, table, sections back to back.
fn build(version: (u16, u16), sections: &[([u8; 4], Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(b"FGCN");
    out.extend_from_slice(&version.0.to_le_bytes());
    out.extend_from_slice(&version.1.to_le_bytes());
    out.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    let mut offset = 16 + 16 * sections.len();
    for (tag, body) in sections {
        out.extend_from_slice(tag);
        out.extend_from_slice(&(offset as u32).to_le_bytes());
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend_from_slice(&CRC32C.checksum(body).to_le_bytes());
        offset += body.len();
    }
    for (_, body) in sections {
        out.extend_from_slice(body);
    }
    reseal_header(&mut out);
    out
}

fn reseal_header(file: &mut [u8]) {
    let count = u32::from_le_bytes(file[8..12].try_into().unwrap()) as usize;
    let mut digest = CRC32C.digest();
    digest.update(&file[..12]);
    digest.update(&file[16..16 + 16 * count]);
    let crc = digest.finalize();
    file[12..16].copy_from_slice(&crc.to_le_bytes());
}

/// `CONF` of the documented layout.
#[allow(clippy::too_many_arguments)]
fn conf(
    widths: &[u32],
    activation: u8,
    pooling: u8,
    output: u8,
    edge: (u8, u16, f32),
    input_scale: f32,
    trained_nodes: u32,
) -> Vec<u8> {
    let mut c = Vec::new();
    c.extend_from_slice(&((widths.len() - 1) as u16).to_le_bytes());
    c.extend_from_slice(&[activation, pooling, output, edge.0]);
    c.extend_from_slice(&edge.1.to_le_bytes());
    c.extend_from_slice(&edge.2.to_le_bytes());
    c.extend_from_slice(&input_scale.to_le_bytes());
    c.extend_from_slice(&trained_nodes.to_le_bytes());
    for w in widths {
        c.extend_from_slice(&w.to_le_bytes());
    }
    c
}

fn tens(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A small model (128 -> 3 -> 2, attention, Gaussian edges) and its tensors.
fn small() -> (ModelConfig, Vec<f32>) {
    let c = config(
        &[128, 3, 2],
        EdgeWeight::Gaussian { sigma: 0.25 },
        Pooling::Attention,
        Output::L2,
    );
    let t = tensors(&c, &mut rng(11));
    (c, t)
}

fn small_conf() -> Vec<u8> {
    conf(&[128, 3, 2], 0, 0, 1, (1, 0, 0.25), 1.0 / 512.0, 256)
}

fn parse(bytes: &[u8]) -> Result<(), FormatError> {
    Weights::parse(bytes).map(|_| ())
}

#[test]
fn writer_emits_the_documented_layout() {
    let (c, t) = small();
    let ours = file(c, &t);
    let theirs = build((1, 0), &[(*b"CONF", small_conf()), (*b"TENS", tens(&t))]);
    assert_eq!(ours, theirs);
    let w = Weights::parse(&ours).unwrap();
    assert_eq!(w.config(), &c);
    assert_eq!(w.version(), (1, 0));
    assert_eq!(w.tensors().iter().collect::<Vec<_>>(), t);
    let layer = w.layer(1).unwrap();
    assert_eq!((layer.inputs(), layer.outputs()), (3, 2));
    assert_eq!(layer.weight_at(2, 1), Some(t[128 * 3 + 3 + 2 * 2 + 1]));
    assert_eq!(layer.weight_at(3, 0), None);
    assert_eq!(layer.bias().get(1), Some(t[128 * 3 + 3 + 6 + 1]));
    assert!(w.layer(2).is_none());
    assert_eq!(w.attention().unwrap().len(), 4);
}

#[test]
fn default_model_sizes() {
    let c = ModelConfig::paper();
    // 128*64+64 + 64*32+32 + 32*16+16 + 16*16 (attention).
    assert_eq!(c.tensor_len(), Ok(11_120));
    let len = WeightsRepr::new(c, &[]).buffer_len().unwrap();
    // Header 16, table 2 x 16, CONF 20 + 4 x 4, TENS 4 x 11 120.
    assert_eq!(len, 16 + 32 + 36 + 44_480);
    println!("default weights file: {len} bytes");
}

#[test]
fn identity_is_crc64_xz() {
    // The CRC-64/XZ check value.
    assert_eq!(identity(b"123456789"), 0x995D_C9BB_DF19_39FA);
    let (c, t) = small();
    let a = file(c, &t);
    let mut t2 = t.clone();
    t2[5] += 1.0;
    assert_eq!(Weights::parse(&a).unwrap().identity(), identity(&a));
    assert_ne!(identity(&a), identity(&file(c, &t2)));
}

#[test]
fn every_truncation_is_refused() {
    let (c, t) = small();
    let bytes = file(c, &t);
    for len in 0..bytes.len() {
        assert!(
            parse(&bytes[..len]).is_err(),
            "truncation to {len} bytes accepted"
        );
    }
    assert_eq!(
        parse(&bytes[..10]),
        Err(FormatError::Container(ContainerError::Truncated {
            needed: 16,
            len: 10
        }))
    );
    assert_eq!(
        parse(&bytes[..40]),
        Err(FormatError::Container(ContainerError::Truncated {
            needed: 48,
            len: 40
        }))
    );
    assert_eq!(
        parse(&bytes[..bytes.len() - 1]),
        Err(FormatError::Container(ContainerError::SectionBounds {
            tag: tag::TENS
        }))
    );
}

#[test]
fn every_single_bit_flip_is_refused() {
    let (c, t) = small();
    let mut bytes = file(c, &t);
    for i in 0..bytes.len() {
        for bit in 0..8 {
            bytes[i] ^= 1 << bit;
            assert!(
                parse(&bytes).is_err(),
                "flip of bit {bit} of byte {i} accepted"
            );
            bytes[i] ^= 1 << bit;
        }
    }
    assert!(parse(&bytes).is_ok());
    bytes[100] ^= 4;
    assert_eq!(
        parse(&bytes),
        Err(FormatError::Container(ContainerError::SectionCrc {
            tag: tag::TENS
        }))
    );
    bytes[100] ^= 4;
    bytes[20] ^= 4;
    assert_eq!(
        parse(&bytes),
        Err(FormatError::Container(ContainerError::HeaderCrc))
    );
}

#[test]
fn header_problems_are_named() {
    let (_, t) = small();
    let good = || vec![(*b"CONF", small_conf()), (*b"TENS", tens(&t))];
    let mut bad_magic = build((1, 0), &good());
    bad_magic[0] = b'X';
    assert_eq!(
        parse(&bad_magic),
        Err(FormatError::Container(ContainerError::BadMagic {
            expected: *b"FGCN"
        }))
    );
    assert_eq!(
        parse(&build((2, 0), &good())),
        Err(FormatError::Container(ContainerError::UnsupportedVersion {
            major: 2,
            minor: 0
        }))
    );
    // A later minor version of major 1 is read.
    assert!(parse(&build((1, 7), &good())).is_ok());
    let mut zero = build((1, 0), &good());
    zero[8..12].copy_from_slice(&0u32.to_le_bytes());
    assert_eq!(
        parse(&zero),
        Err(FormatError::Container(ContainerError::SectionCount {
            count: 0
        }))
    );
    let mut many = build((1, 0), &good());
    many[8..12].copy_from_slice(&33u32.to_le_bytes());
    assert_eq!(
        parse(&many),
        Err(FormatError::Container(ContainerError::SectionCount {
            count: 33
        }))
    );
    let mut trailing = build((1, 0), &good());
    let len = trailing.len();
    trailing.push(0);
    assert_eq!(
        parse(&trailing),
        Err(FormatError::Container(ContainerError::TrailingBytes {
            end: len,
            len: len + 1
        }))
    );
}

#[test]
fn table_problems_are_named() {
    let (_, t) = small();
    let (conf, tens) = (small_conf(), tens(&t));
    assert_eq!(
        parse(&build((1, 0), &[(*b"CONF", conf.clone())])),
        Err(FormatError::Container(ContainerError::MissingSection {
            tag: tag::TENS
        }))
    );
    assert_eq!(
        parse(&build((1, 0), &[(*b"TENS", tens.clone())])),
        Err(FormatError::Container(ContainerError::MissingSection {
            tag: tag::CONF
        }))
    );
    assert_eq!(
        parse(&build(
            (1, 0),
            &[
                (*b"CONF", conf.clone()),
                (*b"CONF", conf.clone()),
                (*b"TENS", tens.clone())
            ]
        )),
        Err(FormatError::Container(ContainerError::DuplicateSection {
            tag: tag::CONF
        }))
    );
    assert_eq!(
        parse(&build(
            (1, 0),
            &[
                (*b"CONF", conf.clone()),
                (*b"QUAN", vec![1, 2, 3]),
                (*b"TENS", tens.clone())
            ]
        )),
        Err(FormatError::Container(
            ContainerError::UnknownRequiredSection { tag: Tag(*b"QUAN") }
        ))
    );
    // Unknown optional sections are skipped, anywhere, and readable by tag.
    let with_optional = build(
        (1, 1),
        &[
            (*b"note", b"trained 3000 steps".to_vec()),
            (*b"CONF", conf.clone()),
            (*b"TENS", tens.clone()),
            (*b"q8\0\0", vec![9; 5]),
        ],
    );
    let w = Weights::parse(&with_optional).unwrap();
    assert_eq!(w.section(Tag(*b"note")), Some(&b"trained 3000 steps"[..]));
    assert_eq!(w.section(Tag(*b"q8\0\0")), Some(&[9u8; 5][..]));
    assert_eq!(w.section(Tag(*b"none")), None);
    assert_eq!(w.version(), (1, 1));
    // A gap between sections.
    let mut gap = build(
        (1, 0),
        &[(*b"CONF", conf.clone()), (*b"TENS", tens.clone())],
    );
    let entry = 16 + 16; // second entry
    let off = u32::from_le_bytes(gap[entry + 4..entry + 8].try_into().unwrap());
    gap[entry + 4..entry + 8].copy_from_slice(&(off + 1).to_le_bytes());
    reseal_header(&mut gap);
    assert_eq!(
        parse(&gap),
        Err(FormatError::Container(ContainerError::SectionBounds {
            tag: tag::TENS
        }))
    );
    // A length past the end.
    let mut long = build((1, 0), &[(*b"CONF", conf), (*b"TENS", tens)]);
    long[entry + 8..entry + 12].copy_from_slice(&u32::MAX.to_le_bytes());
    reseal_header(&mut long);
    assert_eq!(
        parse(&long),
        Err(FormatError::Container(ContainerError::SectionBounds {
            tag: tag::TENS
        }))
    );
}

#[test]
fn field_problems_are_named() {
    let (_, t) = small();
    let scale = 1.0 / 512.0;
    let gauss = (1, 0, 0.25);
    let check = |conf: Vec<u8>, tensors: &[f32], field: &'static str| {
        let f = build((1, 0), &[(*b"CONF", conf), (*b"TENS", tens(tensors))]);
        assert_eq!(
            parse(&f),
            Err(FormatError::BadField {
                section: tag::CONF,
                field
            }),
            "{field}"
        );
    };
    let w = [128, 3, 2];
    check(conf(&w, 2, 0, 1, gauss, scale, 256), &t, "activation");
    check(conf(&w, 0, 2, 1, gauss, scale, 256), &t, "pooling");
    check(conf(&w, 0, 0, 3, gauss, scale, 256), &t, "output");
    check(conf(&w, 0, 0, 1, (3, 0, 0.25), scale, 256), &t, "edge_kind");
    check(
        conf(&w, 0, 0, 1, (0, 0, 0.25), scale, 256),
        &t,
        "knn_k/sigma",
    );
    check(
        conf(&w, 0, 0, 1, (1, 2, 0.25), scale, 256),
        &t,
        "knn_k/sigma",
    );
    check(
        conf(&w, 0, 0, 1, (1, 0, -1.0), scale, 256),
        &t,
        "knn_k/sigma",
    );
    check(
        conf(&w, 0, 0, 1, (2, 0, 0.25), scale, 256),
        &t,
        "knn_k/sigma",
    );
    check(
        conf(&w, 0, 0, 1, (1, 0, f32::NAN), scale, 256),
        &t,
        "knn_k/sigma",
    );
    check(conf(&w, 0, 0, 1, gauss, 0.0, 256), &t, "input_scale");
    check(
        conf(&w, 0, 0, 1, gauss, f32::INFINITY, 256),
        &t,
        "input_scale",
    );
    check(conf(&w, 0, 0, 1, gauss, scale, 2), &t, "trained_nodes");
    check(conf(&[127, 3, 2], 0, 0, 1, gauss, scale, 256), &t, "widths");
    check(conf(&[128, 0, 2], 0, 0, 1, gauss, scale, 256), &t, "widths");
    check(
        conf(&[128, 3, 129], 0, 0, 1, gauss, scale, 256),
        &t,
        "widths",
    );
    check(
        conf(&[128, 5000, 2], 0, 0, 1, gauss, scale, 256),
        &t,
        "widths",
    );
    check(conf(&[128], 0, 0, 1, gauss, scale, 256), &t, "layers");
    check(conf(&[128; 10], 0, 0, 1, gauss, scale, 256), &t, "layers");

    // Lengths that disagree with the configuration.
    let mut short_conf = small_conf();
    short_conf.pop();
    let f = build((1, 0), &[(*b"CONF", short_conf), (*b"TENS", tens(&t))]);
    assert_eq!(
        parse(&f),
        Err(FormatError::SectionLength {
            tag: tag::CONF,
            expected: 32,
            found: 31
        })
    );
    let f = build(
        (1, 0),
        &[(*b"CONF", small_conf()), (*b"TENS", tens(&t[1..]))],
    );
    assert_eq!(
        parse(&f),
        Err(FormatError::SectionLength {
            tag: tag::TENS,
            expected: 4 * t.len(),
            found: 4 * t.len() - 4
        })
    );
    // Mean pooling has no attention matrix: the same tensors are 4 values too many.
    let mean = conf(&w, 0, 1, 1, gauss, scale, 256);
    let f = build((1, 0), &[(*b"CONF", mean), (*b"TENS", tens(&t))]);
    assert!(matches!(
        parse(&f),
        Err(FormatError::SectionLength { tag: tag::TENS, .. })
    ));
    let mut nan = t.clone();
    nan[7] = f32::NAN;
    let f = build((1, 0), &[(*b"CONF", small_conf()), (*b"TENS", tens(&nan))]);
    assert_eq!(parse(&f), Err(FormatError::NonFiniteTensor { index: 7 }));
}

#[test]
fn writer_refuses_bad_models() {
    let (c, t) = small();
    let repr = WeightsRepr::new(c, &t);
    let len = repr.buffer_len().unwrap();
    let mut buf = vec![0u8; len + 10];
    assert_eq!(repr.emit(&mut buf), Ok(len));
    assert_eq!(
        repr.emit(&mut buf[..len - 1]),
        Err(FormatError::Container(ContainerError::BufferLength {
            needed: len,
            given: len - 1
        }))
    );
    assert_eq!(
        WeightsRepr::new(c, &t[1..]).emit(&mut buf),
        Err(FormatError::TensorLength {
            expected: t.len(),
            found: t.len() - 1
        })
    );
    let mut inf = t.clone();
    inf[3] = f32::INFINITY;
    assert_eq!(
        WeightsRepr::new(c, &inf).emit(&mut buf),
        Err(FormatError::NonFiniteTensor { index: 3 })
    );
    let mut bad = c;
    bad.input_scale = -1.0;
    assert_eq!(
        WeightsRepr::new(bad, &t).emit(&mut buf),
        Err(FormatError::BadField {
            section: tag::CONF,
            field: "input_scale"
        })
    );
    let required: &[(Tag, &[u8])] = &[(Tag(*b"XTRA"), b"")];
    let repr = WeightsRepr {
        extra: required,
        ..WeightsRepr::new(c, &t)
    };
    assert_eq!(
        repr.emit(&mut buf),
        Err(FormatError::Container(
            ContainerError::UnknownRequiredSection { tag: Tag(*b"XTRA") }
        ))
    );
    let twice: &[(Tag, &[u8])] = &[(Tag(*b"note"), b"a"), (Tag(*b"note"), b"b")];
    let repr = WeightsRepr {
        extra: twice,
        ..WeightsRepr::new(c, &t)
    };
    assert_eq!(
        repr.emit(&mut buf),
        Err(FormatError::Container(ContainerError::DuplicateSection {
            tag: Tag(*b"note")
        }))
    );
    assert!(ModelConfig::with_widths(&[128]).is_err());
    assert!(ModelConfig::with_widths(&[64, 8]).is_err());
    assert!(ModelConfig::with_widths(&[128, 8, 200]).is_err());
}

#[test]
fn errors_say_what_and_where() {
    let e = FormatError::BadField {
        section: tag::CONF,
        field: "pooling",
    };
    assert_eq!(
        e.to_string(),
        "weights file: section CONF: field `pooling` out of range or inconsistent"
    );
    assert_eq!(
        FormatError::Container(ContainerError::SectionCrc {
            tag: Tag(*b"q8\0\x01")
        })
        .to_string(),
        "weights file: section q8\\x00\\x01 damaged (CRC mismatch)"
    );
    let e = FormatError::from(ContainerError::Truncated {
        needed: 48,
        len: 40,
    });
    assert_eq!(
        e.to_string(),
        "weights file: file truncated: 40 bytes, the header and section table need 48"
    );
    assert!(core::error::Error::source(&e).is_some());
}

#[test]
fn glorot_init_is_seeded_and_bounded() {
    let c = ModelConfig::paper();
    let mut a = vec![0.0; c.tensor_len().unwrap()];
    let mut b = a.clone();
    floor_gcn::init_glorot(&c, &mut rng(5), &mut a).unwrap();
    floor_gcn::init_glorot(&c, &mut rng(5), &mut b).unwrap();
    assert_eq!(a, b);
    floor_gcn::init_glorot(&c, &mut rng(6), &mut b).unwrap();
    assert_ne!(a, b);
    let first = &a[c.weight_range(0).unwrap()];
    let bound = (6.0f32 / (128.0 + 64.0)).sqrt();
    assert!(first.iter().all(|v| v.abs() <= bound));
    // Uniform on [-a, a]: mean near 0, variance a^2 / 3 (8192 samples, 5 sigma bounds).
    let n = first.len() as f32;
    let mean = first.iter().sum::<f32>() / n;
    let var = first.iter().map(|v| v * v).sum::<f32>() / n;
    assert!(mean.abs() < 5.0 * bound / (3.0 * n).sqrt(), "mean {mean}");
    assert!(
        (var / (bound * bound / 3.0) - 1.0).abs() < 0.05,
        "variance {var}"
    );
    assert!(a[c.bias_range(0).unwrap()].iter().all(|&v| v == 0.0));
    assert!(a[c.attention_range().unwrap()].iter().any(|&v| v != 0.0));
    assert_eq!(
        floor_gcn::init_glorot(&c, &mut rng(5), &mut a[1..]),
        Err(FormatError::TensorLength {
            expected: 11_120,
            found: 11_119
        })
    );
}

fn any_config() -> impl Strategy<Value = ModelConfig> {
    (
        prop::collection::vec(1usize..=12, 1..=4),
        0u8..3,
        any::<bool>(),
        any::<bool>(),
        0u8..3,
        (1u16..50, 0.01f32..2.0),
        3u32..2000,
        1e-4f32..1.0,
    )
        .prop_map(
            |(hidden, out, relu, attention, edge, (k, sigma), nodes, scale)| {
                let mut widths = vec![128];
                widths.extend(hidden);
                let mut c = ModelConfig::with_widths(&widths).unwrap();
                c.activation = if relu {
                    Activation::Relu
                } else {
                    Activation::Identity
                };
                c.pooling = if attention {
                    Pooling::Attention
                } else {
                    Pooling::Mean
                };
                c.output = [Output::Softmax, Output::L2, Output::Identity][out as usize];
                c.edge_weight = match edge {
                    0 => EdgeWeight::Distance,
                    1 => EdgeWeight::Gaussian { sigma },
                    _ => EdgeWeight::Knn { k, sigma },
                };
                c.trained_nodes = nodes;
                c.input_scale = scale;
                c
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn round_trip(config in any_config(), seed in any::<u64>(), note in prop::collection::vec(any::<u8>(), 0..40)) {
        let mut r = rng(seed);
        let n = config.tensor_len().unwrap();
        // Any finite f32, including subnormals and -0.
        let t: Vec<f32> = (0..n)
            .map(|_| loop {
                let v = f32::from_bits(rand_core::RngCore::next_u32(&mut r));
                if v.is_finite() { break v; }
            })
            .collect();
        let extra: &[(Tag, &[u8])] = &[(Tag(*b"note"), &note)];
        let repr = WeightsRepr { extra, ..WeightsRepr::new(config, &t) };
        let mut bytes = vec![0u8; repr.buffer_len().unwrap()];
        prop_assert_eq!(repr.emit(&mut bytes), Ok(bytes.len()));
        let w = Weights::parse(&bytes).unwrap();
        prop_assert_eq!(w.config(), &config);
        let back: Vec<u32> = w.tensors().iter().map(f32::to_bits).collect();
        let orig: Vec<u32> = t.iter().map(|v| v.to_bits()).collect();
        prop_assert_eq!(back, orig);
        prop_assert_eq!(w.section(Tag(*b"note")), Some(&note[..]));
        prop_assert_eq!(w.identity(), identity(&bytes));
        // And back: the parsed view re-emitted gives the same bytes.
        let mut values = vec![0.0f32; w.tensors().len()];
        prop_assert_eq!(w.tensors().copy_to(&mut values), values.len());
        let again: &[(Tag, &[u8])] = &[(Tag(*b"note"), w.section(Tag(*b"note")).unwrap())];
        let repr = WeightsRepr { extra: again, ..WeightsRepr::new(*w.config(), &values) };
        let mut bytes2 = vec![0u8; repr.buffer_len().unwrap()];
        prop_assert_eq!(repr.emit(&mut bytes2), Ok(bytes.len()));
        prop_assert_eq!(&bytes2, &bytes);
        for l in 0..config.layers() {
            let layer = w.layer(l).unwrap();
            let r = config.weight_range(l).unwrap();
            prop_assert_eq!(layer.weight().len(), r.len());
            prop_assert_eq!(layer.weight().get(0).map(f32::to_bits), Some(t[r.start].to_bits()));
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = Weights::parse(&bytes);
    }
}
