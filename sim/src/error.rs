//! Errors of the simulation crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading a scene or driving the world.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file that cannot be what it should be: not a regular file, too large, not text.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        message: String,
    },
    /// A scene file is not valid TOML or does not match the scene format.
    #[error("{path}: {message}")]
    SceneFormat {
        /// The scene file.
        path: PathBuf,
        /// What is wrong, with line, column and field where known.
        message: String,
    },
    /// A scene field holds a value that parses but makes no sense.
    #[error("{path}: field `{field}`: {message}")]
    SceneValue {
        /// The scene file.
        path: PathBuf,
        /// The dotted field path, e.g. `robot.neutral_joints`.
        field: String,
        /// What was expected.
        message: String,
    },
    /// A scene has problems: every one found, each with file, line, column and field.
    #[error("{}", .0.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("\n"))]
    SceneInvalid(Vec<crate::validate::Problem>),
    /// A named bundled scene does not exist.
    #[error("unknown scene `{name}`: expected a path to a .toml file or one of the bundled scenes {known}")]
    UnknownScene {
        /// What the user asked for.
        name: String,
        /// The bundled scene names.
        known: String,
    },
    /// A URDF file failed to parse or uses something playtable does not support.
    #[error("{path}: {message}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A reset vector has the wrong length or holds a non-finite number.
    #[error("invalid {what}: {message}")]
    InvalidState {
        /// `robot_obs` or `scene_obs`.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// An action has the wrong length or holds a non-finite number.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// No collision-free random block layout was found.
    #[error("no collision-free block layout found in {0} tries")]
    LayoutFailed(usize),
}

/// Result alias of the simulation crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
