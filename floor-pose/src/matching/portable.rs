//! The portable matching kernel (Cortex-M, RISC-V): two queries per pass over the train set,
//! running minima in registers.

use floor_graph::{DESCRIPTOR_LEN, Descriptor};

use super::nearest::{Nearest, norm_squared};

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
