//! `playtable validate`: one broken fixture per documented problem, with the message it must
//! give, and the bundled scenes valid.

use std::path::Path;
use std::process::{Command, Output};

const BASE: &str = include_str!("../scenes/calvin_D.toml");

fn playtable(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_playtable"))
        .args(args)
        .output()
        .expect("run playtable")
}

/// Writes the fixture `name` and validates it; returns (exit code, stderr).
fn validate(dir: &Path, name: &str, text: &str) -> (Option<i32>, String) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let o = playtable(&["validate", path.to_str().unwrap()]);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

#[test]
fn the_bundled_scenes_are_valid() {
    for s in ["A", "B", "C", "D", "scenes/calvin_A.toml"] {
        let o = playtable(&["validate", s, "--json"]);
        assert!(
            o.status.success(),
            "{s}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["valid"], true);
        assert_eq!(v["problems"].as_array().unwrap().len(), 0);
    }
}

#[test]
fn every_documented_problem_is_found_and_located() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ts = line_of(BASE, "timestep =");
    let eval_table = line_of(BASE, "table = [[");
    let base_pos = line_of(BASE, "base_position");
    let cases: Vec<(&str, String, String)> = vec![
        (
            "syntax",
            BASE.replacen("[physics]", "[physics", 1),
            "syntax.toml:".to_string() + &format!("{}:", line_of(BASE, "[physics]")),
        ),
        (
            "unknown",
            BASE.replacen("[physics]", "[physics]\nfrobnicate = 1", 1),
            format!(
                "unknown.toml:{}:1: field `physics.frobnicate`: unknown field `frobnicate`, expected one of",
                line_of(BASE, "[physics]") + 1
            ),
        ),
        (
            "missing",
            BASE.replacen("name = \"D\"", "", 1),
            "missing.toml: field `name`: missing field `name`".into(),
        ),
        (
            "type",
            BASE.replacen("timestep = 0.004166666666666667", "timestep = \"fast\"", 1),
            format!("type.toml:{ts}:12: field `physics.timestep`: invalid type: string \"fast\", expected f32"),
        ),
        (
            "value",
            BASE.replacen("substeps = 8", "substeps = 0", 1),
            format!(
                "value.toml:{}:1: field `physics.substeps`: expected 1..=1000, got 0",
                line_of(BASE, "substeps = 8")
            ),
        ),
        (
            "camera",
            BASE.replacen("fov_deg = 10.0", "fov_deg = 190.0", 1),
            format!(
                "camera.toml:{}:1: field `cameras.static.fov_deg`: expected degrees in (0, 180), got 190",
                line_of(BASE, "fov_deg = 10.0")
            ),
        ),
        (
            "asset",
            BASE.replacen("urdf = \"block_small.urdf\"", "urdf = \"block_tiny.urdf\"", 1),
            "asset.toml:".to_string() + &format!("{}:1: field `blocks[1].urdf`: asset `block_tiny.urdf` not found", line_of(BASE, "block_small.urdf")),
        ),
        (
            "joint",
            format!("{BASE}\n[desk.parts]\ndrawer_joint = \"drawer_jont\"\n"),
            format!(
                "joint.toml:{}:1: field `desk.parts.drawer_joint`: no joint named `drawer_jont` in calvin_table_D.urdf (it has: ",
                BASE.lines().count() + 3
            ),
        ),
        (
            "inside",
            BASE.replacen("table = [[0.0500000896, -0.120000177, 0.459990009]", "table = [[0.05, -0.12, 0.30]", 1),
            format!("inside.toml:{eval_table}:1: field `eval.table[0]`: a block at [0.05, -0.12, 0.3] is inside the desk (link `base_link`)"),
        ),
        (
            "overlap",
            BASE.replacen(
                "[0.229995412, -0.11999514, 0.45999001]",
                "[0.06, -0.12, 0.46]",
                1,
            ),
            format!("overlap.toml:{eval_table}:1: field `eval.table[1]`: a block at [0.06, -0.12, 0.46] overlaps the block at `eval.table[0]`"),
        ),
        (
            "robot",
            BASE.replacen("base_position = [-0.34, -0.46, 0.24]", "base_position = [0.0, 0.0, 0.3]", 1),
            format!("robot.toml:{base_pos}:1: field `robot.base_position`: with the base at [0.0, 0.0, 0.3] the robot's"),
        ),
    ];
    for (name, text, want) in &cases {
        assert_ne!(text, BASE, "{name}: the fixture must differ from the base");
        let (code, err) = validate(d, &format!("{name}.toml"), text);
        assert_eq!(code, Some(1), "{name}: {err}");
        assert!(
            err.contains(want.as_str()),
            "{name}: expected `{want}` in:\n{err}"
        );
        assert!(err.contains("problem"), "{name}: {err}");
    }
    // A URDF that does not parse is named, with the field that names it.
    std::fs::write(
        d.join("broken.urdf"),
        include_str!("../assets/block_small.urdf").replace("</robot>", ""),
    )
    .unwrap();
    let (code, err) = validate(
        d,
        "urdf.toml",
        &BASE.replacen("block_small.urdf", "broken.urdf", 1),
    );
    assert_eq!(code, Some(1));
    assert!(err.contains("broken.urdf: (named by `blocks["), "{err}");
    assert!(err.contains("cannot parse URDF"), "{err}");
}

#[test]
fn all_problems_are_reported_not_just_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let text = BASE.replacen("substeps = 8", "substeps = 0", 1).replacen(
        "fov_deg = 10.0",
        "fov_deg = 190.0",
        1,
    );
    let (code, err) = validate(dir.path(), "two.toml", &text);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("physics.substeps") && err.contains("cameras.static.fov_deg"),
        "{err}"
    );
    assert!(err.contains("2 problems found"), "{err}");
    // Structural problems in several sections, too.
    let text = BASE
        .replacen("[physics]", "[physics]\nfrobnicate = 1", 1)
        .replacen("[desk]", "[desk]\nwobble = 2", 1);
    let (_, err) = validate(dir.path(), "sections.toml", &text);
    assert!(
        err.contains("physics.frobnicate") && err.contains("desk.wobble"),
        "{err}"
    );
    // Other commands refuse the same scene with the same messages.
    let path = dir.path().join("two.toml");
    let o = playtable(&["info", "--scene", path.to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("physics.substeps") && e.contains("fov_deg"),
        "{e}"
    );
}
