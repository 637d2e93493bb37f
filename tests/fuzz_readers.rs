//! Every file reader takes mutated input without a panic or a hang: action files, reset files,
//! chain lists and MCAP recordings with bytes flipped, inserted, deleted and cut off, and huge
//! numbers. Each case either reads or is refused with an error; what reads is used (actions
//! stepped, resets applied, recordings verified). A fixed seed, so the suite is repeatable;
//! `PLAYTABLE_FUZZ_CASES` explores more.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use playtable::env::Env;
use playtable::record::{Recorder, RecordingMeta, Start};
use playtable::replay::Recording;
use playtable::sim::{chains, Scene, TaskTable};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

const ACTIONS: &str = include_str!("../examples/actions/demo.jsonl");
const RESET: &str = r#"{"robot_obs": [0.0409, -0.1051, 0.5161, 3.1264, -0.0329, 1.5676, 0.0798, -1.2178, 1.0399, 2.1198, -2.3421, -0.8702, 1.6412, 0.5534, 1.0],
 "scene_obs": [0.28, 0.22, 0.0, 0.088, 1.0, 1.0, -0.2409, 0.0924, 0.461, 0.0, 0.0, 1.886, 0.23, -0.12, 0.46, 0.0, 0.0, 1.4881, 0.0703, 0.0924, 0.461, 0.0, 0.0, 1.4684]}"#;
const SEQUENCES: &str = r#"[[{"led": 0, "lightbulb": 0, "slider": "right", "drawer": "closed", "red_block": "table", "blue_block": "slider_right", "pink_block": "slider_left", "grasped": 0}, ["open_drawer", "turn_on_led", "move_slider_left", "push_red_block_left", "close_drawer"]],
 [{"led": 1, "lightbulb": 1, "slider": "left", "drawer": "open", "red_block": "slider_right", "blue_block": "table", "pink_block": "slider_left", "grasped": 0}, ["turn_off_led", "close_drawer", "lift_blue_block_table", "place_in_drawer", "move_slider_right"]]]"#;

/// The longest one case may take: a hang shows as a failure, not a stuck suite.
const CASE_LIMIT: Duration = Duration::from_secs(20);

#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
    /// Replace a digit run with a huge or odd number.
    Number(usize, usize),
}

const NASTY: &[&[u8]] = &[
    b"1e308",
    b"-1e39",
    b"1e-320",
    b"99999999999999999999",
    b"-0",
    b"nan",
];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 0..NASTY.len()).prop_map(|(i, k)| Edit::Number(i, k)),
    ]
}

fn apply(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = base.to_vec();
    for e in edits {
        let n = b.len().max(1);
        match *e {
            Edit::Flip(i, x) if !b.is_empty() => b[i % n] ^= x,
            Edit::Insert(i, x) => b.insert(i % (b.len() + 1), x),
            Edit::Delete(i) if !b.is_empty() => {
                b.remove(i % n);
            }
            Edit::Truncate(i) => b.truncate(i % n),
            Edit::Number(i, k) => {
                let digits: Vec<usize> = (0..b.len()).filter(|&j| b[j].is_ascii_digit()).collect();
                if let Some(&at) = digits.get(i % digits.len().max(1)) {
                    let end = (at..b.len())
                        .find(|&j| !b[j].is_ascii_digit())
                        .unwrap_or(b.len());
                    b.splice(at..end, NASTY[k].iter().copied());
                }
            }
            _ => {}
        }
    }
    b
}

fn runner() -> TestRunner {
    let cases = std::env::var("PLAYTABLE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(32);
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

/// Runs `case` on mutated copies of `base`: no panic, each within [`CASE_LIMIT`]. `case`
/// says whether the input was read; with `some_read`, some must be (mutations that all fail
/// to parse would test only the first check), and always some refused. (A chain list's strict
/// format and a recording's CRCs refuse nearly every byte-level mutation.)
fn fuzz(base: &[u8], some_read: bool, case: impl Fn(&[u8]) -> bool) {
    let read = std::sync::atomic::AtomicUsize::new(0);
    let total = std::sync::atomic::AtomicUsize::new(0);
    runner()
        .run(&prop::collection::vec(edit(), 1..4), |edits| {
            let bytes = apply(base, &edits);
            let start = Instant::now();
            let r = catch_unwind(AssertUnwindSafe(|| case(&bytes)));
            prop_assert!(r.is_ok(), "panicked on {edits:?}");
            prop_assert!(
                start.elapsed() < CASE_LIMIT,
                "took {:?} on {edits:?}",
                start.elapsed()
            );
            total.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if r.unwrap_or(false) {
                read.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(())
        })
        .unwrap();
    let (read, total) = (read.into_inner(), total.into_inner());
    assert!(read < total, "{read} of {total} mutated inputs read");
    assert!(
        !some_read || read > 0,
        "{read} of {total} mutated inputs read"
    );
}

fn scene() -> Scene {
    Scene::load("D").unwrap()
}

#[test]
fn action_files() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    fuzz(ACTIONS.as_bytes(), true, |bytes| {
        let path = dir.path().join("a.jsonl");
        std::fs::write(&path, bytes).unwrap();
        let Ok(actions) = playtable::files::read_actions(&path) else {
            return false;
        };
        let mut env = Env::new(&scene, false).unwrap();
        for a in actions.iter().take(10) {
            env.step(a);
            if env.world.check_stable(&Default::default()).is_err() {
                break;
            }
        }
        true
    });
}

#[test]
fn reset_files() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    fuzz(RESET.as_bytes(), true, |bytes| {
        let path = dir.path().join("r.json");
        std::fs::write(&path, bytes).unwrap();
        let Ok(r) = playtable::files::read_reset(&path) else {
            return false;
        };
        let mut env = Env::new(&scene, false).unwrap();
        if env.reset(&r.robot_obs, &r.scene_obs).is_err() {
            return false;
        }
        env.step(&playtable::sim::Action::hold());
        let _ = env.world.check_stable(&Default::default());
        true
    });
}

#[test]
fn chain_lists() {
    let table = TaskTable::bundled();
    fuzz(SEQUENCES.as_bytes(), false, |bytes| {
        let text = String::from_utf8_lossy(bytes);
        let Ok(list) = chains::parse_sequences(&text, table) else {
            return false;
        };
        let world = playtable::sim::World::new(&scene()).unwrap();
        for c in &list {
            let _ = chains::reset_vectors(&world, &c.state);
        }
        true
    });
}

#[test]
fn recordings() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.mcap");
    {
        let mut env = Env::new(&scene, false).unwrap();
        env.world.reset_random(3).unwrap();
        let meta = RecordingMeta::new(
            "D",
            &scene.name,
            &scene.content_hash().unwrap(),
            Start::Random { seed: 3 },
            "fuzz",
        );
        let mut rec = Recorder::create(&good, &meta, scene.control_period()).unwrap();
        let actions = playtable::files::parse_actions(ACTIONS).unwrap();
        let mut sink = Vec::new();
        playtable::rollout::run(&mut env, &actions[..20], &mut sink, Some(&mut rec)).unwrap();
        rec.finish().unwrap();
    }
    let base = std::fs::read(&good).unwrap();
    fuzz(&base, false, |bytes| {
        let path = dir.path().join("m.mcap");
        std::fs::write(&path, bytes).unwrap();
        let Ok(rec) = Recording::open(&path) else {
            return false;
        };
        if let Ok(scene) = rec.scene(None) {
            let _ = rec.verify(&scene);
        }
        true
    });
}
