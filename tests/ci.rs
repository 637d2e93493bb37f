//! CI use: gates and their exit status, JUnit and Markdown reports, shards from the
//! environment as Kubernetes and Slurm set it.

mod common;
use common::{json, playtable_env, stderr};

#[test]
fn gates_pass_or_fail_with_a_distinct_status_and_say_by_how_much() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("noop");
    let o = out.to_str().unwrap();
    let base = [
        "eval", "--policy", "noop", "--chains", "2", "--record", "none", "--out", o,
    ];
    let run = |extra: &[&str]| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        playtable_env(&args, &[])
    };
    let p = run(&["--fail-under", "avg_len=0", "--fail-under", "success@1=0"]);
    assert!(p.status.success(), "{}", stderr(&p));
    assert!(String::from_utf8_lossy(&p.stdout).contains("all gates passed"));

    let f = run(&[
        "--fail-under",
        "avg_len=0.5",
        "--fail-under",
        "task:rotate_blue_block_right=0.9",
        "--fail-under",
        "task:stack_block=0.5",
    ]);
    assert_eq!(f.status.code(), Some(4), "{}", stderr(&f));
    let e = stderr(&f);
    assert!(
        e.contains("gate failed: avg_len 0.0000 < 0.5 (short by 0.5000)"),
        "{e}"
    );
    // The first two chains start with rotate_blue_block_right (chain 0) and another task; stack_block
    // is never reached: both are named, each with its counts.
    let chains = std::fs::read_to_string(out.join("chains.jsonl")).unwrap();
    assert!(chains.contains("\"rotate_blue_block_right\""));
    assert!(
        e.contains(
            "gate failed: task:rotate_blue_block_right 0.0000 < 0.9 (short by 0.9000) (0 of 1 attempts)"
        ),
        "{e}"
    );
    assert!(
        e.contains("task:stack_block 0.0000 < 0.5 (short by 0.5000) (never attempted"),
        "{e}"
    );
    // The results are written whether or not the gates hold.
    assert!(out.join("results.json").exists());

    // Against a stored run: a drop of 1.0 in average length is more than 0.5.
    let baseline = dir.path().join("baseline.json");
    std::fs::write(&baseline, r#"{"avg_len": 1.0}"#).unwrap();
    let b = baseline.to_str().unwrap();
    let f = run(&["--baseline", b, "--max-drop", "0.5"]);
    assert_eq!(f.status.code(), Some(4));
    assert!(
        stderr(&f).contains("(baseline 1.0000, drop 1.0000 > max drop 0.5)"),
        "{}",
        stderr(&f)
    );
    assert!(run(&["--baseline", b, "--max-drop", "1.0"])
        .status
        .success());

    // Bad gates are refused before anything runs.
    for (gate, msg) in [
        ("avg_len", "expected METRIC=VALUE"),
        ("task:fly=0.1", "unknown task `fly`"),
        ("success@9=0.1", "K must be 1 to 5"),
    ] {
        let o = run(&["--fail-under", gate]);
        assert_eq!(o.status.code(), Some(2), "{gate}");
        assert!(stderr(&o).contains(msg), "{gate}: {}", stderr(&o));
    }
}

#[test]
fn junit_and_summary_match_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let junit = dir.path().join("junit.xml");
    let summary = dir.path().join("summary.md");
    let o = playtable_env(
        &[
            "eval",
            "--policy",
            "scripted",
            "--chains",
            "3",
            "--record",
            "failures",
            "--max-recordings",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
            "--summary",
            summary.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let results = json(&out.join("results.json"));
    let chains: Vec<serde_json::Value> = std::fs::read_to_string(out.join("chains.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let failed: Vec<&serde_json::Value> = chains
        .iter()
        .filter(|c| c["completed"].as_u64().unwrap() < 5)
        .collect();

    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).expect("well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let suites: Vec<_> = root
        .children()
        .filter(|n| n.has_tag_name("testsuite"))
        .collect();
    assert_eq!(suites.len(), 1);
    let suite = suites[0];
    for attr in ["name", "tests", "failures", "errors", "time"] {
        assert!(suite.attribute(attr).is_some(), "testsuite has no {attr}");
    }
    assert_eq!(
        suite.attribute("tests").unwrap(),
        results["chains"].to_string()
    );
    assert_eq!(
        suite.attribute("failures").unwrap(),
        failed.len().to_string()
    );
    let cases: Vec<_> = suite
        .children()
        .filter(|n| n.has_tag_name("testcase"))
        .collect();
    assert_eq!(cases.len(), chains.len());
    let mut failures = 0;
    let mut recorded = 0;
    for (case, chain) in cases.iter().zip(&chains) {
        let i = chain["index"].as_u64().unwrap();
        assert_eq!(case.attribute("name").unwrap(), format!("chain_{i:04}"));
        assert!(case
            .attribute("classname")
            .unwrap()
            .starts_with("playtable.D."));
        let secs: f64 = case.attribute("time").unwrap().parse().unwrap();
        let steps: u64 = chain["steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap())
            .sum();
        assert!(
            (secs - steps as f64 / 30.0).abs() < 0.01,
            "{secs} vs {steps} steps"
        );
        let f: Vec<_> = case
            .children()
            .filter(|n| n.has_tag_name("failure"))
            .collect();
        let done = chain["completed"].as_u64().unwrap() as usize;
        if done == 5 {
            assert!(f.is_empty());
            continue;
        }
        failures += 1;
        let msg = f[0].attribute("message").unwrap();
        let task = chain["tasks"][done].as_str().unwrap();
        let instruction = chain["instructions"][done].as_str().unwrap();
        assert!(
            msg.contains(&format!("subtask {} of 5 failed: {task}", done + 1)),
            "{msg}"
        );
        assert!(msg.contains(instruction), "{msg}");
        let text = f[0].text().unwrap();
        assert!(
            text.contains(
                chain["failure"]
                    .as_str()
                    .unwrap()
                    .split(": ")
                    .nth(1)
                    .unwrap()
            ),
            "{text}"
        );
        if text.contains("recording: ") {
            recorded += 1;
            assert!(text.contains(&format!("chain_{i:04}.mcap")));
        }
    }
    assert_eq!(failures, failed.len());
    assert_eq!(recorded, failed.len().min(1), "--max-recordings 1");

    let md = std::fs::read_to_string(&summary).unwrap();
    let avg = results["avg_len"].as_f64().unwrap();
    assert!(md.contains(&format!("**{avg:.3}**")), "{md}");
    assert!(md.contains("| tasks in a row | 1 | 2 | 3 | 4 | 5 | average length |"));
    for (name, t) in results["per_task"].as_object().unwrap() {
        let row = format!("| {name} | {} / {} |", t["success"], t["attempts"]);
        assert!(md.contains(&row), "no row {row} in\n{md}");
    }
}

#[test]
fn shards_from_kubernetes_and_slurm_environments_merge_into_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_string_lossy().into_owned();
    let eval = |out: &str, shard: Option<&str>, env: &[(&str, &str)]| {
        let o = p(out);
        let mut args = vec![
            "eval", "--policy", "random", "--chains", "5", "--record", "none", "--out", &o,
        ];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        let r = playtable_env(&args, env);
        assert!(r.status.success(), "{out}: {}", stderr(&r));
    };
    eval("whole", None, &[]);
    for i in 0..3 {
        let idx = i.to_string();
        eval(
            &format!("k8s{i}"),
            Some("env:JOB_COMPLETION_INDEX/3"),
            &[("JOB_COMPLETION_INDEX", &idx)],
        );
        eval(
            &format!("slurm{i}"),
            Some("env:SLURM_ARRAY_TASK_ID/env:SLURM_ARRAY_TASK_COUNT"),
            &[
                ("SLURM_ARRAY_TASK_ID", &idx),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ],
        );
    }
    let read = |d: &str, f: &str| std::fs::read(dir.path().join(d).join(f)).unwrap();
    let untimed = |d: &str| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(d, "results.json")).unwrap();
        for k in ["wall_seconds", "steps_per_second"] {
            v.as_object_mut().unwrap().remove(k);
        }
        // Wall times differ; what was counted does not.
        for k in ["policy_time", "simulator_time"] {
            v[k] = serde_json::json!({ "calls": v[k]["calls"] });
        }
        v
    };
    for kind in ["k8s", "slurm"] {
        let merged = format!("{kind}_merged");
        let (a, b, c) = (
            p(&format!("{kind}0")),
            p(&format!("{kind}1")),
            p(&format!("{kind}2")),
        );
        let o = playtable_env(&["eval", "merge", &a, &b, &c, "--out", &p(&merged)], &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            read(&merged, "chains.jsonl"),
            read("whole", "chains.jsonl"),
            "{kind}"
        );
        assert_eq!(untimed(&merged), untimed("whole"), "{kind}");
    }
    // An unset variable is a clear error, not shard 0.
    let o = playtable_env(
        &[
            "eval",
            "--policy",
            "noop",
            "--chains",
            "2",
            "--shard",
            "env:NO_SUCH_INDEX_VAR/2",
            "--out",
            &p("x"),
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("environment variable NO_SUCH_INDEX_VAR is not set"),
        "{}",
        stderr(&o)
    );
}
