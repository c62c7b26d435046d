//! Brute-force L2 matching of `u8` descriptors: exact integer distances, Lowe's ratio test and
//! mutual nearest neighbours; and guided matching, where a predicted transform limits each
//! query to the train keypoints near where it should appear.

use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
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
fn norm_squared(d: &Descriptor) -> i32 {
    // At most 128 * 255^2 < 2^31.
    d.as_bytes()
        .iter()
        .map(|&x| i32::from(x) * i32::from(x))
        .sum()
}

// 128 * 255^2 fits an i32 with room to spare, so every norm, dot product and distance does.
const _: () = assert!(DESCRIPTOR_LEN as u64 * 255 * 255 <= i32::MAX as u64);

/// The nearest and second-nearest distances of one query, and the nearest index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Nearest {
    d1: i32,
    d2: i32,
    best: u32,
}

impl Nearest {
    const NONE: Self = Self {
        d1: i32::MAX,
        d2: i32::MAX,
        best: 0,
    };

    /// Takes `d` at `index`, which must be above every index offered before: the sequential
    /// definition, used by the portable kernel, and the one [`of_row`](Self::of_row) is tested
    /// against.
    #[cfg(any(
        test,
        not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))
    ))]
    #[inline(always)]
    fn offer(&mut self, d: i32, index: u32) {
        if d < self.d1 {
            self.d2 = self.d1;
            self.d1 = d;
            self.best = index;
        } else if d < self.d2 {
            self.d2 = d;
        }
    }

    /// Nearest and second nearest over `row`, of which `d1` is the minimum: the lowest index
    /// at `d1`, and as second the smallest distance left after taking out that one (so an
    /// exact tie gives `d2 == d1`).
    ///
    /// One pass of plain reductions (a count, a masked index minimum and a masked minimum),
    /// which vectorise, instead of the data-dependent branches of `offer`.
    #[cfg(any(
        test,
        target_arch = "x86",
        target_arch = "x86_64",
        target_arch = "aarch64"
    ))]
    fn of_row(row: &[i32], d1: i32) -> Self {
        let (mut best, mut ties, mut above) = (u32::MAX, 0u32, i32::MAX);
        for (i, &d) in (0u32..).zip(row) {
            best = best.min(if d == d1 { i } else { u32::MAX });
            ties += u32::from(d == d1);
            above = above.min(if d > d1 { d } else { i32::MAX });
        }
        Self {
            d1,
            d2: if ties > 1 { d1 } else { above },
            best,
        }
    }
}

/// A matching kernel. From the query and train sets (both non-empty, at most `N` each) and
/// `train_norms[i] = |train[i]|^2`, it fills per query its [`Nearest`] train descriptor
/// (`rows[..query.len()]`), and per train descriptor its nearest query, ties to the lower
/// query index (`col_query[..train.len()]`). The kernels give bit-identical results.
type Scan<const N: usize> =
    fn(&[Descriptor], &[Descriptor], &[i32], &mut [Nearest; N], &mut [u32; N]);

/// The kernel of [`match_descriptors`] on this target: the tiled one where wide SIMD
/// registers make it pay (x86 with `vpmaddwd`, measured; aarch64, whose 32 NEON registers
/// hold its register block: reasoned, not measured).
#[cfg(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))]
fn scan_for_target<const N: usize>() -> Scan<N> {
    tiled::scan::<N>
}

/// The kernel of [`match_descriptors`] on this target: the portable one (Cortex-M, RISC-V;
/// on the Cortex-M7 the tiled kernel's register block spills and costs far more
/// instructions, measured under QEMU).
#[cfg(not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64")))]
fn scan_for_target<const N: usize>() -> Scan<N> {
    portable::scan::<N>
}

/// The SIMD kernel: tiles of [`TILE_QUERIES`](tiled::TILE_QUERIES) queries by the whole train
/// set, `q.t` in 4 x 2 register blocks of 16-bit multiply-adds, then one vectorised pass per
/// row. Besides the output it uses about `(4 TILE_QUERIES + 12) N` bytes of stack plus 2.5 KiB.
#[cfg(any(
    test,
    target_arch = "x86",
    target_arch = "x86_64",
    target_arch = "aarch64"
))]
mod tiled {
    use floor_graph::cpu::{Isa, Kernel, dispatch};
    use floor_graph::{DESCRIPTOR_LEN, Descriptor};

    use super::{Nearest, norm_squared};

    /// `i16` lanes of one 256-bit vector: the chunk the dot-product kernel works in.
    const LANES_I16: usize = 16;
    /// Chunks per descriptor.
    const CHUNKS: usize = DESCRIPTOR_LEN / LANES_I16;
    /// Query descriptors per kernel call.
    const KERNEL_QUERIES: usize = 4;
    /// Query descriptors per tile: their distances to the whole train set are computed
    /// before the tile's rows and columns are scanned. Each widened train pair serves the
    /// whole tile.
    pub(super) const TILE_QUERIES: usize = 2 * KERNEL_QUERIES;

    const _: () = assert!(DESCRIPTOR_LEN.is_multiple_of(LANES_I16));

    /// A descriptor widened to `i16`, the operand type of the 16-bit multiply-add.
    pub(super) type Wide = [i16; DESCRIPTOR_LEN];

    pub(super) fn widen_into(d: &Descriptor, out: &mut Wide) {
        for (o, &b) in out.iter_mut().zip(d.as_bytes()) {
            *o = i16::from(b);
        }
    }

    /// `acc[k] += a[2k] b[2k] + a[2k+1] b[2k+1]` over one 16-lane chunk: exactly the
    /// operation of `vpmaddwd` (AVX2, in the x86-64-v3 compilation) followed by a 32-bit add, and written in its shape
    /// so that the compiler emits it. Wrapping adds: no overflow check in the hot loop (none
    /// can happen, the sums are bounded by the assertion on `DESCRIPTOR_LEN`).
    #[inline(always)]
    fn madd(acc: &mut [i32; 8], a: &[i16; LANES_I16], b: &[i16; LANES_I16]) {
        for (k, s) in acc.iter_mut().enumerate() {
            let pair = i32::from(a[2 * k]) * i32::from(b[2 * k])
                + i32::from(a[2 * k + 1]) * i32::from(b[2 * k + 1]);
            *s = s.wrapping_add(pair);
        }
    }

    /// The 4 x 2 dot products of four query and two train descriptors (all widened).
    ///
    /// A register block: per 16-lane chunk, six loads feed eight multiply-adds into eight
    /// accumulators, so each loaded chunk is used two or four times (14 of the 16 vector
    /// registers). Out of line, so that the kernel is compiled on its own (inlined into the
    /// scan, the compiler's register allocation and instruction choice were worse): the scan
    /// calls it through [`Isa::call`], compiled for the scan's instruction set.
    #[cfg(test)]
    pub(super) fn dots_4x2(
        q: &[Wide; KERNEL_QUERIES],
        t: &[Wide; 2],
    ) -> [[i32; 2]; KERNEL_QUERIES] {
        floor_graph::cpu::Baseline.call(Dots4x2 { q, t })
    }

    /// [`dots_4x2`] as a [`Kernel`].
    struct Dots4x2<'a> {
        q: &'a [Wide; KERNEL_QUERIES],
        t: &'a [Wide; 2],
    }

    impl Kernel for Dots4x2<'_> {
        type Output = [[i32; 2]; KERNEL_QUERIES];

        #[inline(always)]
        fn run<I: Isa>(self, _isa: I) -> Self::Output {
            dots_4x2_body(self.q, self.t)
        }
    }

    #[inline(always)]
    fn dots_4x2_body(q: &[Wide; KERNEL_QUERIES], t: &[Wide; 2]) -> [[i32; 2]; KERNEL_QUERIES] {
        let mut acc = [[[0i32; 8]; 2]; KERNEL_QUERIES];
        for c in 0..CHUNKS {
            let at = c * LANES_I16;
            let chunk = |w: &Wide| -> [i16; LANES_I16] { core::array::from_fn(|k| w[at + k]) };
            let (t0, t1) = (chunk(&t[0]), chunk(&t[1]));
            for (acc_r, q_r) in acc.iter_mut().zip(q) {
                let a = chunk(q_r);
                madd(&mut acc_r[0], &a, &t0);
                madd(&mut acc_r[1], &a, &t1);
            }
        }
        acc.map(|r| r.map(|lanes| lanes.iter().fold(0i32, |s, &v| s.wrapping_add(v))))
    }

    /// See [`Scan`](super::Scan). Compiled for the best instruction set this CPU has
    /// ([`floor_graph::cpu::dispatch`]: AVX2's 16-lane `vpmaddwd` on x86-64-v3); the
    /// results are the same exact integers on every CPU.
    pub(super) fn scan<const N: usize>(
        query: &[Descriptor],
        train: &[Descriptor],
        train_norms: &[i32],
        row_best: &mut [Nearest; N],
        col_query: &mut [u32; N],
    ) {
        dispatch(ScanKernel {
            query,
            train,
            train_norms,
            row_best,
            col_query,
        });
    }

    /// [`scan`] as a [`Kernel`].
    struct ScanKernel<'a, const N: usize> {
        query: &'a [Descriptor],
        train: &'a [Descriptor],
        train_norms: &'a [i32],
        row_best: &'a mut [Nearest; N],
        col_query: &'a mut [u32; N],
    }

    impl<const N: usize> Kernel for ScanKernel<'_, N> {
        type Output = ();

        #[inline(always)]
        fn run<I: Isa>(self, isa: I) {
            scan_with(
                isa,
                self.query,
                self.train,
                self.train_norms,
                self.row_best,
                self.col_query,
            );
        }
    }

    /// [`scan`] compiled for `isa`.
    #[inline(always)]
    fn scan_with<const N: usize, I: Isa>(
        isa: I,
        query: &[Descriptor],
        train: &[Descriptor],
        train_norms: &[i32],
        row_best: &mut [Nearest; N],
        col_query: &mut [u32; N],
    ) {
        let m = train.len();
        // Ties to the lower query index: tiles and their rows are scanned in query order.
        let mut col_distance = [i32::MAX; N];
        let mut tile = [[0i32; N]; TILE_QUERIES];
        let mut wide_query = [[[0i16; DESCRIPTOR_LEN]; KERNEL_QUERIES]; 2];
        let mut wide_train = [[0i16; DESCRIPTOR_LEN]; 2];
        for (tile_index, queries) in query.chunks(TILE_QUERIES).enumerate() {
            let q0 = tile_index * TILE_QUERIES;
            // Rows past the last query stay zero; their distances are never read.
            for (w, q) in wide_query
                .as_flattened_mut()
                .iter_mut()
                .zip(queries.iter().map(Some).chain(core::iter::repeat(None)))
            {
                match q {
                    Some(q) => widen_into(q, w),
                    None => w.fill(0),
                }
            }
            let mut ti = 0;
            while ti < m {
                let pair = &train[ti..m.min(ti + 2)];
                widen_into(&pair[0], &mut wide_train[0]);
                match pair.get(1) {
                    Some(t) => widen_into(t, &mut wide_train[1]),
                    None => wide_train[1].fill(0),
                }
                for (half, wq) in wide_query.iter().enumerate() {
                    let dots = isa.call(Dots4x2 {
                        q: wq,
                        t: &wide_train,
                    });
                    let rows = &mut tile[half * KERNEL_QUERIES..(half + 1) * KERNEL_QUERIES];
                    for (row, d) in rows.iter_mut().zip(dots) {
                        for (slot, v) in row[ti..].iter_mut().zip(d).take(pair.len()) {
                            *slot = v;
                        }
                    }
                }
                ti += 2;
            }
            for (r, (row, q)) in tile.iter_mut().zip(queries).enumerate() {
                let qi = q0 + r;
                let qn = norm_squared(q);
                let row = &mut row[..m];
                let mut d1 = i32::MAX;
                let columns = col_distance.iter_mut().zip(col_query.iter_mut());
                for ((d, &tn), (cd, cq)) in row.iter_mut().zip(train_norms).zip(columns) {
                    *d = (qn + tn) - 2 * *d;
                    d1 = d1.min(*d);
                    if *d < *cd {
                        *cd = *d;
                        *cq = qi as u32;
                    }
                }
                row_best[qi] = Nearest::of_row(row, d1);
            }
        }
    }
}

/// The portable kernel (Cortex-M, RISC-V), two queries per pass over the train set: each train
/// word is loaded and split into 16-bit lanes once for both, and the running nearest / second nearest /
/// column minimum are kept in registers with branches, no row buffer. Besides the output it
/// uses about `4 N` bytes of stack plus 0.5 KiB.
#[cfg(any(
    test,
    not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))
))]
mod portable {
    use floor_graph::{DESCRIPTOR_LEN, Descriptor};

    use super::{Nearest, norm_squared};

    /// A query descriptor as pairs of 16-bit lanes, laid out to meet a train word split by
    /// [`halves`]: word `2j` holds bytes `4j` and `4j + 2`, word `2j + 1` bytes `4j + 1` and
    /// `4j + 3` (low lane first).
    type Wide = [u32; DESCRIPTOR_LEN / 2];

    fn widen(d: &Descriptor) -> Wide {
        let b = d.as_bytes();
        core::array::from_fn(|w| {
            let (j, odd) = (w / 2, w % 2);
            u32::from(b[4 * j + odd]) | u32::from(b[4 * j + 2 + odd]) << 16
        })
    }

    /// Four train bytes as two words of 16-bit lanes: bytes 0 and 2, bytes 1 and 3.
    #[inline(always)]
    fn halves(t: &[u8]) -> (u32, u32) {
        let w = u32::from_le_bytes([t[0], t[1], t[2], t[3]]);
        (w & 0x00FF_00FF, (w >> 8) & 0x00FF_00FF)
    }

    /// `acc + lo(x) lo(y) + hi(x) hi(y)` over signed 16-bit lanes: the operation of the
    /// Cortex-M4/M7 dual multiply-accumulate (`smlad`). Every lane here is at most 255.
    #[inline(always)]
    fn mac(acc: i32, x: u32, y: u32) -> i32 {
        let lo = i32::from(x as i16) * i32::from(y as i16);
        let hi = ((x as i32) >> 16) * ((y as i32) >> 16);
        acc.wrapping_add(lo).wrapping_add(hi)
    }

    /// Dot product of a packed query descriptor with a train descriptor. Out of line, so
    /// that the reduction is compiled on its own.
    #[inline(never)]
    fn dot(q: &Wide, t: &[u8; DESCRIPTOR_LEN]) -> i32 {
        // Every product is non-negative and the sum is at most 128 * 255^2 < 2^31.
        let mut acc = 0i32;
        for (qw, tw) in q.chunks_exact(2).zip(t.chunks_exact(4)) {
            let (e, o) = halves(tw);
            acc = mac(mac(acc, qw[0], e), qw[1], o);
        }
        acc
    }

    /// [`dot`] of two query descriptors with one train descriptor: the train bytes are
    /// loaded and split once for both.
    #[inline(never)]
    fn dot2(a: &Wide, b: &Wide, t: &[u8; DESCRIPTOR_LEN]) -> (i32, i32) {
        let (mut da, mut db) = (0i32, 0i32);
        for ((aw, bw), tw) in a
            .chunks_exact(2)
            .zip(b.chunks_exact(2))
            .zip(t.chunks_exact(4))
        {
            let (e, o) = halves(tw);
            da = mac(mac(da, aw[0], e), aw[1], o);
            db = mac(mac(db, bw[0], e), bw[1], o);
        }
        (da, db)
    }

    /// See [`Scan`](super::Scan).
    pub(super) fn scan<const N: usize>(
        query: &[Descriptor],
        train: &[Descriptor],
        train_norms: &[i32],
        row_best: &mut [Nearest; N],
        col_query: &mut [u32; N],
    ) {
        // Ties to the lower query index: queries are offered in order.
        let mut col_distance = [i32::MAX; N];
        let n = query.len();
        let mut qi = 0usize;
        while qi + 1 < n {
            let (qa, qb) = (&query[qi], &query[qi + 1]);
            let (wa, wb) = (widen(qa), widen(qb));
            let (na, nb) = (norm_squared(qa), norm_squared(qb));
            let (mut ra, mut rb) = (Nearest::NONE, Nearest::NONE);
            let columns = col_distance.iter_mut().zip(col_query.iter_mut());
            let trains = (0u32..).zip(train).zip(train_norms).zip(columns);
            for (((ti, t), &tn), (cd, cq)) in trains {
                let (pa, pb) = dot2(&wa, &wb, t.as_bytes());
                let (da, db) = ((na + tn) - 2 * pa, (nb + tn) - 2 * pb);
                ra.offer(da, ti);
                rb.offer(db, ti);
                if da < *cd {
                    *cd = da;
                    *cq = qi as u32;
                }
                if db < *cd {
                    *cd = db;
                    *cq = qi as u32 + 1;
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
            let columns = col_distance.iter_mut().zip(col_query.iter_mut());
            let trains = (0u32..).zip(train).zip(train_norms).zip(columns);
            for (((ti, t), &tn), (cd, cq)) in trains {
                let d = (qn + tn) - 2 * dot(&w, t.as_bytes());
                r.offer(d, ti);
                if d < *cd {
                    *cd = d;
                    *cq = qi as u32;
                }
            }
            row_best[qi] = r;
        }
    }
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

/// Where the query's keypoints should appear in the train image, for guided matching: the
/// affine map `[u', v'] = [a u + b v + c, d u + e v + f]` (rows `[a, b, c]`, `[d, e, f]`) from
/// query pixels to train pixels, and how far from that prediction a true match may lie.
///
/// A tracker knows the map image's pose and predicts the frame's: for two ideal cameras the map
/// between their pixels is a rotation and a translation, so the guide is exact up to the
/// prediction's error, which `radius_px` must cover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guide {
    /// Query pixel to train pixel.
    pub affine: [[f64; 3]; 2],
    /// The largest distance, train pixels, between the predicted and the true position.
    pub radius_px: f64,
}

impl Guide {
    /// Where query pixel `(u, v)` is predicted in the train image.
    #[inline]
    pub fn predict(&self, u: f64, v: f64) -> [f64; 2] {
        let [[a, b, c], [d, e, f]] = self.affine;
        [a * u + b * v + c, d * u + e * v + f]
    }

    fn check(&self) -> Result<(), PoseError> {
        let finite = self.affine.iter().flatten().all(|x| x.is_finite());
        if finite && self.radius_px.is_finite() && self.radius_px > 0.0 {
            Ok(())
        } else {
            Err(PoseError::BadParameter(crate::Parameter::Guide))
        }
    }
}

/// Guided matching: as [`match_descriptors_into`], but query keypoint `i` is compared only
/// with the train keypoints within `guide.radius_px` of its predicted position
/// ([`Guide::predict`]), so the work is that of the candidates in each window instead of the
/// whole train set. The ratio test compares the two nearest descriptors within the window (a
/// window with one candidate passes it, as a train set of one does), and the mutual check
/// asks the train descriptor's nearest among the queries whose windows hold it: the same
/// tests, restricted to the geometrically possible pairs.
///
/// Exact integer distances; ties to the lower index. Stack: about `8 N` bytes plus the output.
///
/// # Errors
/// [`PoseError::LengthMismatch`] if keypoints and descriptors differ in length on either side;
/// [`PoseError::CapacityExceeded`] if a side holds more than `N` (or than `u16` indexes);
/// [`PoseError::BadParameter`] for a ratio outside `(0, 1]` or a guide that is not finite
/// with a positive radius; [`PoseError::NonFinite`] for a train keypoint off the plane. `out`
/// is then empty.
#[allow(clippy::too_many_arguments)]
pub fn match_guided_into<const N: usize>(
    query: &[Keypoint],
    query_descriptors: &[Descriptor],
    train: &[Keypoint],
    train_descriptors: &[Descriptor],
    guide: &Guide,
    config: &MatchConfig,
    out: &mut Vec<Match, N>,
) -> Result<(), PoseError> {
    out.clear();
    let ratio = config.ratio;
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(PoseError::BadParameter(crate::Parameter::Ratio));
    }
    guide.check()?;
    for (k, d) in [(query, query_descriptors), (train, train_descriptors)] {
        if k.len() != d.len() {
            return Err(PoseError::LengthMismatch {
                left: k.len(),
                right: d.len(),
            });
        }
        if k.len() > N || k.len() > usize::from(u16::MAX) {
            return Err(PoseError::CapacityExceeded {
                found: k.len(),
                capacity: N.min(usize::from(u16::MAX)),
            });
        }
    }
    if let Some(index) = train
        .iter()
        .position(|k| !(k.x.is_finite() && k.y.is_finite()))
    {
        return Err(PoseError::NonFinite { index });
    }
    let m = train.len();
    if query.is_empty() || m == 0 {
        return Ok(());
    }
    // The train keypoints by column, so that each window is a contiguous run of the order.
    let mut order = [0u16; N];
    for (i, o) in order.iter_mut().enumerate().take(m) {
        *o = i as u16;
    }
    let order = &mut order[..m];
    order.sort_unstable_by(|&a, &b| train[usize::from(a)].x.total_cmp(&train[usize::from(b)].x));
    // Per train descriptor: the nearest query among those whose windows hold it.
    let mut col = [(u32::MAX, u32::MAX); N];
    let mut rows = [Nearest::NONE; N];
    let r = guide.radius_px;
    let r2 = r * r;
    for (qi, (k, qd)) in query.iter().zip(query_descriptors).enumerate() {
        let [pu, pv] = guide.predict(f64::from(k.x), f64::from(k.y));
        if !(pu.is_finite() && pv.is_finite()) {
            continue;
        }
        let start = order.partition_point(|&t| f64::from(train[usize::from(t)].x) < pu - r);
        let mut best = Nearest::NONE;
        for &t in &order[start..] {
            let tk = &train[usize::from(t)];
            let du = f64::from(tk.x) - pu;
            if du > r {
                break;
            }
            let dv = f64::from(tk.y) - pv;
            if du * du + dv * dv > r2 {
                continue;
            }
            let d = distance_squared(qd, &train_descriptors[usize::from(t)]);
            let di = d as i32;
            // The window is visited by column, not by index: ties go to the lower index, and
            // a tie at the nearest distance makes it the second nearest too.
            let t32 = u32::from(t);
            if di < best.d1 {
                best = Nearest {
                    d1: di,
                    d2: best.d1,
                    best: t32,
                };
            } else if di == best.d1 {
                best.d2 = di;
                best.best = best.best.min(t32);
            } else if di < best.d2 {
                best.d2 = di;
            }
            let c = &mut col[usize::from(t)];
            if d < c.0 || (d == c.0 && (qi as u32) < c.1) {
                *c = (d, qi as u32);
            }
        }
        rows[qi] = best;
    }
    accept(&rows[..query.len()], |t| col[t as usize].1, config, out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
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
