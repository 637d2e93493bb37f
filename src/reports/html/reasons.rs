//! Failure reasons grouped: the failed check's words with its measured numbers put into
//! buckets, so that `dz 0.021 < 0.05` and `dz 0.018 < 0.05` count together as
//! `dz [0.01, 0.02) < 0.05`. The text is `chains.jsonl`'s own `failure` (or `unstable`); only
//! the numbers a check measured are bucketed, its thresholds are kept as written.

use std::collections::BTreeMap;

use crate::eval::ChainResult;

/// Chains that failed one task for the same bucketed reason.
#[derive(Debug, Clone, PartialEq)]
pub struct ReasonGroup {
    /// The reason with its measured numbers as buckets.
    pub reason: String,
    /// The chains, by index, ascending.
    pub chains: Vec<usize>,
}

/// The failed chains of one task, grouped by reason, the largest group first.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFailures {
    /// The task that failed.
    pub task: String,
    /// Its groups.
    pub groups: Vec<ReasonGroup>,
    /// Chains that failed it, over all groups.
    pub failed: usize,
}

/// What a failed chain's result says about why: the check's reason, or the physics' when it
/// blew up.
pub fn reason_of(r: &ChainResult) -> String {
    let text = match (&r.unstable, &r.failure) {
        // It says so itself: `unstable physics after control step 467: ...`.
        (Some(u), _) => u.clone(),
        (None, Some(f)) => f.clone(),
        (None, None) => "no reason recorded".to_string(),
    };
    // `chains.jsonl` writes the task in front of its reason; the page groups by task already.
    let task = r.tasks.get(r.completed).map(String::as_str).unwrap_or("");
    text.strip_prefix(task)
        .and_then(|t| t.strip_prefix(": "))
        .map(str::to_string)
        .unwrap_or(text)
}

/// Every failed task's chains grouped by bucketed reason; the tasks with the most failures
/// first (then by name).
pub fn group(results: &[ChainResult]) -> Vec<TaskFailures> {
    let mut by_task: BTreeMap<String, BTreeMap<String, Vec<usize>>> = BTreeMap::new();
    for r in results.iter().filter(|r| r.completed < r.tasks.len()) {
        let task = r.tasks[r.completed].clone();
        by_task
            .entry(task)
            .or_default()
            .entry(bucketed(&reason_of(r)))
            .or_default()
            .push(r.index);
    }
    let mut out: Vec<TaskFailures> = by_task
        .into_iter()
        .map(|(task, groups)| {
            let mut groups: Vec<ReasonGroup> = groups
                .into_iter()
                .map(|(reason, mut chains)| {
                    chains.sort_unstable();
                    ReasonGroup { reason, chains }
                })
                .collect();
            groups.sort_by(|a, b| {
                b.chains
                    .len()
                    .cmp(&a.chains.len())
                    .then(a.reason.cmp(&b.reason))
            });
            let failed = groups.iter().map(|g| g.chains.len()).sum();
            TaskFailures {
                task,
                groups,
                failed,
            }
        })
        .collect();
    out.sort_by(|a, b| b.failed.cmp(&a.failed).then(a.task.cmp(&b.task)));
    out
}

/// A piece of a reason: words, or a number as written.
#[derive(Debug, Clone, PartialEq)]
enum Piece {
    Text(String),
    Number(String, f64),
}

fn pieces(text: &str) -> Vec<Piece> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut word = String::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        // A number starts with a digit, or with a minus right before one that does not follow
        // a letter or digit (`desk/base_link-2` is a name, `-0.15` a number).
        let prev_is_word = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
        let starts = (c.is_ascii_digit() && !prev_is_word)
            || (c == '-' && !prev_is_word && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
        if !starts {
            word.push(c);
            i += 1;
            continue;
        }
        let mut j = i + 1;
        while j < chars.len() && (chars[j].is_ascii_digit() || chars[j] == '.') {
            j += 1;
        }
        // A digit run glued to letters (`block2`, `3x`) is part of a name.
        if chars.get(j).is_some_and(|d| d.is_alphabetic() && *d != '°') {
            word.extend(&chars[i..j]);
            i = j;
            continue;
        }
        let s: String = chars[i..j].iter().collect();
        match s.trim_end_matches('.').parse::<f64>() {
            Ok(v) => {
                if !word.is_empty() {
                    out.push(Piece::Text(std::mem::take(&mut word)));
                }
                out.push(Piece::Number(s, v));
            }
            Err(_) => word.push_str(&s),
        }
        i = j;
    }
    if !word.is_empty() {
        out.push(Piece::Text(word));
    }
    out
}

/// A power of ten near `x`'s size: the bucket width for numbers compared with `x`.
fn width_for(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return 0.01;
    }
    10f64.powf(x.abs().log10().floor())
}

/// `v`'s bucket of width `w`, as `[a, b)` with as many decimals as `w` needs.
fn bucket(v: f64, w: f64) -> String {
    let k = (v / w).floor();
    let decimals = (-w.log10().floor()).max(0.0) as usize;
    // `+ 0.0` turns a negative zero into zero, so `[-0.00, ...)` never shows.
    let lo = k * w + 0.0;
    let hi = (k + 1.0) * w + 0.0;
    format!("[{lo:.decimals$}, {hi:.decimals$})")
}

/// The comparison a piece of text ends with (`… <`), or starts with (`> …`).
fn ends_with_comparison(t: &str) -> bool {
    let t = t.trim_end();
    t.ends_with('<') || t.ends_with('>') || t.ends_with("<=") || t.ends_with(">=")
}

/// `text` with each measured number replaced by its bucket. A measured number is one followed
/// by a comparison (`dz -0.012 < 0.05`, `moved 0.104 m > 0.1`: bucketed as wide as the
/// threshold's power of ten) or one no comparison or `limit` names (`tilted x -90.0°`:
/// bucketed by its own size); thresholds stay as they are.
pub fn bucketed(text: &str) -> String {
    let p = pieces(text);
    let mut out = String::new();
    for (i, piece) in p.iter().enumerate() {
        match piece {
            Piece::Text(t) => out.push_str(t),
            Piece::Number(s, v) => {
                let before = i.checked_sub(1).and_then(|k| match &p[k] {
                    Piece::Text(t) => Some(t.as_str()),
                    Piece::Number(..) => None,
                });
                let is_threshold = before
                    .is_some_and(|t| ends_with_comparison(t) || t.trim_end().ends_with("limit"));
                if is_threshold {
                    out.push_str(s);
                    continue;
                }
                // What it is compared with: `<` or `>` after at most a unit, then a number.
                let after = p.get(i + 1).and_then(|q| match q {
                    Piece::Text(t) => Some(t.as_str()),
                    Piece::Number(..) => None,
                });
                let compared = after.and_then(|t| {
                    let words: Vec<&str> = t.split_whitespace().collect();
                    let ok = match words.as_slice() {
                        [op] => matches!(*op, "<" | ">" | "<=" | ">="),
                        [_unit, op] => matches!(*op, "<" | ">" | "<=" | ">="),
                        _ => false,
                    };
                    match (ok, p.get(i + 2)) {
                        (true, Some(Piece::Number(_, limit))) => Some(*limit),
                        _ => None,
                    }
                });
                let w = match compared {
                    Some(limit) => width_for(limit),
                    None => width_for(*v),
                };
                out.push_str(&bucket(*v, w));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_numbers_are_bucketed_and_thresholds_kept() {
        assert_eq!(bucketed("dz 0.021 < 0.05"), "dz [0.02, 0.03) < 0.05");
        assert_eq!(bucketed("dz 0.028 < 0.05"), "dz [0.02, 0.03) < 0.05");
        assert_eq!(bucketed("dz -0.000 < 0.05"), "dz [0.00, 0.01) < 0.05");
        assert_eq!(bucketed("dz -0.432 < 0.05"), "dz [-0.44, -0.43) < 0.05");
        assert_eq!(bucketed("moved 0.000 > -0.15"), "moved [0.0, 0.1) > -0.15");
        assert_eq!(bucketed("moved 0.104 m > 0.1"), "moved [0.1, 0.2) m > 0.1");
        assert_eq!(
            bucketed("tilted x -90.0°, y -76.1° (limit 30°)"),
            "tilted x [-90, -80)°, y [-80, -70)° (limit 30°)"
        );
    }

    #[test]
    fn names_with_digits_are_words() {
        let t =
            "the robot must hold exactly one block at the start (touches desk/slide_link, block2)";
        assert_eq!(bucketed(t), t);
        assert_eq!(
            bucketed("red: ends on desk/plank_link"),
            "red: ends on desk/plank_link"
        );
    }

    fn failed(index: usize, task: &str, failure: &str) -> ChainResult {
        let chain = playtable_sim::chains::generate(playtable_sim::TaskTable::bundled(), 1, 0);
        ChainResult {
            index,
            state: chain[0].state,
            tasks: vec![task.to_string(); 5],
            instructions: vec![String::new()],
            completed: 0,
            steps: vec![360],
            failure: Some(format!("{task}: {failure}")),
            unstable: None,
        }
    }

    #[test]
    fn failures_group_by_task_then_reason_largest_first() {
        let mut ok = failed(0, "open_drawer", "");
        ok.completed = 5;
        ok.failure = None;
        let results = vec![
            ok,
            failed(1, "lift_red_block_table", "dz 0.012 < 0.05"),
            failed(2, "lift_red_block_table", "dz 0.001 < 0.05"),
            failed(3, "lift_red_block_table", "dz 0.015 < 0.05"),
            failed(4, "move_slider_left", "moved 0.000 > 0.15"),
        ];
        let g = group(&results);
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].task, "lift_red_block_table");
        assert_eq!(g[0].failed, 3);
        assert_eq!(g[0].groups[0].reason, "dz [0.01, 0.02) < 0.05");
        assert_eq!(g[0].groups[0].chains, vec![1, 3]);
        assert_eq!(g[0].groups[1].chains, vec![2]);
        assert_eq!(g[1].task, "move_slider_left");
    }
}
