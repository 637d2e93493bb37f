//! What several commands share: which scene, and the state to start from.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use playtable::env::Env;
use playtable::files;
use playtable::sim::{Scene, World};

/// Which scene, and the state to start from.
#[derive(clap::Args)]
pub struct StartArgs {
    /// Bundled scene name (A, B, C, D, swapped) or path to a scene .toml file.
    #[arg(long, default_value = "D")]
    pub scene: String,
    /// Reset file {"robot_obs": [...15], "scene_obs": [...24]}; default: a seeded random layout.
    #[arg(long)]
    pub reset: Option<PathBuf>,
    /// Seed of the random layout when no reset file is given.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Loads a scene, naming it in the error.
pub fn load_scene(spec: &str) -> Result<Scene> {
    Scene::load(spec).with_context(|| format!("loading scene `{spec}`"))
}

/// Loads a scene and builds its world.
pub fn load_world(spec: &str) -> Result<World> {
    let scene = load_scene(spec)?;
    World::new(&scene).with_context(|| format!("building the world of scene `{spec}`"))
}

/// Loads a scene and builds its environment, with a renderer when `render`.
pub fn load_env(spec: &str, render: bool) -> Result<Env> {
    let scene = load_scene(spec)?;
    let what = if render {
        format!("building scene `{spec}` and opening the renderer")
    } else {
        format!("building scene `{spec}`")
    };
    Env::new(&scene, render).with_context(|| what)
}

pub fn reset_world(world: &mut World, reset: Option<&Path>, seed: u64) -> Result<()> {
    match reset {
        Some(path) => {
            let state = files::read_reset(path)?;
            world
                .reset_from_obs(&state.robot_obs, &state.scene_obs)
                .with_context(|| format!("{}: cannot reset from this state", path.display()))
        }
        None => world.reset_random(seed).context("random reset"),
    }
}
