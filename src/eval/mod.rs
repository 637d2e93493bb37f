//! CALVIN's long-horizon evaluation (spec 6): one chain ([`run_chain`]), a whole run in
//! parallel ([`Evaluator`]), its scores ([`score`]) and typed report ([`RunReport`]), shards
//! combined ([`merge`]) and every task's verdict between two states ([`explain`]).

mod chain;
mod error;
mod evaluator;
mod explain;
mod merge;
mod report;
mod run_dir;
mod score;
mod timing;

pub(crate) use chain::next_action;
pub use chain::{chain_start, run_chain, ChainOptions, ChainResult, ChainSink, EP_LEN};
pub use error::EvalError;
pub use evaluator::{
    chain_seed, ChainFrames, ChainWriter, Evaluator, Observer, Outcome, PolicyFactory, Progress,
    RecordMode, RenderMode,
};
pub use explain::{explain, Explanation, TaskVerdict};
pub use merge::{merge, Merged};
pub use report::{RunId, RunReport};
pub use run_dir::{read_chains, recording_path};
pub(crate) use run_dir::{read_report, read_run_id};
pub use score::{score, Scores, TaskScore};
pub use timing::{PolicyClock, TimeSummary, Timer};
