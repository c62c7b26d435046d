//! `match_descriptors` against a plain reference: the algorithm as first written (one query at
//! a time, exact integer distances offered in train order, strict comparisons), so that any
//! faster kernel must give bit-identical matches, distances and tie-breaking.
#![allow(missing_docs, clippy::unwrap_used)]

mod synthetic;

use floor_graph::{DESCRIPTOR_LEN, Descriptor};
use floor_pose::{Match, MatchConfig, match_descriptors};
use proptest::prelude::*;
use synthetic::runner;

fn reference(query: &[Descriptor], train: &[Descriptor], config: &MatchConfig) -> Vec<Match> {
    let mut out = Vec::new();
    if query.is_empty() || train.is_empty() {
        return out;
    }
    // Per train: nearest query, ties to the lower query index.
    let mut col = vec![(u32::MAX, 0usize); train.len()];
    let mut rows = Vec::new();
    for (qi, q) in query.iter().enumerate() {
        let (mut d1, mut d2, mut best) = (u32::MAX, u32::MAX, 0usize);
        for (ti, t) in train.iter().enumerate() {
            let d = q.distance_squared(t);
            if d < d1 {
                d2 = d1;
                d1 = d;
                best = ti;
            } else if d < d2 {
                d2 = d;
            }
            if d < col[ti].0 {
                col[ti] = (d, qi);
            }
        }
        rows.push((d1, d2, best));
    }
    let ratio2 = f64::from(config.ratio) * f64::from(config.ratio);
    for (qi, &(d1, d2, best)) in rows.iter().enumerate() {
        if d1 > config.max_distance_squared {
            continue;
        }
        if config.ratio < 1.0 && train.len() > 1 && f64::from(d1) >= ratio2 * f64::from(d2) {
            continue;
        }
        if config.mutual && col[best].1 != qi {
            continue;
        }
        out.push(Match {
            query: qi as u32,
            train: best as u32,
            distance_squared: d1,
        });
    }
    out
}

/// Descriptors from a few byte values, so that equal distances (ties) are common, or from
/// any bytes (including 0 and 255, the extremes of the arithmetic).
fn descriptor() -> impl Strategy<Value = Descriptor> {
    prop_oneof![
        prop::collection::vec(prop::sample::select(vec![0u8, 1, 2, 255]), DESCRIPTOR_LEN),
        prop::collection::vec(any::<u8>(), DESCRIPTOR_LEN),
        prop::collection::vec(prop::sample::select(vec![0u8, 255]), DESCRIPTOR_LEN),
    ]
    .prop_map(|v| Descriptor(v.try_into().unwrap()))
}

fn config() -> impl Strategy<Value = MatchConfig> {
    (
        prop_oneof![Just(1.0f32), Just(0.8), 0.01f32..1.0],
        any::<bool>(),
        prop_oneof![Just(u32::MAX), 0u32..2_000_000],
    )
        .prop_map(|(ratio, mutual, max_distance_squared)| MatchConfig {
            ratio,
            mutual,
            max_distance_squared,
        })
}

#[test]
fn equals_reference_on_arbitrary_sets() {
    // Sizes across tile and lane boundaries (queries are tiled by 8, trains go in pairs and
    // are scanned in lanes of 8).
    let strategy = (
        prop::collection::vec(descriptor(), 0..40),
        prop::collection::vec(descriptor(), 0..40),
        config(),
    );
    runner(21, 300)
        .run(&strategy, |(q, t, cfg)| {
            let ours = match_descriptors::<40>(&q, &t, &cfg).unwrap();
            let want = reference(&q, &t, &cfg);
            prop_assert_eq!(ours.as_slice(), want.as_slice());
            Ok(())
        })
        .unwrap();
}

#[test]
fn equals_reference_with_duplicates_and_noisy_copies() {
    // Sets built from a small pool: many exact duplicates on both sides.
    let strategy = (
        prop::collection::vec(descriptor(), 1..6),
        prop::collection::vec(any::<u8>(), 1..70),
        prop::collection::vec(any::<u8>(), 1..70),
        config(),
    );
    runner(22, 200)
        .run(&strategy, |(pool, qi, ti, cfg)| {
            let pick = |i: &u8| pool[usize::from(*i) % pool.len()];
            let q: Vec<Descriptor> = qi.iter().map(pick).collect();
            let t: Vec<Descriptor> = ti.iter().map(pick).collect();
            let ours = match_descriptors::<70>(&q, &t, &cfg).unwrap();
            let want = reference(&q, &t, &cfg);
            prop_assert_eq!(ours.as_slice(), want.as_slice());
            Ok(())
        })
        .unwrap();
}

#[test]
fn equals_reference_at_full_size() {
    let mut rng = synthetic::rng(23);
    let random = |rng: &mut rand_pcg::Pcg64| {
        let mut d = [0u8; DESCRIPTOR_LEN];
        rand_core::RngCore::fill_bytes(rng, &mut d);
        Descriptor(d)
    };
    let train: Vec<Descriptor> = (0..256).map(|_| random(&mut rng)).collect();
    let mut query: Vec<Descriptor> = (0..256)
        .map(|i| {
            if i % 2 == 0 {
                let mut d = train[(i * 7) % 256];
                for b in d.0.iter_mut() {
                    *b = b.saturating_add((rand_core::RngCore::next_u32(&mut rng) % 8) as u8);
                }
                d
            } else {
                random(&mut rng)
            }
        })
        .collect();
    for len in [256, 255, 249, 8, 1] {
        for cfg in [
            MatchConfig::default(),
            MatchConfig {
                ratio: 1.0,
                mutual: false,
                max_distance_squared: u32::MAX,
            },
        ] {
            let ours = match_descriptors::<256>(&query[..len], &train[..len], &cfg).unwrap();
            assert_eq!(
                ours.as_slice(),
                reference(&query[..len], &train[..len], &cfg).as_slice()
            );
        }
    }
    query.reverse();
    let cfg = MatchConfig::default();
    let ours = match_descriptors::<256>(&query, &train, &cfg).unwrap();
    assert_eq!(ours.as_slice(), reference(&query, &train, &cfg).as_slice());
}
