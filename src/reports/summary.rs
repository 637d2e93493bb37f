//! A Markdown summary for a CI job page.

use std::fmt::Write as _;

use crate::eval::RunReport;

/// A Markdown summary for a CI job page: success@1..5, average length, per-task table, and
/// the gates that failed.
pub fn summary(report: &RunReport, gate_failures: &[String]) -> String {
    let s = &report.scores;
    let mut m = String::new();
    let _ = writeln!(
        m,
        "## playtable: policy `{}` on scene {}, {} chains\n",
        report.policy, report.scene, s.chains
    );
    let _ = writeln!(
        m,
        "| tasks in a row | 1 | 2 | 3 | 4 | 5 | average length |\n|---|---|---|---|---|---|---|"
    );
    let sr: Vec<String> = s
        .success_rate
        .iter()
        .map(|r| format!("{:.1}%", r * 100.0))
        .collect();
    let _ = writeln!(
        m,
        "| success | {} | **{:.3}** |\n",
        sr.join(" | "),
        s.avg_len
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
    for (name, t) in &s.per_task {
        let _ = writeln!(
            m,
            "| {name} | {} / {} | {:.1}% |",
            t.success,
            t.attempts,
            100.0 * t.success as f64 / t.attempts.max(1) as f64
        );
    }
    let _ = writeln!(
        m,
        "\nScene hash `{}`, seed {}, playtable {}.",
        report.scene_hash, report.seed, report.playtable_version
    );
    m
}
