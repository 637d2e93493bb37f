//! playtable: a CALVIN-like simulation and evaluation environment for language-conditioned
//! robot manipulation.
//!
//! The physics world lives in [`sim`], the cameras in [`render`], policies in [`policy`];
//! this crate joins them into an [`env::Env`], runs CALVIN's evaluation protocol ([`eval`],
//! [`run`]), records rollouts to MCAP and replays them ([`record`], [`replay`], [`export`]),
//! and reads and writes the command line's files ([`files`], [`images`], [`rollout`]).

pub use playtable_policy as policy;
pub use playtable_render as render;
pub use playtable_sim as sim;

pub mod env;
pub mod eval;
pub mod export;
pub mod files;
pub mod images;
pub mod record;
pub mod replay;
pub mod rollout;
pub mod run;
