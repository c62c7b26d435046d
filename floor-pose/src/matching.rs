//! Brute-force L2 matching of `u8` descriptors: exact integer distances, Lowe's ratio test and
//! mutual nearest neighbours; and guided matching, where a predicted transform limits each
//! query to the train keypoints near where it should appear.
//!
//! `matching/nearest.rs` holds what a kernel finds per query, `matching/tiled.rs` and
//! `matching/portable.rs` the two kernels (the target picks one; the results are the same),
//! `matching/guided.rs` the guided matching; this file the exhaustive matching and the tests a
//! match must pass (ratio, mutual, distance cap).

use floor_graph::Descriptor;
use heapless::Vec;

use crate::PoseError;

mod guided;
mod nearest;
/// The portable kernel (Cortex-M, RISC-V), two queries per pass over the train set: each train
/// word is loaded and split into 16-bit lanes once for both, and the running nearest / second nearest /
/// column minimum are kept in registers with branches, no row buffer. Besides the output it
/// uses about `4 N` bytes of stack plus 0.5 KiB.
#[cfg(any(
    test,
    not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))
))]
mod portable;
/// The SIMD kernel: tiles of [`TILE_QUERIES`](tiled::TILE_QUERIES) queries by the whole train
/// set, `q.t` in 4 x 2 register blocks of 16-bit multiply-adds, then one vectorised pass per
/// row. Besides the output it uses about `(4 TILE_QUERIES + 12) N` bytes of stack plus 2.5 KiB.
#[cfg(any(
    test,
    target_arch = "x86",
    target_arch = "x86_64",
    target_arch = "aarch64"
))]
mod tiled;

pub use guided::{Guide, match_guided_into};
use nearest::{Nearest, Scan, norm_squared};

/// One accepted match between a query descriptor and a train (map) descriptor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    /// Index into the query slice.
    pub query: u32,
    /// Index into the train slice.
    pub train: u32,
    /// Squared Euclidean distance between the two descriptors.
    pub distance_squared: u32,
}

/// Which tests a nearest-neighbour match must pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchConfig {
    /// Lowe's ratio on distances (not squared): keep the best match only if
    /// `d1 < ratio * d2`. `1.0` disables the test. Must be in `(0, 1]`.
    pub ratio: f32,
    /// Keep a match only if the query descriptor is also the train descriptor's nearest
    /// neighbour (cross check).
    pub mutual: bool,
    /// Keep a match only if its squared distance is at most this.
    pub max_distance_squared: u32,
}

impl Default for MatchConfig {
    /// Ratio 0.8 (Lowe), mutual check on, no distance cap.
    fn default() -> Self {
        Self {
            ratio: 0.8,
            mutual: true,
            max_distance_squared: u32::MAX,
        }
    }
}

/// Squared L2 distance of two descriptors, exact.
///
/// The plain form, a reduction of squared `u8` absolute differences; [`match_descriptors`]
/// computes the same value as `|q|^2 + |t|^2 - 2 q.t`, which vectorises better in its loop.
#[inline]
pub fn distance_squared(a: &Descriptor, b: &Descriptor) -> u32 {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut acc = [0u32; 16];
    for (ca, cb) in a.chunks_exact(16).zip(b.chunks_exact(16)) {
        for ((s, &x), &y) in acc.iter_mut().zip(ca).zip(cb) {
            let d = u32::from(x.abs_diff(y));
            *s += d * d;
        }
    }
    acc.iter().sum()
}

/// The kernel of [`match_descriptors`] on targets with wide SIMD registers (x86 with
/// `vpmaddwd`; aarch64, whose 32 NEON registers hold the tiled kernel's register block): the
/// tiled one.
#[cfg(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))]
fn scan_for_target<const N: usize>() -> Scan<N> {
    tiled::scan::<N>
}

/// The kernel of [`match_descriptors`] on the other targets (Cortex-M, RISC-V), where the
/// tiled kernel's register block does not fit the register file and spills: the portable
/// one.
#[cfg(not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64")))]
fn scan_for_target<const N: usize>() -> Scan<N> {
    portable::scan::<N>
}

/// Matches every query descriptor to its nearest train descriptor and keeps those that pass
/// the tests of `config`, in query order.
///
/// Ties are broken towards the lower index. A train set of one descriptor passes every
/// ratio test (there is no second neighbour). `N` bounds both slices and the output.
///
/// Distances are exact integers, computed as `|q|^2 + |t|^2 - 2 q.t`. The kernel depends on
/// the target, the results do not: on x86 and aarch64, 16-bit multiply-adds over tiles of
/// eight queries by the whole train set (besides the output about `44 N` bytes of stack plus
/// 2.5 KiB, 11 KiB at `N = 256`); elsewhere (Cortex-M, RISC-V), two queries per pass with
/// multiply-accumulates on packed 16-bit lanes (about `16 N` bytes plus 0.5 KiB).
///
/// # Errors
///
/// [`PoseError::CapacityExceeded`] if either slice is longer than `N` (or than `u32` can
/// index); [`PoseError::BadParameter`] if the ratio is not in `(0, 1]`.
pub fn match_descriptors<const N: usize>(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
) -> Result<Vec<Match, N>, PoseError> {
    let mut out = Vec::new();
    match_with::<N>(query, train, config, scan_for_target::<N>(), &mut out)?;
    Ok(out)
}

/// [`match_descriptors`] into the caller's `out` (cleared first): no result of `12 N` bytes
/// returned by value, which on a small target costs its copies on the stack.
///
/// # Errors
/// As [`match_descriptors`]; `out` is then empty.
pub fn match_descriptors_into<const N: usize>(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
    out: &mut Vec<Match, N>,
) -> Result<(), PoseError> {
    match_with::<N>(query, train, config, scan_for_target::<N>(), out)
}

/// [`match_descriptors`] with the given kernel.
#[inline(always)]
fn match_with<const N: usize>(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
    scan: Scan<N>,
    out: &mut Vec<Match, N>,
) -> Result<(), PoseError> {
    out.clear();
    let ratio = config.ratio;
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(PoseError::BadParameter(crate::Parameter::Ratio));
    }
    for len in [query.len(), train.len()] {
        if len > N || u32::try_from(len).is_err() {
            return Err(PoseError::CapacityExceeded {
                found: len,
                capacity: N,
            });
        }
    }
    if query.is_empty() || train.is_empty() {
        return Ok(());
    }
    let (n, m) = (query.len(), train.len());
    // |q - t|^2 = |q|^2 + |t|^2 - 2 q.t, exact in integers (and never negative).
    let mut train_norms = [0i32; N];
    for (t, nrm) in train.iter().zip(train_norms.iter_mut()) {
        *nrm = norm_squared(t);
    }
    // Per query: best train and the best and second-best distances. Per train: best query.
    let mut row_best = [Nearest::NONE; N];
    let mut col_query = [0u32; N];
    scan(
        query,
        train,
        &train_norms[..m],
        &mut row_best,
        &mut col_query,
    );
    accept(&row_best[..n], |t| col_query[t as usize], config, out);
    Ok(())
}

/// Applies the tests of `config` to each query's nearest train descriptor (`rows`, in query
/// order; `d1 == i32::MAX` for a query that met none, `d2 == i32::MAX` for one that met only
/// one, which passes the ratio test), `nearest_query(t)` being train `t`'s nearest query for
/// the mutual check, and pushes the matches that pass.
fn accept<const N: usize>(
    rows: &[Nearest],
    nearest_query: impl Fn(u32) -> u32,
    config: &MatchConfig,
    out: &mut Vec<Match, N>,
) {
    let ratio = config.ratio;
    let ratio2 = f64::from(ratio) * f64::from(ratio);
    for (qi, &Nearest { d1, d2, best }) in rows.iter().enumerate() {
        if d1 == i32::MAX {
            continue;
        }
        // Distances are never negative (exact arithmetic), so the casts keep their values.
        let (d1, single) = (d1.unsigned_abs(), d2 == i32::MAX);
        if d1 > config.max_distance_squared {
            continue;
        }
        if ratio < 1.0 && !single && f64::from(d1) >= ratio2 * f64::from(d2) {
            continue;
        }
        if config.mutual && nearest_query(best) != qi as u32 {
            continue;
        }
        // At most one match per query and rows.len() <= N: the push cannot fail.
        let _ = out.push(Match {
            query: qi as u32,
            train: best,
            distance_squared: d1,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use floor_graph::{DESCRIPTOR_LEN, Keypoint};
    use rand_core::{RngCore, SeedableRng};
    use rand_pcg::Pcg64;

    /// `match_with` returning its output, as `match_descriptors` does.
    fn match_owned<const N: usize>(
        query: &[Descriptor],
        train: &[Descriptor],
        config: &MatchConfig,
        scan: Scan<N>,
    ) -> Result<Vec<Match, N>, PoseError> {
        let mut out = Vec::new();
        match_with::<N>(query, train, config, scan, &mut out).map(|()| out)
    }

    fn random_descriptors(rng: &mut Pcg64, n: usize) -> std::vec::Vec<Descriptor> {
        (0..n)
            .map(|_| {
                let mut d = [0u8; DESCRIPTOR_LEN];
                rng.fill_bytes(&mut d);
                Descriptor(d)
            })
            .collect()
    }

    /// Reference: float distances, full sort per query, explicit cross check.
    fn reference(
        query: &[Descriptor],
        train: &[Descriptor],
        config: &MatchConfig,
    ) -> std::vec::Vec<Match> {
        let dist = |a: &Descriptor, b: &Descriptor| -> f64 {
            a.0.iter()
                .zip(b.0.iter())
                .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
                .sum()
        };
        let mut out = std::vec::Vec::new();
        for (qi, q) in query.iter().enumerate() {
            let mut ds: std::vec::Vec<(f64, usize)> = train
                .iter()
                .enumerate()
                .map(|(i, t)| (dist(q, t), i))
                .collect();
            ds.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let (d1, best) = ds[0];
            if d1 > f64::from(config.max_distance_squared) {
                continue;
            }
            if ds.len() > 1
                && config.ratio < 1.0
                && d1.sqrt() >= f64::from(config.ratio) * ds[1].0.sqrt()
            {
                continue;
            }
            if config.mutual {
                let mut back: std::vec::Vec<(f64, usize)> = query
                    .iter()
                    .enumerate()
                    .map(|(i, x)| (dist(x, &train[best]), i))
                    .collect();
                back.sort_by(|a, b| a.partial_cmp(b).unwrap());
                if back[0].1 != qi {
                    continue;
                }
            }
            out.push(Match {
                query: qi as u32,
                train: best as u32,
                distance_squared: d1 as u32,
            });
        }
        out
    }

    /// Both kernels, whatever the target.
    fn kernels<const N: usize>() -> [(&'static str, Scan<N>); 2] {
        [
            ("tiled", tiled::scan::<N>),
            ("portable", portable::scan::<N>),
        ]
    }

    fn wide(d: &Descriptor) -> tiled::Wide {
        let mut w = [0; DESCRIPTOR_LEN];
        tiled::widen_into(d, &mut w);
        w
    }

    #[test]
    fn dot_form_is_exact() {
        let mut rng = Pcg64::seed_from_u64(4);
        let mut ds = random_descriptors(&mut rng, 30);
        ds.push(Descriptor([255; DESCRIPTOR_LEN]));
        ds.push(Descriptor::ZERO);
        ds.push(Descriptor([255; DESCRIPTOR_LEN]));
        ds.push(Descriptor([255; DESCRIPTOR_LEN]));
        for q in ds.chunks_exact(4) {
            let wq = [wide(&q[0]), wide(&q[1]), wide(&q[2]), wide(&q[3])];
            for t in ds.chunks_exact(2) {
                let dots = tiled::dots_4x2(&wq, &[wide(&t[0]), wide(&t[1])]);
                for (r, a) in q.iter().enumerate() {
                    for (c, b) in t.iter().enumerate() {
                        let via_dot = norm_squared(a) + norm_squared(b) - 2 * dots[r][c];
                        assert_eq!(via_dot.unsigned_abs(), a.distance_squared(b));
                    }
                }
            }
        }
    }

    #[test]
    fn nearest_of_row_equals_sequential_offers() {
        let mut rng = Pcg64::seed_from_u64(5);
        for len in [1usize, 2, 7, 8, 9, 16, 17, 40, 256] {
            for spread in [3u32, 1000] {
                let row: std::vec::Vec<i32> =
                    (0..len).map(|_| (rng.next_u32() % spread) as i32).collect();
                let mut want = Nearest::NONE;
                for (i, &d) in row.iter().enumerate() {
                    want.offer(d, i as u32);
                }
                let got = Nearest::of_row(&row, row.iter().copied().min().unwrap());
                assert_eq!((got.d1, got.best), (want.d1, want.best), "{row:?}");
                if len > 1 {
                    assert_eq!(got.d2, want.d2, "{row:?}");
                }
            }
        }
    }

    #[test]
    fn distance_matches_floor_graph() {
        let mut rng = Pcg64::seed_from_u64(1);
        let ds = random_descriptors(&mut rng, 20);
        for a in &ds {
            for b in &ds {
                assert_eq!(distance_squared(a, b), a.distance_squared(b));
            }
        }
        let max = Descriptor([255; DESCRIPTOR_LEN]);
        assert_eq!(distance_squared(&max, &Descriptor::ZERO), 128 * 255 * 255);
    }

    #[test]
    fn matches_equal_reference_on_noisy_copies() {
        let mut rng = Pcg64::seed_from_u64(2);
        let train = random_descriptors(&mut rng, 120);
        // Query: 80 noisy copies of train descriptors in shuffled order, plus 40 random.
        let mut query = std::vec::Vec::new();
        for i in 0..80 {
            let mut d = train[(i * 37) % 120];
            for b in d.0.iter_mut() {
                let noise = (rng.next_u32() % 21) as i32 - 10;
                *b = (i32::from(*b) + noise).clamp(0, 255) as u8;
            }
            query.push(d);
        }
        query.extend(random_descriptors(&mut rng, 40));
        // Exact ties: a query twice, and a query equal to a train descriptor twice over.
        query.push(query[3]);
        // Train 7 has no noisy copy above.
        query.push(train[7]);
        query.push(train[7]);
        for config in [
            MatchConfig::default(),
            MatchConfig {
                ratio: 1.0,
                mutual: false,
                max_distance_squared: u32::MAX,
            },
            MatchConfig {
                ratio: 0.6,
                mutual: false,
                max_distance_squared: 300_000,
            },
            MatchConfig {
                ratio: 1.0,
                mutual: true,
                max_distance_squared: u32::MAX,
            },
        ] {
            // Even and odd query counts (queries are processed in pairs).
            for len in [query.len(), query.len() - 1, 1] {
                let q = &query[..len];
                let want = reference(q, &train, &config);
                for (name, scan) in kernels::<128>() {
                    let ours = match_owned::<128>(q, &train, &config, scan).unwrap();
                    assert_eq!(ours.as_slice(), want.as_slice(), "{name} {config:?} {len}");
                }
                let ours = match_descriptors::<128>(q, &train, &config).unwrap();
                assert_eq!(ours.as_slice(), want.as_slice(), "{config:?} {len}");
            }
        }
        // The noisy copies all come back, matched to their originals.
        let ours = match_descriptors::<128>(&query, &train, &MatchConfig::default()).unwrap();
        for i in 0..80u32 {
            assert!(
                ours.iter()
                    .any(|m| m.query == i && m.train == (i * 37) % 120),
                "copy {i}"
            );
        }
    }

    #[test]
    fn edge_cases() {
        let mut rng = Pcg64::seed_from_u64(3);
        let ds = random_descriptors(&mut rng, 5);
        let cfg = MatchConfig::default();
        for ((_, scan), (_, scan4)) in kernels::<8>().into_iter().zip(kernels::<4>()) {
            edge_cases_with(&ds, &cfg, scan, scan4);
        }
    }

    fn edge_cases_with(ds: &[Descriptor], cfg: &MatchConfig, scan: Scan<8>, scan4: Scan<4>) {
        let cfg = *cfg;
        assert!(match_owned::<8>(&[], ds, &cfg, scan).unwrap().is_empty());
        assert!(match_owned::<8>(ds, &[], &cfg, scan).unwrap().is_empty());
        // One train descriptor: no second neighbour, the ratio test passes.
        let one = match_owned::<8>(&ds[..1], &ds[..1], &cfg, scan).unwrap();
        assert_eq!(
            one.as_slice(),
            &[Match {
                query: 0,
                train: 0,
                distance_squared: 0
            }]
        );
        // Identical train descriptors: the ratio test rejects the ambiguous match.
        let twins = [ds[0], ds[0]];
        assert!(
            match_owned::<8>(&ds[..1], &twins, &cfg, scan)
                .unwrap()
                .is_empty()
        );
        assert_eq!(
            match_owned::<4>(ds, ds, &cfg, scan4),
            Err(PoseError::CapacityExceeded {
                found: 5,
                capacity: 4
            })
        );
        for ratio in [0.0, -1.0, 1.5, f32::NAN] {
            let bad = MatchConfig { ratio, ..cfg };
            assert_eq!(
                match_owned::<8>(ds, ds, &bad, scan),
                Err(PoseError::BadParameter(crate::Parameter::Ratio))
            );
        }
    }

    /// Descriptors from a few byte values (ties common) or from any bytes.
    fn descriptor() -> impl proptest::strategy::Strategy<Value = Descriptor> {
        use proptest::prelude::*;
        prop_oneof![
            prop::collection::vec(prop::sample::select(vec![0u8, 1, 2, 255]), DESCRIPTOR_LEN),
            prop::collection::vec(any::<u8>(), DESCRIPTOR_LEN),
        ]
        .prop_map(|v| Descriptor(v.try_into().unwrap()))
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Both kernels equal the reference on any sizes (odd, partial tiles, one), ties and
        /// configurations, and the public entry equals them.
        #[test]
        fn kernels_are_bit_identical(
            query in proptest::collection::vec(descriptor(), 1..=19),
            train in proptest::collection::vec(descriptor(), 1..=19),
            ratio in proptest::prop_oneof![proptest::strategy::Just(1.0f32), 0.01f32..1.0],
            mutual in proptest::prelude::any::<bool>(),
        ) {
            let config = MatchConfig { ratio, mutual, max_distance_squared: u32::MAX };
            let want = reference(&query, &train, &config);
            for (name, scan) in kernels::<19>() {
                let ours = match_owned::<19>(&query, &train, &config, scan).unwrap();
                proptest::prop_assert_eq!(ours.as_slice(), want.as_slice(), "{}", name);
            }
            let ours = match_descriptors::<19>(&query, &train, &config).unwrap();
            proptest::prop_assert_eq!(ours.as_slice(), want.as_slice());
        }

        /// Guided matching equals the tests applied by brute force to the pairs within the
        /// windows, and with windows covering the whole image equals exhaustive matching.
        #[test]
        fn guided_matching_is_windowed_exhaustive_matching(
            query in proptest::collection::vec((descriptor(), 0f32..100.0, 0f32..100.0), 1..=19),
            train in proptest::collection::vec((descriptor(), 0f32..100.0, 0f32..100.0), 1..=19),
            ratio in proptest::prop_oneof![proptest::strategy::Just(1.0f32), 0.01f32..1.0],
            mutual in proptest::prelude::any::<bool>(),
            shift in -20f64..20.0,
            radius in 1f64..60.0,
        ) {
            let config = MatchConfig { ratio, mutual, max_distance_squared: u32::MAX };
            let kp = |&(_, x, y): &(Descriptor, f32, f32)| Keypoint::at(x, y, 0.0);
            let (qk, qd): (std::vec::Vec<_>, std::vec::Vec<_>) =
                query.iter().map(|q| (kp(q), q.0)).unzip();
            let (tk, td): (std::vec::Vec<_>, std::vec::Vec<_>) =
                train.iter().map(|t| (kp(t), t.0)).unzip();
            let guide = Guide { affine: [[1.0, 0.0, shift], [0.0, 1.0, -shift]], radius_px: radius };
            let inside = |q: usize, t: usize| {
                let [u, v] = guide.predict(f64::from(qk[q].x), f64::from(qk[q].y));
                (f64::from(tk[t].x) - u).powi(2) + (f64::from(tk[t].y) - v).powi(2) <= radius * radius
            };
            let mut want = std::vec::Vec::new();
            for q in 0..qk.len() {
                let mut ds: std::vec::Vec<(u32, usize)> = (0..tk.len())
                    .filter(|&t| inside(q, t))
                    .map(|t| (distance_squared(&qd[q], &td[t]), t))
                    .collect();
                ds.sort();
                let Some(&(d1, best)) = ds.first() else { continue };
                if ds.len() > 1 && ratio < 1.0
                    && f64::from(d1) >= f64::from(ratio).powi(2) * f64::from(ds[1].0)
                {
                    continue;
                }
                if mutual {
                    let back = (0..qk.len())
                        .filter(|&x| inside(x, best))
                        .min_by_key(|&x| (distance_squared(&qd[x], &td[best]), x));
                    if back != Some(q) {
                        continue;
                    }
                }
                want.push(Match { query: q as u32, train: best as u32, distance_squared: d1 });
            }
            let mut ours = Vec::<Match, 19>::new();
            match_guided_into::<19>(&qk, &qd, &tk, &td, &guide, &config, &mut ours).unwrap();
            proptest::prop_assert_eq!(ours.as_slice(), want.as_slice());

            let everywhere = Guide { affine: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], radius_px: 1e3 };
            match_guided_into::<19>(&qk, &qd, &tk, &td, &everywhere, &config, &mut ours).unwrap();
            let exhaustive = match_descriptors::<19>(&qd, &td, &config).unwrap();
            proptest::prop_assert_eq!(ours.as_slice(), exhaustive.as_slice());
        }
    }

    #[test]
    fn guided_matching_refuses_bad_guides_and_mismatched_slices() {
        let k = [Keypoint::at(1.0, 1.0, 0.0)];
        let d = [Descriptor::ZERO];
        let mut out = Vec::<Match, 4>::new();
        let config = MatchConfig::default();
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        for radius in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let g = Guide {
                affine: identity,
                radius_px: radius,
            };
            let e = match_guided_into(&k, &d, &k, &d, &g, &config, &mut out);
            assert_eq!(e, Err(PoseError::BadParameter(crate::Parameter::Guide)));
        }
        let g = Guide {
            affine: [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
            radius_px: 5.0,
        };
        assert!(match_guided_into(&k, &d, &k, &d, &g, &config, &mut out).is_err());
        let g = Guide {
            affine: identity,
            radius_px: 5.0,
        };
        let e = match_guided_into(&k, &[], &k, &d, &g, &config, &mut out);
        assert_eq!(e, Err(PoseError::LengthMismatch { left: 1, right: 0 }));
        let off = [Keypoint::at(f32::NAN, 1.0, 0.0)];
        let e = match_guided_into(&k, &d, &off, &d, &g, &config, &mut out);
        assert_eq!(e, Err(PoseError::NonFinite { index: 0 }));
        match_guided_into(&k, &d, &k, &d, &g, &config, &mut out).unwrap();
        assert_eq!(out.len(), 1);
    }
}
