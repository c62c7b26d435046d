//! The weights files committed to the repository, written before the byte readers moved to
//! `floor_graph::wire` (issue 21): read to the same values, and written again byte for byte.
//!
//! `tests/data/committed.txt` was written by [`describe`] when this test was added. Set
//! `FLOOR_BLESS=1` to rewrite it (only when the format changes on purpose).

use std::fmt::Write as _;
use std::path::PathBuf;

use floor_gcn::{Weights, WeightsRepr};

const FILES: [&str; 3] = [
    "../models/default.fgcn",
    "../models/paper.fgcn",
    "../examples/embedded-cortex-m/data/weights.fgcn",
];

/// 64-bit FNV-1a.
fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// What the reader gives for `w`, as text; tensors as a digest of their bits.
fn describe(name: &str, w: &Weights<'_>) -> String {
    let mut s = String::new();
    let out = &mut s;
    writeln!(out, "file {name}").unwrap();
    writeln!(
        out,
        "  version {:?} identity {:016x}",
        w.version(),
        w.identity()
    )
    .unwrap();
    writeln!(out, "  config {:?}", w.config()).unwrap();
    let bits = |t: floor_gcn::Tensor<'_>| fnv1a(t.iter().flat_map(|v| v.to_bits().to_le_bytes()));
    let t = w.tensors();
    writeln!(out, "  tensors {} values, digest {:016x}", t.len(), bits(t)).unwrap();
    writeln!(out, "  first {:?} last {:?}", t.get(0), t.get(t.len() - 1)).unwrap();
    assert!(t.get(t.len()).is_none());
    for l in 0.. {
        let Some(layer) = w.layer(l) else { break };
        writeln!(
            out,
            "  layer {l} {} x {} weight {:016x} bias {:016x} w[1][2] {:?}",
            layer.inputs(),
            layer.outputs(),
            bits(layer.weight()),
            bits(layer.bias()),
            layer.weight_at(1, 2)
        )
        .unwrap();
    }
    if let Some(a) = w.attention() {
        writeln!(out, "  attention {} values {:016x}", a.len(), bits(a)).unwrap();
    }
    s
}

#[test]
fn committed_weights_read_as_before_and_write_back_byte_for_byte() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut text = String::new();
    for name in FILES {
        let bytes = std::fs::read(root.join(name)).unwrap();
        let w = Weights::parse(&bytes).unwrap();
        text += &describe(name, &w);
        let mut tensors = vec![0.0; w.tensors().len()];
        assert_eq!(w.tensors().copy_to(&mut tensors), tensors.len());
        let repr = WeightsRepr::new(*w.config(), &tensors);
        let mut again = vec![0; repr.buffer_len().unwrap()];
        assert_eq!(repr.emit(&mut again), Ok(bytes.len()));
        assert!(again == bytes, "{name} is not written back byte for byte");
    }
    let path = root.join("tests/data/committed.txt");
    if std::env::var_os("FLOOR_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let expected = std::fs::read_to_string(&path).unwrap();
    for (n, (a, b)) in expected.lines().zip(text.lines()).enumerate() {
        assert_eq!(a, b, "{}: line {} differs", path.display(), n + 1);
    }
    assert_eq!(expected.lines().count(), text.lines().count());
}
