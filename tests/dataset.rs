//! `playtable dataset`: CALVIN-format files, bit-exact replay of the recorded relative
//! actions, language windows the task checks confirm, determinism across workers and
//! reruns, resume, and a refused folder.

mod common;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use playtable::dataset::calvin::{finish, CalvinOptions, CalvinWriter};
use playtable::dataset::{read_summary, FrameOptions};
use playtable::env::Env;
use playtable::eval::{chain_start, EvalError, Evaluator, Observer, Progress};
use playtable::sim::{chains, Action, Scene, TaskTable, Verdict};

const CHAINS: usize = 2;

fn options() -> CalvinOptions {
    CalvinOptions {
        validation: 1,
        frames: FrameOptions::default(),
    }
}

/// Generates a dataset of `CHAINS` chains into `dir` with `jobs` workers of `worlds` worlds.
fn generate(
    dir: &Path,
    jobs: usize,
    worlds: usize,
    observer: Option<&dyn Observer>,
) -> Result<(), EvalError> {
    let writer = CalvinWriter::new(dir, 0, options());
    let mut ev = Evaluator::new(Scene::load("D").unwrap(), "D")
        .named("scripted-rel")
        .chains(CHAINS)
        .jobs(jobs)
        .worlds(worlds)
        .out(dir)
        .writer(&writer);
    if let Some(o) = observer {
        ev = ev.observer(o);
    }
    ev.run()?;
    finish(dir, "D", CHAINS, &options(), None)?;
    Ok(())
}

/// The dataset every test reads (generated once per test binary, with one worker). It lives
/// in cargo's per-target scratch folder and is regenerated on each run: a static is never
/// dropped, so a temporary folder would be left behind in /tmp (230 MB per run).
fn dataset() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dataset-shared");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        std::fs::create_dir_all(&dir).unwrap();
        generate(&dir, 1, 1, None).unwrap();
        dir
    })
}

/// Every file under `dir` (but the run's lock and timing files) with an FNV hash of its bytes.
fn hashes(dir: &Path) -> BTreeMap<PathBuf, u64> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                stack.push(p);
            } else if !["results.json", ".lock", "chains.progress.jsonl"].contains(&name.as_str()) {
                let bytes = std::fs::read(&p).unwrap();
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    playtable::sim::hash::fnv1a(&bytes),
                );
            }
        }
    }
    out
}

/// One array of an `.npz`: its shape and little-endian bytes.
fn npz_array(path: &Path, key: &str) -> (Vec<usize>, Vec<u8>) {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut entry = zip.by_name(&format!("{key}.npy")).unwrap();
    let mut bytes = Vec::new();
    entry.read_to_end(&mut bytes).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = String::from_utf8(bytes[10..10 + len].to_vec()).unwrap();
    let shape_text = header.split("'shape': (").nth(1).unwrap();
    let shape = shape_text[..shape_text.find(')').unwrap()]
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect();
    (shape, bytes[10 + len..].to_vec())
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Where chain `index`'s frames went: (split folder, first frame), from the summaries.
fn chain_frames(dir: &Path, index: usize) -> (PathBuf, u64, u64) {
    let (split, first) = if index + options().validation >= CHAINS {
        let before: u64 = (CHAINS - options().validation..index)
            .map(|i| read_summary(&dir.join("chains"), i).unwrap().frames)
            .sum();
        ("validation", before)
    } else {
        let before: u64 = (0..index)
            .map(|i| read_summary(&dir.join("chains"), i).unwrap().frames)
            .sum();
        ("training", before)
    };
    let n = read_summary(&dir.join("chains"), index).unwrap().frames;
    (dir.join(split), first, n)
}

#[test]
fn frames_hold_calvins_keys_shapes_and_ranges() {
    let dir = dataset();
    let (split, first, n) = chain_frames(dir, 0);
    assert!(n > 100, "{n} frames");
    for k in [first, first + n / 2, first + n - 1] {
        let path = split.join(format!("episode_{k:07}.npz"));
        for (key, shape) in [
            ("actions", vec![7]),
            ("rel_actions", vec![7]),
            ("robot_obs", vec![15]),
            ("scene_obs", vec![24]),
            ("rgb_static", vec![200, 200, 3]),
            ("rgb_gripper", vec![84, 84, 3]),
            ("depth_static", vec![200, 200]),
            ("depth_gripper", vec![84, 84]),
        ] {
            assert_eq!(
                npz_array(&path, key).0,
                shape,
                "{key} of {}",
                path.display()
            );
        }
        let rel = f32s(&npz_array(&path, "rel_actions").1);
        assert!(rel.iter().all(|v| (-1.0..=1.0).contains(v)), "{rel:?}");
        assert!(rel[6] == 1.0 || rel[6] == -1.0);
    }
    // The folder carries the task table its labels use, in the runtime's order.
    let text = std::fs::read_to_string(dir.join("tasks.json")).unwrap();
    let tasks: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    let names: Vec<&str> = tasks.iter().map(|t| t["name"].as_str().unwrap()).collect();
    let table: Vec<&str> = playtable::sim::TaskTable::bundled()
        .tasks
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(names, table);
}

/// Replaying a chain's `rel_actions` from its start state gives every frame's state bit for
/// bit, each frame's `actions` is the next frame's measured pose, and every language window
/// of the chain is confirmed by its task's check between the window's first and last frame.
#[test]
fn rel_actions_replay_bit_for_bit_and_windows_are_true() {
    let dir = dataset();
    let table = TaskTable::bundled();
    let chain = &chains::generate(table, CHAINS, 0)[0];
    let (split, first, n) = chain_frames(dir, 0);
    let scene = Scene::load("D").unwrap();
    let mut env = Env::new(&scene, false).unwrap();
    let (r, s) = chain_start(&env.world, chain).unwrap();
    env.reset(&r, &s).unwrap();
    let mut snapshots = Vec::new();
    let mut last_actions: Option<Vec<f32>> = None;
    for k in 0..n {
        let path = split.join(format!("episode_{:07}.npz", first + k));
        let robot = f32s(&npz_array(&path, "robot_obs").1);
        let scene_obs = f32s(&npz_array(&path, "scene_obs").1);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&robot),
            bits(&env.world.robot_obs()),
            "robot_obs of frame {k}"
        );
        assert_eq!(
            bits(&scene_obs),
            bits(&env.world.scene_obs()),
            "scene_obs of frame {k}"
        );
        if let Some(a) = &last_actions {
            assert_eq!(
                bits(&a[..6]),
                bits(&robot[..6]),
                "actions of frame {}",
                k - 1
            );
        }
        snapshots.push(env.world.snapshot());
        let rel: [f32; 7] = f32s(&npz_array(&path, "rel_actions").1).try_into().unwrap();
        last_actions = Some(f32s(&npz_array(&path, "actions").1));
        env.step(&Action::CartesianRel(rel));
    }
    // The last frame's `actions` is the state after its (executed) action.
    let last = last_actions.unwrap();
    let now = env.world.robot_obs();
    assert_eq!(last[..6], now[..6]);
    snapshots.push(env.world.snapshot());
    let summary = read_summary(&dir.join("chains"), 0).unwrap();
    assert_eq!(
        summary.labels.len(),
        summary.attempts.iter().filter(|a| a.done).count()
    );
    assert!(!summary.labels.is_empty());
    for l in &summary.labels {
        let task = table.get(&l.task).unwrap();
        assert!(l.start < l.end, "{l:?}");
        let v = task
            .check
            .evaluate(&snapshots[l.start as usize], &snapshots[l.end as usize])
            .unwrap();
        assert_eq!(v, Verdict::Done, "window {l:?}");
        assert!(
            task.variants.contains(&l.ann),
            "{} is no variant of {}",
            l.ann,
            l.task
        );
    }
}

#[test]
fn the_same_dataset_for_any_number_of_workers_and_worlds_per_worker() {
    let two = tempfile::tempdir().unwrap();
    generate(two.path(), 2, 1, None).unwrap();
    assert_eq!(hashes(dataset()), hashes(two.path()), "--jobs 2");
    // Both chains' worlds on one worker, their cameras rendered in one submission.
    let batched = tempfile::tempdir().unwrap();
    generate(batched.path(), 1, 2, None).unwrap();
    assert_eq!(hashes(dataset()), hashes(batched.path()), "--worlds 2");
}

/// Stops the run after its first chain.
struct StopAfterOne(std::sync::atomic::AtomicBool);

impl Observer for StopAfterOne {
    fn chain_finished(&self, _: &playtable::eval::ChainResult, _: &Progress) {
        self.0.store(true, std::sync::atomic::Ordering::SeqCst);
    }
    fn cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::SeqCst)
    }
}

#[test]
fn an_interrupted_run_resumes_to_the_same_files_and_other_options_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let stop = StopAfterOne(Default::default());
    let e = generate(dir.path(), 1, 1, Some(&stop)).unwrap_err();
    assert!(matches!(e, EvalError::Cancelled), "{e}");
    assert!(!dir.path().join("dataset.json").exists());
    generate(dir.path(), 1, 1, None).unwrap();
    assert_eq!(hashes(dataset()), hashes(dir.path()));
    // The same folder with other options: refused, nothing touched.
    let before = hashes(dir.path());
    let writer = CalvinWriter::new(
        dir.path(),
        0,
        CalvinOptions {
            validation: 0,
            ..options()
        },
    );
    let e = Evaluator::new(Scene::load("D").unwrap(), "D")
        .named("scripted-rel")
        .chains(CHAINS)
        .out(dir.path())
        .writer(&writer)
        .run()
        .unwrap_err();
    assert!(e.to_string().contains("holds a different run"), "{e}");
    assert!(e.to_string().contains("validation 1"), "{e}");
    assert_eq!(before, hashes(dir.path()));
}
