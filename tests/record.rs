//! Recordings: what goes into an MCAP file, that it replays bit for bit, that tampering is
//! caught, and that an unfinished file never passes for a recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use foxglove::schemas::{CameraCalibration, FrameTransforms, RawImage};
use foxglove::Decode;

mod common;
use common::{ok, playtable};

fn demo_actions() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/actions/demo.jsonl")
}

/// Records the 50-step demo rollout; returns the recording and the JSON-lines log.
fn record_demo(dir: &Path, scene: &str) -> (PathBuf, PathBuf) {
    let mcap = dir.join("demo.mcap");
    let log = dir.join("demo.jsonl");
    ok(&playtable(&[
        "rollout",
        "--scene",
        scene,
        "--actions",
        demo_actions().to_str().unwrap(),
        "--out",
        log.to_str().unwrap(),
        "--record",
        mcap.to_str().unwrap(),
    ]));
    (mcap, log)
}

/// Whether a protobuf schema (a FileDescriptorSet) defines `full_name` (`foxglove.RawImage`).
fn defines(schema: &[u8], full_name: &str) -> bool {
    use prost::Message;
    let set = prost_types::FileDescriptorSet::decode(schema).expect("descriptor set");
    set.file.iter().any(|f| {
        f.message_type
            .iter()
            .any(|m| format!("{}.{}", f.package(), m.name()) == full_name)
    })
}

#[test]
fn a_recorded_rollout_holds_every_message_with_its_schema() {
    let dir = tempfile::tempdir().unwrap();
    let (mcap_path, log) = record_demo(dir.path(), "D");
    let bytes = std::fs::read(&mcap_path).unwrap();
    let steps = 50u64;
    // 4 physics steps of 1/120 s (as an f32): 1/30 s.
    let period = playtable::sim::Scene::load("D").unwrap().control_period();
    let period_ns = (period * 1e9).round() as u64;
    assert_eq!(period_ns / 1000, 33_333);
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let log_lines: Vec<serde_json::Value> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let demo = playtable::files::read_actions(&demo_actions()).unwrap();
    assert_eq!(demo.len() as u64, steps);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        *counts.entry(topic.clone()).or_default() += 1;
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        match m.channel.message_encoding.as_str() {
            "protobuf" => {
                assert_eq!(schema.encoding, "protobuf");
                assert!(
                    defines(&schema.data, &schema.name),
                    "{topic}: {}",
                    schema.name
                );
            }
            "json" => {
                assert_eq!(schema.encoding, "jsonschema");
                let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
                assert_eq!(s["type"], "object", "{topic}");
            }
            e => panic!("{topic}: unexpected encoding {e}"),
        }
        // Simulated time: step t at t control periods.
        let step = m.log_time / period_ns;
        assert_eq!(m.log_time, step * period_ns, "{topic}");
        assert!(step <= steps, "{topic} at step {step}");
        match (schema.name.as_str(), topic.as_str()) {
            ("foxglove.RawImage", t) => {
                let img = RawImage::decode(&m.data[..]).unwrap();
                let (w, h) = if t.contains("static") {
                    (200, 200)
                } else {
                    (84, 84)
                };
                assert_eq!((img.width, img.height), (w, h), "{t}");
                let ts = img.timestamp.unwrap();
                assert_eq!(
                    ts.sec() as u64 * 1_000_000_000 + ts.nsec() as u64,
                    m.log_time
                );
                if t.ends_with("/rgb") {
                    assert_eq!(img.encoding, "rgb8");
                    assert_eq!(img.step, w * 3);
                    assert_eq!(img.data.len() as u32, w * h * 3);
                    assert!(img.data.iter().any(|&b| b != img.data[0]), "{t} is blank");
                } else {
                    assert_eq!(img.encoding, "32FC1");
                    assert_eq!(img.step, w * 4);
                    let depth: Vec<f32> = img
                        .data
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                    assert_eq!(depth.len() as u32, w * h);
                    assert!(depth.iter().all(|d| d.is_finite() && *d > 0.0), "{t}");
                }
                assert_eq!(
                    img.frame_id,
                    format!("camera/{}", t.split('/').nth(2).unwrap())
                );
            }
            ("foxglove.CameraCalibration", t) => {
                let c = CameraCalibration::decode(&m.data[..]).unwrap();
                let f = if t.contains("static") { 1143.0 } else { 54.7 };
                assert!((c.k[0] - f).abs() < 1.0, "{t}: fx {}", c.k[0]);
                assert_eq!(c.k[0], c.p[0]);
                assert_eq!(c.k[8], 1.0);
            }
            ("foxglove.FrameTransforms", _) => {
                let tf = FrameTransforms::decode(&m.data[..]).unwrap();
                let names: Vec<&str> = tf
                    .transforms
                    .iter()
                    .map(|t| t.child_frame_id.as_str())
                    .collect();
                for want in [
                    "robot/panda_link0",
                    "robot/panda_hand",
                    "robot/tcp",
                    "desk/drawer_link",
                    "block/red",
                    "camera/static",
                    "camera/gripper",
                ] {
                    assert!(names.contains(&want), "no {want} in {names:?}");
                }
                for t in &tf.transforms {
                    assert_eq!(t.parent_frame_id, "world");
                    let q = t.rotation.as_ref().unwrap();
                    let n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
                    assert!((n - 1.0).abs() < 1e-4, "{}", t.child_frame_id);
                }
            }
            (_, "/robot_obs") | (_, "/scene_obs") => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(v["step"].as_u64().unwrap(), step);
                let key = &topic[1..];
                let values = v["values"].as_array().unwrap();
                assert_eq!(values.len(), if key == "robot_obs" { 15 } else { 24 });
                // The log has the state after each action: step t + 1 of the recording.
                if step > 0 {
                    assert_eq!(
                        &log_lines[step as usize - 1][key],
                        &v["values"],
                        "{topic}@{step}"
                    );
                }
            }
            (_, "/action") => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                let recorded: playtable::sim::Action =
                    serde_json::from_value(v["action"].clone()).unwrap();
                assert_eq!(recorded, demo[step as usize], "action {step}");
            }
            (s, t) => panic!("unexpected channel {t} ({s})"),
        }
    }
    for t in [
        "/robot_obs",
        "/scene_obs",
        "/tf",
        "/camera/static/rgb",
        "/camera/static/depth",
        "/camera/static/calibration",
        "/camera/gripper/rgb",
        "/camera/gripper/depth",
        "/camera/gripper/calibration",
    ] {
        assert_eq!(counts.get(t), Some(&(steps + 1)), "{t}: {counts:?}");
    }
    assert_eq!(counts.get("/action"), Some(&steps));
    // The metadata says how to replay it.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let idx = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "playtable")
        .unwrap();
    let meta = mcap::read::metadata(&bytes, idx).unwrap();
    let m: serde_json::Value = serde_json::from_str(&meta.metadata["meta"]).unwrap();
    assert_eq!(m["scene"], "D");
    assert_eq!(m["start"]["random"]["seed"], 0);
    assert!(m["renderer"].as_str().is_some());
    assert_eq!(
        meta.metadata["scene_hash"],
        m["scene_hash"].as_str().unwrap()
    );
}

/// Rewrites a recording, changing the messages `edit` returns new data for.
fn rewrite(src: &Path, dst: &Path, edit: impl Fn(&str, u64, &[u8]) -> Option<Vec<u8>>) {
    let bytes = std::fs::read(src).unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(dst).unwrap())).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    for idx in &summary.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(&bytes, idx).unwrap())
            .unwrap();
    }
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let mut m = m.unwrap();
        if let Some(data) = edit(&m.channel.topic, m.log_time, &m.data) {
            m.data = data.into();
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn verify_passes_on_a_fresh_recording_and_names_the_step_of_a_tampered_one() {
    let dir = tempfile::tempdir().unwrap();
    let (mcap_path, _) = record_demo(dir.path(), "D");
    let path = mcap_path.to_str().unwrap();
    let out = ok(&playtable(&["replay", path, "--verify"]));
    assert!(out.contains("50 steps replayed"), "{out}");

    // The action of step 21 nudged by 0.01: the state of step 22 is the first to differ.
    let tampered = dir.path().join("action.mcap");
    rewrite(&mcap_path, &tampered, |topic, _, data| {
        if topic != "/action" {
            return None;
        }
        let mut v: serde_json::Value = serde_json::from_slice(data).unwrap();
        if v["step"] != 21 {
            return None;
        }
        let x = v["action"]["CartesianRel"][0].as_f64().unwrap();
        v["action"]["CartesianRel"][0] = serde_json::json!(x + 0.01);
        Some(serde_json::to_vec(&v).unwrap())
    });
    let o = playtable(&["replay", tampered.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("diverges at step 22: robot_obs["), "{err}");

    // A recorded state edited in its last bit: found at that step.
    let edited = dir.path().join("state.mcap");
    rewrite(&mcap_path, &edited, |topic, _, data| {
        if topic != "/scene_obs" {
            return None;
        }
        let mut v: serde_json::Value = serde_json::from_slice(data).unwrap();
        if v["step"] != 7 {
            return None;
        }
        let x = v["values"][6].as_f64().unwrap() as f32;
        v["values"][6] = serde_json::json!(f32::from_bits(x.to_bits() ^ 1));
        Some(serde_json::to_vec(&v).unwrap())
    });
    let o = playtable(&["replay", edited.to_str().unwrap(), "--verify", "--json"]);
    assert_eq!(o.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["divergence"]["step"], 7);
    assert_eq!(v["divergence"]["what"], "scene_obs");
    assert_eq!(v["divergence"]["index"], 6);
}

#[test]
fn a_changed_scene_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("my_d.toml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/calvin_D.toml"))
            .unwrap();
    std::fs::write(&scene, &text).unwrap();
    let (mcap_path, _) = record_demo(dir.path(), scene.to_str().unwrap());
    let path = mcap_path.to_str().unwrap();
    ok(&playtable(&["replay", path, "--verify"]));
    std::fs::write(
        &scene,
        text.replacen("description = \"", "description = \"edited ", 1),
    )
    .unwrap();
    let o = playtable(&["replay", path, "--verify"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("has changed since the recording"), "{err}");
}

#[test]
fn an_unfinished_recording_never_passes_for_a_complete_one() {
    use playtable::record::{partial_path, Recorder, RecordingMeta, Start};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    let scene = playtable::sim::Scene::load("D").unwrap();
    let world = playtable::sim::World::new(&scene).unwrap();
    let meta = RecordingMeta {
        scene: "D".into(),
        scene_name: "D".into(),
        scene_hash: scene.content_hash().unwrap(),
        seed: 0,
        start: Start::Random { seed: 0 },
        chain: None,
        policy: "test".into(),
        playtable_version: "test".into(),
        renderer: None,
        variation_seed: None,
    };
    let mut rec = Recorder::create(&path, &meta, scene.control_period()).unwrap();
    rec.observation(0, &world, &[]).unwrap();
    assert!(partial_path(&path).exists());
    assert!(!path.exists(), "the final name appears only when finished");
    drop(rec); // as on an error or a panic
    assert!(!partial_path(&path).exists() && !path.exists());

    // A file cut short (a kill during the final write, a full disk) is refused.
    let (full, _) = record_demo(dir.path(), "D");
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("half.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    for cmd in ["inspect", "replay"] {
        let mut args = vec![cmd, cut.to_str().unwrap()];
        if cmd == "replay" {
            args.push("--verify");
        }
        let o = playtable(&args);
        assert_eq!(o.status.code(), Some(1), "{cmd}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("half.mcap: not a playtable recording"),
            "{err}"
        );
    }
}

#[test]
fn eval_recordings_replay_continue_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = out.to_str().unwrap();
    ok(&playtable(&[
        "eval", "--policy", "scripted", "--chains", "2", "--record", "all", "--out", o,
    ]));
    let chains: Vec<serde_json::Value> = std::fs::read_to_string(out.join("chains.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for c in &chains {
        let i = c["index"].as_u64().unwrap() as usize;
        let file = out.join(format!("recordings/chain_{i:04}.mcap"));
        let f = file.to_str().unwrap();
        ok(&playtable(&["replay", f, "--verify"]));
        let info: serde_json::Value =
            serde_json::from_str(&ok(&playtable(&["inspect", f, "--json"]))).unwrap();
        let steps: Vec<u64> = c["steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap())
            .collect();
        let subtasks = info["subtasks"].as_array().unwrap();
        assert_eq!(subtasks.len(), steps.len());
        for (s, n) in subtasks.iter().zip(&steps) {
            assert_eq!(s["steps"].as_u64().unwrap(), *n);
        }
        assert_eq!(info["meta"]["chain"]["index"], i);
        // Continue the last attempted subtask from its start with the same policy: the
        // chain ends as recorded.
        let last_start: u64 = steps[..steps.len() - 1].iter().sum();
        let r: serde_json::Value = serde_json::from_str(&ok(&playtable(&[
            "replay",
            f,
            "--from",
            &last_start.to_string(),
            "--policy",
            "scripted",
            "--json",
        ])))
        .unwrap();
        assert_eq!(&r["result"], c, "chain {i}");
    }
    // A person's view: labelled frames and a GIF.
    let file = out.join("recordings/chain_0000.mcap");
    let frames = dir.path().join("frames");
    let gif = dir.path().join("chain.gif");
    ok(&playtable(&[
        "export",
        file.to_str().unwrap(),
        "--every",
        "40",
        "--frames",
        frames.to_str().unwrap(),
        "--gif",
        gif.to_str().unwrap(),
    ]));
    let total: u64 = chains[0]["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .sum();
    let n = (total / 40 + 1) as usize;
    assert_eq!(std::fs::read_dir(&frames).unwrap().count(), n);
    let first = image::open(frames.join("frame_00000.png"))
        .unwrap()
        .to_rgb8();
    assert!(first.width() >= 200 + 84 && first.height() > 200);
    use image::AnimationDecoder;
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(&gif).unwrap(),
    ))
    .unwrap();
    assert_eq!(decoder.into_frames().count(), n);
}

#[test]
fn failure_recordings_are_limited_and_resume_redoes_a_cut_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = out.to_str().unwrap();
    let args = [
        "eval",
        "--policy",
        "noop",
        "--chains",
        "3",
        "--record",
        "failures",
        "--max-recordings",
        "2",
        "--out",
        o,
    ];
    ok(&playtable(&args));
    let mut names: Vec<String> = std::fs::read_dir(out.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    // noop fails every chain: the first two by index are recorded.
    assert_eq!(names, ["chain_0000.mcap", "chain_0001.mcap"]);
    // A run interrupted while recording leaves a partial file and a missing recording.
    let second = out.join("recordings/chain_0001.mcap");
    let partial = out.join("recordings/.chain_0001.mcap.partial");
    std::fs::rename(&second, &partial).unwrap();
    ok(&playtable(&args));
    assert!(!partial.exists());
    ok(&playtable(&[
        "replay",
        second.to_str().unwrap(),
        "--verify",
    ]));
}

#[test]
fn without_a_renderer_eval_still_scores_and_says_failures_are_not_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = |record: &str| {
        Command::new(env!("CARGO_BIN_EXE_playtable"))
            .args([
                "eval", "--policy", "noop", "--chains", "1", "--record", record,
            ])
            .arg("--out")
            .arg(&out)
            // No such adapter on Linux: as on a machine without Mesa.
            .env("WGPU_BACKEND", "metal")
            .output()
            .unwrap()
    };
    let o = run("failures");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: failed chains are not recorded"),
        "{err}"
    );
    assert!(out.join("results.json").exists());
    assert!(!out.join("recordings/chain_0000.mcap").exists());
    // Asking for every chain to be recorded cannot be done: an error.
    std::fs::remove_dir_all(&out).unwrap();
    let o = run("all");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no renderer"));
}

#[test]
fn varied_chains_look_different_are_reproducible_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, vary: bool, jobs: &str| {
        let out = dir.path().join(name);
        let mut args = vec![
            "eval", "--policy", "scripted", "--chains", "2", "--record", "all", "--jobs", jobs,
        ];
        if vary {
            args.push("--vary");
        }
        args.extend(["--out", out.to_str().unwrap()]);
        ok(&playtable(&args));
        out
    };
    let (plain, varied) = (run("plain", false, "2"), run("varied", true, "2"));
    let again = run("again", true, "1");
    let lines = |d: &Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(d.join("chains.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    // The same chains are asked for; D's variation changes block sizes and may add a
    // distractor, so the steps (and where a chain ends) may differ from the plain run, but not
    // between varied runs. A chain lists the instructions of the subtasks it reached.
    for (p, v) in lines(&plain).iter().zip(lines(&varied)) {
        for k in ["index", "state", "tasks"] {
            assert_eq!(p[k], v[k], "{k}");
        }
        let (a, b) = (
            p["instructions"].as_array().unwrap(),
            v["instructions"].as_array().unwrap(),
        );
        let n = a.len().min(b.len());
        assert!(n > 0, "both runs reach the first subtask");
        assert_eq!(a[..n], b[..n], "instructions");
    }
    assert_eq!(
        std::fs::read(varied.join("chains.jsonl")).unwrap(),
        std::fs::read(again.join("chains.jsonl")).unwrap(),
        "a varied evaluation is reproducible, for any --jobs"
    );
    let first_image = |dir: &Path, chain: usize| {
        let rec = playtable::replay::Recording::open(
            &dir.join(format!("recordings/chain_{chain:04}.mcap")),
        )
        .unwrap();
        rec.images("static").unwrap().remove(0).2
    };
    assert_ne!(
        first_image(&plain, 0),
        first_image(&varied, 0),
        "variation changes the pixels"
    );
    assert_ne!(
        first_image(&varied, 0),
        first_image(&varied, 1),
        "each chain has its own draw"
    );
    let f = varied.join("recordings/chain_0001.mcap");
    let info: serde_json::Value =
        serde_json::from_str(&ok(&playtable(&["inspect", f.to_str().unwrap(), "--json"]))).unwrap();
    assert!(info["meta"]["variation_seed"].as_u64().is_some());
    ok(&playtable(&["replay", f.to_str().unwrap(), "--verify"]));
    // A scene without [variation] cannot be varied.
    let o = playtable(&[
        "eval",
        "--scene",
        "A",
        "--policy",
        "noop",
        "--chains",
        "1",
        "--vary",
        "--out",
        dir.path().join("a").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("declares no [variation]"));
}
