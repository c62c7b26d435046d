//! Tracking retrieval: the map images nearest a pose prior, no descriptor touched.

use floor_db::Map;
use floor_graph::GraphView;
use heapless::Vec as HVec;

use super::{Retrieval, insert_ranked};
use crate::error::LocalizeError;
use crate::vocabulary::config::MAX_NEIGHBOURS;
use crate::vocabulary::prior::Prior;

/// Tracking retrieval: the `k` map images whose camera positions lie nearest the prior's
/// position, within its radius, nearest first. No embedding and no descriptor is touched: the
/// map's spatial cells (when it has them) or its pose list give the images, so the cost is that
/// of the geometric verification that follows. Without a prior it retrieves nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Nearest;

impl Nearest {
    /// The `k` (at most [`MAX_NEIGHBOURS`]) nearest map images to `prior`, nearest first.
    pub fn nearest(map: &Map<'_>, prior: &Prior, k: usize) -> HVec<u32, MAX_NEIGHBOURS> {
        let k = k.min(MAX_NEIGHBOURS);
        let mut best: HVec<(f64, u32), MAX_NEIGHBOURS> = HVec::new();
        let mut consider = |image: u32| {
            let Some(p) = map.pose(image as usize) else {
                return;
            };
            let (dx, dy) = (p[0] - prior.x, p[1] - prior.y);
            let d = dx * dx + dy * dy;
            // Written so that a NaN distance or radius admits nothing.
            let inside = d <= prior.radius * prior.radius;
            if !inside || best.iter().any(|&(_, i)| i == image) {
                return;
            }
            insert_ranked(&mut best, k, (d, image), |new, old| new < old);
        };
        match map.cells() {
            Some(cells) => {
                if let Some(([c0, c1], [r0, r1])) = cells.cover([prior.x, prior.y], prior.radius) {
                    for row in r0..=r1 {
                        for column in c0..=c1 {
                            cells.cell(column, row).for_each(&mut consider);
                        }
                    }
                }
            }
            None => (0..map.len() as u32).for_each(&mut consider),
        }
        best.iter().map(|&(_, i)| i).collect()
    }
}

impl Retrieval for Nearest {
    type Buffers<'s> = ();

    fn retrieve(
        &self,
        map: &Map<'_>,
        _graph: GraphView<'_>,
        (): (),
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        Ok(prior.map_or_else(HVec::new, |p| Self::nearest(map, p, k)))
    }
}
