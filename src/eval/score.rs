//! Scores of a set of chains: success@1..5, average length, per task.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::ChainResult;

/// Per-task successes and attempts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskScore {
    /// Subtasks of this task completed.
    pub success: usize,
    /// Subtasks of this task attempted.
    pub attempts: usize,
}

/// The numbers of `results.json` that come from the chains alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Fraction of chains with at least k subtasks done, k = 1..5.
    pub success_rate: [f64; 5],
    /// Mean number of subtasks done in a row.
    pub avg_len: f64,
    /// Chains scored.
    pub chains: usize,
    /// Per task.
    pub per_task: BTreeMap<String, TaskScore>,
    /// Control steps simulated.
    pub steps: u64,
}

/// Scores a set of chain results.
pub fn score(results: &[ChainResult]) -> Scores {
    let n = results.len().max(1) as f64;
    // Counted, then divided once: summing 1/n per chain gives 1.0000000000000004 for "all".
    let mut reached = [0usize; 5];
    let mut per_task: BTreeMap<String, TaskScore> = BTreeMap::new();
    let mut steps = 0u64;
    for r in results {
        for (k, count) in reached.iter_mut().enumerate() {
            if r.completed > k {
                *count += 1;
            }
        }
        for (i, t) in r.tasks.iter().enumerate().take(r.steps.len()) {
            let e = per_task.entry(t.clone()).or_default();
            e.attempts += 1;
            if i < r.completed {
                e.success += 1;
            }
        }
        steps += r.steps.iter().map(|s| *s as u64).sum::<u64>();
    }
    let avg_len = results.iter().map(|r| r.completed as f64).sum::<f64>() / n;
    let success_rate = reached.map(|c| c as f64 / n);
    Scores {
        chains: results.len(),
        success_rate,
        avg_len,
        per_task,
        steps,
    }
}
