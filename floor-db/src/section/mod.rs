//! One module per section of the map file, each with its field table (`mod field`, where the
//! section has a header), its checked view (parse, validation, accessors) and its writer (emit
//! and length):
//!
//! | module | sections |
//! |---|---|
//! | [`info`] | `INFO` (counts, embedding layout, model identity), `CAMR` (camera, mount) |
//! | [`poses`] | `POSE` |
//! | [`embeddings`] | `EMBD` |
//! | [`keypoints`] | `KOFF`, `KPTS`, `DESC`, `KCOD` |
//! | [`pca`] | `pcab` |
//! | [`vote`] | `vidx` |
//! | [`cells`] | `cell` |
//! | [`ivf`] | `ivfq`, `ivfl` |
//! | [`landmarks`] | `lmrk` |
//! | [`kd`] | the kd-tree inside `vidx` and `lmrk` |
//!
//! A section module imports [`fmap`](crate::fmap) (tags and shared checks) and sections
//! below it, never the map or the searches.

pub(crate) mod cells;
pub(crate) mod embeddings;
pub(crate) mod info;
pub(crate) mod ivf;
pub(crate) mod kd;
pub(crate) mod keypoints;
pub(crate) mod landmarks;
pub(crate) mod pca;
pub(crate) mod poses;
pub(crate) mod vote;
