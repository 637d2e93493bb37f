//! Why an evaluation could not run or finish.

use std::path::PathBuf;

use crate::env::EnvError;
use crate::record::RecordError;

/// Errors of [`crate::eval::Evaluator`] and [`crate::eval::merge`].
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The named policy could not be loaded (an unknown name, a model that does not load or
    /// is outside the contract).
    #[error(transparent)]
    LoadPolicy(#[from] playtable_policy::LoadError),
    /// The policy factory failed for a chain.
    #[error("chain {index}: making the policy: {message}")]
    MakePolicy {
        /// The chain.
        index: usize,
        /// What the factory said.
        message: String,
    },
    /// `vary` on a scene without `[variation]`.
    #[error("--vary: scene `{0}` declares no [variation] (docs/scenes.md describes it)")]
    NoVariation(String),
    /// Recording was asked of an evaluation without an output folder.
    #[error("recording chains needs an output folder")]
    RecordWithoutOut,
    /// Rendering was needed and no renderer could be made.
    #[error("no renderer: {0} (run `playtable doctor`)")]
    NoRenderer(#[source] playtable_render::RenderError),
    /// A file or folder could not be read or written.
    #[error("{path}: {action}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done (`cannot write`).
        action: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file of a run holds something it cannot hold.
    #[error("{path}: {message}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line where known.
        message: String,
    },
    /// The output folder holds another run.
    #[error("{dir} holds a different run ({differences}); use another --out folder")]
    DifferentRun {
        /// The folder.
        dir: PathBuf,
        /// What differs, e.g. `policy scripted vs noop`.
        differences: String,
    },
    /// Another process is writing to the output folder.
    #[error("{dir}: another playtable run is writing to this folder (it holds the lock on {lock}); wait for it or use another --out folder")]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
    },
    /// A chain failed to run.
    #[error("chain {index}: {source}")]
    Chain {
        /// The chain.
        index: usize,
        /// Why.
        #[source]
        source: EnvError,
    },
    /// The code running a chain panicked (a bug of playtable's or of the policy's).
    #[error("chain {index}: panicked: {message}")]
    Panicked {
        /// The chain.
        index: usize,
        /// The panic message.
        message: String,
    },
    /// A recording of a failed chain did not reproduce the scored result.
    #[error("chain {index} did not reproduce when re-run for its recording (completed {again} vs {scored})")]
    NotReproduced {
        /// The chain.
        index: usize,
        /// Subtasks completed when re-run.
        again: usize,
        /// Subtasks completed when scored.
        scored: usize,
    },
    /// A recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A dataset could not be written.
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    /// The scene could not be hashed or built.
    #[error(transparent)]
    Sim(#[from] playtable_sim::SimError),
    /// Shards that cannot be merged.
    #[error("{0}")]
    Merge(String),
    /// The run was cancelled (by its observer).
    #[error("the evaluation was cancelled")]
    Cancelled,
}

impl EvalError {
    /// An I/O error on `path`.
    pub(crate) fn io(
        path: impl Into<PathBuf>,
        action: &'static str,
    ) -> impl FnOnce(std::io::Error) -> EvalError {
        let path = path.into();
        move |source| EvalError::Io {
            path,
            action,
            source,
        }
    }
}
