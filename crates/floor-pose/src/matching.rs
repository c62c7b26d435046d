//! Brute-force L2 matching of `u8` descriptors: exact integer distances, Lowe's ratio test and
//! mutual nearest neighbours.

use floor_graph::{DESCRIPTOR_LEN, Descriptor};
use heapless::Vec;

use crate::PoseError;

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

/// Sum of squares of a descriptor's bytes.
fn norm_squared(d: &Descriptor) -> u32 {
    d.as_bytes()
        .iter()
        .map(|&x| u32::from(x) * u32::from(x))
        .sum()
}

/// Dot product of a descriptor widened to `i16` with a `u8` descriptor.
///
/// Kept out of line on purpose: compiled on its own, the reduction becomes 16-bit widening
/// multiply-adds (`vpmaddwd` on x86-64-v3); inlined into the matching loop, the compiler
/// widened to 32 bits (`vpmulld`) instead and ran half as fast (measured with
/// `benches/cpu_time.rs`).
#[inline(never)]
fn dot(q: &[i16; DESCRIPTOR_LEN], t: &[u8; DESCRIPTOR_LEN]) -> u32 {
    // Every product is non-negative and the sum is at most 128 * 255^2 < 2^31.
    q.iter()
        .zip(t)
        .map(|(&a, &b)| i32::from(a) * i32::from(b))
        .sum::<i32>()
        .unsigned_abs()
}

/// [`dot`] of two query descriptors with one train descriptor: the train bytes are loaded
/// and widened once for both.
#[inline(never)]
fn dot2(
    a: &[i16; DESCRIPTOR_LEN],
    b: &[i16; DESCRIPTOR_LEN],
    t: &[u8; DESCRIPTOR_LEN],
) -> (u32, u32) {
    let da = a
        .iter()
        .zip(t)
        .map(|(&x, &y)| i32::from(x) * i32::from(y))
        .sum::<i32>();
    let db = b
        .iter()
        .zip(t)
        .map(|(&x, &y)| i32::from(x) * i32::from(y))
        .sum::<i32>();
    (da.unsigned_abs(), db.unsigned_abs())
}

/// The nearest and second-nearest distances seen so far, and the nearest index.
#[derive(Clone, Copy)]
struct Nearest {
    d1: u32,
    d2: u32,
    best: u32,
}

impl Nearest {
    const NONE: Self = Self {
        d1: u32::MAX,
        d2: u32::MAX,
        best: 0,
    };

    #[inline(always)]
    fn offer(&mut self, d: u32, index: u32) {
        if d < self.d1 {
            self.d2 = self.d1;
            self.d1 = d;
            self.best = index;
        } else if d < self.d2 {
            self.d2 = d;
        }
    }
}

fn widen(d: &Descriptor) -> [i16; DESCRIPTOR_LEN] {
    core::array::from_fn(|i| i16::from(d.0[i]))
}

// 128 * 255^2 fits a u32 with room to spare.
const _: () = assert!(DESCRIPTOR_LEN as u64 * 255 * 255 <= u32::MAX as u64);

/// Matches every query descriptor to its nearest train descriptor and keeps those that pass
/// the tests of `config`, in query order.
///
/// Ties are broken towards the lower index. A train set of one descriptor passes every
/// ratio test (there is no second neighbour). `N` bounds both slices and the output.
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
    let mut out = Vec::new();
    if query.is_empty() || train.is_empty() {
        return Ok(out);
    }
    // |q - t|^2 = |q|^2 + |t|^2 - 2 q.t, exact in integers (and never negative).
    let mut train_norms = [0u32; N];
    for (t, n) in train.iter().zip(train_norms.iter_mut()) {
        *n = norm_squared(t);
    }
    // Per query: best train and the best and second-best distances. Per train: best query
    // (ties to the lower query index: queries are offered in order).
    let mut row_best = [Nearest::NONE; N];
    let mut col_best = [(u32::MAX, 0u32); N];
    let n = query.len();
    let mut qi = 0usize;
    // Two queries per pass over the train set.
    while qi + 1 < n {
        let (qa, qb) = (&query[qi], &query[qi + 1]);
        let (wa, wb) = (widen(qa), widen(qb));
        let (na, nb) = (norm_squared(qa), norm_squared(qb));
        let (mut ra, mut rb) = (Nearest::NONE, Nearest::NONE);
        let trains = train.iter().zip(&train_norms).zip(col_best.iter_mut());
        for (ti, ((t, &tn), col)) in trains.enumerate() {
            let (pa, pb) = dot2(&wa, &wb, t.as_bytes());
            let (da, db) = ((na + tn) - 2 * pa, (nb + tn) - 2 * pb);
            ra.offer(da, ti as u32);
            rb.offer(db, ti as u32);
            if da < col.0 {
                *col = (da, qi as u32);
            }
            if db < col.0 {
                *col = (db, qi as u32 + 1);
            }
        }
        row_best[qi] = ra;
        row_best[qi + 1] = rb;
        qi += 2;
    }
    if qi < n {
        let q = &query[qi];
        let (w, qn) = (widen(q), norm_squared(q));
        let mut r = Nearest::NONE;
        let trains = train.iter().zip(&train_norms).zip(col_best.iter_mut());
        for (ti, ((t, &tn), col)) in trains.enumerate() {
            let d = (qn + tn) - 2 * dot(&w, t.as_bytes());
            r.offer(d, ti as u32);
            if d < col.0 {
                *col = (d, qi as u32);
            }
        }
        row_best[qi] = r;
    }
    let ratio2 = f64::from(ratio) * f64::from(ratio);
    for (qi, &Nearest { d1, d2, best }) in row_best.iter().take(n).enumerate() {
        if d1 > config.max_distance_squared {
            continue;
        }
        // A single train descriptor has no second neighbour: d2 stays u32::MAX.
        if ratio < 1.0 && train.len() > 1 && f64::from(d1) >= ratio2 * f64::from(d2) {
            continue;
        }
        if config.mutual && col_best[best as usize].1 != qi as u32 {
            continue;
        }
        // At most one match per query and query.len() <= N: the push cannot fail.
        let _ = out.push(Match {
            query: qi as u32,
            train: best,
            distance_squared: d1,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::{RngCore, SeedableRng};
    use rand_pcg::Pcg64;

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

    #[test]
    fn dot_form_is_exact() {
        let mut rng = Pcg64::seed_from_u64(4);
        let mut ds = random_descriptors(&mut rng, 30);
        ds.push(Descriptor([255; DESCRIPTOR_LEN]));
        ds.push(Descriptor::ZERO);
        for a in &ds {
            let wide = widen(a);
            for b in &ds {
                let via_dot = norm_squared(a) + norm_squared(b) - 2 * dot(&wide, b.as_bytes());
                assert_eq!(via_dot, a.distance_squared(b));
                let (x, y) = dot2(&wide, &widen(b), a.as_bytes());
                assert_eq!(
                    (x, y),
                    (dot(&wide, a.as_bytes()), dot(&widen(b), a.as_bytes()))
                );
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
                let ours = match_descriptors::<128>(q, &train, &config).unwrap();
                assert_eq!(
                    ours.as_slice(),
                    reference(q, &train, &config).as_slice(),
                    "{config:?} {len}"
                );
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
        assert!(match_descriptors::<8>(&[], &ds, &cfg).unwrap().is_empty());
        assert!(match_descriptors::<8>(&ds, &[], &cfg).unwrap().is_empty());
        // One train descriptor: no second neighbour, the ratio test passes.
        let one = match_descriptors::<8>(&ds[..1], &ds[..1], &cfg).unwrap();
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
            match_descriptors::<8>(&ds[..1], &twins, &cfg)
                .unwrap()
                .is_empty()
        );
        assert_eq!(
            match_descriptors::<4>(&ds, &ds, &cfg),
            Err(PoseError::CapacityExceeded {
                found: 5,
                capacity: 4
            })
        );
        for ratio in [0.0, -1.0, 1.5, f32::NAN] {
            let bad = MatchConfig { ratio, ..cfg };
            assert_eq!(
                match_descriptors::<8>(&ds, &ds, &bad),
                Err(PoseError::BadParameter(crate::Parameter::Ratio))
            );
        }
    }
}
