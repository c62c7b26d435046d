//! Recall@k and latency of the quantized exact search and of the inverted file against exact
//! `f32` search, on synthetic 16-d L2-normalised embeddings. Prints markdown.
//!
//! ```sh
//! cargo run --release -p floor-db --example ivf -- [--sizes 2232,100000,1000000] [--queries 200]
//!     [--lists L] [--probes 1,4,16,64] [--kinds floor,uniform] [--layouts ivfq,ivfl]
//!     [--no-exact]
//! ```
//!
//! Latency is the query thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), so waiting for a core
//! on a loaded machine does not count; wall time is printed beside it. `--layouts` chooses
//! the inverted file's residual codes: `ivfq` (per list and dimension, minor 2) and `ivfl`
//! (one scale for the map, minor 1), both from the same k-means lists.
//!
//! Two kinds of entries: `floor`, a smooth random 2-D manifold in 16-d (a floor position
//! mapped through random Fourier features, then normalised: the shape embeddings of a
//! mapped floor have), queried at new positions; `uniform`, points uniform on the 16-d
//! sphere queried at uniform points (no structure: the worst case for a coarse quantizer).
#![allow(missing_docs)]

use std::time::Instant;

#[repr(C)]
struct Timespec {
    sec: i64,
    nsec: i64,
}

unsafe extern "C" {
    fn clock_gettime(clock: i32, out: *mut Timespec) -> i32;
}

/// CPU time of the calling thread, in microseconds.
fn thread_cpu_us() -> f64 {
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec; the clock id is Linux's thread CPU clock.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(rc, 0, "clock_gettime");
    t.sec as f64 * 1e6 + t.nsec as f64 * 1e-3
}

use floor_db::{Map, MapBuilder, MapImage, Quantization};
use floor_graph::Camera;

const DIM: usize = 16;
const K: usize = 3;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.unit().max(1e-300), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Random Fourier features of a 2-D position: 16 outputs, 8 frequencies each.
struct Manifold {
    freq: Vec<[f64; 2]>,
    phase: Vec<f64>,
    weight: Vec<f64>,
}

impl Manifold {
    fn new(rng: &mut Rng) -> Self {
        let n = DIM * 8;
        Self {
            freq: (0..n)
                .map(|_| [rng.normal() * 40.0, rng.normal() * 40.0])
                .collect(),
            phase: (0..n).map(|_| rng.unit() * std::f64::consts::TAU).collect(),
            weight: (0..n).map(|_| rng.normal()).collect(),
        }
    }
    fn at(&self, p: [f64; 2]) -> [f32; DIM] {
        let mut v = [0.0f64; DIM];
        for (i, ((f, ph), w)) in self
            .freq
            .iter()
            .zip(&self.phase)
            .zip(&self.weight)
            .enumerate()
        {
            v[i % DIM] += w * (f[0] * p[0] + f[1] * p[1] + ph).cos();
        }
        normalise(v)
    }
}

fn normalise(v: [f64; DIM]) -> [f32; DIM] {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
    std::array::from_fn(|i| (v[i] / n) as f32)
}

fn exact_f32(entries: &[[f32; DIM]], q: &[f32; DIM]) -> Vec<u32> {
    let mut best: Vec<(f32, u32)> = Vec::with_capacity(K + 1);
    for (i, e) in entries.iter().enumerate() {
        let d: f32 = e.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
        if best.len() < K || d < best[K - 1].0 {
            let at = best.iter().position(|b| b.0 > d).unwrap_or(best.len());
            best.insert(at, (d, i as u32));
            best.truncate(K);
        }
    }
    best.into_iter().map(|b| b.1).collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let sizes: Vec<usize> = get("--sizes")
        .unwrap_or_else(|| "2232,100000,1000000".into())
        .split(',')
        .map(|s| s.parse().expect("size"))
        .collect();
    let queries: usize = get("--queries").map_or(200, |q| q.parse().expect("queries"));
    let lists_arg: Option<usize> = get("--lists").map(|l| l.parse().expect("lists"));
    let probe_counts: Vec<usize> = get("--probes")
        .unwrap_or_else(|| "1,4,16,64".into())
        .split(',')
        .map(|s| s.parse().expect("probes"))
        .collect();
    let layouts: Vec<String> = get("--layouts")
        .unwrap_or_else(|| "ivfq,ivfl".into())
        .split(',')
        .map(String::from)
        .collect();
    let exact = !args.iter().any(|a| a == "--no-exact");
    let kinds: Vec<String> = get("--kinds")
        .unwrap_or_else(|| "floor,uniform".into())
        .split(',')
        .map(String::from)
        .collect();
    let camera = Camera::ideal(808, 608, 0.000_135);
    println!(
        "| entries | kind | lists | search | probes | recall@{K} vs exact f32 | median CPU (us) | p95 CPU (us) | median wall (us) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for &n in &sizes {
        for kind in kinds.iter().map(String::as_str) {
            let mut rng = Rng(n as u64 ^ 0x1234);
            let manifold = Manifold::new(&mut rng);
            let side = (n as f64 / 2232.0).sqrt();
            let draw = |rng: &mut Rng| -> ([f64; 2], [f32; DIM]) {
                if kind == "floor" {
                    let p = [rng.unit() * side, rng.unit() * side];
                    (p, manifold.at(p))
                } else {
                    ([0.0; 2], normalise(std::array::from_fn(|_| rng.normal())))
                }
            };
            let entries: Vec<([f64; 2], [f32; DIM])> = (0..n).map(|_| draw(&mut rng)).collect();
            let qs: Vec<[f32; DIM]> = (0..queries).map(|_| draw(&mut rng).1).collect();
            let lists = lists_arg.unwrap_or(
                ((n as f64).sqrt() as usize)
                    .clamp(8, 2048)
                    .next_power_of_two()
                    / 2,
            );
            let t = Instant::now();
            let mut b = MapBuilder::new(camera, 1, 256, DIM, Quantization::SymmetricI8).unwrap();
            for (p, e) in &entries {
                b.add(&MapImage {
                    pose: [p[0], p[1], 0.0],
                    embedding: e,
                    keypoints: &[],
                    descriptors: &[],
                })
                .unwrap();
            }
            let f32_entries: Vec<[f32; DIM]> = entries.iter().map(|e| e.1).collect();
            drop(entries);
            let truth: Vec<Vec<u32>> = qs.iter().map(|q| exact_f32(&f32_entries, q)).collect();
            drop(f32_entries);
            eprintln!("{n} {kind}: truth in {:.1} s", t.elapsed().as_secs_f64());
            let run = |map: &Map<'_>, name: &str, probes: Option<usize>| {
                let mut found = 0usize;
                let mut cpu = Vec::with_capacity(queries);
                let mut wall = Vec::with_capacity(queries);
                for (q, t) in qs.iter().zip(&truth) {
                    let (start, c0) = (Instant::now(), thread_cpu_us());
                    let hits = match probes {
                        None => map.search(q, K).unwrap(),
                        Some(p) => map.search_ivf(q, K, p).unwrap(),
                    };
                    cpu.push(thread_cpu_us() - c0);
                    wall.push(1e6 * start.elapsed().as_secs_f64());
                    found += hits.iter().filter(|h| t.contains(&h.image)).count();
                }
                let mut sorted = cpu.clone();
                sorted.sort_by(f64::total_cmp);
                let p95 = sorted[(sorted.len() * 95 / 100).min(sorted.len() - 1)];
                println!(
                    "| {n} | {kind} | {lists} | {name} | {} | {:.4} | {:.1} | {:.1} | {:.1} |",
                    probes.map_or("-".into(), |p| p.to_string()),
                    found as f64 / (K * queries) as f64,
                    median(&mut cpu),
                    p95,
                    median(&mut wall),
                );
            };
            if exact {
                let bytes = b.build().unwrap();
                let map = Map::parse(&bytes).unwrap();
                run(&map, "exact, i8 codes", None);
            }
            for layout in layouts.iter().map(String::as_str) {
                let t = Instant::now();
                match layout {
                    "ivfl" => b.inverted_file_global_scale(lists, 42).unwrap(),
                    _ => b.inverted_file(lists, 42).unwrap(),
                };
                let bytes = b.build().unwrap();
                let map = Map::parse(&bytes).unwrap();
                let section = map
                    .sections()
                    .find(|(t, _)| t.0 == *b"ivfq" || t.0 == *b"ivfl")
                    .map_or(0, |s| s.1);
                eprintln!(
                    "{n} {kind} {layout}: built in {:.1} s, {:.1} bytes per entry",
                    t.elapsed().as_secs_f64(),
                    section as f64 / n as f64
                );
                let name = match layout {
                    "ivfl" => "IVF, one i8 scale (ivfl)",
                    _ => "IVF, per-list 16-bit, 8-bit scan + re-score 32 (ivfq)",
                };
                for &probes in &probe_counts {
                    if probes <= lists {
                        run(&map, name, Some(probes));
                    }
                }
            }
        }
    }
}
