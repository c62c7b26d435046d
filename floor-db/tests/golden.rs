//! Map files written before the byte readers moved to `floor_graph::wire` (issue 21): the
//! builder still writes them byte for byte, and the reader still gives the same values.
//!
//! `tests/data/*.fmap` and their `.txt` dumps were written by this test's builders and
//! [`dump`] at the commit that added them. Set `FLOOR_BLESS=1` to rewrite them (only when the
//! format changes on purpose).
#![cfg(feature = "alloc")]

use std::fmt::Write as _;
use std::path::PathBuf;

use floor_db::{CompressOptions, Map, MapBuilder, MapImage, Quantization, Selection, VoteOptions};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};

/// A fixed sequence of numbers, the same on every platform.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) as u32
    }
    /// Uniform on `[lo, hi)`, `f64`.
    fn unit(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * f64::from(self.next()) / f64::from(1u32 << 31)
    }
}

const CAMERA: Camera = Camera::ideal(404, 304, 0.000_27);

fn builder(seed: u64, quantization: Quantization) -> MapBuilder {
    let mut rng = Lcg(seed);
    let dim = 8;
    let mut b = MapBuilder::new(CAMERA, 0x0123_4567_89ab_cdef, 16, dim, quantization).unwrap();
    b.mount(Pose2::new(0.01, -0.02, 0.3)).unwrap();
    for _ in 0..12 {
        let count = rng.next() as usize % 7;
        let pose = [
            rng.unit(-0.5, 0.5),
            rng.unit(-0.5, 0.5),
            rng.unit(-3.0, 3.0),
        ];
        let embedding: Vec<f32> = (0..dim)
            .map(|_| match quantization {
                Quantization::SqrtU8 => rng.unit(0.0, 0.3) as f32,
                _ => rng.unit(-1.0, 1.0) as f32,
            })
            .collect();
        let keypoints: Vec<Keypoint> = (0..count)
            .map(|_| {
                Keypoint::at(
                    rng.unit(0.0, 403.0) as f32,
                    rng.unit(0.0, 303.0) as f32,
                    rng.unit(0.0, 1.0) as f32,
                )
            })
            .collect();
        let descriptors: Vec<Descriptor> = (0..count)
            .map(|_| Descriptor(core::array::from_fn(|_| (rng.next() % 120) as u8)))
            .collect();
        b.add(&MapImage {
            pose,
            embedding: &embedding,
            keypoints: &keypoints,
            descriptors: &descriptors,
        })
        .unwrap();
    }
    b
}

/// Every optional section of minor 2: compressed keypoints (`KCOD`, `pcab`), the descriptor
/// index, spatial cells and the `ivfq` inverted file.
fn full() -> Vec<u8> {
    let mut b = builder(7, Quantization::SymmetricI8);
    b.vote_index(VoteOptions {
        dims: 4,
        per_image: 3,
        leaf: 2,
    })
    .unwrap();
    b.spatial_cells(0.3).unwrap();
    b.inverted_file(3, 1).unwrap();
    b.compress_keypoints(CompressOptions {
        dims: 4,
        max_keypoints: 4,
        selection: Selection::Strongest,
    })
    .unwrap();
    b.build().unwrap()
}

/// Full descriptors (`DESC`), square-root quantization and minor 1's `ivfl` inverted file.
fn plain() -> Vec<u8> {
    let mut b = builder(11, Quantization::SqrtU8);
    b.inverted_file_global_scale(2, 5).unwrap();
    b.build().unwrap()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Every value the reader gives, as text.
fn dump(bytes: &[u8]) -> String {
    let map = Map::parse(bytes).unwrap();
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "version {:?}", map.version()).unwrap();
    for (tag, len) in map.sections() {
        writeln!(w, "section {tag} {len}").unwrap();
    }
    writeln!(
        w,
        "images {} keypoints {} dim {} quantization {:?} nodes {} model {:016x}",
        map.len(),
        map.keypoint_count(),
        map.dim(),
        map.quantization(),
        map.nodes(),
        map.model_identity()
    )
    .unwrap();
    writeln!(w, "camera {:?}", map.camera()).unwrap();
    writeln!(w, "mount {:?}", map.mount()).unwrap();
    writeln!(w, "code dims {:?}", map.keypoint_code_dims()).unwrap();
    let mut embedding = vec![0.0f32; map.dim()];
    for i in 0..map.len() {
        map.embedding(i, &mut embedding).unwrap();
        writeln!(w, "image {i} pose {:?}", map.pose(i).unwrap()).unwrap();
        writeln!(w, "  codes {:?}", map.embedding_codes(i).unwrap()).unwrap();
        writeln!(w, "  embedding {embedding:?}").unwrap();
        let kps = map.keypoints(i).unwrap();
        for j in 0..kps.len() {
            writeln!(w, "  keypoint {j} {:?}", kps.position(j).unwrap()).unwrap();
            if let Some(code) = kps.code(j) {
                writeln!(w, "    code {code:?}").unwrap();
            }
            if let Some(d) = kps.descriptor(j) {
                writeln!(w, "    descriptor {}", hex(d)).unwrap();
            }
        }
    }
    assert!(map.pose(map.len()).is_none() && map.keypoints(map.len()).is_none());
    if let Some(pca) = map.pca() {
        writeln!(w, "pca dims {} scale {:?}", pca.dims(), pca.scale()).unwrap();
        let mean: Vec<f32> = (0..128).map(|j| pca.mean(j).unwrap()).collect();
        writeln!(w, "  mean {mean:?}").unwrap();
        for i in 0..pca.dims() {
            let row: Vec<f32> = (0..128).map(|j| pca.component(i, j).unwrap()).collect();
            writeln!(w, "  component {i} {row:?}").unwrap();
        }
        assert!(pca.mean(128).is_none() && pca.component(0, 128).is_none());
        assert!(pca.component(pca.dims(), 0).is_none());
    }
    if let Some(vote) = map.vote_index() {
        writeln!(
            w,
            "vote entries {} dims {} depth {}",
            vote.len(),
            vote.dims(),
            vote.depth()
        )
        .unwrap();
        for e in 0..vote.len() {
            writeln!(w, "  entry {e} {:?}", vote.entry(e).unwrap()).unwrap();
        }
        assert!(vote.entry(vote.len()).is_none());
        let (code, _) = vote.entry(0).unwrap();
        writeln!(w, "  nearest {:?}", vote.nearest(code, 4, 8)).unwrap();
    }
    if let Some(cells) = map.cells() {
        let (columns, rows) = cells.size();
        writeln!(
            w,
            "cells origin {:?} side {:?} size {columns} x {rows}",
            cells.origin(),
            cells.side()
        )
        .unwrap();
        for r in 0..rows {
            for c in 0..columns {
                let ids: Vec<u32> = cells.cell(c, r).collect();
                writeln!(w, "  cell {c} {r} {ids:?}").unwrap();
            }
        }
        assert_eq!(
            cells.cell(columns, 0).count() + cells.cell(0, rows).count(),
            0
        );
    }
    if let Some(ivf) = map.inverted_file() {
        writeln!(
            w,
            "ivf lists {} per-list {} residual scale {:?}",
            ivf.lists(),
            ivf.per_list_codes(),
            ivf.residual_scale()
        )
        .unwrap();
        for l in 0..ivf.lists() {
            let ids: Vec<u32> = ivf.list(l).collect();
            writeln!(w, "  list {l} {ids:?}").unwrap();
        }
        assert_eq!(ivf.list(ivf.lists()).count(), 0);
    }
    for i in 0..map.len() {
        map.embedding(i, &mut embedding).unwrap();
        let q: Vec<f32> = embedding.iter().map(|v| v * 0.9 + 0.01).collect();
        writeln!(w, "query {i} exact {:?}", map.search(&q, 3).unwrap()).unwrap();
        if map.inverted_file().is_some() {
            writeln!(w, "  ivf {:?}", map.search_ivf(&q, 3, 2).unwrap()).unwrap();
        }
        let p = map.pose(i).unwrap();
        let near = map.search_near(&q, 3, [p[0], p[1]], 0.3).unwrap();
        writeln!(w, "  near {near:?}").unwrap();
    }
    s
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn check(name: &str, bytes: Vec<u8>) {
    let (file, text) = (data(&format!("{name}.fmap")), data(&format!("{name}.txt")));
    if std::env::var_os("FLOOR_BLESS").is_some() {
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(&file, &bytes).unwrap();
        std::fs::write(&text, dump(&bytes)).unwrap();
    }
    let golden = std::fs::read(&file).unwrap();
    assert!(
        bytes == golden,
        "the builder no longer writes {} byte for byte",
        file.display()
    );
    let expected = std::fs::read_to_string(&text).unwrap();
    let found = dump(&golden);
    for (n, (a, b)) in expected.lines().zip(found.lines()).enumerate() {
        assert_eq!(a, b, "{}: line {} differs", text.display(), n + 1);
    }
    assert_eq!(expected.lines().count(), found.lines().count());
}

#[test]
fn a_full_map_is_written_and_read_as_before() {
    check("full", full());
}

#[test]
fn a_plain_minor_1_map_is_written_and_read_as_before() {
    check("plain", plain());
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// FNV-1a of [`dump`] of the embedded example's map, as the reader gave it when this test
/// was added (the dump itself is about 1 MB); re-blessed when the example's host generator
/// wrote the map again at format minor 3, the file differing only in its version byte and
/// checksum.
const EMBEDDED_MAP_DUMP: u64 = 0x7b05_0014_9d42_954e;

/// The embedded example's map (written by its host generator from a rendered floor): read
/// as before.
#[test]
fn the_embedded_example_map_is_read_as_before() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/embedded-cortex-m/data/map.fmap");
    let digest = fnv1a(dump(&std::fs::read(path).unwrap()).as_bytes());
    assert_eq!(digest, EMBEDDED_MAP_DUMP, "dump digest {digest:#018x}");
}
