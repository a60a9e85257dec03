//! Analysis over batches: `compare` (two batches metric by metric, with a verdict), `gate` (the CI
//! friction sweep against its committed baseline) and `paper` (the main job: the §6 experiments as
//! batches, and their figures beside the paper's).
//!
//! Not here: running a single trial (`sim`), the batch runner and its files (`batch`), the
//! statistics themselves (`crate::stats`), file I/O (`crate::files`).

pub(crate) mod compare;
pub mod gate;
pub(crate) mod junit;
pub mod paper;
