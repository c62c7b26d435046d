//! The searches over a map, above the section views they read: exact top-k over the
//! embeddings ([`exact`]), with a pose prior ([`near`]), by the inverted file ([`ivf`]), and
//! the descriptor index of feature voting ([`vote`]) through the kd-tree search ([`kd`]).

pub(crate) mod exact;
pub(crate) mod ivf;
pub(crate) mod kd;
pub(crate) mod near;
pub(crate) mod vote;
