use super::*;
use crate::eval::score;

fn chain(index: usize, completed: usize, failure: Option<&str>) -> ChainResult {
    static CHAIN: std::sync::OnceLock<playtable_sim::chains::Chain> = std::sync::OnceLock::new();
    let c = CHAIN.get_or_init(|| {
        playtable_sim::chains::generate(playtable_sim::TaskTable::bundled(), 1, 0).remove(0)
    });
    let attempted = (completed + 1).min(5);
    ChainResult {
        index,
        state: c.state,
        tasks: c.tasks.clone(),
        instructions: vec!["do <it> & \"now\"".to_string(); attempted],
        completed,
        steps: vec![100; attempted],
        failure: failure.map(|f| format!("{}: {f}", c.tasks[completed.min(4)])),
        unstable: None,
    }
}

fn data(chains: Vec<ChainResult>, baseline: Option<Baseline>) -> PageData {
    let id = RunId {
        scene: "D".into(),
        scene_hash: "abc".into(),
        policy: "my <policy>".into(),
        policy_hash: None,
        policy_kernels: None,
        seed: 3,
        chains: chains.len(),
        chain_list_hash: "def".into(),
        shard: None,
        render: false,
        vary: false,
        output: None,
    };
    let report = RunReport::new(&id, score(&chains), 2.0, 1000, None, 1.0 / 30.0);
    PageData {
        dir: PathBuf::from("out dir"),
        id: Some(id),
        report,
        chains,
        animations: Vec::new(),
        baseline,
    }
}

#[test]
fn the_page_shows_the_runs_numbers_escaped() {
    let chains = vec![
        chain(0, 5, None),
        chain(1, 2, Some("dz 0.012 < 0.05")),
        chain(2, 2, Some("dz 0.018 < 0.05")),
        chain(3, 0, Some("dz 0.001 < 0.05")),
    ];
    let d = data(chains, None);
    let html = render(&d);
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(
        html.contains("my &lt;policy&gt;"),
        "the policy name is escaped"
    );
    assert!(!html.contains("<policy>"));
    assert!(!html.contains("<script"), "the page runs no script");
    for fetch in ["src=\"http", "href=\"http", "url(", "@import"] {
        assert!(!html.contains(fetch), "the page fetches nothing: {fetch}");
    }
    // success@k as results.json has it.
    for (k, v) in d.report.scores.success_rate.iter().enumerate() {
        assert!(html.contains(&format!(r#"data-k="{}" data-rate="{v}""#, k + 1)));
    }
    // One row per task of results.json, with its counts.
    for (name, t) in &d.report.scores.per_task {
        assert!(html.contains(&format!(
            r#"data-task="{name}" data-success="{}" data-attempts="{}""#,
            t.success, t.attempts
        )));
    }
    // Two chains failed the same task with a dz in [0.01, 0.02): one group of two.
    assert!(html.contains(r#"<tr class="reason" data-count="2"><td class="num">2</td><td>dz [0.01, 0.02) &lt; 0.05</td><td>1, 2</td></tr>"#), "{html}");
    assert!(html.contains("No failed chain was recorded"));
}

#[test]
fn against_a_baseline_the_page_shows_deltas_and_changed_chains() {
    let before = vec![chain(0, 5, None), chain(1, 1, Some("dz 0.012 < 0.05"))];
    let now = vec![chain(0, 3, Some("dz 0.012 < 0.05")), chain(1, 5, None)];
    let base = Baseline {
        path: PathBuf::from("base/results.json"),
        scores: score(&before),
        chains: Some(before),
    };
    let html = render(&data(now, Some(base)));
    assert!(html.contains(r#"data-changed="2""#));
    assert!(html.contains("2 changed outcome: 1 better, 1 worse"));
    assert_eq!(html.matches(r#"class="baseline-bar""#).count(), 5);
    assert!(html.contains(r#"baseline 3.000, <span class="up">+1.000</span>"#));
}

#[test]
fn shell_words_are_quoted_when_they_need_it() {
    assert_eq!(
        shell_word("out/recordings/chain_0001.mcap"),
        "out/recordings/chain_0001.mcap"
    );
    assert_eq!(shell_word("my out/x.mcap"), "'my out/x.mcap'");
    assert_eq!(shell_word("it's"), r"'it'\''s'");
}
