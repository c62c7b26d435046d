//! The public vocabulary of the localizer: what goes in (`config`: the configuration and
//! its validation, `names`: the names of its enums; `prior`: what the caller already
//! knows of the pose) and what comes out (`fix`).
//!
//! Nothing here depends on the pipeline's stages; the stages depend on it.

pub(crate) mod config;
pub(crate) mod fix;
pub(crate) mod names;
pub(crate) mod prior;
