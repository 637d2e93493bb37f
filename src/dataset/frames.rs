//! One chain's play turned into frames: each observation with the action executed from it
//! and the next state, the oracle's language windows, the per-chain statistics, and the
//! chain's summary file. Format-independent: a [`FrameOut`] writes each frame.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use playtable_sim::world::Snapshot;
use playtable_sim::{Action, TaskTable, World};
use serde::{Deserialize, Serialize};

use super::DatasetError;
use crate::env::{CameraImage, EnvError};
use crate::eval::{ChainFrames, ChainResult, ChainSink, EvalError};

/// The length of a language window (CALVIN's annotator: 64 frames).
pub const WINDOW: u64 = 64;

/// One frame, as a format writes it.
pub struct Frame<'a> {
    /// `robot_obs` (15).
    pub robot_obs: &'a [f32; 15],
    /// `scene_obs`.
    pub scene_obs: &'a [f32],
    /// Both cameras' images.
    pub images: &'a [CameraImage],
    /// The normalized relative action executed from this frame (`rel_actions`).
    pub rel_actions: [f32; 7],
    /// The next frame's measured TCP position and Euler angles, and this frame's gripper
    /// action (`actions`).
    pub actions: [f32; 7],
}

/// Writes frames of one chain into its folder.
pub trait FrameOut: Send {
    /// Writes frame `local` (from 0 within the chain); returns the bytes written.
    fn write(&mut self, dir: &Path, local: u64, frame: &Frame<'_>) -> Result<u64, DatasetError>;
}

/// A language window: frames `start..=end` (within the chain, or within the split once
/// numbered) in which the task was done, labelled with `ann`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Label {
    /// First frame.
    pub start: u64,
    /// Last frame: the one at which the task's check first passed.
    pub end: u64,
    /// Task name.
    pub task: String,
    /// The training instruction it is labelled with.
    pub ann: String,
}

/// A subtask attempted in the chain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Task name.
    pub task: String,
    /// Whether its check passed.
    pub done: bool,
    /// Its first frame.
    pub start: u64,
    /// The frame at which its check passed, or its last frame when it failed.
    pub end: u64,
}

/// Sums over a chain's frames, from which a split's `statistics.yaml` is computed (summed
/// in chain order, so the same numbers for any number of workers).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Frames summed.
    pub n: u64,
    /// Per element of `robot_obs`: sum and sum of squares.
    pub robot_sum: Vec<f64>,
    /// Sum of squares.
    pub robot_sq: Vec<f64>,
    /// Per element of `scene_obs`: sum.
    pub scene_sum: Vec<f64>,
    /// Sum of squares.
    pub scene_sq: Vec<f64>,
    /// Per element of `rel_actions`: smallest.
    pub rel_min: Vec<f32>,
    /// Largest.
    pub rel_max: Vec<f32>,
}

impl Stats {
    fn add(&mut self, frame: &Frame<'_>) {
        fn sums(sum: &mut Vec<f64>, sq: &mut Vec<f64>, x: &[f32]) {
            sum.resize(x.len(), 0.0);
            sq.resize(x.len(), 0.0);
            for (k, v) in x.iter().enumerate() {
                sum[k] += *v as f64;
                sq[k] += (*v as f64) * (*v as f64);
            }
        }
        sums(&mut self.robot_sum, &mut self.robot_sq, frame.robot_obs);
        sums(&mut self.scene_sum, &mut self.scene_sq, frame.scene_obs);
        if self.n == 0 {
            self.rel_min = frame.rel_actions.to_vec();
            self.rel_max = frame.rel_actions.to_vec();
        }
        for (k, v) in frame.rel_actions.iter().enumerate() {
            self.rel_min[k] = self.rel_min[k].min(*v);
            self.rel_max[k] = self.rel_max[k].max(*v);
        }
        self.n += 1;
    }

    /// Adds another chain's sums after these.
    pub fn merge(&mut self, other: &Stats) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = other.clone();
            return;
        }
        let add = |a: &mut Vec<f64>, b: &[f64]| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.robot_sum, &other.robot_sum);
        add(&mut self.robot_sq, &other.robot_sq);
        add(&mut self.scene_sum, &other.scene_sum);
        add(&mut self.scene_sq, &other.scene_sq);
        for k in 0..self.rel_min.len() {
            self.rel_min[k] = self.rel_min[k].min(other.rel_min[k]);
            self.rel_max[k] = self.rel_max[k].max(other.rel_max[k]);
        }
        self.n += other.n;
    }

    /// Mean and standard deviation (population, as numpy's `std`) of each element.
    pub fn mean_std(sum: &[f64], sq: &[f64], n: u64) -> (Vec<f64>, Vec<f64>) {
        let n = n.max(1) as f64;
        sum.iter()
            .zip(sq)
            .map(|(s, q)| {
                let mean = s / n;
                (mean, (q / n - mean * mean).max(0.0).sqrt())
            })
            .unzip()
    }
}

/// One chain's summary file (`chains/NNNNNN.json`): what [`super::finish`] numbers and
/// indexes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainSummary {
    /// Chain index.
    pub index: usize,
    /// Frames written.
    pub frames: u64,
    /// Language windows, in chain frames.
    pub labels: Vec<Label>,
    /// Subtasks attempted.
    pub attempts: Vec<Attempt>,
    /// When the physics blew up: the chain's frames are dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unstable: Option<String>,
    /// Bytes of its frame files.
    pub bytes: u64,
    /// Sums for the statistics.
    pub stats: Stats,
}

/// The summary file of chain `index` in `chains_dir`.
pub fn summary_path(chains_dir: &Path, index: usize) -> PathBuf {
    chains_dir.join(format!("{index:06}.json"))
}

/// The frame folder of chain `index` in `chains_dir` (while it is written, and after).
pub fn chain_dirs(chains_dir: &Path, index: usize) -> (PathBuf, PathBuf) {
    (
        chains_dir.join(format!(".{index:06}.partial")),
        chains_dir.join(format!("{index:06}")),
    )
}

/// An observation waiting for its action and for the next state.
struct Pending {
    t: u64,
    robot_obs: [f32; 15],
    scene_obs: Vec<f32>,
    images: Vec<CameraImage>,
    action: Option<[f32; 7]>,
}

/// A task done at frame `end`, whose window is settled when frame `end`'s state is seen.
struct Due {
    task: String,
    end: u64,
    subtask_start: u64,
    subtask: usize,
}

/// Collects one chain's frames and writes them through `out`.
pub struct ChainCollector<F: FrameOut> {
    index: usize,
    seed: u64,
    table: &'static TaskTable,
    chains_dir: PathBuf,
    partial: PathBuf,
    out: F,
    pending: Option<Pending>,
    /// The last `WINDOW + 1` states' snapshots, for the language windows' checks.
    ring: VecDeque<(u64, Snapshot)>,
    subtask_start: u64,
    due: Option<Due>,
    summary: ChainSummary,
}

impl<F: FrameOut> ChainCollector<F> {
    /// Starts chain `index`: its partial folder in `chains_dir` is made afresh.
    pub fn open(
        chains_dir: &Path,
        index: usize,
        seed: u64,
        out: F,
    ) -> Result<ChainCollector<F>, DatasetError> {
        let (partial, _) = chain_dirs(chains_dir, index);
        if partial.exists() {
            std::fs::remove_dir_all(&partial)
                .map_err(DatasetError::io(&partial, "removing an unfinished chain"))?;
        }
        std::fs::create_dir_all(&partial).map_err(DatasetError::io(&partial, "creating"))?;
        Ok(ChainCollector {
            index,
            seed,
            table: TaskTable::bundled(),
            chains_dir: chains_dir.to_path_buf(),
            partial,
            out,
            pending: None,
            ring: VecDeque::new(),
            subtask_start: 0,
            due: None,
            summary: ChainSummary {
                index,
                frames: 0,
                labels: Vec::new(),
                attempts: Vec::new(),
                unstable: None,
                bytes: 0,
                stats: Stats::default(),
            },
        })
    }

    /// The training instruction a window of `task` in subtask `subtask` is labelled with:
    /// one of the task's variants, drawn from the run seed, the chain and the subtask.
    fn variant(&self, task: &str, subtask: usize) -> String {
        let Some(t) = self.table.get(task) else {
            return task.to_string();
        };
        if t.variants.is_empty() {
            return t.instruction.clone();
        }
        let h = playtable_sim::hash::Fnv1a::default()
            .part(&self.seed.to_le_bytes())
            .part(&(self.index as u64).to_le_bytes())
            .part(&(subtask as u64).to_le_bytes())
            .part(task.as_bytes())
            .finish();
        t.variants[(h % t.variants.len() as u64) as usize].clone()
    }

    /// The window of a task done at `due.end`, now that frame `end`'s snapshot is known:
    /// the 64 frames before it when the task's check passes over them alone, else from the
    /// subtask's first frame (where the evaluation's own check started).
    fn settle(&mut self, due: Due, now: &Snapshot) -> Result<(), DatasetError> {
        let mut start = due.subtask_start;
        if due.end >= due.subtask_start + WINDOW {
            let from = due.end - WINDOW;
            let task = self.table.get(&due.task);
            let earlier = self.ring.iter().find(|(t, _)| *t == from).map(|(_, s)| s);
            if let (Some(task), Some(earlier)) = (task, earlier) {
                if matches!(task.check.is_done(earlier, now), Ok(true)) {
                    start = from;
                }
            }
        }
        let ann = self.variant(&due.task, due.subtask);
        self.summary.labels.push(Label {
            start,
            end: due.end,
            task: due.task,
            ann,
        });
        Ok(())
    }

    fn write_pending(&mut self, next_robot_obs: &[f32; 15]) -> Result<(), DatasetError> {
        let Some(p) = self.pending.take() else {
            return Ok(());
        };
        let Some(rel) = p.action else { return Ok(()) };
        let mut actions = [0.0f32; 7];
        actions[..6].copy_from_slice(&next_robot_obs[..6]);
        actions[6] = rel[6];
        let frame = Frame {
            robot_obs: &p.robot_obs,
            scene_obs: &p.scene_obs,
            images: &p.images,
            rel_actions: rel,
            actions,
        };
        debug_assert_eq!(p.t, self.summary.frames);
        let bytes = self.out.write(&self.partial, p.t, &frame)?;
        self.summary.stats.add(&frame);
        self.summary.bytes += bytes;
        self.summary.frames += 1;
        Ok(())
    }
}

impl<F: FrameOut> ChainSink for ChainCollector<F> {
    fn subtask(&mut self, t: u64, _: usize, _: &str, _: &str) -> Result<(), EnvError> {
        self.subtask_start = t;
        Ok(())
    }

    fn observation(
        &mut self,
        t: u64,
        world: &World,
        images: &[CameraImage],
    ) -> Result<(), EnvError> {
        let robot_obs = world.robot_obs();
        self.write_pending(&robot_obs)?;
        let now = world.snapshot();
        if let Some(due) = self.due.take_if(|d| d.end == t) {
            self.settle(due, &now)?;
        }
        self.ring.push_back((t, now));
        while self.ring.len() as u64 > WINDOW + 1 {
            self.ring.pop_front();
        }
        self.pending = Some(Pending {
            t,
            robot_obs,
            scene_obs: world.scene_obs(),
            images: images.to_vec(),
            action: None,
        });
        Ok(())
    }

    fn action(&mut self, t: u64, action: &Action) -> Result<(), EnvError> {
        let Action::CartesianRel(rel) = action else {
            return Err(DatasetError::ActionSpace {
                index: self.index,
                step: t,
                kind: action.to_parts().0,
            }
            .into());
        };
        if let Some(p) = self.pending.as_mut() {
            p.action = Some(*rel);
        }
        Ok(())
    }

    fn subtask_ended(
        &mut self,
        t: u64,
        subtask: usize,
        task: &str,
        reason: Option<&str>,
    ) -> Result<(), EnvError> {
        self.summary.attempts.push(Attempt {
            task: task.to_string(),
            done: reason.is_none(),
            start: self.subtask_start,
            end: t,
        });
        if reason.is_none() {
            self.due = Some(Due {
                task: task.to_string(),
                end: t,
                subtask_start: self.subtask_start,
                subtask,
            });
        }
        Ok(())
    }

    fn outcome(&mut self, _: &ChainResult) -> Result<(), EnvError> {
        Ok(())
    }
}

impl<F: FrameOut + 'static> ChainFrames for ChainCollector<F> {
    fn sink(&mut self) -> &mut dyn ChainSink {
        self
    }

    fn finish(mut self: Box<Self>, result: &ChainResult) -> Result<(), EvalError> {
        // The last observation has no action after it: it is not a frame. A window whose
        // end was that observation cannot be (a chain without its trailing step).
        self.pending = None;
        self.due = None;
        let (partial, done) = chain_dirs(&self.chains_dir, self.index);
        if let Some(u) = &result.unstable {
            // A blow-up is not play: the chain's frames are dropped, its summary says why.
            self.summary = ChainSummary {
                unstable: Some(u.clone()),
                frames: 0,
                labels: Vec::new(),
                bytes: 0,
                stats: Stats::default(),
                ..self.summary.clone()
            };
            std::fs::remove_dir_all(&partial).map_err(DatasetError::io(&partial, "removing"))?;
            std::fs::create_dir_all(&partial).map_err(DatasetError::io(&partial, "creating"))?;
        }
        if done.exists() {
            std::fs::remove_dir_all(&done)
                .map_err(DatasetError::io(&done, "removing an earlier copy"))?;
        }
        std::fs::rename(&partial, &done).map_err(DatasetError::io(&partial, "renaming"))?;
        let path = summary_path(&self.chains_dir, self.index);
        let text = serde_json::to_string(&self.summary).map_err(|e| DatasetError::BadFile {
            path: path.clone(),
            message: e.to_string(),
        })?;
        super::write_file(&path, text.as_bytes())?;
        Ok(())
    }
}

/// The frames' chain folder and summary of a finished chain, read back.
pub fn read_summary(chains_dir: &Path, index: usize) -> Result<ChainSummary, DatasetError> {
    let path = summary_path(chains_dir, index);
    let text = std::fs::read_to_string(&path).map_err(DatasetError::io(&path, "reading"))?;
    serde_json::from_str(&text).map_err(|e| DatasetError::BadFile {
        path,
        message: format!("{e}: not a chain summary of this dataset"),
    })
}
