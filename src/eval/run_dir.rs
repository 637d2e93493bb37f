//! A run's output folder: `run.json`, the lock, the resumable progress log, `chains.jsonl`
//! and `results.json`, each written so that a crash never leaves a half-written result.

use std::fs::File;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use playtable_sim::chains::Chain;

use super::{ChainResult, EvalError, RunId, RunReport};
use crate::files::write_atomically;

/// Where chain `index`'s recording goes in a run's folder.
pub fn recording_path(out: &Path, index: usize) -> PathBuf {
    out.join("recordings")
        .join(format!("chain_{index:04}.mcap"))
}

/// An output folder opened for one run, locked against other processes until dropped.
pub(crate) struct RunDir {
    out: PathBuf,
    progress_path: PathBuf,
    progress: File,
    // Held for the lock: an advisory `flock` on `.playtable.lock`, released when dropped.
    _lock: File,
}

/// Takes the folder's lock: an advisory `flock` (exclusive) on `DIR/.playtable.lock`.
pub(crate) fn lock(out: &Path) -> Result<File, EvalError> {
    std::fs::create_dir_all(out).map_err(EvalError::io(out, "cannot create folder"))?;
    let path = out.join(".playtable.lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(EvalError::io(&path, "cannot open the lock file"))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(EvalError::Locked {
            dir: out.to_path_buf(),
            lock: path,
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(EvalError::io(&path, "cannot lock")(e)),
    }
}

/// Reads one of a run's files, with the input limits of every reader.
fn read_run_file(path: &Path, what: &str) -> Result<String, EvalError> {
    playtable_sim::input::read_text(path, playtable_sim::input::limits::RUN_FILE, what)
        .map_err(EvalError::from)
}

fn read_json_lines(path: &Path) -> Vec<ChainResult> {
    let Ok(f) = File::open(path) else {
        return Vec::new();
    };
    // A line cut short by a crash does not parse and is simply redone.
    std::io::BufReader::new(f)
        .lines()
        .map_while(|l| l.ok())
        .filter_map(|l| serde_json::from_str(&l).ok())
        .collect()
}

/// Reads a finished run's `chains.jsonl`.
pub fn read_chains(dir: &Path) -> Result<Vec<ChainResult>, EvalError> {
    let path = dir.join("chains.jsonl");
    let text = read_run_file(&path, "chains.jsonl")?;
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| EvalError::BadFile {
                path: path.clone(),
                message: format!("line {}: not a chain result: {e}", i + 1),
            })
        })
        .collect()
}

/// Reads a run's `run.json`, if it has one.
pub(crate) fn read_run_id(dir: &Path) -> Result<Option<RunId>, EvalError> {
    let path = dir.join("run.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = read_run_file(&path, "run.json")?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| EvalError::BadFile {
            path,
            message: format!("not a playtable run: {e}"),
        })
}

/// Reads a run's `results.json`.
pub(crate) fn read_report(dir: &Path) -> Result<RunReport, EvalError> {
    let path = dir.join("results.json");
    let text = read_run_file(&path, "results.json")?;
    serde_json::from_str(&text).map_err(|e| EvalError::BadFile {
        path,
        message: format!("not a playtable results.json: {e}"),
    })
}

/// Writes `run.json`, `chains.jsonl` and `results.json` of a finished run or merge.
pub(crate) fn write_results(
    out: &Path,
    id: &RunId,
    results: &[ChainResult],
    report: &RunReport,
) -> Result<(), EvalError> {
    write_json(&out.join("run.json"), id)?;
    write_chains(out, results)?;
    write_json(&out.join("results.json"), report)
}

/// Writes `DIR/chains.jsonl`, one result per line in the order given.
fn write_chains(out: &Path, results: &[ChainResult]) -> Result<(), EvalError> {
    let path = out.join("chains.jsonl");
    write_atomically(&path, |w| {
        for r in results {
            writeln!(w, "{}", line(r))?;
        }
        Ok(())
    })
    .map_err(|e| EvalError::BadFile {
        path: path.clone(),
        message: format!("cannot write: {e:#}"),
    })
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), EvalError> {
    write_atomically(path, |w| Ok(serde_json::to_writer_pretty(w, value)?)).map_err(|e| {
        EvalError::BadFile {
            path: path.to_path_buf(),
            message: format!("cannot write: {e:#}"),
        }
    })
}

impl RunDir {
    /// Opens `out` for run `id`: creates it, takes its lock, refuses a folder holding another
    /// run, and returns the chains among `wanted` that an interrupted run already finished.
    pub(crate) fn open(
        out: &Path,
        id: &RunId,
        list: &[Chain],
        wanted: &[usize],
    ) -> Result<(RunDir, Vec<ChainResult>), EvalError> {
        let lock = lock(out)?;
        let progress_path = out.join("chains.progress.jsonl");
        let mut done = Vec::new();
        if let Some(old) = read_run_id(out)? {
            let differences = old.differences(id);
            if !differences.is_empty() {
                return Err(EvalError::DifferentRun {
                    dir: out.to_path_buf(),
                    differences: differences.join(", "),
                });
            }
            let mut from = progress_path.clone();
            done = read_json_lines(&from);
            if done.is_empty() {
                from = out.join("chains.jsonl");
                done = read_json_lines(&from);
            }
            // What a resume keeps must be a result of this run's chain list.
            for r in &done {
                let chain = list.get(r.index).ok_or_else(|| EvalError::BadFile {
                    path: from.clone(),
                    message: format!(
                        "chain {}: not in this run's list of {} chains",
                        r.index,
                        list.len()
                    ),
                })?;
                r.check(Some(chain)).map_err(|m| EvalError::BadFile {
                    path: from.clone(),
                    message: format!("chain {}: cannot be a result of this run: {m}", r.index),
                })?;
            }
        }
        write_json(&out.join("run.json"), id)?;
        done.retain(|r| wanted.contains(&r.index));
        done.sort_by_key(|r| r.index);
        done.dedup_by_key(|r| r.index);
        // Rewrite the progress file from what is known good, then append as chains finish.
        let mut progress =
            File::create(&progress_path).map_err(EvalError::io(&progress_path, "cannot write"))?;
        for r in &done {
            writeln!(progress, "{}", line(r))
                .map_err(EvalError::io(&progress_path, "cannot write"))?;
        }
        progress
            .sync_all()
            .map_err(EvalError::io(&progress_path, "cannot write"))?;
        remove_partials(&out.join("recordings"));
        Ok((
            RunDir {
                out: out.to_path_buf(),
                progress_path,
                progress,
                _lock: lock,
            },
            done,
        ))
    }

    /// Appends a finished chain to the progress log.
    pub(crate) fn append(&mut self, r: &ChainResult) -> Result<(), EvalError> {
        writeln!(self.progress, "{}", line(r))
            .map_err(EvalError::io(&self.progress_path, "cannot write"))
    }

    /// The folder.
    pub(crate) fn path(&self) -> &Path {
        &self.out
    }

    /// Writes `chains.jsonl` (in chain order) and drops the progress log.
    pub(crate) fn finish_chains(&self, results: &[ChainResult]) -> Result<(), EvalError> {
        write_chains(&self.out, results)?;
        let _ = std::fs::remove_file(&self.progress_path);
        Ok(())
    }

    /// Writes `results.json`.
    pub(crate) fn finish_report(&self, report: &RunReport) -> Result<(), EvalError> {
        write_json(&self.out.join("results.json"), report)
    }
}

fn line(r: &ChainResult) -> String {
    // A ChainResult holds strings and numbers only: serializing it cannot fail.
    serde_json::to_string(r).unwrap_or_default()
}

/// Removes recordings cut short by an interrupted run: they are redone.
fn remove_partials(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".partial") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}
