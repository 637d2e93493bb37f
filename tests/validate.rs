//! `playtable validate`: one broken fixture per documented problem, with the message it must
//! give, and the bundled scenes valid.

use std::path::Path;

mod common;
use common::playtable;

const BASE: &str = include_str!("../scenes/calvin_D.toml");
/// The example scene with a distractor and size and distractor variation.
const SWAPPED: &str = include_str!("../scenes/swapped.toml");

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
    for s in ["A", "B", "C", "D", "swapped", "scenes/calvin_A.toml"] {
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
            BASE.replacen("timestep = 0.008333333333333333", "timestep = \"fast\"", 1),
            format!("type.toml:{ts}:12: field `physics.timestep`: invalid type: string \"fast\", expected f32"),
        ),
        (
            "camera_eye_is_target",
            BASE.replacen(
                "target = [-0.026242351159453392, -0.0302329882979393, 0.3920000493526459]",
                "target = [2.871459009488717, -2.166602199425597, 2.555159848480571]",
                1,
            ),
            "field `cameras.static.target`: expected a target at least 0.1 mm from `eye`".into(),
        ),
        (
            "camera_up_along_view",
            BASE.replacen(
                "up = [0.4041403970338857, 0.22629790978217404, 0.8862616969685161]",
                "up = [-2.897701360648170, 2.136369200627658, -2.163159799127834]",
                1,
            ),
            "field `cameras.static.up`: expected an `up` that is not along the viewing direction".into(),
        ),
        (
            "value",
            BASE.replacen("substeps = 4", "substeps = 0", 1),
            format!(
                "value.toml:{}:1: field `physics.substeps`: expected 1..=1000, got 0",
                line_of(BASE, "substeps = 4")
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
            "iterations",
            format!("{BASE}\n[robot.control]\nik_max_iterations = 5000\n"),
            format!(
                "iterations.toml:{}:1: field `robot.control.ik_max_iterations`: expected at most 1000 iterations per control step, got 5000",
                BASE.lines().count() + 3
            ),
        ),
        (
            "overshoot",
            format!("{BASE}\n[robot.control]\nspring_overshoot = 0.0\n"),
            format!(
                "overshoot.toml:{}:1: field `robot.control.spring_overshoot`: expected a factor in 0.5..=2, got 0",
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
    let distractor = line_of(SWAPPED, "position = [-0.39");
    let region = line_of(SWAPPED, "region = {");
    let swapped_cases: Vec<(&str, String, String)> = vec![
        (
            "distractor_inside",
            SWAPPED.replacen("position = [-0.39, -0.10, 0.46]", "position = [-0.39, -0.10, 0.40]", 1),
            format!("distractor_inside.toml:{distractor}:1: field `distractors[0].position`: a distractor at [-0.39, -0.1, 0.4] is inside the desk (link `base_link`)"),
        ),
        (
            "distractor_on_spot",
            SWAPPED.replacen("position = [-0.39, -0.10, 0.46]", "position = [0.13, -0.11, 0.46]", 1),
            format!("distractor_on_spot.toml:{distractor}:1: field `distractors[0].position`: a distractor at [0.13, -0.11, 0.46] overlaps the evaluation block position [0.13, -0.12, 0.46]"),
        ),
        (
            "distractor_name",
            SWAPPED.replacen("name = \"yellow\"", "name = \"red\"", 1),
            "field `distractors[0].name`: the name `red` is taken by a block or another distractor".into(),
        ),
        (
            "scale_range",
            SWAPPED.replacen("block_scale = [0.9, 1.1]", "block_scale = [0.9, 2.0]", 1),
            "field `variation.block_scale`: expected [min, max] with 0.5 <= min <= max <= 1.5, got [0.9, 2]".into(),
        ),
        (
            "block_scale",
            SWAPPED.replacen("color = [1.0, 0.0, 1.0]", "color = [1.0, 0.0, 1.0]\nscale = 1.9", 1),
            "field `blocks[2].scale`: expected a size factor in 0.5-1.5, got 1.9".into(),
        ),
        (
            "region",
            SWAPPED.replacen("max = [0.39, -0.07, 0.46]", "max = [0.39, 0.05, 0.46]", 1),
            format!("region.toml:{region}:1: field `variation.distractors.region`: a distractor drawn in this region can land inside the desk (link `base_link`)"),
        ),
        (
            "count",
            SWAPPED.replacen("count = [0, 2]", "count = [3, 12]", 1),
            "field `variation.distractors.count`: expected [min, max] with min <= max <= 8, got [3, 12]".into(),
        ),
    ];
    for (name, text, want) in cases.iter().chain(&swapped_cases) {
        assert!(
            text != BASE && text != SWAPPED,
            "{name}: the fixture must differ from the base"
        );
        let (code, err) = validate(d, &format!("{name}.toml"), text);
        assert_eq!(code, Some(1), "{name}: {err}");
        assert!(
            err.contains(want.as_str()),
            "{name}: expected `{want}` in:\n{err}"
        );
        assert!(err.contains("problem"), "{name}: {err}");
    }
    // A block too wide for the open gripper at the variation's largest size.
    std::fs::write(
        d.join("wide.urdf"),
        include_str!("../assets/block_small.urdf").replace("0.04 0.04 0.04", "0.07 0.07 0.04"),
    )
    .unwrap();
    let (code, err) = validate(
        d,
        "too_big.toml",
        &SWAPPED.replacen("urdf = \"block_small.urdf\"", "urdf = \"wide.urdf\"", 1),
    );
    assert_eq!(code, Some(1));
    assert!(
        err.contains("field `variation.block_scale`: block `blue` would be 0.077 m across its narrow side: expected less than the open gripper (0.08 m) minus 5 mm"),
        "{err}"
    );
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
    let text = BASE.replacen("substeps = 4", "substeps = 0", 1).replacen(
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

/// URDFs whose joints do not make one tree, or make a tree whose fixed root is a moving part,
/// are refused by name (rapier3d-urdf panicked on the first; the others built a desk or an arm
/// that fell apart).
#[test]
fn urdf_structure_problems_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let desk = include_str!("../assets/calvin_table_D.urdf");
    let arm = include_str!("../assets/panda_longer_finger.urdf");
    let slide = r#"<parent link="base_link"/><child link="slide_link"/>"#;
    let extra = |parent: &str, child: &str| {
        format!(
            r#"<joint name="extra" type="fixed"><parent link="{parent}"/><child link="{child}"/></joint></robot>"#
        )
    };
    let cases = [
        (
            "self_parent",
            "calvin_table_D.urdf",
            desk.replacen(slide, r#"<parent link="slide_link"/><child link="slide_link"/>"#, 1),
            "joint `base__slide`: link `slide_link` is its own parent; expected the links to form a tree",
        ),
        (
            "two_parents",
            "calvin_table_D.urdf",
            desk.replacen("</robot>", &extra("plank_link", "slide_link"), 1),
            "joints `base__slide` and `extra` both give link `slide_link` a parent; expected one parent per link",
        ),
        (
            "cycle",
            "calvin_table_D.urdf",
            desk.replacen("</robot>", &extra("slide_link", "base_link"), 1),
            "link `base_link` is its own ancestor (a kinematic loop through joint `extra`)",
        ),
        (
            "door_carries_desk",
            "calvin_table_D.urdf",
            desk.replacen(slide, r#"<parent link="slide_link"/><child link="base_link"/>"#, 1),
            "part joint `base__drawer` hangs from link `base_link`, which part joint `base__slide` moves",
        ),
        (
            "arm_turned_round",
            "panda_longer_finger.urdf",
            arm.replacen(
                r#"<parent link="panda_link0"/><child link="panda_link1"/>"#,
                r#"<parent link="panda_link1"/><child link="panda_link0"/>"#,
                1,
            ),
            "arm joint `panda_joint2` hangs from link `panda_link1`",
        ),
    ];
    for (name, asset, urdf, want) in cases {
        let original = if asset.starts_with("panda") {
            arm
        } else {
            desk
        };
        assert_ne!(
            urdf, original,
            "{name}: the fixture must differ from the asset"
        );
        let file = format!("{name}.urdf");
        std::fs::write(d.join(&file), urdf).unwrap();
        let (code, err) = validate(d, &format!("{name}.toml"), &BASE.replacen(asset, &file, 1));
        assert_eq!(code, Some(1), "{name}: {err}");
        assert!(err.contains(want), "{name}: expected `{want}` in:\n{err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

/// Bounds that keep every accepted scene cheap to check and to run.
#[test]
fn physics_and_block_counts_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = validate(
        dir.path(),
        "iterations.toml",
        &BASE.replacen("solver_iterations = 2", "solver_iterations = 100000000", 1),
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("field `physics.solver_iterations`: expected 1..=100, got 100000000"),
        "{err}"
    );
    let (code, err) = validate(
        dir.path(),
        "pgs.toml",
        &BASE.replacen("pgs_iterations = 8", "pgs_iterations = 0", 1),
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("field `physics.pgs_iterations`: expected 1..=100, got 0"),
        "{err}"
    );
    // A servo period of 0 would ask for infinitely many servo updates per physics step.
    for (name, period) in [("period0.toml", "0.0"), ("period_tiny.toml", "1e-9")] {
        let (code, err) = validate(
            dir.path(),
            name,
            &format!("{BASE}\n[robot.control]\nservo_period = {period}\n"),
        );
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains("field `robot.control.servo_period`: expected a period > 0 s"),
            "{err}"
        );
    }
    let block =
        "\n[[blocks]]\nname = \"b{i}\"\nurdf = \"block_small.urdf\"\ncolor = [0.5, 0.5, 0.5]\n";
    let many: String = (0..17)
        .map(|i| block.replace("{i}", &i.to_string()))
        .collect();
    let text = BASE.replacen(
        "\n[surfaces.table]",
        &format!("{many}\n[surfaces.table]"),
        1,
    );
    let (code, err) = validate(dir.path(), "blocks.toml", &text);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("field `blocks`: expected at most 16 [[blocks]] entries, got 20"),
        "{err}"
    );
}

/// Loading a scene does not build a world, so a layout problem is found when the world is
/// built: every command that runs the scene still refuses it, by field.
#[test]
fn a_layout_problem_stops_every_command_that_builds_the_world() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("inside.toml");
    let text = BASE.replacen(
        "base_position = [-0.34, -0.46, 0.24]",
        "base_position = [0.1, -0.1, 0.40]",
        1,
    );
    assert_ne!(text, BASE);
    std::fs::write(&path, &text).unwrap();
    let scene = path.to_str().unwrap();
    let out = dir.path().join("out.jsonl");
    let o = playtable(&[
        "rollout",
        "--scene",
        scene,
        "--actions",
        concat!(env!("CARGO_MANIFEST_DIR"), "/examples/actions/demo.jsonl"),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("field `robot.base_position`"), "{err}");
    assert!(!out.exists(), "no output from a scene that cannot run");
}
