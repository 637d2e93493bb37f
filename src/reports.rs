//! Reports CI systems read: JUnit XML (one test case per chain) and a Markdown summary.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use crate::eval::ChainResult;
use crate::run::recording_path;

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 cannot hold other control characters at all.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// JUnit XML: a `testsuite` for the run, a `testcase` per chain (time: simulated seconds), a
/// `failure` on each chain that did not finish its five subtasks, naming the failed subtask,
/// its instruction, why its check failed and the chain's recording when there is one.
pub fn junit(report: &Value, results: &[ChainResult], out: &Path, period_s: f64) -> String {
    let name = format!(
        "playtable eval: policy {} on scene {}",
        report["policy"].as_str().unwrap_or("?"),
        report["scene"].as_str().unwrap_or("?")
    );
    let class = format!(
        "playtable.{}.{}",
        report["scene"].as_str().unwrap_or("scene"),
        report["policy"].as_str().unwrap_or("policy")
    );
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
    for key in [
        "scene",
        "scene_hash",
        "policy",
        "seed",
        "avg_len",
        "playtable_version",
    ] {
        let v = match &report[key] {
            Value::String(s) => s.clone(),
            v => v.to_string(),
        };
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

/// A Markdown summary for a CI job page: success@1..5, average length, per-task table, and
/// the gates that failed.
pub fn summary(report: &Value, gate_failures: &[String]) -> String {
    let mut m = String::new();
    let _ = writeln!(
        m,
        "## playtable: policy `{}` on scene {}, {} chains\n",
        report["policy"].as_str().unwrap_or("?"),
        report["scene"].as_str().unwrap_or("?"),
        report["chains"]
    );
    let _ = writeln!(
        m,
        "| tasks in a row | 1 | 2 | 3 | 4 | 5 | average length |\n|---|---|---|---|---|---|---|"
    );
    let sr: Vec<String> = (0..5)
        .map(|k| {
            format!(
                "{:.1}%",
                report["success_rate"][k].as_f64().unwrap_or(0.0) * 100.0
            )
        })
        .collect();
    let _ = writeln!(
        m,
        "| success | {} | **{:.3}** |\n",
        sr.join(" | "),
        report["avg_len"].as_f64().unwrap_or(0.0)
    );
    if gate_failures.is_empty() {
        m.push_str("All gates passed.\n\n");
    } else {
        m.push_str("**Gates failed:**\n\n");
        for g in gate_failures {
            let _ = writeln!(m, "- {g}");
        }
        m.push('\n');
    }
    m.push_str("| task | success / attempts | rate |\n|---|---|---|\n");
    if let Some(tasks) = report["per_task"].as_object() {
        for (name, t) in tasks {
            let (s, a) = (
                t["success"].as_u64().unwrap_or(0),
                t["attempts"].as_u64().unwrap_or(0),
            );
            let _ = writeln!(
                m,
                "| {name} | {s} / {a} | {:.1}% |",
                100.0 * s as f64 / a.max(1) as f64
            );
        }
    }
    let _ = writeln!(
        m,
        "\nScene hash `{}`, seed {}, playtable {}.",
        report["scene_hash"].as_str().unwrap_or("?"),
        report["seed"],
        report["playtable_version"].as_str().unwrap_or("?")
    );
    m
}
