//! Pass/fail gates on an evaluation's scores, for CI: `avg_len=3.5`, `success@5=0.4`,
//! `task:open_drawer=0.9`, and a maximum drop of the average length against a stored run.

use std::fmt;
use std::str::FromStr;

use playtable_sim::TaskTable;

use crate::eval::Scores;

/// What a gate measures.
#[derive(Debug, Clone, PartialEq)]
pub enum Metric {
    /// Average number of subtasks completed in a row (0-5).
    AvgLen,
    /// Fraction of chains with at least `k` subtasks completed (k = 1..5).
    SuccessAt(usize),
    /// Success rate of one task over its attempts.
    Task(String),
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Metric::AvgLen => write!(f, "avg_len"),
            Metric::SuccessAt(k) => write!(f, "success@{k}"),
            Metric::Task(t) => write!(f, "task:{t}"),
        }
    }
}

/// A minimum a metric must reach: `METRIC=VALUE`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    /// The metric.
    pub metric: Metric,
    /// Its minimum.
    pub min: f64,
}

/// Why a gate text does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("gate `{text}`: {message}")]
pub struct GateError {
    /// The text given.
    pub text: String,
    /// What was expected.
    pub message: String,
}

impl FromStr for Gate {
    type Err = GateError;

    fn from_str(text: &str) -> Result<Gate, GateError> {
        let err = |message: String| GateError {
            text: text.to_string(),
            message,
        };
        let (name, value) = text.split_once('=').ok_or_else(|| {
            err("expected METRIC=VALUE with METRIC avg_len, success@K or task:NAME".into())
        })?;
        let min: f64 = value
            .trim()
            .parse()
            .map_err(|_| err(format!("`{value}` is not a number")))?;
        let name = name.trim();
        let (metric, range) = if name == "avg_len" {
            (Metric::AvgLen, 0.0..=5.0)
        } else if let Some(k) = name.strip_prefix("success@") {
            let k: usize = k
                .parse()
                .ok()
                .filter(|k| (1..=5).contains(k))
                .ok_or_else(|| err(format!("success@{k}: K must be 1 to 5")))?;
            (Metric::SuccessAt(k), 0.0..=1.0)
        } else if let Some(t) = name.strip_prefix("task:") {
            if TaskTable::bundled().get(t).is_none() {
                return Err(err(format!(
                    "unknown task `{t}` (`playtable tasks list` names them)"
                )));
            }
            (Metric::Task(t.to_string()), 0.0..=1.0)
        } else {
            return Err(err(format!(
                "unknown metric `{name}`: expected avg_len, success@K or task:NAME"
            )));
        };
        if !range.contains(&min) {
            return Err(err(format!(
                "{metric} is between {} and {}, got {min}",
                range.start(),
                range.end()
            )));
        }
        Ok(Gate { metric, min })
    }
}

/// A gate that did not hold.
#[derive(Debug, Clone, PartialEq)]
pub struct GateFailure {
    /// What was measured.
    pub metric: String,
    /// The measured value.
    pub value: f64,
    /// The minimum it had to reach.
    pub min: f64,
    /// Why, in words.
    pub detail: String,
}

impl fmt::Display for GateFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "gate failed: {} {:.4} < {} (short by {:.4}){}",
            self.metric,
            self.value,
            self.min,
            self.min - self.value,
            self.detail
        )
    }
}

impl Gate {
    /// The metric's value in `scores` (a task never attempted counts as 0 of 0: a failure,
    /// since the gate cannot be shown to hold).
    pub fn value(&self, scores: &Scores) -> f64 {
        match &self.metric {
            Metric::AvgLen => scores.avg_len,
            Metric::SuccessAt(k) => scores.success_rate[k - 1],
            Metric::Task(t) => scores
                .per_task
                .get(t)
                .filter(|s| s.attempts > 0)
                .map(|s| s.success as f64 / s.attempts as f64)
                .unwrap_or(0.0),
        }
    }

    /// Checks the gate.
    pub fn check(&self, scores: &Scores) -> Result<(), GateFailure> {
        let value = self.value(scores);
        if value >= self.min {
            return Ok(());
        }
        let detail = match &self.metric {
            Metric::Task(t) => {
                let s = scores.per_task.get(t).cloned().unwrap_or_default();
                if s.attempts == 0 {
                    " (never attempted in these chains)".to_string()
                } else {
                    format!(" ({} of {} attempts)", s.success, s.attempts)
                }
            }
            _ => String::new(),
        };
        Err(GateFailure {
            metric: self.metric.to_string(),
            value,
            min: self.min,
            detail,
        })
    }
}

/// Checks every gate, and the average length against a baseline's less `max_drop`.
pub fn check_all(
    scores: &Scores,
    gates: &[Gate],
    baseline: Option<(f64, f64)>,
) -> Vec<GateFailure> {
    let mut out: Vec<GateFailure> = gates.iter().filter_map(|g| g.check(scores).err()).collect();
    if let Some((base, max_drop)) = baseline {
        let min = base - max_drop;
        if base - scores.avg_len > max_drop {
            out.push(GateFailure {
                metric: "avg_len".into(),
                value: scores.avg_len,
                min,
                detail: format!(
                    " (baseline {base:.4}, drop {:.4} > max drop {max_drop})",
                    base - scores.avg_len
                ),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::TaskScore;

    fn scores() -> Scores {
        let mut per_task = std::collections::BTreeMap::new();
        per_task.insert(
            "open_drawer".to_string(),
            TaskScore {
                success: 8,
                attempts: 10,
            },
        );
        Scores {
            chains: 10,
            success_rate: [0.9, 0.7, 0.5, 0.3, 0.1],
            avg_len: 2.5,
            per_task,
            steps: 1000,
        }
    }

    #[test]
    fn gates_parse_check_and_explain() {
        let s = scores();
        let g: Gate = "avg_len=2.5".parse().unwrap();
        assert!(g.check(&s).is_ok());
        let f = "avg_len=3".parse::<Gate>().unwrap().check(&s).unwrap_err();
        assert_eq!(
            f.to_string(),
            "gate failed: avg_len 2.5000 < 3 (short by 0.5000)"
        );
        let f = "task:open_drawer=0.9"
            .parse::<Gate>()
            .unwrap()
            .check(&s)
            .unwrap_err();
        assert!(f.to_string().contains("(8 of 10 attempts)"), "{f}");
        let f = "task:close_drawer=0.1"
            .parse::<Gate>()
            .unwrap()
            .check(&s)
            .unwrap_err();
        assert!(f.to_string().contains("never attempted"), "{f}");
        assert!("success@2=0.7".parse::<Gate>().unwrap().check(&s).is_ok());
        assert!("success@3=0.51".parse::<Gate>().unwrap().check(&s).is_err());
        for (bad, msg) in [
            ("avg_len", "expected METRIC=VALUE"),
            ("avg_len=x", "is not a number"),
            ("avg_len=6", "between 0 and 5"),
            ("success@6=0.1", "K must be 1 to 5"),
            ("success@1=1.5", "between 0 and 1"),
            ("task:fly=0.5", "unknown task `fly`"),
            ("speed=1", "unknown metric `speed`"),
        ] {
            let e = bad.parse::<Gate>().unwrap_err().to_string();
            assert!(e.contains(msg), "{bad}: {e}");
        }
        let fails = check_all(&s, &[], Some((2.7, 0.1)));
        assert_eq!(fails.len(), 1);
        assert!(
            fails[0].to_string().contains("max drop 0.1"),
            "{}",
            fails[0]
        );
        assert!(check_all(&s, &[], Some((2.55, 0.1))).is_empty());
    }
}
