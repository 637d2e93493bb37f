//! CALVIN's dataset layout (spec 4 and 8.9; `docs/datasets.md`), as calvin_agent's
//! `DiskDataset` reads it:
//!
//! ```text
//! DIR/training/episode_0000000.npz ...   one frame each: actions, rel_actions, robot_obs,
//!                                        scene_obs, rgb_static, rgb_gripper, depth_static,
//!                                        depth_gripper
//! DIR/training/ep_start_end_ids.npy      (first, last) frame of each chain's play, int64
//! DIR/training/scene_info.npy            {"calvin_scene_D": [first, last]}
//! DIR/training/statistics.yaml           robot_obs / scene_obs mean and std, action bounds
//! DIR/training/lang_annotations/auto_lang_ann.npy
//! DIR/validation/...                     the same for the last --validation chains
//! DIR/dataset.json                       what was written: frames, windows, failures
//! DIR/subtasks.jsonl                     every subtask attempted: split, frames, task, outcome
//! DIR/tasks.json                         the task table the data was labelled with
//! ```

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use playtable_policy::Embeddings;
use playtable_sim::TaskTable;
use serde::{Deserialize, Serialize};

use super::frames::{chain_dirs, read_summary, ChainCollector, Frame, FrameOut};
use super::numpy::{f32_bytes, i64_bytes, object_npy, Dtype, Npz, Py};
use super::{write_file, DatasetError, FrameOptions, Split, Stats};
use crate::env::Env;
use crate::eval::{ChainFrames, ChainWriter, EvalError};

/// Options of a CALVIN-format dataset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CalvinOptions {
    /// Chains (the last ones) written to `validation/`.
    pub validation: usize,
    /// What each frame holds.
    pub frames: FrameOptions,
}

/// The [`ChainWriter`] of a CALVIN-format dataset in `dir`.
pub struct CalvinWriter {
    dir: PathBuf,
    seed: u64,
    options: CalvinOptions,
}

impl CalvinWriter {
    /// A writer into `dir` for a run with seed `seed` (which draws the windows' instruction
    /// variants).
    pub fn new(dir: impl Into<PathBuf>, seed: u64, options: CalvinOptions) -> CalvinWriter {
        CalvinWriter {
            dir: dir.into(),
            seed,
            options,
        }
    }
}

impl ChainWriter for CalvinWriter {
    fn identity(&self) -> String {
        let f = &self.options.frames;
        format!(
            "dataset calvin 1, validation {}, images {}, depth {}, compress {}",
            self.options.validation, f.images, f.depth, f.compress
        )
    }

    fn needs_images(&self) -> bool {
        self.options.frames.images
    }

    fn open(&self, index: usize, _env: &Env) -> Result<Box<dyn ChainFrames>, EvalError> {
        let out = NpzFrames {
            options: self.options.frames.clone(),
        };
        Ok(Box::new(ChainCollector::open(
            &self.dir.join("chains"),
            index,
            self.seed,
            out,
        )?))
    }
}

/// Writes each frame as one `.npz`.
struct NpzFrames {
    options: FrameOptions,
}

impl FrameOut for NpzFrames {
    fn write(&mut self, dir: &Path, local: u64, frame: &Frame<'_>) -> Result<u64, DatasetError> {
        let path = dir.join(format!("{local:07}.npz"));
        let io = |action| DatasetError::io(&path, action);
        let file = std::fs::File::create(&path).map_err(io("creating"))?;
        let mut npz = Npz::new(BufWriter::new(file), self.options.compress);
        let mut add = |key: &str, dtype, shape: &[usize], data: &[u8]| {
            npz.array(key, dtype, shape, data).map_err(io("writing"))
        };
        add("actions", Dtype::F32, &[7], &f32_bytes(&frame.actions))?;
        add(
            "rel_actions",
            Dtype::F32,
            &[7],
            &f32_bytes(&frame.rel_actions),
        )?;
        add("robot_obs", Dtype::F32, &[15], &f32_bytes(frame.robot_obs))?;
        add(
            "scene_obs",
            Dtype::F32,
            &[frame.scene_obs.len()],
            &f32_bytes(frame.scene_obs),
        )?;
        for im in frame.images {
            let (w, h) = (im.frame.width as usize, im.frame.height as usize);
            add(
                &format!("rgb_{}", im.name),
                Dtype::U8,
                &[h, w, 3],
                &im.frame.rgb,
            )?;
        }
        if self.options.images && self.options.depth {
            for im in frame.images {
                let (w, h) = (im.frame.width as usize, im.frame.height as usize);
                add(
                    &format!("depth_{}", im.name),
                    Dtype::F32,
                    &[h, w],
                    &f32_bytes(&im.frame.depth),
                )?;
            }
        }
        let mut w = npz.finish().map_err(io("writing"))?;
        let bytes = w.stream_position().map_err(io("writing"))?;
        w.flush().map_err(io("writing"))?;
        Ok(bytes)
    }
}

/// What [`finish`] wrote: `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetReport {
    /// `calvin`.
    pub format: String,
    /// Scene name.
    pub scene: String,
    /// Chains run.
    pub chains: usize,
    /// Per split (`training`, `validation`).
    pub splits: BTreeMap<String, SplitReport>,
    /// Subtasks attempted per task: done and failed (failed attempts stay in the play data,
    /// unlabelled).
    pub attempts: BTreeMap<String, [u64; 2]>,
    /// Chains whose physics blew up (dropped from the data).
    pub unstable_chains: Vec<usize>,
    /// Whether the language windows carry embeddings (`language.emb`).
    pub embeddings: bool,
}

/// One split of [`DatasetReport`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SplitReport {
    /// Frames.
    pub frames: u64,
    /// Play segments (chains).
    pub episodes: usize,
    /// Language windows.
    pub windows: usize,
    /// Bytes of the frame files.
    pub bytes: u64,
}

/// CALVIN's name for a scene (`calvin_scene_D`).
fn scene_key(scene: &str) -> String {
    if matches!(scene, "A" | "B" | "C" | "D") {
        format!("calvin_scene_{scene}")
    } else {
        scene.to_string()
    }
}

/// Numbers the finished chains' frames of each split consecutively in chain order (moving
/// them from `chains/NNNNNN/` into `training/` and `validation/`) and writes each split's
/// index files and `dataset.json`. Idempotent: run again after an interruption, it finishes
/// the moves and writes the same files.
pub fn finish(
    dir: &Path,
    scene: &str,
    chains: usize,
    options: &CalvinOptions,
    embeddings: Option<&Path>,
) -> Result<DatasetReport, DatasetError> {
    let chains_dir = dir.join("chains");
    let summaries = (0..chains)
        .map(|i| read_summary(&chains_dir, i))
        .collect::<Result<Vec<_>, _>>()?;
    let embeddings = match embeddings {
        Some(p) => Some((Embeddings::read(p)?.0, p.to_path_buf())),
        None => None,
    };
    let mut report = DatasetReport {
        format: "calvin".into(),
        scene: scene.to_string(),
        chains,
        splits: BTreeMap::new(),
        attempts: BTreeMap::new(),
        unstable_chains: summaries
            .iter()
            .filter(|s| s.unstable.is_some())
            .map(|s| s.index)
            .collect(),
        embeddings: embeddings.is_some(),
    };
    for s in &summaries {
        for a in &s.attempts {
            let e = report.attempts.entry(a.task.clone()).or_default();
            e[if a.done { 0 } else { 1 }] += 1;
        }
    }
    // Every subtask attempted, in split frames: what the LeRobot conversion cuts episodes by.
    let mut subtasks = String::new();
    for split in [Split::Training, Split::Validation] {
        let split_dir = dir.join(split.dir());
        std::fs::create_dir_all(split_dir.join("lang_annotations"))
            .map_err(DatasetError::io(&split_dir, "creating"))?;
        let mut base = 0u64;
        let mut episodes: Vec<i64> = Vec::new();
        let mut windows = Vec::new();
        let mut stats = Stats::default();
        let mut sr = SplitReport::default();
        for s in summaries
            .iter()
            .filter(|s| Split::of(s.index, chains, options.validation) == split)
        {
            let (_, chain_dir) = chain_dirs(&chains_dir, s.index);
            for local in 0..s.frames {
                let src = chain_dir.join(format!("{local:07}.npz"));
                let dst = split_dir.join(format!("episode_{:07}.npz", base + local));
                if src.exists() {
                    std::fs::rename(&src, &dst).map_err(DatasetError::io(&src, "moving"))?;
                } else if !dst.exists() {
                    return Err(DatasetError::BadFile {
                        path: src,
                        message: "a frame of a finished chain is missing".into(),
                    });
                }
            }
            if chain_dir.exists() {
                std::fs::remove_dir(&chain_dir)
                    .map_err(DatasetError::io(&chain_dir, "removing the emptied folder"))?;
            }
            if s.frames == 0 {
                continue;
            }
            episodes.extend([base as i64, (base + s.frames - 1) as i64]);
            for l in &s.labels {
                windows.push((base + l.start, base + l.end, l.task.clone(), l.ann.clone()));
            }
            for a in &s.attempts {
                let ann = s
                    .labels
                    .iter()
                    .find(|l| l.end == a.end && l.task == a.task)
                    .map(|l| l.ann.as_str());
                let line = serde_json::json!({
                    "split": split.dir(),
                    "chain": s.index,
                    "start": base + a.start,
                    "end": base + a.end,
                    "task": a.task,
                    "done": a.done,
                    "ann": ann,
                });
                subtasks.push_str(&format!("{line}\n"));
            }
            stats.merge(&s.stats);
            sr.bytes += s.bytes;
            base += s.frames;
        }
        sr.frames = base;
        sr.episodes = episodes.len() / 2;
        sr.windows = windows.len();
        let mut ids = Vec::new();
        super::numpy::write_npy(
            &mut ids,
            Dtype::I64,
            &[sr.episodes, 2],
            &i64_bytes(&episodes),
        )
        .map_err(DatasetError::io(&split_dir, "writing"))?;
        write_file(&split_dir.join("ep_start_end_ids.npy"), &ids)?;
        let last = base.saturating_sub(1) as i64;
        let scene_info = Py::Dict(vec![(
            scene_key(scene),
            Py::List(vec![Py::Int(0), Py::Int(last)]),
        )]);
        write_file(&split_dir.join("scene_info.npy"), &object_npy(&scene_info))?;
        write_file(
            &split_dir.join("statistics.yaml"),
            statistics_yaml(&stats).as_bytes(),
        )?;
        let ann = lang_annotations(&windows, embeddings.as_ref())?;
        write_file(
            &split_dir.join("lang_annotations").join("auto_lang_ann.npy"),
            &object_npy(&ann),
        )?;
        if let (Split::Validation, Some((e, path))) = (split, &embeddings) {
            write_file(
                &split_dir.join("lang_annotations").join("embeddings.npy"),
                &object_npy(&eval_embeddings(e, path)?),
            )?;
        }
        report.splits.insert(split.dir().to_string(), sr);
    }
    write_file(&dir.join("subtasks.jsonl"), subtasks.as_bytes())?;
    // The table the subtasks were judged by, in its order (a policy's one-hot task index), as
    // `playtable tasks list --json` prints it: a training script needs only the folder.
    let tasks = serde_json::to_string_pretty(&TaskTable::bundled().tasks).map_err(|e| {
        DatasetError::BadFile {
            path: dir.join("tasks.json"),
            message: e.to_string(),
        }
    })?;
    write_file(&dir.join("tasks.json"), tasks.as_bytes())?;
    let text = serde_json::to_string_pretty(&report).map_err(|e| DatasetError::BadFile {
        path: dir.join("dataset.json"),
        message: e.to_string(),
    })?;
    write_file(&dir.join("dataset.json"), text.as_bytes())?;
    Ok(report)
}

/// `auto_lang_ann.npy`'s dict, as CALVIN's annotator saves it.
fn lang_annotations(
    windows: &[(u64, u64, String, String)],
    embeddings: Option<&(Embeddings, PathBuf)>,
) -> Result<Py, DatasetError> {
    let mut language = vec![
        (
            "ann".to_string(),
            Py::List(windows.iter().map(|w| Py::Str(w.3.clone())).collect()),
        ),
        (
            "task".to_string(),
            Py::List(windows.iter().map(|w| Py::Str(w.2.clone())).collect()),
        ),
    ];
    if let Some((e, path)) = embeddings {
        let mut data = Vec::with_capacity(windows.len() * e.dim());
        for w in windows {
            let v = e.get(&w.3).ok_or_else(|| DatasetError::MissingEmbedding {
                path: path.clone(),
                instruction: w.3.clone(),
            })?;
            data.extend_from_slice(v);
        }
        // CALVIN's are (annotations, 1, dim).
        language.push((
            "emb".to_string(),
            Py::F32Array {
                shape: vec![windows.len(), 1, e.dim()],
                data,
            },
        ));
    }
    let indx = windows
        .iter()
        .map(|w| Py::Tuple(vec![Py::Int(w.0 as i64), Py::Int(w.1 as i64)]))
        .collect();
    Ok(Py::Dict(vec![
        ("language".to_string(), Py::Dict(language)),
        (
            "info".to_string(),
            Py::Dict(vec![
                ("episodes".to_string(), Py::List(Vec::new())),
                ("indx".to_string(), Py::List(indx)),
            ]),
        ),
    ]))
}

/// The validation folder's `embeddings.npy`: each task's eval instruction and its vector,
/// which CALVIN's rollouts condition on.
fn eval_embeddings(e: &Embeddings, path: &Path) -> Result<Py, DatasetError> {
    let mut tasks = Vec::new();
    for task in &TaskTable::bundled().tasks {
        let v = e
            .get(&task.instruction)
            .ok_or_else(|| DatasetError::MissingEmbedding {
                path: path.to_path_buf(),
                instruction: task.instruction.clone(),
            })?;
        tasks.push((
            task.name.clone(),
            Py::Dict(vec![
                (
                    "emb".to_string(),
                    Py::F32Array {
                        shape: vec![1, 1, e.dim()],
                        data: v.to_vec(),
                    },
                ),
                (
                    "ann".to_string(),
                    Py::List(vec![Py::Str(task.instruction.clone())]),
                ),
            ]),
        ));
    }
    Ok(Py::Dict(tasks))
}

fn list(v: impl IntoIterator<Item = String>) -> String {
    format!("[{}]", v.into_iter().collect::<Vec<_>>().join(", "))
}

/// `statistics.yaml` as calvin_agent's `load_dataset_statistics` reads it: a
/// `NormalizeVector` transform per state key, and the relative actions' bounds.
fn statistics_yaml(stats: &Stats) -> String {
    let (rm, rs) = Stats::mean_std(&stats.robot_sum, &stats.robot_sq, stats.n);
    let (sm, ss) = Stats::mean_std(&stats.scene_sum, &stats.scene_sq, stats.n);
    let f = |v: &[f64]| list(v.iter().map(|x| format!("{x:?}")));
    let g = |v: &[f32]| list(v.iter().map(|x| format!("{x:?}")));
    let mut out = format!(
        "# Written by playtable from the {} frames of this split.\n",
        stats.n
    );
    for (key, mean, std) in [("robot_obs", &rm, &rs), ("scene_obs", &sm, &ss)] {
        out.push_str(&format!(
            "{key}:\n  - _target_: calvin_models.calvin_agent.utils.transforms.NormalizeVector\n    mean: {}\n    std: {}\n",
            f(mean),
            f(std)
        ));
    }
    out.push_str(&format!("act_min_bound: {}\n", g(&stats.rel_min)));
    out.push_str(&format!("act_max_bound: {}\n", g(&stats.rel_max)));
    out
}
