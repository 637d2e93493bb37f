//! Regression tests for the hardening classes: orderly teardown under load, a locked output
//! folder, a closed or full stdout, bounded counts, `--chains` with `--sequences`.

use std::process::{Command, Stdio};

mod common;
use common::{playtable, stderr};

/// Several recorded evaluations at once, each with two workers: every one exits 0. Before
/// worker threads were joined and renderers dropped before exit, about one run in twenty
/// aborted at exit with heap corruption under this load (`scripts/stress-teardown.sh` runs
/// the long version).
#[test]
fn concurrent_recorded_evals_all_exit_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    for round in 0..2 {
        let children: Vec<_> = (0..4)
            .map(|k| {
                let out = dir.path().join(format!("r{round}-{k}"));
                let mut c = Command::new(env!("CARGO_BIN_EXE_playtable"));
                c.args([
                    "eval", "--policy", "noop", "--chains", "2", "--record", "all", "--jobs", "2",
                ])
                .arg("--out")
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::piped());
                if k % 2 == 1 {
                    c.arg("--vary");
                }
                c.spawn().unwrap()
            })
            .collect();
        for child in children {
            let o = child.wait_with_output().unwrap();
            assert!(
                o.status.success(),
                "exit {:?}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

/// A second run on a folder another run is writing to is refused with a message; the folder
/// is not touched.
#[test]
fn a_locked_output_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    std::fs::create_dir_all(&out).unwrap();
    // This test holds the lock, as a running `playtable eval` would.
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".playtable.lock"))
        .unwrap();
    lock.lock().unwrap();
    let eval = || {
        playtable(&[
            "eval",
            "--policy",
            "noop",
            "--chains",
            "1",
            "--record",
            "none",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = eval();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("another playtable run is writing to this folder"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("run.json").exists());
    drop(lock);
    let o = eval();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A full stdout is an error with a message, not a panic.
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full");
    let Ok(full) = full else { return };
    let o = Command::new(env!("CARGO_BIN_EXE_playtable"))
        .args(["tasks", "list"])
        .stdout(full)
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("writing to standard output"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
}

/// Counts outside their bounds are refused before any work starts.
#[test]
fn jobs_and_chains_are_bounded() {
    for (flag, value) in [
        ("--jobs", "0"),
        ("--jobs", "100000"),
        ("--chains", "0"),
        ("--chains", "99999999999"),
        ("--worlds", "0"),
        ("--worlds", "65"),
    ] {
        let o = playtable(&[
            "eval",
            "--policy",
            "noop",
            flag,
            value,
            "--out",
            "/nonexistent/x",
        ]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("expected a whole number from 1 to"),
            "{}",
            stderr(&o)
        );
    }
}

/// `--chains N` with `--sequences FILE` runs the file's first N chains.
#[test]
fn chains_with_sequences_takes_the_first_n() {
    let dir = tempfile::tempdir().unwrap();
    let state = r#"{"led": 0, "lightbulb": 0, "slider": "right", "drawer": "closed", "red_block": "table", "blue_block": "slider_right", "pink_block": "slider_left", "grasped": 0}"#;
    let tasks = r#"["open_drawer", "turn_on_led", "move_slider_left", "push_red_block_left", "close_drawer"]"#;
    let file = dir.path().join("seq.json");
    std::fs::write(
        &file,
        format!("[[{state}, {tasks}], [{state}, {tasks}], [{state}, {tasks}]]"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--chains",
        "2",
        "--record",
        "none",
        "--sequences",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines = std::fs::read_to_string(out.join("chains.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2);
}

/// One byte flipped anywhere in a recording's data section: `inspect`, `replay --verify` and
/// `export` all refuse the file, naming the damage, instead of reading wrong frames.
#[test]
fn a_damaged_recording_is_refused_by_every_reader() {
    let dir = tempfile::tempdir().unwrap();
    let actions = dir.path().join("a.jsonl");
    std::fs::write(&actions, "[1,0,0,0,0,0,1]\n".repeat(5)).unwrap();
    let rec = dir.path().join("r.mcap");
    let o = playtable(&[
        "rollout",
        "--actions",
        actions.to_str().unwrap(),
        "--out",
        dir.path().join("o.jsonl").to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let good = std::fs::read(&rec).unwrap();
    // Positions inside the data section: the first third of the file is chunks.
    for at in [good.len() / 6, good.len() / 4, good.len() / 3] {
        let mut bad = good.clone();
        bad[at] ^= 0x20;
        let path = dir.path().join(format!("bad{at}.mcap"));
        std::fs::write(&path, &bad).unwrap();
        let p = path.to_str().unwrap();
        let gif = dir.path().join("x.gif");
        for args in [
            vec!["inspect", p],
            vec!["replay", p, "--verify"],
            vec!["export", p, "--gif", gif.to_str().unwrap()],
        ] {
            let o = playtable(&args);
            let e = stderr(&o);
            assert_eq!(
                o.status.code(),
                Some(1),
                "{args:?} on a byte flipped at {at}: {e}"
            );
            assert!(e.contains("damaged") || e.contains("CRC"), "{args:?}: {e}");
            assert!(!e.contains("panicked"), "{e}");
        }
    }
}

/// Output paths that are not regular files are written through, never replaced.
#[test]
fn rollout_writes_through_a_symlink() {
    let dir = tempfile::tempdir().unwrap();
    let actions = dir.path().join("a.jsonl");
    std::fs::write(&actions, "[1,0,0,0,0,0,1]\n").unwrap();
    let target = dir.path().join("target.jsonl");
    std::fs::write(&target, "").unwrap();
    let link = dir.path().join("link.jsonl");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = playtable(&[
        "rollout",
        "--actions",
        actions.to_str().unwrap(),
        "--out",
        link.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&target)
        .unwrap()
        .contains("robot_obs"));
    let o = playtable(&[
        "rollout",
        "--actions",
        actions.to_str().unwrap(),
        "--out",
        "/dev/null",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
}

/// Readers refuse what is not a regular file, at once and saying what it is: nothing blocks on
/// a FIFO or grows on `/dev/zero`.
#[test]
fn readers_refuse_devices_fifos_and_directories() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.jsonl");
    let made = Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .map(|s| s.success());
    let d = dir.path().to_str().unwrap();
    let mut cases = vec![
        (
            vec!["rollout", "--actions", "/dev/zero"],
            "is a character device",
        ),
        (vec!["rollout", "--actions", d], "is a directory"),
        (
            vec![
                "tasks",
                "explain",
                "--start",
                "/dev/zero",
                "--end",
                "/dev/zero",
            ],
            "is a character device",
        ),
        (vec!["validate", d], "is a directory"),
        (vec!["inspect", "/dev/zero"], "is a character device"),
    ];
    let f = fifo.to_str().unwrap().to_string();
    if made.unwrap_or(false) {
        cases.push((vec!["rollout", "--actions", f.as_str()], "is a FIFO"));
        cases.push((
            vec!["eval", "--sequences", f.as_str(), "--out", d],
            "is a FIFO",
        ));
    }
    for (args, needle) in cases {
        let o = playtable(&args);
        let e = stderr(&o);
        assert_ne!(o.status.code(), Some(0), "{args:?}");
        assert!(e.contains(needle), "{args:?}: {e}");
    }
}

/// An action that is finite as a double but not as the simulator's f32 is refused with its
/// line, before it can wedge the target pose.
#[test]
fn huge_action_numbers_are_refused_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let actions = dir.path().join("a.jsonl");
    std::fs::write(&actions, "[0,0,0,0,0,0,1]\n[1e308,0,0,0,0,0,1]\n").unwrap();
    let o = playtable(&["rollout", "--actions", actions.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("line 2") && e.contains("must lie within ±1000"),
        "{e}"
    );
}

/// Slams the arm between two far absolute targets every step, opening and closing the
/// gripper: the physics cannot follow.
struct Slammer(u32);

impl playtable::policy::Policy for Slammer {
    fn step(
        &mut self,
        _obs: &playtable::policy::Observation<'_>,
        _instruction: &str,
    ) -> playtable::sim::Action {
        self.0 += 1;
        let far = self.0.is_multiple_of(2);
        playtable::sim::Action::CartesianAbs {
            position: if far {
                [0.6, 0.4, 0.9]
            } else {
                [-0.4, -0.4, 0.2]
            },
            orientation: playtable::sim::Orientation::Euler([
                std::f32::consts::PI,
                0.0,
                if far { -1.5 } else { 1.5 },
            ]),
            gripper: if self.0 % 4 < 2 { 1.0 } else { -1.0 },
        }
    }
}

/// Scene D with an arm servo that closes the whole error every physics step at up to
/// 100 rad/s: CALVIN's speed cap (2 rad/s) keeps the real arm from blowing up, this one
/// cannot follow a slammed target (the gripper camera moves at 97 m/s in the first step,
/// measured).
fn uncapped_arm(scene: &mut playtable::sim::Scene) {
    let c = &mut scene.robot.control;
    c.servo_gain = 1.0;
    c.arm_max_velocity = 100.0;
    c.arm_max_force = 1.0e5;
}

/// The same, as the `[robot.control]` table of a scene file.
const UNCAPPED_ARM: &str =
    "\n[robot.control]\nservo_gain = 1.0\narm_max_velocity = 100.0\narm_max_force = 100000.0\n";

/// Scene D's text with `table` inserted before its `[desk]` table.
fn scene_d_with(table: &str) -> String {
    let text = include_str!("../scenes/calvin_D.toml");
    let at = text.find("\n[desk]").expect("scene D has a [desk] table");
    format!("{}{table}{}", &text[..at], &text[at..])
}

/// A chain driven into instability ends there with the step and body named in its result;
/// the other chains of the run go on as before.
#[test]
fn a_chain_that_blows_up_is_stopped_and_the_run_goes_on() {
    use playtable::eval::Evaluator;
    let mut scene = playtable::sim::Scene::load("D").unwrap();
    uncapped_arm(&mut scene);
    let outcome = Evaluator::new(scene, "D")
        .policy("slam chain 0", |chain| {
            Ok(if chain == 0 {
                Box::new(Slammer(0)) as Box<dyn playtable::policy::Policy>
            } else {
                Box::new(playtable::policy::Noop)
            })
        })
        .chains(2)
        .jobs(2)
        .run()
        .unwrap();
    let [slammed, calm] = &outcome.chains[..] else {
        panic!("two chains")
    };
    let why = slammed.unstable.as_deref().expect("chain 0 blew up");
    assert!(why.contains("unstable physics after control step"), "{why}");
    assert!(why.contains("robot/") && why.contains("m/s"), "{why}");
    assert!(slammed.steps[0] < 360, "{:?}", slammed.steps);
    assert!(slammed.failure.as_deref().unwrap().contains("unstable"));
    assert_eq!(calm.unstable, None);
    assert_eq!(calm.steps, vec![360]);
}

/// A rollout driven into instability (absolute targets jumped across the room every step,
/// with an uncapped arm) stops with an error naming the step and body instead of writing on
/// from a broken state.
#[test]
fn a_rollout_that_blows_up_stops_with_the_body_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("uncapped.toml");
    std::fs::write(&scene, scene_d_with(UNCAPPED_ARM)).unwrap();
    let actions = dir.path().join("a.jsonl");
    let lines: Vec<String> = (0..30)
        .map(|i| {
            let (p, yaw) = if i % 2 == 0 {
                ("0.6, 0.4, 0.9", -1.5)
            } else {
                ("-0.4, -0.4, 0.2", 1.5)
            };
            let g = if i % 4 < 2 { 1 } else { -1 };
            format!(r#"{{"type": "cartesian_abs", "action": [{p}, 3.14, 0, {yaw}, {g}]}}"#)
        })
        .collect();
    std::fs::write(&actions, lines.join("\n")).unwrap();
    let out = dir.path().join("o.jsonl");
    let o = playtable(&[
        "rollout",
        "--scene",
        scene.to_str().unwrap(),
        "--actions",
        actions.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("unstable physics after control step") && e.contains("robot/"),
        "{e}"
    );
    assert!(!out.exists(), "a half-written output was left");
}

/// A robot stood on the desk top and driven into it is stopped as unstable physics, with the
/// step and the body named, and leaves no half-written output. (With the old stiff arm motor
/// rapier panicked on NaN in its joint constraints within the first step, and the world
/// turned the panic into this error; with CALVIN's capped servo the blow-up check stops the
/// step first, in step 2, and no input tried (fast servo, huge forces, contact frequencies,
/// length units) makes the engine panic any more; the catch stays in `World::step`.)
#[test]
fn a_robot_stood_in_the_desk_is_stopped_as_unstable() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("on_desk.toml");
    let text = include_str!("../scenes/calvin_D.toml").replacen(
        "base_position = [-0.34, -0.46, 0.24]",
        "base_position = [0.0, 0.0, 0.45]",
        1,
    );
    std::fs::write(&scene, text).unwrap();
    let out = dir.path().join("o.jsonl");
    let o = playtable(&[
        "rollout",
        "--scene",
        scene.to_str().unwrap(),
        "--actions",
        concat!(env!("CARGO_MANIFEST_DIR"), "/examples/actions/demo.jsonl"),
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("unstable physics after control step") && e.contains("desk/"),
        "{e}"
    );
    assert!(!out.exists(), "a half-written output was left");
}

/// A reset the simulator cannot start from (an arm joint far past its limit, which made
/// rapier's solver produce NaN or panic) is refused, naming the element and the joint.
#[test]
fn a_reset_past_the_joint_limits_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let reset = dir.path().join("reset.json");
    std::fs::write(
        &reset,
        r#"{"robot_obs": [0,0,0,0,0,0,0.08,-1.2178,1.0399,2.1198,-2.3421,4.0,1.6412,0.5534,1],
            "scene_obs": [0,0,0,0,0,0, 0.05,-0.12,0.46,0,0,0, 0.2,-0.1,0.46,0,0,0, -0.1,-0.1,0.46,0,0,0]}"#,
    )
    .unwrap();
    let r = reset.to_str().unwrap();
    let actions = dir.path().join("a.jsonl");
    std::fs::write(&actions, "[0,0,0,0,0,0,1]\n").unwrap();
    for args in [
        vec![
            "rollout",
            "--reset",
            r,
            "--actions",
            actions.to_str().unwrap(),
        ],
        vec!["tasks", "explain", "--start", r, "--end", r],
    ] {
        let o = playtable(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains("element 11 (joint panda_joint5) is 4 rad, outside its limits"),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
}

/// Merge and resume check every chain result against the protocol: a `chains.jsonl` edited
/// to `completed: 7` is refused by `eval merge`, an edited progress file by a resumed run.
#[test]
fn merge_and_resume_refuse_results_that_cannot_be_true() {
    let dir = tempfile::tempdir().unwrap();
    let out = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    for k in 0..2 {
        let o = playtable(&[
            "eval",
            "--policy",
            "noop",
            "--chains",
            "2",
            "--record",
            "none",
            "--shard",
            &format!("{k}/2"),
            "--out",
            &out(&format!("s{k}")),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let chains = dir.path().join("s0/chains.jsonl");
    let text = std::fs::read_to_string(&chains).unwrap();
    assert!(text.contains(r#""completed":0"#));
    std::fs::write(
        &chains,
        text.replace(r#""completed":0"#, r#""completed":7"#),
    )
    .unwrap();
    let o = playtable(&["eval", "merge", &out("s0"), &out("s1"), "--out", &out("m")]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("cannot be a result of a playtable run: completed 7 of 5"),
        "{e}"
    );
    // Resume: the same edit in a finished run's chains.jsonl is refused on rerun.
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--chains",
        "2",
        "--record",
        "none",
        "--shard",
        "0/2",
        "--out",
        &out("s0"),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("cannot be a result of this run: completed 7 of 5"),
        "{e}"
    );
}

/// Item 10's smaller messages: a named cause for a bogus `WGPU_BACKEND`, action-file errors
/// in the file's terms (no serde internals, the file's line), start states no chain can have
/// refused when the list is read.
#[test]
fn messages_name_the_cause_in_the_users_terms() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::playtable_env(
        &["render", "--out", dir.path().join("r").to_str().unwrap()],
        &[("WGPU_BACKEND", "bogus")],
    );
    let e = common::fails_with(
        &o,
        "WGPU_BACKEND=bogus names `bogus`, which wgpu does not know",
    );
    assert!(!e.contains("apt-get"), "not a missing driver: {e}");

    let actions = dir.path().join("a.jsonl");
    let cases = [
        ("[0, 0, 0, 0, 0, 0, \"x\"]", "line 3: invalid action: the array's element 6 is \"x\": expected a number"),
        (r#"{"type": 3, "action": []}"#, "line 3: invalid action: \"type\" is 3: expected a string"),
        (r#"{"type": "joint_abs", "action": [1], "speed": 2}"#, "line 3: invalid action: unknown key `speed`"),
        ("[0, 0, 0", "line 3: invalid action: expected a JSON array of 7 numbers or {\"type\": ..., \"action\": [...]}: not valid JSON (EOF while parsing a list at column 8)"),
    ];
    for (line, want) in cases {
        std::fs::write(
            &actions,
            format!("[0, 0, 0, 0, 0, 0, 1]\n[0, 0, 0, 0, 0, 0, 1]\n{line}\n"),
        )
        .unwrap();
        let o = playtable(&[
            "rollout",
            "--actions",
            actions.to_str().unwrap(),
            "--out",
            dir.path().join("o.jsonl").to_str().unwrap(),
        ]);
        let e = common::fails_with(&o, want);
        assert!(
            !e.contains("untagged") && !e.contains("line 1 column"),
            "{e}"
        );
    }

    let state = r#"{"led": 0, "lightbulb": 0, "slider": "right", "drawer": "closed", "red_block": "stacked_top", "blue_block": "slider_right", "pink_block": "slider_left", "grasped": 0}"#;
    let file = dir.path().join("seq.json");
    std::fs::write(&file, format!(r#"[[{state}, ["open_drawer"]]]"#)).unwrap();
    let out = dir.path().join("run");
    let o = playtable(&[
        "eval",
        "--policy",
        "noop",
        "--record",
        "none",
        "--sequences",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = common::fails_with(&o, "seq.json: chain 0: red_block is `stacked_top`: a chain starts with every block at `table`, `slider_left` or `slider_right`");
    assert!(!e.contains("StackedTop"), "{e}");
}

/// `--record all` on a folder whose chains were scored without recordings records them (each
/// re-run must reproduce its score) instead of doing nothing.
#[test]
fn record_all_on_a_finished_folder_records_its_chains() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = |record: &str| {
        playtable(&[
            "eval",
            "--policy",
            "scripted",
            "--chains",
            "2",
            "--record",
            record,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    common::ok(&run("none"));
    let chains = std::fs::read(out.join("chains.jsonl")).unwrap();
    assert!(!out.join("recordings").exists());
    common::ok(&run("all"));
    for i in 0..2 {
        let rec = out.join(format!("recordings/chain_{i:04}.mcap"));
        assert!(rec.is_file(), "{} missing", rec.display());
        common::ok(&playtable(&["replay", rec.to_str().unwrap(), "--verify"]));
    }
    assert_eq!(std::fs::read(out.join("chains.jsonl")).unwrap(), chains);
}

/// A command run without `XDG_RUNTIME_DIR` makes itself a private one in the temp folder (for
/// lavapipe) and removes it when it ends, also when it fails: it leaves nothing behind.
#[test]
fn the_private_runtime_folder_is_removed_at_exit() {
    let tmp = tempfile::tempdir().unwrap();
    for args in [
        &["tasks", "list"][..],
        &["info", "--scene", "no-such-scene"][..],
        &["info", "--no-such-flag"][..],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_playtable"))
            .args(args)
            .env_remove("XDG_RUNTIME_DIR")
            .env("TMPDIR", tmp.path())
            .output()
            .unwrap();
        assert!(o.status.code().is_some(), "{args:?}: {o:?}");
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(left.is_empty(), "{args:?} left {left:?} in the temp folder");
    }
}
