//! Procedural floors (speckled epoxy, concrete, asphalt-like, terrazzo, granite, rubber,
//! marbled vinyl), made lazily tile by tile and cached, so a square metre at camera resolution
//! never has to sit in memory whole.
//!
//! The floor is a raster of texels (`texel` metres each). Every texel is a pure function of
//! its world position, the kind and the seed: tiles can be made in any order, on any thread,
//! and join without seams. Each tile is made with a margin, low-pass filtered with a Gaussian
//! of one texel (so the raster holds no detail finer than it can represent), then cropped.
//!
//! This file holds the kinds ([`TextureKind`]) and the cached floor ([`ProceduralFloor`]);
//! `texture/recipe.rs` what each kind is made of (background and grain populations),
//! `texture/grain.rs` one grain drawn and painted, `texture/tile.rs` one tile made.

use std::collections::{HashMap, VecDeque};
use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::Floor;
use crate::DataError;

mod grain;
mod recipe;
mod tile;

use tile::make_tile;

/// Texels per tile side.
pub const TILE: usize = 256;
/// Texels of margin around a tile while it is made (the low-pass kernel's reach).
const MARGIN: usize = 4;
/// Texels per side of a tile while it is made: the tile and its margin.
const RAW: usize = TILE + 2 * MARGIN;

/// The kinds of procedural floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum TextureKind {
    /// Speckled epoxy: a smooth mid-grey coat with flecks and chips of several sizes and tones.
    Epoxy,
    /// Concrete: multi-scale mottling, sand, pores and larger aggregate.
    Concrete,
    /// Asphalt-like: dense dark stones in a darker binder with a few bright specks.
    Asphalt,
    /// Terrazzo: large and small marble chips of many tones set in a light, smooth matrix.
    Terrazzo,
    /// Granite tile: interlocking light feldspar, grey quartz and black mica crystals.
    Granite,
    /// Speckled rubber: elongated shreds of dark and bright granules in a mid-grey sheet.
    Rubber,
    /// Marbled sheet vinyl: multi-scale mottled veining with fine flecks and sparse chips.
    Vinyl,
}

impl TextureKind {
    /// Every kind, in a fixed order.
    pub const ALL: [Self; 7] = [
        Self::Epoxy,
        Self::Concrete,
        Self::Asphalt,
        Self::Terrazzo,
        Self::Granite,
        Self::Rubber,
        Self::Vinyl,
    ];
}

floor_graph::named_enum!(TextureKind, "texture kind", [
    Epoxy => "epoxy",
    Concrete => "concrete",
    Asphalt => "asphalt",
    Terrazzo => "terrazzo",
    Granite => "granite",
    Rubber => "rubber",
    Vinyl => "vinyl",
]);

struct Cache {
    tiles: HashMap<(i64, i64), Arc<Vec<u16>>>,
    order: VecDeque<(i64, i64)>,
}

/// A procedural floor of one kind and seed, unbounded, made tile by tile on demand.
pub struct ProceduralFloor {
    kind: TextureKind,
    seed: u64,
    texel: f64,
    max_tiles: usize,
    cache: Mutex<Cache>,
    made: AtomicUsize,
}

impl fmt::Debug for ProceduralFloor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ProceduralFloor")
            .field("kind", &self.kind)
            .field("seed", &self.seed)
            .field("texel", &self.texel)
            .field("max_tiles", &self.max_tiles)
            .finish_non_exhaustive()
    }
}

/// Default tile cache: 1 GiB, enough for a whole square metre at 0.0675 mm per texel.
pub const DEFAULT_CACHE_BYTES: usize = 1 << 30;

impl ProceduralFloor {
    /// A floor of `kind` made from `seed`, with texels of `texel` metres. For a camera of `s`
    /// metres per pixel use `texel <= s / 2` (the renderer integrates each pixel over the
    /// texels it covers).
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] unless `texel` is finite and between 1 um and 1 mm.
    pub fn new(kind: TextureKind, seed: u64, texel: f64) -> Result<Self, DataError> {
        if !(texel.is_finite() && (1e-6..=1e-3).contains(&texel)) {
            return Err(DataError::invalid(
                "texel size must be between 1e-6 and 1e-3 m",
            ));
        }
        Ok(Self {
            kind,
            seed,
            texel,
            max_tiles: DEFAULT_CACHE_BYTES / (TILE * TILE * 2),
            cache: Mutex::new(Cache {
                tiles: HashMap::new(),
                order: VecDeque::new(),
            }),
            made: AtomicUsize::new(0),
        })
    }

    /// Bounds the tile cache to about `bytes` (at least one tile); older tiles are dropped
    /// first and made again when needed.
    pub fn with_cache_bytes(mut self, bytes: usize) -> Self {
        self.max_tiles = (bytes / (TILE * TILE * 2)).max(1);
        self
    }

    /// The kind.
    pub fn kind(&self) -> TextureKind {
        self.kind
    }

    /// How many tiles have been made so far (tiles made again after eviction count again).
    pub fn tiles_made(&self) -> usize {
        self.made.load(Ordering::Relaxed)
    }

    fn tile(&self, tx: i64, ty: i64) -> Arc<Vec<u16>> {
        // A poisoned lock only means another thread panicked mid-insert; the map is intact.
        let lock = || {
            self.cache
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
        };
        if let Some(t) = lock().tiles.get(&(tx, ty)) {
            return Arc::clone(t);
        }
        // Made outside the lock: two threads may make the same tile, both get equal data.
        let tile = Arc::new(make_tile(self.kind, self.seed, self.texel, tx, ty));
        self.made.fetch_add(1, Ordering::Relaxed);
        let mut cache = lock();
        if let Some(t) = cache.tiles.get(&(tx, ty)) {
            return Arc::clone(t);
        }
        cache.tiles.insert((tx, ty), Arc::clone(&tile));
        cache.order.push_back((tx, ty));
        while cache.order.len() > self.max_tiles {
            if let Some(old) = cache.order.pop_front() {
                cache.tiles.remove(&old);
            }
        }
        tile
    }
}

impl Floor for ProceduralFloor {
    fn texel_size(&self) -> f64 {
        self.texel
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        None
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        if out.len() < w * h {
            return Err(DataError::invalid("texel buffer smaller than w * h"));
        }
        let t = TILE as i64;
        let (ix1, iy1) = (ix0 + w as i64, iy0 + h as i64);
        for ty in iy0.div_euclid(t)..=(iy1 - 1).div_euclid(t) {
            for tx in ix0.div_euclid(t)..=(ix1 - 1).div_euclid(t) {
                let tile = self.tile(tx, ty);
                let (x0, y0) = ((tx * t).max(ix0), (ty * t).max(iy0));
                let (x1, y1) = (((tx + 1) * t).min(ix1), ((ty + 1) * t).min(iy1));
                for y in y0..y1 {
                    let src = ((y - ty * t) * t + (x0 - tx * t)) as usize;
                    let dst = ((y - iy0) as usize) * w + (x0 - ix0) as usize;
                    let n = (x1 - x0) as usize;
                    for (d, s) in out[dst..dst + n].iter_mut().zip(&tile[src..src + n]) {
                        *d = f32::from(*s) * (1.0 / 65535.0);
                    }
                }
            }
        }
        Ok(())
    }
}
