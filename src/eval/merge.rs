//! `playtable eval merge`: the outputs of `--shard I/N` runs combined into one report.

use std::path::{Path, PathBuf};

use super::run_dir::{lock, read_chains, read_report, read_run_id, write_results};
use super::{score, ChainResult, EvalError, RunId, RunReport, TimeSummary};

/// What a merge gives back: the combined report and every chain in index order.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The combined `results.json`.
    pub report: RunReport,
    /// Every chain, in index order.
    pub chains: Vec<ChainResult>,
}

/// Combines the outputs of the shards of one run into one report in `out`. Refuses shards of
/// different runs (scene content, policy, seed, chain list, rendering) and incomplete sets.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged, EvalError> {
    let mut ids: Vec<RunId> = Vec::new();
    let mut reports: Vec<RunReport> = Vec::new();
    let mut results: Vec<ChainResult> = Vec::new();
    for d in dirs {
        let id = read_run_id(d)?.ok_or_else(|| {
            EvalError::Merge(format!("{}: no run.json: not a playtable run", d.display()))
        })?;
        if !d.join("chains.jsonl").exists() || !d.join("results.json").exists() {
            return Err(EvalError::Merge(format!(
                "{}: the run is not finished (no chains.jsonl / results.json)",
                d.display()
            )));
        }
        let chains = read_chains(d)?;
        for r in &chains {
            if r.index >= id.chains {
                return Err(EvalError::Merge(format!(
                    "{}: chain {} is not in the run's list of {} chains",
                    d.display(),
                    r.index,
                    id.chains
                )));
            }
            r.check(None).map_err(|m| {
                EvalError::Merge(format!(
                    "{}: chain {} cannot be a result of a playtable run: {m}",
                    d.display(),
                    r.index
                ))
            })?;
        }
        results.extend(chains);
        reports.push(read_report(d)?);
        ids.push(id);
    }
    let Some(first) = ids.first().cloned() else {
        return Err(EvalError::Merge(
            "nothing to merge: name the shard folders".into(),
        ));
    };
    for (d, id) in dirs.iter().zip(&ids) {
        let differences = RunId {
            shard: first.shard,
            ..id.clone()
        }
        .differences(&first);
        if !differences.is_empty() {
            return Err(EvalError::Merge(format!(
                "{} is from a different run than {} ({})",
                d.display(),
                dirs[0].display(),
                differences.join(", ")
            )));
        }
    }
    let mut shards: Vec<(usize, usize)> = ids.iter().filter_map(|i| i.shard).collect();
    shards.sort_unstable();
    shards.dedup();
    if let Some(&(_, n)) = shards.first() {
        let want: Vec<(usize, usize)> = (0..n).map(|i| (i, n)).collect();
        if shards != want || ids.len() != n {
            let got: Vec<String> = ids
                .iter()
                .map(|i| match i.shard {
                    Some((k, n)) => format!("{k}/{n}"),
                    None => "unsharded".into(),
                })
                .collect();
            return Err(EvalError::Merge(format!(
                "expected shards 0..{n} of {n} exactly once each, got {}",
                got.join(", ")
            )));
        }
    }
    results.sort_by_key(|r| r.index);
    let before = results.len();
    results.dedup_by_key(|r| r.index);
    if results.len() != before || results.len() != first.chains {
        return Err(EvalError::Merge(format!(
            "the shards hold {} chains ({} distinct) of the run's {}",
            before,
            results.len(),
            first.chains
        )));
    }
    let _lock = lock(out)?;
    let id = RunId {
        shard: None,
        ..first
    };
    let wall = reports.iter().map(|r| r.wall_seconds).sum();
    let renderer = reports.iter().find_map(|r| r.renderer.clone());
    let period = reports[0].control_period_s;
    let s = score(&results);
    let steps = s.steps;
    let report = RunReport::new(&id, s, wall, steps, renderer, period).with_times(
        TimeSummary::sum(reports.iter().map(|r| &r.policy_time)),
        TimeSummary::sum(reports.iter().map(|r| &r.simulator_time)),
    );
    write_results(out, &id, &results, &report)?;
    Ok(Merged {
        report,
        chains: results,
    })
}
