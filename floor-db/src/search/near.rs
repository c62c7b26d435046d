//! Searches with a pose prior: the images whose poses lie near a point (by the spatial cells,
//! section `cell`, when the map has them, else over every pose), and the exact top-k among
//! them.

use heapless::Vec as HVec;

use crate::MapError;
use crate::limits::MAX_K;
use crate::search::exact::{Hit, TopK, check_query, row_distance};
use crate::section::cells::Cells;
use crate::section::embeddings::Embeddings;
use crate::section::poses::Poses;

/// Where the images of a map are: their poses, and the spatial cells if it has them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Places<'m, 'a> {
    pub(crate) poses: &'m Poses<'a>,
    pub(crate) cells: Option<&'m Cells<'a>>,
    pub(crate) images: usize,
}

impl Places<'_, '_> {
    /// Calls `visit` with every image whose pose position lies within `radius` of `centre`:
    /// cell by cell (each in increasing order) with cells, else in increasing image order.
    pub(crate) fn for_each_near(&self, centre: [f64; 2], radius: f64, mut visit: impl FnMut(u32)) {
        let near = |i: u32| {
            self.poses.get(i as usize).is_some_and(|p| {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                dx * dx + dy * dy <= radius * radius
            })
        };
        match self.cells {
            Some(cells) => {
                let Some(([c0, c1], [r0, r1])) = cells.cover(centre, radius) else {
                    return;
                };
                for row in r0..=r1 {
                    for column in c0..=c1 {
                        for i in cells.cell(column, row) {
                            if near(i) {
                                visit(i);
                            }
                        }
                    }
                }
            }
            None => {
                for i in 0..self.images as u32 {
                    if near(i) {
                        visit(i);
                    }
                }
            }
        }
    }

    /// The `k` nearest of `embeddings` to `query` among the images within `radius` of
    /// `centre`, exact over that subset.
    pub(crate) fn search_near(
        &self,
        embeddings: &Embeddings<'_>,
        query: &[f32],
        k: usize,
        centre: [f64; 2],
        radius: f64,
    ) -> Result<HVec<Hit, MAX_K>, MapError> {
        let dim = embeddings.dim();
        check_query(dim, query, k)?;
        let (quantization, scale) = embeddings.quantization();
        let mut best = TopK::<MAX_K>::new(k);
        self.for_each_near(centre, radius, |image| {
            if let Some(d) = row_distance(
                embeddings.as_bytes(),
                dim,
                quantization,
                scale,
                query,
                image as usize,
            ) {
                best.offer(image as usize, d);
            }
        });
        Ok(best.hits)
    }
}
