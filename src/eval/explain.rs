//! `playtable tasks explain`: every task's verdict between two states.

use std::collections::BTreeMap;

use playtable_sim::{TaskTable, Verdict, World};
use serde::Serialize;

use crate::env::EnvError;

/// One task's verdict, as `tasks explain --json` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskVerdict {
    /// Whether the task counts as done.
    pub done: bool,
    /// When not, the condition that failed; empty when done.
    pub reason: String,
}

/// Every task's verdict between two states.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Explanation {
    /// The tasks done, in the table's order.
    pub completed: Vec<String>,
    /// Every task's verdict, by name.
    pub tasks: BTreeMap<String, TaskVerdict>,
}

/// Resets to each state (CALVIN's vectors, one physics step to settle as CALVIN does) and
/// judges every task of `table` between them.
pub fn explain(
    world: &mut World,
    table: &TaskTable,
    start: (&[f32], &[f32]),
    end: (&[f32], &[f32]),
) -> Result<Explanation, EnvError> {
    world.reset_from_obs(start.0, start.1)?;
    let s = world.snapshot();
    world.reset_from_obs(end.0, end.1)?;
    let e = world.snapshot();
    let mut completed = Vec::new();
    let mut tasks = BTreeMap::new();
    for t in &table.tasks {
        let verdict = match t.check.evaluate(&s, &e)? {
            Verdict::Done => {
                completed.push(t.name.clone());
                TaskVerdict {
                    done: true,
                    reason: String::new(),
                }
            }
            Verdict::NotDone(reason) => TaskVerdict {
                done: false,
                reason,
            },
        };
        tasks.insert(t.name.clone(), verdict);
    }
    Ok(Explanation { completed, tasks })
}
