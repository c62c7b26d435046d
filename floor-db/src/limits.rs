//! The limits of the searches, which their errors name (the lowest module: it imports
//! nothing).

/// Most neighbours one search returns.
pub const MAX_K: usize = 32;

/// Most lists one search of the inverted file probes.
pub const MAX_PROBES: usize = 256;
