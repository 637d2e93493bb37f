//! The command line, end to end: `info`, `rollout` and every bad-input path of `rollout`,
//! `chains`.

use std::path::Path;
use std::process::Command;

mod common;
use common::{ok, playtable, stderr};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

const RESET: &str = r#"{"robot_obs": [0.02586889, -0.2313129, 0.5712808, 3.09045411, -0.02908596, 1.50013585, 0.07999963, -1.21779124, 1.03987629, 2.11978254, -2.34205014, -0.87015899, 1.64119093, 0.55344928, 1.0],
 "scene_obs": [0.28, 0.22, 0, 0.088, 1, 1, -0.24085166, 0.09240447, 0.46099001, 0, 0, 1.88594101, 0.22999541, -0.11999514, 0.45999001, 0, 0, 1.48814344, 0.07034163, 0.09240447, 0.46099001, 0, 0, 1.46839869]}"#;

#[test]
fn info_lists_parts_and_cameras() {
    let o = playtable(&["info", "--scene", "D", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["scene"], "D");
    assert_eq!(v["parts"][0]["part"], "door");
    assert!((v["parts"][0]["range"][1].as_f64().unwrap() - 0.28).abs() < 1e-6);
    assert!((v["parts"][1]["range"][1].as_f64().unwrap() - 0.22).abs() < 1e-6);
    assert_eq!(v["cameras"]["static"]["width"], 200);
    assert_eq!(v["cameras"]["gripper"]["link"], "gripper_cam");
    assert_eq!(v["blocks"].as_array().unwrap().len(), 3);
    let text = playtable(&["info", "--scene", "B"]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("door    base__slide: [0.000, 0.304] m"));
}

#[test]
fn rollout_writes_one_line_per_step_and_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let reset = write(dir.path(), "reset.json", RESET);
    let actions = write(
        dir.path(),
        "actions.jsonl",
        "[1,0,0,0,0,0,1]\n[1,0,0,0,0,0,1]\n\n{\"type\":\"cartesian_abs\",\"action\":[0.1,-0.2,0.55,3.1416,0,1.5708,-1]}\n{\"type\":\"joint_rel\",\"action\":[0,0,0,0,0,0,0.01,-1]}\n{\"type\":\"joint_abs\",\"action\":[-1.2178,1.0399,2.1198,-2.3421,-0.8702,1.6412,0.5534,1]}\n",
    );
    let out1 = dir.path().join("a.jsonl");
    let out2 = dir.path().join("b.jsonl");
    for out in [&out1, &out2] {
        let o = playtable(&[
            "rollout",
            "--scene",
            "D",
            "--reset",
            &reset,
            "--actions",
            &actions,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let a = std::fs::read_to_string(&out1).unwrap();
    assert_eq!(
        a,
        std::fs::read_to_string(&out2).unwrap(),
        "two runs must be byte-identical"
    );
    let lines: Vec<serde_json::Value> = a
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["step"], i);
        assert_eq!(l["robot_obs"].as_array().unwrap().len(), 15);
        assert_eq!(l["scene_obs"].as_array().unwrap().len(), 24);
    }
    // The first relative step moves the TCP toward +x; the reset put the door left and lights on.
    let x0 = lines[0]["robot_obs"][0].as_f64().unwrap();
    assert!(x0 > 0.0259, "x after one +x step: {x0}");
    assert!((lines[0]["scene_obs"][0].as_f64().unwrap() - 0.28).abs() < 2e-3);
    assert_eq!(lines[0]["scene_obs"][5], 1.0);
    assert_eq!(lines[3]["robot_obs"][14], -1.0);
}

#[test]
fn rollout_runs_a_policy_until_its_task_is_done_and_the_actions_replay() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("policy.jsonl");
    let o = playtable(&[
        "rollout",
        "--policy",
        "scripted",
        "--task",
        "open_drawer",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("open_drawer: done after"),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Stops at the step the check passes.
    assert!(lines.len() < 360);
    assert_eq!(lines.last().unwrap()["task_done"], true);
    assert!(lines[..lines.len() - 1]
        .iter()
        .all(|l| l["task_done"] == false));
    // The executed actions, as an action file, give the same states from the same reset.
    let actions: String = lines.iter().map(|l| format!("{}\n", l["action"])).collect();
    let file = write(dir.path(), "actions.jsonl", &actions);
    let again = dir.path().join("again.jsonl");
    let o = playtable(&[
        "rollout",
        "--actions",
        &file,
        "--seed",
        "3",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (a, b) in text
        .lines()
        .zip(std::fs::read_to_string(&again).unwrap().lines())
    {
        let a: serde_json::Value = serde_json::from_str(a).unwrap();
        let b: serde_json::Value = serde_json::from_str(b).unwrap();
        assert_eq!(a["robot_obs"], b["robot_obs"]);
        assert_eq!(a["scene_obs"], b["scene_obs"]);
    }
    // The two modes exclude each other; a policy needs a task.
    let o = playtable(&["rollout", "--policy", "scripted"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--task"), "{}", stderr(&o));
    let o = playtable(&["rollout", "--policy", "scripted", "--task", "fly"]);
    assert!(
        stderr(&o).contains("--task `fly`: no such task"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn rollout_rejects_bad_input_with_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let good_actions = write(dir.path(), "ok.jsonl", "[0,0,0,0,0,0,1]\n");
    let reset = write(dir.path(), "reset.json", RESET);
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![write(dir.path(), "a1.jsonl", "[0,0,0,0,0,0,1]\n[0,0,0]\n")],
            "line 2: invalid action: `cartesian_rel` expects 7 numbers, got 3",
        ),
        (
            vec![write(dir.path(), "a2.jsonl", "[0,0,NaN,0,0,0,1]\n")],
            "line 1: invalid action: expected a JSON array",
        ),
        (
            vec![write(
                dir.path(),
                "a3.jsonl",
                "{\"type\":\"teleport\",\"action\":[1]}\n",
            )],
            "line 1: invalid action: unknown action type `teleport`",
        ),
        (vec![write(dir.path(), "a4.jsonl", "\n\n")], "no actions"),
        (
            vec![dir
                .path()
                .join("missing.jsonl")
                .to_string_lossy()
                .into_owned()],
            "cannot read action file",
        ),
    ];
    for (args, needle) in cases {
        let o = playtable(&[
            "rollout",
            "--scene",
            "D",
            "--reset",
            &reset,
            "--actions",
            &args[0],
        ]);
        assert!(!o.status.success(), "should fail: {needle}");
        let e = stderr(&o);
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
        assert!(e.contains(&args[0]), "error must name the file: {e}");
    }
    let short = write(
        dir.path(),
        "short.json",
        r#"{"robot_obs": [0, 0], "scene_obs": []}"#,
    );
    let o = playtable(&["rollout", "--reset", &short, "--actions", &good_actions]);
    assert!(
        stderr(&o).contains("robot_obs: expected 15 numbers, got 2"),
        "{}",
        stderr(&o)
    );
    let typo = write(dir.path(), "typo.json", r#"{"robot_ob": []}"#);
    let o = playtable(&["rollout", "--reset", &typo, "--actions", &good_actions]);
    assert!(
        stderr(&o).contains("typo.json: expected {\"robot_obs\""),
        "{}",
        stderr(&o)
    );
    let o = playtable(&["rollout", "--scene", "Z", "--actions", &good_actions]);
    assert!(stderr(&o).contains("unknown scene `Z`"), "{}", stderr(&o));
    // A failed run leaves no output file behind.
    let out = dir.path().join("never.jsonl");
    let o = playtable(&[
        "rollout",
        "--reset",
        &short,
        "--actions",
        &good_actions,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(!out.exists());
}

#[test]
fn scene_file_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let base = include_str!("../scenes/calvin_D.toml");
    let actions = write(dir.path(), "ok.jsonl", "[0,0,0,0,0,0,1]\n");
    let cases = [
        (
            base.replace("substeps = 4", "substeps = 0"),
            "field `physics.substeps`: expected 1..=1000, got 0",
        ),
        (
            base.replace("fov_deg = 10.0", "fov_deg = 190.0"),
            "field `cameras.static.fov_deg`",
        ),
        (
            base.replace("[physics]", "[physics]\nfrobnicate = 1"),
            "unknown field `frobnicate`",
        ),
        (
            base.replace("urdf = \"block_small.urdf\"", "urdf = \"block_tiny.urdf\""),
            "asset `block_tiny.urdf` not found",
        ),
        (
            base.replace("timestep = 0.008333333333333333", "timestep = \"fast\""),
            "scene4.toml:8:12: field `physics.timestep`: invalid type: string \"fast\", expected f32",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let path = write(dir.path(), &format!("scene{i}.toml"), text);
        let o = playtable(&["rollout", "--scene", &path, "--actions", &actions]);
        let e = stderr(&o);
        assert!(
            !o.status.success() && e.contains(needle),
            "case {i}: expected `{needle}` in: {e}"
        );
        assert!(
            e.contains(&format!("scene{i}.toml")),
            "case {i}: error must name the file: {e}"
        );
    }
    // A scene file outside the checkout still finds the bundled assets.
    let path = write(dir.path(), "copy.toml", base);
    let o = playtable(&["info", "--scene", &path]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn doctor_and_render_work_on_this_machine() {
    let o = playtable(&["doctor"]);
    assert!(o.status.success(), "doctor failed: {}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("adapter:") && out.contains("backend:") && out.contains("rendering works"),
        "{out}"
    );
    // doctor renders one state again and again, so both cameras stand still and keep their
    // fixed items' image; on GL nothing is kept.
    let keeps = if out.contains("backend:  gl") {
        "kept backgrounds: none on GL"
    } else {
        "kept backgrounds: 2 of 2 cameras stand still"
    };
    assert!(out.contains(keeps), "{out}");
    let dir = tempfile::tempdir().unwrap();
    let o = playtable(&[
        "render",
        "--scene",
        "D",
        "--seed",
        "3",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "render failed: {}", stderr(&o));
    for cam in ["static", "gripper"] {
        let rgb = image::open(dir.path().join(format!("{cam}_rgb.png"))).unwrap();
        let depth = image::open(dir.path().join(format!("{cam}_depth.png"))).unwrap();
        let want = if cam == "static" { 200 } else { 84 };
        assert_eq!((rgb.width(), rgb.height()), (want, want));
        assert!(
            matches!(depth, image::DynamicImage::ImageLuma16(_)),
            "depth preview must be 16-bit"
        );
        let npy = std::fs::read(dir.path().join(format!("{cam}_depth.npy"))).unwrap();
        assert_eq!(&npy[..6], b"\x93NUMPY");
        let hlen = u16::from_le_bytes([npy[8], npy[9]]) as usize;
        assert_eq!(npy.len(), 10 + hlen + (want * want) as usize * 4);
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("cameras.json")).unwrap())
            .unwrap();
    assert!(meta["renderer"]["adapter"]
        .as_str()
        .is_some_and(|s| !s.is_empty()));
    assert!(
        (meta["cameras"]["static"]["intrinsics"]["fx"]
            .as_f64()
            .unwrap()
            - 1143.0)
            .abs()
            < 0.5
    );
}

#[test]
fn doctor_without_an_adapter_names_the_packages_and_fails() {
    // Forcing a backend this Linux build does not have leaves wgpu with no adapter at all.
    let o = Command::new(env!("CARGO_BIN_EXE_playtable"))
        .arg("doctor")
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("no graphics adapter found")
            && e.contains("mesa-vulkan-drivers")
            && e.contains("libgl1-mesa-dri"),
        "{e}"
    );
}

#[test]
fn tasks_explain_reports_each_verdict_and_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let start = write(dir.path(), "s.json", RESET);
    // The same state with the drawer closed by 0.15 and the LED off.
    let end_text = RESET.replace(
        "[0.28, 0.22, 0, 0.088, 1, 1,",
        "[0.28, 0.07, 0, 0.088, 1, 0,",
    );
    assert_ne!(end_text, RESET);
    let end = write(dir.path(), "e.json", &end_text);
    let o = playtable(&[
        "tasks", "explain", "--scene", "D", "--start", &start, "--end", &end, "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let done: Vec<&str> = v["completed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(done, vec!["close_drawer", "turn_off_led"]);
    assert_eq!(v["tasks"].as_object().unwrap().len(), 34);
    assert!(
        v["tasks"]["open_drawer"]["reason"]
            .as_str()
            .unwrap()
            .contains("moved -0.150 < 0.12"),
        "{}",
        v["tasks"]["open_drawer"]
    );
    assert!(
        v["tasks"]["lift_blue_block_table"]["reason"]
            .as_str()
            .unwrap()
            .starts_with("dz "),
        "{}",
        v["tasks"]["lift_blue_block_table"]
    );
    let text = playtable(&["tasks", "explain", "--start", &start, "--end", &end]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("close_drawer: done"));
    let list = playtable(&["tasks", "list"]);
    assert_eq!(String::from_utf8_lossy(&list.stdout).lines().count(), 34);
}

#[test]
fn render_writes_an_overview_and_a_layout_grid() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("preview");
    let o = playtable(&[
        "render",
        "D",
        "--seed",
        "5",
        "--grid",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let overview = image::open(out.join("overview.png")).unwrap().to_rgb8();
    assert_eq!(overview.dimensions(), (480, 360));
    // Wood, blocks and floor: many colours, not an empty frame.
    let mut colours: Vec<[u8; 3]> = overview.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(colours.len() > 100, "{} colours", colours.len());
    let grid = image::open(out.join("grid.png")).unwrap().to_rgb8();
    // 3 layouts in 2 columns and 2 rows of half-size tiles.
    assert_eq!(grid.dimensions(), (480, 360));
    let tile = |k: u32| {
        image::imageops::crop_imm(&grid, (k % 2) * 240, (k / 2) * 180 + 20, 240, 160).to_image()
    };
    assert_ne!(tile(0), tile(1), "different seeds give different layouts");
    assert!(
        tile(3).pixels().all(|p| p.0 == [24, 24, 24]),
        "the fourth cell is empty"
    );
}

#[test]
fn chains_prints_each_chains_start_state() {
    let dir = tempfile::tempdir().unwrap();
    let lines = |o: String| -> Vec<serde_json::Value> {
        o.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let generated = lines(ok(&playtable(&["chains", "--chains", "3", "--json"])));
    assert_eq!(generated.len(), 3);
    for (i, c) in generated.iter().enumerate() {
        assert_eq!(c["index"], i);
        assert_eq!(c["tasks"].as_array().unwrap().len(), 5);
        assert_eq!(c["instructions"].as_array().unwrap().len(), 5);
        assert_eq!(c["robot_obs"].as_array().unwrap().len(), 15);
        assert_eq!(c["scene_obs"].as_array().unwrap().len(), 24);
    }
    // The same chains read back as a CALVIN chain list give the same start states.
    let list: Vec<serde_json::Value> = generated
        .iter()
        .map(|c| serde_json::json!([c["state"], c["tasks"]]))
        .collect();
    let seq = write(
        dir.path(),
        "seq.json",
        &serde_json::to_string(&list).unwrap(),
    );
    assert_eq!(
        lines(ok(&playtable(&["chains", "--sequences", &seq, "--json"]))),
        generated
    );
    // The first state of CALVIN's published list starts where CALVIN starts it (spec 6.5).
    let calvin = write(
        dir.path(),
        "calvin.json",
        r#"[[{"led": 1, "lightbulb": 1, "slider": "left", "drawer": "open", "red_block": "slider_left",
        "blue_block": "table", "pink_block": "slider_right", "grasped": 0}, ["rotate_blue_block_right",
        "move_slider_right", "lift_red_block_slider", "place_in_slider", "turn_off_lightbulb"]]]"#,
    );
    let c = &lines(ok(&playtable(&[
        "chains",
        "--sequences",
        &calvin,
        "--json",
    ])))[0];
    let want = playtable::sim::chains::FIRST_EVAL_SCENE_OBS;
    let got: Vec<f64> = c["scene_obs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - f64::from(w)).abs() < 1e-6,
            "scene_obs[{k}]: {g} vs CALVIN's {w}"
        );
    }
    assert_eq!(
        c["instructions"][0],
        "take the blue block and rotate it to the right"
    );
    // The text form: one line per chain.
    assert_eq!(
        ok(&playtable(&["chains", "--chains", "4"])).lines().count(),
        4
    );
    let bad = playtable(&["chains", "--sequences", "/nonexistent/seq.json"]);
    assert!(!bad.status.success() && stderr(&bad).contains("/nonexistent/seq.json"));
}

#[test]
fn bench_prints_a_table_per_stage_and_per_number_of_worlds() {
    let o = playtable(&["bench", "--steps", "3", "--render", "--worlds", "1,2"]);
    let out = ok(&o);
    for row in [
        "| physics substeps (rapier) |",
        "| task check (snapshot + open_drawer) |",
        "| render: rasterize + map (wait) |",
        "| observations, contacts, task check |",
        "| **step + both cameras** |",
        "K = 2 world(s) per submission",
        "| worlds per submission | ms per world-step |",
    ] {
        assert!(out.contains(row), "no `{row}` in:\n{out}");
    }
    // Two worlds draw twice what one does: per submission 2 x 47 056 pixels.
    assert!(out.contains("per submission 94112 pixels"), "{out}");
    let e = common::fails_with(
        &playtable(&["bench", "--steps", "2", "--render", "--worlds", "0"]),
        "at least 1",
    );
    assert!(e.contains("--worlds"), "{e}");
}
