//! playtable: a CALVIN-like simulation and evaluation environment for language-conditioned
//! robot manipulation.
//!
//! The physics world lives in [`sim`], the cameras in [`render`], policies in [`policy`];
//! this crate joins them into an [`env::Env`], runs CALVIN's evaluation protocol
//! ([`eval::Evaluator`]), records rollouts to MCAP and replays them ([`record`], [`replay`], [`export`]),
//! gates and reports results for CI ([`gates`], [`reports`], [`testing`]), and reads and
//! writes the command line's files ([`files`], [`images`], [`rollout`]).

pub use playtable_policy as policy;
pub use playtable_render as render;
pub use playtable_sim as sim;

pub mod batch;
pub mod dataset;
pub mod env;
pub mod eval;
pub mod export;
pub mod files;
pub mod gates;
pub mod images;
pub mod preview;
pub mod record;
pub mod replay;
pub mod reports;
pub mod rollout;
pub mod testing;
