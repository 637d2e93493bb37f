//! playtable's off-screen renderer.
//!
//! Not implemented yet (issue 3): this crate will hold the wgpu renderer fed the neutral
//! visual description that `playtable_sim::World::visuals` already produces. It has no
//! dependencies until then so the physics build stays small.
