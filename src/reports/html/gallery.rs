//! The failed chains' animations: for each recorded failure, its failed subtask as `export`
//! draws it (both cameras, step, subtask, instruction and outcome written on each frame), as
//! an animated GIF to embed in the page.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::ReportError;
use crate::eval::{recording_path, ChainResult};
use crate::replay::Recording;

/// One failed chain's animation.
#[derive(Debug, Clone)]
pub struct Animation {
    /// The chain's index.
    pub chain: usize,
    /// The recording it was made from.
    pub recording: PathBuf,
    /// The control step the failed subtask started at (the recording's clock).
    pub from_step: u64,
    /// Frames in the animation.
    pub frames: usize,
    /// The animated GIF.
    pub gif: Vec<u8>,
}

/// The recording of chain `index` in the first of `dirs` that holds one.
pub fn find_recording(dirs: &[PathBuf], index: usize) -> Option<PathBuf> {
    dirs.iter()
        .map(|d| recording_path(d, index))
        .find(|p| p.is_file())
}

/// The animations of the failed chains that have a recording in one of `dirs` (the first
/// `max` by index), every `every`-th step of the failed subtask; made in parallel.
pub fn animations(
    results: &[ChainResult],
    dirs: &[PathBuf],
    every: usize,
    max: usize,
) -> Result<Vec<Animation>, ReportError> {
    let mut failed: Vec<(&ChainResult, PathBuf)> = results
        .iter()
        .filter(|r| r.completed < r.tasks.len())
        .filter_map(|r| find_recording(dirs, r.index).map(|p| (r, p)))
        .collect();
    failed.sort_by_key(|(r, _)| r.index);
    failed.truncate(max);
    failed
        .par_iter()
        .map(|(r, path)| animate(r, path, every))
        .collect()
}

/// The animation of chain `r`'s failed subtask from its recording at `path`.
fn animate(r: &ChainResult, path: &Path, every: usize) -> Result<Animation, ReportError> {
    let failed = |message: String| ReportError::Recording {
        path: path.to_path_buf(),
        message,
    };
    let rec = Recording::open(path).map_err(|e| failed(e.to_string()))?;
    let chain = rec.meta.chain.as_ref().map(|c| c.index);
    if chain != Some(r.index) {
        return Err(failed(format!(
            "it records chain {}, not chain {} of chains.jsonl",
            chain.map_or("none".to_string(), |c| c.to_string()),
            r.index
        )));
    }
    // The failed subtask starts where the recording announced its instruction.
    let from_step = rec
        .instructions
        .iter()
        .find(|v| v["subtask"].as_u64() == Some(r.completed as u64))
        .and_then(|v| v["step"].as_u64())
        .ok_or_else(|| failed(format!("no instruction for subtask {}", r.completed + 1)))?;
    let frames = crate::export::frames_from(&rec, from_step as usize, every, false)
        .map_err(|e| failed(format!("{e:#}")))?;
    let fps = rec
        .scene(None)
        .map(|s| (1.0 / s.control_period() / every.max(1) as f64).round() as u32)
        .unwrap_or(10);
    let gif = crate::export::gif(&frames, fps).map_err(|e| failed(format!("{e:#}")))?;
    Ok(Animation {
        chain: r.index,
        recording: path.to_path_buf(),
        from_step,
        frames: frames.len(),
        gif,
    })
}
