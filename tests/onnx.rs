//! ONNX models as policies (`--policy onnx:PATH`): the contract, chunks, errors, determinism.
//! The models are built here (tests/common/onnx.rs) or exported from PyTorch by
//! scripts/make-onnx-fixtures.py (tests/fixtures/onnx/).

mod common;
#[path = "common/onnx.rs"]
mod models;

use std::path::{Path, PathBuf};

use common::{fails_with, ok, playtable};
use models::{linear_model, linear_weights, Dim, Graph};
use playtable::env::Env;
use playtable::eval::{run_chain, ChainOptions, ChainResult, PolicyClock};
use playtable::policy::{CameraObs, Observation, Policy, PolicyError, PolicyMaker};
use playtable::sim::{chains, Action, Scene, TaskTable};
use tract_onnx::pb::tensor_proto::DataType;

/// What the policy was shown and gave, call by call.
struct Call {
    robot_obs: [f32; 15],
    rgb_mean: Option<f64>,
    instruction: String,
    chunk: Vec<Action>,
}

/// Wraps a policy and keeps every call.
struct Spy<'a> {
    inner: Box<dyn Policy>,
    calls: &'a mut Vec<Call>,
}

impl Policy for Spy<'_> {
    fn needs_images(&self) -> bool {
        self.inner.needs_images()
    }
    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        self.try_chunk(obs, instruction).unwrap()[0]
    }
    fn try_chunk(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        let chunk = self.inner.try_chunk(obs, instruction)?;
        let rgb_mean = obs
            .cameras
            .iter()
            .find(|c| c.name == "static")
            .map(|c| c.rgb.iter().map(|v| f64::from(*v)).sum::<f64>() / c.rgb.len() as f64);
        self.calls.push(Call {
            robot_obs: *obs.robot_obs,
            rgb_mean,
            instruction: instruction.to_string(),
            chunk: chunk.clone(),
        });
        Ok(chunk)
    }
}

/// Runs chain 0 of the generated list with the policy named `spec`, watching every call.
fn run_spied(spec: &str) -> (ChainResult, Vec<Call>, PolicyClock) {
    let maker = PolicyMaker::named(spec).unwrap();
    let scene = Scene::load("D").unwrap();
    let mut env = Env::new(&scene, maker.needs_images()).unwrap();
    let chain = &chains::generate(TaskTable::bundled(), 1, 0)[0];
    let mut calls = Vec::new();
    let clock = PolicyClock::default();
    let mut spy = Spy {
        inner: maker.make(0),
        calls: &mut calls,
    };
    let result = run_chain(
        &mut env,
        TaskTable::bundled(),
        0,
        chain,
        &mut spy,
        ChainOptions {
            clock: Some(&clock),
            ..ChainOptions::default()
        },
    )
    .unwrap();
    (result, calls, clock)
}

fn rel(a: &Action) -> [f32; 7] {
    match a {
        Action::CartesianRel(v) => *v,
        other => panic!("expected a relative action, got {other:?}"),
    }
}

fn spec(path: &Path) -> String {
    format!("onnx:{}", path.display())
}

#[test]
fn a_linear_model_gives_the_actions_the_test_computes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("linear.onnx");
    linear_model(&path);
    let (result, calls, clock) = run_spied(&spec(&path));
    // One call per step.
    let steps: u32 = result.steps.iter().sum();
    assert_eq!(calls.len() as u32, steps);
    assert_eq!(clock.calls(), u64::from(steps));
    let (w, b) = linear_weights();
    for (n, call) in calls.iter().enumerate() {
        assert_eq!(call.chunk.len(), 1);
        let got = rel(&call.chunk[0]);
        for j in 0..7 {
            let want: f64 = f64::from(b[j])
                + (0..15)
                    .map(|i| f64::from(call.robot_obs[i]) * f64::from(w[i * 7 + j]))
                    .sum::<f64>();
            assert!(
                (f64::from(got[j]) - want).abs() < 1e-5,
                "call {n}, action[{j}]: {} vs {want}",
                got[j]
            );
        }
    }
    // The arm moved: the inputs were the live observation, not a constant.
    assert_ne!(calls[0].robot_obs, calls[calls.len() - 1].robot_obs);
}

/// Calls a policy answering in chunks of which `n` actions are executed makes over a chain:
/// each subtask starts a fresh chunk.
fn calls_for(result: &ChainResult, n: u32) -> usize {
    result.steps.iter().map(|s| s.div_ceil(n) as usize).sum()
}

/// `action = reshape(robot_obs · W + b, [1, 4, 7])`: a chunk of four actions.
fn chunk_model(path: &Path, metadata: Option<(&str, &str)>) {
    let (w, b) = linear_weights();
    // Chunk action k is the linear map's action scaled by (k + 1) / 4.
    let mut w4 = vec![0.0; 15 * 28];
    let mut b4 = vec![0.0; 28];
    for k in 0..4 {
        let s = (k + 1) as f32 / 4.0;
        for i in 0..15 {
            for j in 0..7 {
                w4[i * 28 + k * 7 + j] = w[i * 7 + j] * s;
            }
        }
        for j in 0..7 {
            b4[k * 7 + j] = if j == 6 { 1.0 } else { b[j] * s };
        }
    }
    let mut g = Graph::default()
        .input_f32("robot_obs", &[Dim::N(1), Dim::N(15)])
        .output("action", &[Dim::N(1), Dim::N(4), Dim::N(7)])
        .constant("W", &[15, 28], &w4)
        .constant("b", &[28], &b4)
        .constant_i64("shape", &[3], &[1, 4, 7])
        .node("MatMul", &["robot_obs", "W"], "xw")
        .node("Add", &["xw", "b"], "flat")
        .node("Reshape", &["flat", "shape"], "action");
    if let Some((k, v)) = metadata {
        g = g.metadata(k, v);
    }
    g.write(path);
}

#[test]
fn chunks_run_open_loop_as_far_as_configured() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chunk.onnx");
    chunk_model(&path, None);
    // All four actions of each chunk: a call every fourth step.
    let (result, calls, clock) = run_spied(&spec(&path));
    assert_eq!(clock.calls() as usize, calls_for(&result, 4));
    assert!(calls.iter().all(|c| c.chunk.len() == 4));
    // The first two (the flag): a call every second step, each giving its first two.
    let (result, calls, _) = run_spied(&format!("{},execute=2", spec(&path)));
    assert_eq!(calls.len(), calls_for(&result, 2));
    assert!(calls.iter().all(|c| c.chunk.len() == 2));
    let a = rel(&calls[0].chunk[0]);
    let b = rel(&calls[0].chunk[1]);
    assert!((b[0] - 2.0 * a[0]).abs() < 1e-6, "{a:?} {b:?}");
    // The same from the model's metadata; the flag overrides it.
    let meta = dir.path().join("chunk3.onnx");
    chunk_model(&meta, Some(("playtable.execute", "3")));
    let (result, calls, _) = run_spied(&spec(&meta));
    assert_eq!(calls.len(), calls_for(&result, 3));
    assert!(calls.iter().all(|c| c.chunk.len() == 3));
    let (result, calls, _) = run_spied(&format!("{},execute=1", spec(&meta)));
    assert_eq!(calls.len(), calls_for(&result, 1));
}

#[test]
fn executed_chunk_actions_are_the_recorded_ones() {
    // Through the command line: the recording's actions are the chunks' actions, in order.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chunk.onnx");
    chunk_model(&path, None);
    let out = dir.path().join("run");
    let policy = format!("{},execute=3", spec(&path));
    ok(&playtable(&[
        "eval",
        "--policy",
        &policy,
        "--chains",
        "1",
        "--record",
        "all",
        "--out",
        out.to_str().unwrap(),
    ]));
    let rec = playtable::replay::Recording::open(&out.join("recordings/chain_0000.mcap")).unwrap();
    let chain: ChainResult = serde_json::from_str(
        std::fs::read_to_string(out.join("chains.jsonl"))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    let steps: u32 = chain.steps.iter().sum();
    assert_eq!(rec.actions.len() as u32, steps);
    // The step each subtask started at: chunks start afresh there.
    let starts: Vec<usize> = chain
        .steps
        .iter()
        .scan(0usize, |t, s| {
            let start = *t;
            *t += *s as usize;
            Some(start)
        })
        .collect();
    for (t, a) in rec.actions.iter().enumerate() {
        // Action t is action k of the chunk computed k steps before, counting from the
        // subtask's start.
        let start = starts.iter().rev().find(|s| **s <= t).copied().unwrap_or(0);
        let k = (t - start) % 3;
        let obs = &rec.robot_obs[t - k];
        let (w, b) = linear_weights();
        let s = (k + 1) as f64 / 4.0;
        let got = rel(a);
        let want0 = s
            * (f64::from(b[0])
                + (0..15)
                    .map(|i| f64::from(obs[i]) * f64::from(w[i * 7]))
                    .sum::<f64>());
        assert!((f64::from(got[0]) - want0).abs() < 1e-5, "step {t}");
    }
    ok(&playtable(&[
        "replay",
        "--verify",
        out.join("recordings/chain_0000.mcap").to_str().unwrap(),
    ]));
    // replay --from continues the chain with the same model: the same chain again.
    let continued = ok(&playtable(&[
        "replay",
        out.join("recordings/chain_0000.mcap").to_str().unwrap(),
        "--from",
        "0",
        "--policy",
        &policy,
        "--json",
    ]));
    let continued: serde_json::Value = serde_json::from_str(continued.trim()).unwrap();
    assert_eq!(
        continued["result"]["completed"], chain.completed,
        "{continued}"
    );
    assert_eq!(continued["result"]["steps"], serde_json::json!(chain.steps));
    let r = common::json(&out.join("results.json"));
    assert_eq!(r["policy_time"]["calls"], calls_for(&chain, 3));
    assert!(r["policy_time"]["p99_seconds"].as_f64().unwrap() > 0.0);
    assert_eq!(r["simulator_time"]["calls"], steps);
}

/// `action = mean(rgb_static) / 255 · v`: a model with an image input.
fn image_model(path: &Path) {
    Graph::default()
        .input(
            "rgb_static",
            DataType::Uint8,
            &[Dim::N(1), Dim::N(200), Dim::N(200), Dim::N(3)],
        )
        .output("action", &[Dim::N(1), Dim::N(7)])
        .constant("v", &[1, 7], &[0.1, -0.1, 0.0, 0.0, 0.0, 0.0, 1.0])
        .constant("scale", &[1], &[1.0 / 255.0])
        .node_int("Cast", &["rgb_static"], "f", "to", DataType::Float as i64)
        .node_ints("ReduceMean", &["f"], "m4", &[("axes", &[1, 2, 3])])
        .constant_i64("flat", &[1], &[1])
        .node("Reshape", &["m4", "flat"], "m")
        .node("Mul", &["m", "scale"], "ms")
        .node("Mul", &["ms", "v"], "action")
        .write(path);
}

#[test]
fn a_model_with_an_image_input_sees_the_rendered_camera() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("image.onnx");
    image_model(&path);
    let maker = PolicyMaker::named(&spec(&path)).unwrap();
    assert!(maker.needs_images());
    let (result, calls, _) = run_spied(&spec(&path));
    assert_eq!(calls.len() as u32, result.steps.iter().sum::<u32>());
    for c in &calls {
        let mean = c.rgb_mean.expect("the static camera was rendered");
        let got = rel(&c.chunk[0]);
        assert!((f64::from(got[0]) - 0.1 * mean / 255.0).abs() < 1e-5);
        assert!((f64::from(got[6]) - mean / 255.0).abs() < 1e-5);
    }
    // A state-only model gets no images (nothing is rendered for it).
    let linear = dir.path().join("linear.onnx");
    linear_model(&linear);
    assert!(!PolicyMaker::named(&spec(&linear)).unwrap().needs_images());
}

#[test]
fn task_index_and_instruction_embeddings_follow_the_instruction() {
    let dir = tempfile::tempdir().unwrap();
    let table = TaskTable::bundled();
    // action = task_index · v
    let by_index = dir.path().join("task.onnx");
    Graph::default()
        .input("task_index", DataType::Int64, &[Dim::N(1)])
        .output("action", &[Dim::N(1), Dim::N(7)])
        .constant("v", &[1, 7], &[0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .node_int("Cast", &["task_index"], "f", "to", DataType::Float as i64)
        .node("Mul", &["f", "v"], "action")
        .write(&by_index);
    let (_, calls, _) = run_spied(&spec(&by_index));
    let index = table
        .tasks
        .iter()
        .position(|t| t.instruction == calls[0].instruction)
        .unwrap();
    assert!((rel(&calls[0].chunk[0])[0] - 0.001 * index as f32).abs() < 1e-7);

    // action = embedding · W, the embedding looked up by task name
    let by_embedding = dir.path().join("emb.onnx");
    Graph::default()
        .input_f32("instruction_embedding", &[Dim::N(1), Dim::N(3)])
        .output("action", &[Dim::N(1), Dim::N(7)])
        .constant(
            "W",
            &[3, 7],
            &[
                1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
                0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ],
        )
        .node("MatMul", &["instruction_embedding", "W"], "action")
        .write(&by_embedding);
    let emb = dir.path().join("emb.json");
    let vectors: serde_json::Map<String, serde_json::Value> = table
        .tasks
        .iter()
        .enumerate()
        .map(|(i, t)| {
            (
                t.name.clone(),
                serde_json::json!([i as f32 * 0.01, -0.02, 1.0]),
            )
        })
        .collect();
    std::fs::write(&emb, serde_json::to_string(&vectors).unwrap()).unwrap();
    let (_, calls, _) = run_spied(&format!(
        "{},embeddings={}",
        spec(&by_embedding),
        emb.display()
    ));
    let a = rel(&calls[0].chunk[0]);
    assert!((a[0] - index as f32 * 0.01).abs() < 1e-7, "{a:?}");
    assert_eq!(a[6], 1.0);
    // Without the file, the model is refused before any chain runs.
    let e = PolicyMaker::named(&spec(&by_embedding))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("input `instruction_embedding` needs an embeddings file"),
        "{e}"
    );
}

#[test]
fn models_outside_the_contract_are_refused_naming_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, g: Graph| -> String {
        let p = dir.path().join(name);
        g.write(&p);
        spec(&p)
    };
    let err = |s: &str| PolicyMaker::named(s).unwrap_err().to_string();
    let unknown = write(
        "foo.onnx",
        Graph::default()
            .input_f32("foo", &[Dim::N(1), Dim::N(15)])
            .output("action", &[Dim::N(1), Dim::N(15)])
            .node("Relu", &["foo"], "action"),
    );
    let e = err(&unknown);
    assert!(
        e.contains("foo.onnx") && e.contains("input `foo` is not in the contract"),
        "{e}"
    );
    let short = write(
        "short.onnx",
        Graph::default()
            .input_f32("robot_obs", &[Dim::N(1), Dim::N(14)])
            .output("action", &[Dim::N(1), Dim::N(14)])
            .node("Relu", &["robot_obs"], "action"),
    );
    let e = err(&short);
    assert!(
        e.contains("input `robot_obs` has shape [1, 14]: expected [1, 15]"),
        "{e}"
    );
    let wide = write(
        "wide.onnx",
        Graph::default()
            .input_f32("robot_obs", &[Dim::N(1), Dim::N(15)])
            .output("act", &[Dim::N(1), Dim::N(15)])
            .node("Relu", &["robot_obs"], "act"),
    );
    let e = err(&wide);
    assert!(
        e.contains("no output named `action` (the model's outputs: act)"),
        "{e}"
    );
    let six = write(
        "six.onnx",
        Graph::default()
            .input_f32("robot_obs", &[Dim::N(1), Dim::N(15)])
            .output("action", &[Dim::N(1), Dim::N(15)])
            .node("Relu", &["robot_obs"], "action"),
    );
    let e = err(&six);
    assert!(
        e.contains("output `action` has shape [1, 15]: expected [1, 7] or a chunk [1, K, 7]"),
        "{e}"
    );
    let e = err(&format!("{six},action_type=joint_abs"));
    assert!(e.contains("expected [1, 8]"), "{e}");
    let e = err(&format!("{six},action_type=teleport"));
    assert!(
        e.contains("action type `teleport`: expected one of cartesian_rel"),
        "{e}"
    );

    let garbage = dir.path().join("garbage.onnx");
    std::fs::write(&garbage, b"not a model at all").unwrap();
    let e = err(&spec(&garbage));
    assert!(e.contains("garbage.onnx: the model does not load"), "{e}");
    let missing = dir.path().join("missing.onnx");
    let e = err(&spec(&missing));
    assert!(
        e.contains("missing.onnx") && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn a_nan_action_stops_the_run_naming_the_chain_and_step() {
    let dir = tempfile::tempdir().unwrap();
    // 0 / 0 in every element.
    let path = dir.path().join("nan.onnx");
    Graph::default()
        .input_f32("robot_obs", &[Dim::N(1), Dim::N(15)])
        .output("action", &[Dim::N(1), Dim::N(7)])
        .constant("Z", &[15, 7], &[0.0; 105])
        .node("MatMul", &["robot_obs", "Z"], "zero")
        .node("Div", &["zero", "zero"], "action")
        .write(&path);
    let out = dir.path().join("run");
    let o = playtable(&[
        "eval",
        "--policy",
        &spec(&path),
        "--chains",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = fails_with(&o, "chain 0");
    assert!(e.contains("step 0") && e.contains("NaN"), "{e}");
    assert!(!out.join("results.json").exists());
    // A model that does not load fails before the run's folder is made.
    let out2 = dir.path().join("never");
    let o = playtable(&[
        "eval",
        "--policy",
        "onnx:/nonexistent/model.onnx",
        "--out",
        out2.to_str().unwrap(),
    ]);
    fails_with(&o, "/nonexistent/model.onnx");
    assert!(!out2.exists());
}

#[test]
fn onnx_evaluations_are_identical_across_runs_and_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("linear.onnx");
    linear_model(&path);
    let run = |name: &str, jobs: &str| -> String {
        let out = dir.path().join(name);
        ok(&playtable(&[
            "eval",
            "--policy",
            &spec(&path),
            "--chains",
            "3",
            "--jobs",
            jobs,
            "--record",
            "none",
            "--out",
            out.to_str().unwrap(),
        ]));
        let r = common::json(&out.join("run.json"));
        assert!(r["policy_hash"].as_str().is_some_and(|h| h.len() == 16));
        let kernels = r["policy_kernels"].as_str().unwrap_or_default();
        assert_eq!(
            kernels,
            playtable::policy::kernels::kernel_isa().unwrap(),
            "run.json names the kernels"
        );
        std::fs::read_to_string(out.join("chains.jsonl")).unwrap()
    };
    let a = run("a", "1");
    assert_eq!(a, run("b", "1"));
    assert_eq!(a, run("c", "2"));
    // Running again into a finished folder, as a resume does.
    let again = |name: &str| {
        playtable(&[
            "eval",
            "--policy",
            &spec(&path),
            "--chains",
            "3",
            "--out",
            dir.path().join(name).to_str().unwrap(),
        ])
    };
    // A run made with other kernels (another machine's) is not resumed here.
    let run_json = dir.path().join("b/run.json");
    let mut r = common::json(&run_json);
    r["policy_kernels"] = "x86_64,avx,avx2,fma,f16c,avx512f".into();
    std::fs::write(&run_json, serde_json::to_string_pretty(&r).unwrap()).unwrap();
    fails_with(&again("b"), "policy kernels");
    // A changed model is a different run: resuming into its folder is refused.
    chunk_model(&path, None);
    fails_with(&again("a"), "policy hash");
}

/// The fixed inputs of scripts/make-onnx-fixtures.py.
fn fixture_inputs() -> ([f32; 15], Vec<f32>, Vec<u8>) {
    let robot: [f32; 15] = std::array::from_fn(|i| (0.1 * ((i + 1) as f64).sin()) as f32);
    let scene: Vec<f32> = (0..24).map(|i| (0.05 * (i as f64).cos()) as f32).collect();
    let mut rgb = vec![0u8; 200 * 200 * 3];
    for y in 0..200 {
        for x in 0..200 {
            for c in 0..3 {
                rgb[(y * 200 + x) * 3 + c] = ((7 * y + 3 * x + 11 * c) % 256) as u8;
            }
        }
    }
    (robot, scene, rgb)
}

/// A model exported by scripts/make-onnx-fixtures.py: the committed one, or a fresh export in
/// `PLAYTABLE_ONNX_FIXTURES` (scripts/onnx-torch-test.sh).
fn fixture(name: &str) -> PathBuf {
    match std::env::var_os("PLAYTABLE_ONNX_FIXTURES") {
        Some(dir) => PathBuf::from(dir).join(name),
        None => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/onnx")
            .join(name),
    }
}

/// The executed actions (relative form, flattened) the model at `path` gives on the fixed
/// inputs of scripts/make-onnx-fixtures.py (its task_index is 3).
fn actions_on_fixture_inputs(path: &Path) -> Vec<f32> {
    let scene = Scene::load("D").unwrap();
    let world = playtable::sim::World::new(&scene).unwrap();
    let (robot, scene_obs, rgb) = fixture_inputs();
    let depth = vec![0.0f32; 200 * 200];
    let cams = [CameraObs {
        name: "static",
        width: 200,
        height: 200,
        rgb: &rgb,
        depth: &depth,
    }];
    let instruction = &TaskTable::bundled().tasks[3].instruction;
    let maker = PolicyMaker::named(&format!("onnx:{}", path.display())).unwrap();
    let mut policy = maker.make(0);
    let obs = Observation {
        robot_obs: &robot,
        scene_obs: &scene_obs,
        cameras: &cams,
        world: &world,
    };
    let chunk = policy.try_chunk(&obs, instruction).unwrap();
    chunk.iter().flat_map(rel).collect()
}

#[test]
fn models_exported_from_pytorch_match_torch_in_tract() {
    for name in ["mlp", "cnn"] {
        let expected = common::json(&fixture(&format!("{name}.expected.json")));
        let want: Vec<f64> = expected["action"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let got = actions_on_fixture_inputs(&fixture(&format!("{name}.onnx")));
        // The CNN's chunk is 4 actions; its metadata executes the first 2.
        let n = if name == "cnn" { 14 } else { 7 };
        assert_eq!(got.len(), n, "{name}");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (f64::from(*g) - w).abs() < 1e-4,
                "{name}[{i}]: tract {g}, torch {w}"
            );
        }
    }
}

#[test]
fn an_exported_cnn_runs_a_chain_with_both_cameras() {
    let (result, calls, _) = run_spied(&format!("onnx:{}", fixture("cnn.onnx").display()));
    assert!(result.steps[0] > 0);
    assert!(calls.iter().all(|c| c.rgb_mean.is_some()));
    assert!(calls
        .iter()
        .flat_map(|c| c.chunk.iter())
        .all(|a| rel(a).iter().all(|v| v.is_finite() && v.abs() <= 1.0)));
}

/// tract picks kernels by the CPU's instruction sets, and wider ones add up in other orders:
/// without the pin (`playtable::policy::kernels`) these fixtures gave other last bits on an
/// AVX-512 machine (and the state baseline another CI score). Pinned, every x86-64 machine
/// with AVX2 and FMA gives the bits below, recorded on an AVX-512 machine (AMD EPYC,
/// 2026-12-24) and equal to what its AVX2 kernels give; `TRACT_CPU_ISA=+avx512f` there makes
/// this test fail. Elsewhere (no AVX2 or FMA, another architecture, a `TRACT_CPU_ISA` of the
/// user's) other bits are expected and the test checks nothing.
#[test]
fn onnx_actions_are_the_same_bits_on_every_x86_machine_with_avx2_and_fma() {
    #[cfg(target_arch = "x86_64")]
    {
        if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"))
            || std::env::var_os("TRACT_CPU_ISA").is_some()
        {
            return;
        }
        let isa = playtable::policy::kernels::kernel_isa().unwrap();
        assert!(!isa.contains("avx512"), "tract's kernels use {isa}");
        let expected: [(&str, &[u32]); 2] = [
            (
                "mlp",
                &[
                    0x3dcb4b34, 0xbdb35cf5, 0xbadc4462, 0xbdc1f176, 0x3d840e21, 0xbe0fac82,
                    0xbde5d569,
                ],
            ),
            (
                "cnn",
                &[
                    0x3e7bf68c, 0x3e7c9ac3, 0x3da8112c, 0x3e98220c, 0xbe548c1e, 0x3d8d2998,
                    0x3d1b7032, 0x3c0c9a96, 0x3e91e0b4, 0x3d99d166, 0x3e19af7c, 0x3e0caec2,
                    0x3e066050, 0xbe5a1603,
                ],
            ),
        ];
        for (name, want) in expected {
            // The committed models, whatever PLAYTABLE_ONNX_FIXTURES says: the bits are theirs.
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures/onnx")
                .join(format!("{name}.onnx"));
            let got: Vec<u32> = actions_on_fixture_inputs(&path)
                .into_iter()
                .map(f32::to_bits)
                .collect();
            assert_eq!(got, want, "{name}: action bits (tract kernels {isa})");
        }
    }
}
