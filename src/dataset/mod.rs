//! Demonstration datasets: the scripted expert's play, acting in CALVIN's relative action
//! space (`scripted-rel`), written frame by frame as training data.
//!
//! The generator is an evaluation ([`crate::eval::Evaluator`]) with a [`ChainWriter`]: the
//! same chain list, seeds, workers, output folder, lock and resume; `run.json` names the
//! dataset's options, so a folder holding a different dataset is refused. Each chain's frames
//! are written to `chains/NNNNNN/` as it runs (`chains/.NNNNNN.partial/` until complete) with
//! a summary `chains/NNNNNN.json`; when every chain is done, [`finish`] numbers the frames
//! of each split consecutively in chain order and writes the split's index files. So the
//! bytes do not depend on `--jobs`, and an interrupted run (or an interrupted [`finish`])
//! resumes where it stopped.
//!
//! Formats: `calvin` ([`calvin`]); the layout is in `docs/datasets.md`.

pub mod calvin;
mod frames;
pub mod numpy;

use std::path::PathBuf;

pub use frames::{read_summary, ChainSummary, Label, Stats};

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or folder could not be written or read.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The reason.
        source: std::io::Error,
    },
    /// A file of the dataset folder is not what this run wrote.
    #[error("{}: {message}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The policy gave an action outside the dataset's action space.
    #[error("chain {index}, step {step}: the dataset records relative Cartesian actions, the policy gave `{kind}`")]
    ActionSpace {
        /// Chain index.
        index: usize,
        /// Control step since the chain's reset.
        step: u64,
        /// The action's type.
        kind: &'static str,
    },
    /// The language embeddings do not cover an annotation.
    #[error("{}: no vector for the instruction `{instruction}` (the file needs one for every training variant in scenes/tasks.toml)", path.display())]
    MissingEmbedding {
        /// The embeddings file.
        path: PathBuf,
        /// The instruction without one.
        instruction: String,
    },
    /// The embeddings file does not load.
    #[error(transparent)]
    Embeddings(#[from] playtable_policy::LoadError),
}

impl DatasetError {
    pub(crate) fn io(
        path: impl Into<PathBuf>,
        action: &'static str,
    ) -> impl FnOnce(std::io::Error) -> DatasetError {
        let path = path.into();
        move |source| DatasetError::Io {
            path,
            action,
            source,
        }
    }
}

/// Writes `path` through a temporary sibling and a rename: never half-written.
pub(crate) fn write_file(path: &std::path::Path, bytes: &[u8]) -> Result<(), DatasetError> {
    crate::files::write_atomically(path, |w| Ok(std::io::Write::write_all(w, bytes)?)).map_err(
        |e| DatasetError::BadFile {
            path: path.to_path_buf(),
            message: format!("cannot write: {e:#}"),
        },
    )
}

/// Which frames a chain's data goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// `training/`.
    Training,
    /// `validation/`.
    Validation,
}

impl Split {
    /// The folder name.
    pub fn dir(self) -> &'static str {
        match self {
            Split::Training => "training",
            Split::Validation => "validation",
        }
    }

    /// The split of chain `index` of `chains`, the last `validation` chains validating.
    pub fn of(index: usize, chains: usize, validation: usize) -> Split {
        if index + validation >= chains {
            Split::Validation
        } else {
            Split::Training
        }
    }
}

/// What goes into each frame beyond the state and actions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameOptions {
    /// Camera images at all (`rgb_*`, and `depth_*` with `depth`): without them the cameras
    /// are not rendered, for state-only data.
    pub images: bool,
    /// Depth images (`depth_static`, `depth_gripper`).
    pub depth: bool,
    /// Deflate each frame's arrays (as `np.savez_compressed`) instead of storing them.
    pub compress: bool,
}

impl Default for FrameOptions {
    fn default() -> Self {
        FrameOptions {
            images: true,
            depth: true,
            compress: false,
        }
    }
}
