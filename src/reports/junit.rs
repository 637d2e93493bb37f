//! JUnit XML: one test case per chain.

use std::fmt::Write as _;
use std::path::Path;

use crate::eval::recording_path;
use crate::eval::{ChainResult, RunReport};

use super::escape as xml_escape;

/// JUnit XML: a `testsuite` for the run, a `testcase` per chain (time: simulated seconds), a
/// `failure` on each chain that did not finish its five subtasks, naming the failed subtask,
/// its instruction, why its check failed and the chain's recording when there is one.
pub fn junit(report: &RunReport, results: &[ChainResult], out: &Path) -> String {
    let period_s = report.control_period_s;
    let name = format!(
        "playtable eval: policy {} on scene {}",
        report.policy, report.scene
    );
    let class = format!("playtable.{}.{}", report.scene, report.policy);
    let failures = results
        .iter()
        .filter(|r| r.completed < r.tasks.len())
        .count();
    let secs = |r: &ChainResult| r.steps.iter().map(|s| *s as f64).sum::<f64>() * period_s;
    let total: f64 = results.iter().map(secs).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"playtable\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" time=\"{total:.3}\">",
        results.len()
    );
    let _ = writeln!(
        x,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"0\" time=\"{total:.3}\">",
        xml_escape(&name),
        results.len()
    );
    let _ = writeln!(x, "    <properties>");
    let properties = [
        ("scene", report.scene.clone()),
        ("scene_hash", report.scene_hash.clone()),
        ("policy", report.policy.clone()),
        ("seed", report.seed.to_string()),
        // As serde_json writes an f64, so the property reads as results.json does.
        (
            "avg_len",
            serde_json::json!(report.scores.avg_len).to_string(),
        ),
        ("playtable_version", report.playtable_version.clone()),
    ];
    for (key, v) in properties {
        let _ = writeln!(
            x,
            "      <property name=\"{key}\" value=\"{}\"/>",
            xml_escape(&v)
        );
    }
    let _ = writeln!(x, "    </properties>");
    for r in results {
        let _ = write!(
            x,
            "    <testcase name=\"chain_{:04}\" classname=\"{}\" time=\"{:.3}\"",
            r.index,
            xml_escape(&class),
            secs(r)
        );
        if r.completed >= r.tasks.len() {
            x.push_str("/>\n");
            continue;
        }
        let k = r.completed;
        let task = r.tasks.get(k).map(String::as_str).unwrap_or("?");
        let instruction = r.instructions.get(k).map(String::as_str).unwrap_or("");
        let reason = r.failure.as_deref().unwrap_or("");
        let message = format!(
            "subtask {} of {} failed: {task} (\"{instruction}\"), {} completed",
            k + 1,
            r.tasks.len(),
            k
        );
        let rec = recording_path(out, r.index);
        let mut body = format!(
            "tasks: {}\ninstruction: {instruction}\ncheck: {reason}\n",
            r.tasks.join(", ")
        );
        if rec.exists() {
            let _ = writeln!(body, "recording: {}", rec.display());
        }
        let _ = writeln!(
            x,
            ">\n      <failure message=\"{}\" type=\"{}\">{}</failure>\n    </testcase>",
            xml_escape(&message),
            xml_escape(task),
            xml_escape(&body)
        );
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}
