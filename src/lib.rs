//! playtable: a CALVIN-like simulation and evaluation environment for language-conditioned
//! robot manipulation.
//!
//! The physics world lives in [`sim`]; this crate adds the file formats the command line
//! reads and writes (reset files, action files, rollout logs) and, later, the evaluation
//! protocol and the renderer wiring.

pub use playtable_policy as policy;
pub use playtable_render as render;
pub use playtable_sim as sim;

pub mod env;
pub mod eval;
pub mod files;
pub mod images;
pub mod rollout;
pub mod run;
