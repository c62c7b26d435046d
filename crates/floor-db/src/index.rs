//! Exhaustive search of the quantized embeddings.

use heapless::Vec as HVec;

use crate::{MapError, Quantization};

/// Most neighbours one search returns.
pub const MAX_K: usize = 32;
/// Largest embedding dimension a map may have.
pub const MAX_DIM: usize = 1024;

/// One search result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index of the map image.
    pub image: u32,
    /// Squared Euclidean distance between the query and the decoded embedding.
    pub distance: f32,
}

/// The `k` nearest of the embeddings `codes` (rows of `dim` bytes) to `query`, nearest first,
/// ties to the lower index. Distances are computed between the `f32` query and the decoded
/// codes, so quantization costs only the codes' own rounding.
///
/// # Errors
/// [`MapError::BadQuery`] if `query.len() != dim` or a value is not finite;
/// [`MapError::BadK`] if `k` is not in `1..=MAX_K`.
pub fn search_exact(
    codes: &[u8],
    dim: usize,
    quantization: Quantization,
    scale: f32,
    query: &[f32],
    k: usize,
) -> Result<HVec<Hit, MAX_K>, MapError> {
    if query.len() != dim || dim == 0 || dim > MAX_DIM || !query.iter().all(|v| v.is_finite()) {
        return Err(MapError::BadQuery {
            expected: dim,
            found: query.len(),
        });
    }
    if k == 0 || k > MAX_K {
        return Err(MapError::BadK { k });
    }
    // The decoded value of every code, so the inner loop is a table look-up and a square.
    let mut table = [0.0f32; 256];
    for (c, t) in table.iter_mut().enumerate() {
        *t = quantization.decode(c as u8, scale);
    }
    let mut best: HVec<Hit, MAX_K> = HVec::new();
    let mut worst = f32::INFINITY;
    for (image, row) in codes.chunks_exact(dim).enumerate() {
        let distance: f32 = row
            .iter()
            .zip(query)
            .map(|(&c, &q)| {
                let d = q - table[usize::from(c)];
                d * d
            })
            .sum();
        if best.len() == k && distance >= worst {
            continue;
        }
        let hit = Hit {
            image: image as u32,
            distance,
        };
        // Insert after every hit that is at least as near (earlier images win ties).
        let at = best
            .iter()
            .position(|h| h.distance > distance)
            .unwrap_or(best.len());
        if best.len() == k {
            best.pop();
        }
        // Cannot fail: there is room after the pop, and `at <= len`.
        let _ = best.insert(at.min(best.len()), hit);
        if best.len() == k {
            worst = best.last().map_or(f32::INFINITY, |h| h.distance);
        }
    }
    Ok(best)
}
