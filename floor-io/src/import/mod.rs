//! Importers from other datasets into the dataset folder.

pub mod microgps;

pub use microgps::{
    MicroGpsEntry, MicroGpsOptions, MicroGpsSummary, PixelOrigin, import_microgps, parse_database,
};
