//! Nothing a user writes in a scene or URDF file may crash playtable: mutated copies of the
//! bundled files either load or are refused with an error, and what loads can be stepped.
//! The cases found by exploring other seeds are kept below as regression tests.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use playtable_sim::scene::SceneSource;
use playtable_sim::{Action, Scene, World};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

const SCENE: &str = include_str!("../../scenes/calvin_D.toml");
const DESK: &str = include_str!("../../assets/calvin_table_D.urdf");

/// Values that break naive code: zero, negative, huge, tiny, non-finite, wrong type.
const NASTY: &[&str] = &[
    "0", "-1", "1e30", "-1e30", "1e-30", "nan", "inf", "-inf", "\"x\"", "[]", "true", "3",
];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// Replace the n-th number in the text.
    Number(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (any::<usize>(), 0..NASTY.len()).prop_map(|(a, b)| Mutation::Number(a, b)),
    ]
}

fn mutate(text: &str, muts: &[Mutation], xml: bool) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for m in muts {
        let n = lines.len().max(1);
        match m {
            Mutation::DeleteLine(i) => {
                lines.remove(i % n);
            }
            Mutation::DuplicateLine(i) => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Mutation::SwapLines(a, b) => lines.swap(a % n, b % n),
            Mutation::Number(i, v) => {
                let joined = lines.join("\n");
                let spans: Vec<(usize, usize)> = number_spans(&joined);
                if spans.is_empty() {
                    continue;
                }
                let (s, e) = spans[i % spans.len()];
                let value = if xml {
                    NASTY[*v].trim_matches('"').replace("[]", "")
                } else {
                    NASTY[*v].to_string()
                };
                let out = format!("{}{}{}", &joined[..s], value, &joined[e..]);
                lines = out.lines().map(String::from).collect();
            }
        }
    }
    lines.join("\n")
}

fn number_spans(t: &str) -> Vec<(usize, usize)> {
    let b = t.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || (b[i] == b'-' && b.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+'))
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Loads a scene from `dir` and, if it loads, builds its world and steps it: nothing may
/// panic. Returns whether it loaded.
fn exercise(dir: &Path, scene_text: &str) -> Result<bool, String> {
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene_text).unwrap();
    let r = catch_unwind(AssertUnwindSafe(|| {
        let Ok(scene) = Scene::parse(scene_text, SceneSource::File(path.clone()), "") else {
            return false;
        };
        let Ok(mut world) = World::new(&scene) else {
            return true;
        };
        let _ = world.reset_random(1);
        for i in 0..3 {
            world.step(&Action::CartesianRel([
                0.3,
                -0.2,
                0.1,
                0.0,
                0.0,
                0.1,
                if i == 1 { -1.0 } else { 1.0 },
            ]));
        }
        let _ = world.snapshot();
        true
    }));
    r.map_err(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

fn runner(cases: u32) -> TestRunner {
    let seed = std::env::var("PLAYTABLE_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .unwrap_or(7);
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let cases = std::env::var("PLAYTABLE_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(cases);
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &bytes),
    )
}

#[test]
fn mutated_scene_files_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let loaded = std::cell::Cell::new(0u32);
    runner(48)
        .run(&proptest::collection::vec(mutation(), 1..4), |muts| {
            let text = mutate(SCENE, &muts, false);
            match exercise(dir.path(), &text) {
                Ok(ok) => {
                    loaded.set(loaded.get() + ok as u32);
                    Ok(())
                }
                Err(panic) => Err(TestCaseError::fail(format!(
                    "panic `{panic}` on mutations {muts:?}"
                ))),
            }
        })
        .unwrap();
    assert!(
        loaded.get() > 0,
        "some mutations must leave a loadable scene, or the test tests nothing"
    );
}

#[test]
fn mutated_desk_urdfs_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let scene = SCENE.replacen("calvin_table_D.urdf", "desk.urdf", 1);
    runner(48)
        .run(&proptest::collection::vec(mutation(), 1..3), |muts| {
            std::fs::write(dir.path().join("desk.urdf"), mutate(DESK, &muts, true)).unwrap();
            exercise(dir.path(), &scene).map(|_| ()).map_err(|panic| {
                TestCaseError::fail(format!("panic `{panic}` on URDF mutations {muts:?}"))
            })
        })
        .unwrap();
}

/// Writes `desk.urdf` next to a scene that uses it and loads the scene: the error text.
fn load_with_desk(urdf: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("desk.urdf"), urdf).unwrap();
    let scene = SCENE.replacen("calvin_table_D.urdf", "desk.urdf", 1);
    let path = dir.path().join("scene.toml");
    let r = catch_unwind(AssertUnwindSafe(|| {
        Scene::parse(&scene, SceneSource::File(path.clone()), "").map(|_| ())
    }));
    match r {
        Ok(Ok(())) => panic!("the broken desk was accepted"),
        Ok(Err(e)) => e.to_string(),
        Err(_) => panic!("loading the broken desk panicked"),
    }
}

// Cases the fuzzer found (each used to panic inside the physics), kept as regression tests.

#[test]
fn regression_huge_neutral_joint() {
    let text = SCENE.replacen("neutral_joints = [-1.21779206", "neutral_joints = [1e30", 1);
    assert_ne!(text, SCENE);
    let e = Scene::parse(&text, SceneSource::Bundled, "calvin_D.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("field `robot.neutral_joints[0]`: expected radians within ±10, got 1000000000000000000000000000000"), "{e}");
}

#[test]
fn regression_nan_in_a_urdf_number() {
    let urdf = DESK.replacen(
        r#"<origin xyz="0.3 0.0609 0.4949""#,
        r#"<origin xyz="nan 0.0609 0.4949""#,
        1,
    );
    assert_ne!(urdf, DESK);
    let e = load_with_desk(&urdf);
    assert!(
        e.contains("joint `base__switch` origin xyz: expected numbers within ±100, got NaN"),
        "{e}"
    );
}

#[test]
fn regression_joint_to_a_missing_link_and_huge_origin() {
    let e = load_with_desk(&DESK.replacen(
        r#"<child link="switch_link"/>"#,
        r#"<child link="nowhere"/>"#,
        1,
    ));
    assert!(
        e.contains("joint `base__switch`: child link `nowhere` is not a link of this file"),
        "{e}"
    );
    let urdf = DESK.replacen(
        r#"<origin xyz="0.3 0.0609 0.4949""#,
        r#"<origin xyz="1e30 0.0609 0.4949""#,
        1,
    );
    assert_ne!(
        urdf, DESK,
        "the switch joint's origin is not where the test expects it"
    );
    let e = load_with_desk(&urdf);
    assert!(e.contains("joint `base__switch` origin xyz"), "{e}");
}

#[test]
fn regression_prismatic_joint_without_limit() {
    let urdf = DESK.replacen(
        r#"<limit lower="0" upper="0.088" effort="4" velocity="1"/>"#,
        "",
        1,
    );
    assert_ne!(urdf, DESK);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("desk.urdf"), &urdf).unwrap();
    // Loads or is refused, but never panics.
    assert!(exercise(
        dir.path(),
        &SCENE.replacen("calvin_table_D.urdf", "desk.urdf", 1)
    )
    .is_ok());
}
