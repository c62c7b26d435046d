//! Compressed keypoint storage against full descriptors on the synthetic keypoint floor:
//! recall@3, failures, position error and the localizer's thread CPU time per frame, same
//! queries for every map. Prints markdown.
//!
//! ```sh
//! cargo run --release -p floor-localize --example compressed -- [--queries 200]
//! ```
//!
//! Latency is `Localizer::locate`'s thread CPU time (`CLOCK_THREAD_CPUTIME_ID`), so waiting
//! for a core on a loaded machine does not count.
#![allow(missing_docs, dead_code)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use floor_db::{CompressOptions, Map, Selection, VoteOptions};
use floor_gcn::Weights;
use floor_localize::{Config, Localizer, Scratch, Status};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

const NODES: usize = 256;

#[repr(C)]
struct Timespec {
    sec: i64,
    nsec: i64,
}

unsafe extern "C" {
    fn clock_gettime(clock: i32, out: *mut Timespec) -> i32;
}

fn thread_cpu_ms() -> f64 {
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec; 3 is Linux's CLOCK_THREAD_CPUTIME_ID.
    let rc = unsafe { clock_gettime(3, &mut t) };
    assert_eq!(rc, 0);
    t.sec as f64 * 1e3 + t.nsec as f64 * 1e-6
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let queries: usize = args
        .iter()
        .position(|a| a == "--queries")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let mut rng = Pcg64::seed_from_u64(1);
    let floor = square_floor(&mut rng, 1.0, 40_000);
    let weights = weights_file(2);
    let w = Weights::parse(&weights).unwrap();
    let (grid, spacing) = (47, 1.0 / 46.0);
    let c = |dims, max_keypoints, selection| {
        Some(CompressOptions {
            dims,
            max_keypoints,
            selection,
        })
    };
    let strongest = Selection::Strongest;
    let repeatable = Selection::Repeatable { radius: 1.5 };
    // (name, descriptor index entries per image and their code bytes, compression)
    let maps: Vec<(&str, usize, usize, Option<CompressOptions>)> = vec![
        ("full keypoints, 48 index entries", 48, 16, None),
        ("full keypoints, 48 entries of 8 bytes", 48, 8, None),
        (
            "96 x 3-byte codes, strongest, 48 entries (previous default)",
            48,
            16,
            c(3, 96, strongest),
        ),
        (
            "96 x 3-byte codes, repeatable, 48 entries",
            48,
            16,
            c(3, 96, repeatable),
        ),
        (
            "155 x 3-byte codes, strongest, 48 entries of 8 bytes",
            48,
            8,
            c(3, 155, strongest),
        ),
        (
            "155 x 3-byte codes, repeatable, 48 entries of 8 bytes (CompressOptions::default, VoteOptions::compact)",
            48,
            8,
            Some(CompressOptions::default()),
        ),
    ];
    let frames = random_frames::<NODES>(&floor, queries, &mut rng);
    println!(
        "{queries} queries (random pose and yaw, 0.05 px keypoint noise), k = 3, N = {NODES}, 2209 map images, default Config"
    );
    println!();
    println!(
        "| map | bytes / image | MB/m^2 | recall@3 | median error (mm) | p95 (mm) | failed | locate CPU median (ms) | p95 (ms) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut scratch = Box::new(Scratch::<NODES>::new());
    for (name, entries, vote_dims, compress) in maps {
        let (bytes, poses) = map_file::<NODES>(
            &floor,
            &weights,
            grid,
            spacing,
            [0.0; 3],
            &mut Pcg64::seed_from_u64(7),
            |b| {
                b.vote_index(VoteOptions {
                    per_image: entries,
                    dims: vote_dims,
                    ..VoteOptions::default()
                })
                .unwrap();
                if let Some(c) = compress {
                    b.compress_keypoints(c).unwrap();
                }
            },
        );
        let map = Map::parse(&bytes).unwrap();
        let localizer = Localizer::new(w, map, Config::default()).unwrap();
        let mut qrng = Pcg64::seed_from_u64(5);
        let (mut found, mut failed) = (0usize, 0usize);
        let (mut errors, mut cpu) = (Vec::new(), Vec::new());
        for (truth, graph) in &frames {
            let c0 = thread_cpu_ms();
            let fix = localizer
                .locate(graph.view(), &mut *scratch, &mut qrng)
                .unwrap();
            cpu.push(thread_cpu_ms() - c0);
            if fix
                .neighbours
                .iter()
                .any(|&i| overlap(*truth, poses[i as usize]) >= 0.5)
            {
                found += 1;
            }
            if fix.status == Status::Ok {
                let e = (fix.camera_pose.x - truth[0]).hypot(fix.camera_pose.y - truth[1]);
                errors.push(1000.0 * e);
            } else {
                failed += 1;
            }
        }
        let per = bytes.len() as f64 / map.len() as f64;
        let mut sorted = errors.clone();
        sorted.sort_by(f64::total_cmp);
        let p95e = sorted
            .get(sorted.len() * 95 / 100)
            .copied()
            .unwrap_or(f64::NAN);
        let mut sc = cpu.clone();
        sc.sort_by(f64::total_cmp);
        let p95c = sc[(sc.len() * 95 / 100).min(sc.len() - 1)];
        println!(
            "| {name} | {per:.0} | {:.2} | {:.3} | {:.4} | {:.4} | {:.1} % | {:.3} | {:.3} |",
            per * 2232.0 / 1e6,
            found as f64 / queries as f64,
            median(&mut errors),
            p95e,
            100.0 * failed as f64 / queries as f64,
            median(&mut cpu),
            p95c,
        );
    }
}
