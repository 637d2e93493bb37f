//! The evaluation protocol end to end, on short chain lists.

mod common;
use common::playtable;
use std::path::Path;

fn results(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

#[test]
fn noop_scores_zero_and_random_near_zero() {
    let dir = tempfile::tempdir().unwrap();
    for policy in ["noop", "random"] {
        let out = dir.path().join(policy);
        let o = playtable(&[
            "eval",
            "--policy",
            policy,
            "--chains",
            "4",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = results(&out);
        let avg = r["avg_len"].as_f64().unwrap();
        if policy == "noop" {
            assert_eq!(avg, 0.0);
        } else {
            assert!(avg <= 0.5, "random avg len {avg}");
        }
        assert_eq!(r["chains"], 4);
        let lines = std::fs::read_to_string(out.join("chains.jsonl")).unwrap();
        // Failed subtasks run the full 360 steps, unless the physics blew up and the chain was
        // stopped there (random actions can: the arm has no joint speed cap yet).
        for l in lines.lines() {
            let c: serde_json::Value = serde_json::from_str(l).unwrap();
            if c.get("unstable").is_none() {
                let steps: Vec<u64> = c["steps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|s| s.as_u64().unwrap())
                    .collect();
                assert_eq!(
                    steps.last(),
                    Some(&360),
                    "failed subtasks run the full 360 steps"
                );
            }
        }
        assert_eq!(lines.lines().count(), 4);
        let first: serde_json::Value = serde_json::from_str(lines.lines().next().unwrap()).unwrap();
        assert_eq!(first["index"], 0);
        assert_eq!(first["tasks"].as_array().unwrap().len(), 5);
        assert!(
            first["failure"].as_str().is_some(),
            "a failed chain says why"
        );
        report_shows_the_recorded_failures(&out, &lines);
    }
}

/// `eval` wrote `report.html`: one task row per task of results.json, and one animation per
/// recorded failed chain, each a GIF of the failed subtask.
fn report_shows_the_recorded_failures(out: &std::path::Path, lines: &str) {
    use base64::Engine as _;
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let r = results(out);
    for (task, t) in r["per_task"].as_object().unwrap() {
        let row = format!(
            r#"data-task="{task}" data-success="{}" data-attempts="{}""#,
            t["success"], t["attempts"]
        );
        assert!(html.contains(&row), "no row {row}");
    }
    let mut recorded = Vec::new();
    for l in lines.lines() {
        let c: serde_json::Value = serde_json::from_str(l).unwrap();
        let i = c["index"].as_u64().unwrap() as usize;
        let failed = c["completed"].as_u64() < Some(c["tasks"].as_array().unwrap().len() as u64);
        let rec = out.join("recordings").join(format!("chain_{i:04}.mcap"));
        if failed && rec.exists() {
            recorded.push(i);
        }
    }
    assert!(
        !recorded.is_empty(),
        "failed chains are recorded by default"
    );
    let figures: Vec<&str> = html.split(r#"<figure id="chain-"#).skip(1).collect();
    assert_eq!(figures.len(), recorded.len(), "one animation per recording");
    for (f, i) in figures.iter().zip(&recorded) {
        assert!(f.starts_with(&format!(r#"{i}" data-chain="{i}""#)));
        let b64 = f
            .split("data:image/gif;base64,")
            .nth(1)
            .and_then(|t| t.split('"').next())
            .unwrap();
        let gif = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        assert!(gif.starts_with(b"GIF89a"), "chain {i}: not a GIF");
        assert!(f.contains(&format!(
            "replay --verify {}",
            out.join("recordings")
                .join(format!("chain_{i:04}.mcap"))
                .display()
        )));
    }
}

/// `chains.jsonl` of the scripted expert's first three chains run into `out` with `args`.
fn scripted_chains(out: &Path, args: &[&str]) -> Vec<u8> {
    let out_arg = out.to_str().unwrap();
    let mut all = vec![
        "eval", "--policy", "scripted", "--chains", "3", "--out", out_arg,
    ];
    all.extend_from_slice(args);
    let o = playtable(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out.join("chains.jsonl")).unwrap()
}

#[test]
fn results_do_not_depend_on_jobs_and_rerun_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let chains: Vec<Vec<u8>> = [("a", "1"), ("b", "2"), ("c", "2")]
        .iter()
        .map(|(name, jobs)| scripted_chains(&dir.path().join(name), &["--jobs", jobs]))
        .collect();
    assert_eq!(chains[0], chains[1], "--jobs 1 and --jobs 2 differ");
    assert_eq!(chains[1], chains[2], "two runs differ");
    let r = results(&dir.path().join("a"));
    assert!(
        r["avg_len"].as_f64().unwrap() > 0.0,
        "the expert solves something"
    );
}

#[test]
fn worlds_rendered_together_give_the_chains_of_worlds_rendered_alone() {
    // Three chains of different lengths: batches shrink as their members finish, and a
    // member that leaves must not keep the others waiting.
    let dir = tempfile::tempdir().unwrap();
    let chains: Vec<Vec<u8>> = [
        ("alone", "1", "1"),
        ("together", "1", "3"),
        ("two", "2", "2"),
    ]
    .iter()
    .map(|(name, jobs, worlds)| {
        let args = ["--render", "always", "--jobs", jobs, "--worlds", worlds];
        scripted_chains(&dir.path().join(name), &args)
    })
    .collect();
    assert_eq!(chains[0], chains[1], "--worlds 3 differs from --worlds 1");
    assert_eq!(chains[0], chains[2], "--jobs 2 --worlds 2 differs");
}

#[test]
fn a_run_resumes_and_refuses_another_runs_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--chains",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let full = std::fs::read(out.join("chains.jsonl")).unwrap();
    // Simulate an interrupted run: two chains recorded, the third cut mid-line.
    let text = String::from_utf8(full.clone()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let partial = format!("{}\n{}\n{}", lines[0], lines[2], &lines[1][..20]);
    std::fs::write(out.join("chains.progress.jsonl"), partial).unwrap();
    std::fs::remove_file(out.join("chains.jsonl")).unwrap();
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--chains",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("chains.jsonl")).unwrap(),
        full,
        "resumed run must equal the full run"
    );
    let r = results(&out);
    assert_eq!(r["steps"].as_u64().unwrap(), 3 * 360);
    let o = playtable(&[
        "eval",
        "--policy",
        "random",
        "--chains",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds a different run"));
}

#[test]
fn three_shards_merge_into_the_unsharded_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_string_lossy().into_owned();
    let o = playtable(&[
        "eval",
        "--policy",
        "scripted",
        "--chains",
        "4",
        "--out",
        &p("whole"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for i in 0..3 {
        let shard = format!("{i}/3");
        let o = playtable(&[
            "eval",
            "--policy",
            "scripted",
            "--chains",
            "4",
            "--shard",
            &shard,
            "--out",
            &p(&format!("s{i}")),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = playtable(&[
        "eval",
        "merge",
        &p("s0"),
        &p("s1"),
        &p("s2"),
        "--out",
        &p("merged"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |d: &str, f: &str| std::fs::read_to_string(dir.path().join(d).join(f)).unwrap();
    assert_eq!(
        read("merged", "chains.jsonl"),
        read("whole", "chains.jsonl"),
        "merged chains differ"
    );
    let strip = |d: &str| {
        let mut v: serde_json::Value = serde_json::from_str(&read(d, "results.json")).unwrap();
        for k in ["wall_seconds", "steps_per_second"] {
            v.as_object_mut().unwrap().remove(k);
        }
        // Wall times differ; what was counted does not.
        for k in ["policy_time", "simulator_time"] {
            v[k] = serde_json::json!({ "calls": v[k]["calls"] });
        }
        v
    };
    assert_eq!(strip("merged"), strip("whole"), "merged results differ");
    let page = read("merged", "report.html");
    assert!(
        page.contains(r#"data-avg-len=""#),
        "eval merge writes report.html"
    );
    // Missing a shard, or a shard of another run, is refused.
    let o = playtable(&["eval", "merge", &p("s0"), &p("s1"), "--out", &p("bad")]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("expected shards 0..3"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--chains",
        "4",
        "--shard",
        "2/3",
        "--out",
        &p("other"),
    ]);
    assert!(o.status.success());
    let o = playtable(&[
        "eval",
        "merge",
        &p("s0"),
        &p("s1"),
        &p("other"),
        "--out",
        &p("bad2"),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("is from a different run"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn shards_cover_the_list() {
    let dir = tempfile::tempdir().unwrap();
    let mut indices = Vec::new();
    for shard in ["0/2", "1/2"] {
        let out = dir.path().join(shard.replace('/', "_"));
        let o = playtable(&[
            "eval",
            "--policy",
            "noop",
            "--chains",
            "5",
            "--shard",
            shard,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for l in std::fs::read_to_string(out.join("chains.jsonl"))
            .unwrap()
            .lines()
        {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            indices.push(v["index"].as_u64().unwrap());
        }
    }
    indices.sort();
    assert_eq!(indices, vec![0, 1, 2, 3, 4]);
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--shard",
        "2/2",
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected 0 <= I < N"));
}

/// A block put down in the cabinet came to rest touching the shelf, but the narrow phase kept
/// its manifold points 1.0-1.6 mm away, so the snapshot said it touched nothing and this
/// place_in_slider failed (found in the 1000-chain expert run; contacts are now measured from
/// the shapes' exact distance). With the manifold points this chain stops after 2 subtasks.
#[test]
fn a_block_at_rest_on_the_shelf_counts_as_placed() {
    use playtable::sim::{chains, Scene, TaskTable};
    let table = TaskTable::bundled();
    let list = chains::parse_sequences(
        r#"[[{"led": 1, "lightbulb": 0, "slider": "left", "drawer": "open", "red_block": "slider_right",
              "blue_block": "slider_left", "pink_block": "table", "grasped": 0},
             ["turn_off_led", "lift_red_block_slider", "place_in_slider", "move_slider_right", "push_into_drawer"]]]"#,
        table,
    )
    .unwrap();
    let scene = Scene::load("D").unwrap();
    let mut env = playtable::env::Env::new(&scene, false).unwrap();
    let mut expert = playtable::policy::Scripted::new();
    let r = playtable::eval::run_chain(
        &mut env,
        table,
        0,
        &list[0],
        &mut expert,
        playtable::eval::ChainOptions::default(),
    )
    .unwrap();
    assert!(r.completed >= 3, "{:?}", r.failure);
}

/// Every chain's varied scene D builds: a block [variation] makes larger than CALVIN's rests
/// higher than the eval spot, as the reset puts it (the layout check once tested the largest
/// block at the spot's own height, and `eval --vary` stopped at chain 8: "inside the desk").
#[test]
fn varied_scenes_build_for_every_chain() {
    let scene = playtable::sim::Scene::load("D").unwrap();
    for i in 0..60 {
        let varied = scene.varied(playtable::eval::chain_seed(0, i));
        if let Err(e) = playtable::sim::World::new(&varied) {
            panic!("chain {i}: {e}");
        }
    }
}
