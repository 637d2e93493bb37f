//! `playtable._playtable`: the Rust core as a Python extension. The Gymnasium environment
//! and the documented API live in `playtable/__init__.py`, on top of this module.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArrayMethods};
use playtable::env::{CameraImage, Env};
use playtable::policy::{CameraObs, Observation, Policy, PolicyError};
use playtable::sim::chains::SymState;
use playtable::sim::{Action, Scene, Snapshot, TaskTable, Verdict};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

mod vector;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// A JSON value as the Python object `json.loads` makes of it.
fn from_json<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let json = py.import("json")?;
    json.call_method1("loads", (v.to_string(),))
}

fn f32_array<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyArray1<f32>> {
    PyArray1::from_slice(py, v)
}

/// `{"rgb_obs": {"rgb_NAME": HxWx3 uint8}, "depth_obs": {"depth_NAME": HxW float32}}` entries
/// added to `dict`.
fn add_images<'py>(
    py: Python<'py>,
    dict: &Bound<'py, PyDict>,
    images: &[CameraObs<'_>],
) -> PyResult<()> {
    let rgb = PyDict::new(py);
    let depth = PyDict::new(py);
    for c in images {
        let (w, h) = (c.width as usize, c.height as usize);
        rgb.set_item(
            format!("rgb_{}", c.name),
            PyArray1::from_slice(py, c.rgb).reshape([h, w, 3])?,
        )?;
        depth.set_item(
            format!("depth_{}", c.name),
            PyArray1::from_slice(py, c.depth).reshape([h, w])?,
        )?;
    }
    dict.set_item("rgb_obs", rgb)?;
    dict.set_item("depth_obs", depth)?;
    Ok(())
}

/// Reads a policy's answer: 7 numbers (CALVIN's relative action) or
/// `{"type": "cartesian_abs" | ..., "action": [...]}`.
fn parse_action(obj: &Bound<'_, PyAny>) -> PyResult<Action> {
    if let Ok(d) = obj.downcast::<PyDict>() {
        let kind: String = d
            .get_item("type")?
            .ok_or_else(|| value_error("action dict: missing `type`"))?
            .extract()?;
        let values: Vec<f64> = d
            .get_item("action")?
            .ok_or_else(|| value_error("action dict: missing `action`"))?
            .extract()?;
        return Action::from_parts(&kind, &values).map_err(value_error);
    }
    let values: Vec<f64> = obj.extract().map_err(|_| {
        value_error(
            "an action is 7 numbers (relative: dx dy dz drx dry drz gripper) or {\"type\": ..., \"action\": [...]}",
        )
    })?;
    Action::from_parts("cartesian_rel", &values).map_err(value_error)
}

/// Reads a policy's answer that may be a chunk: one action (as [`parse_action`] reads it),
/// or a sequence of them (a list of actions, a [K, 7] array) executed in order.
fn parse_chunk(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Action>> {
    if let Ok(one) = parse_action(obj) {
        return Ok(vec![one]);
    }
    let items: Vec<Bound<'_, PyAny>> = obj
        .try_iter()
        .and_then(|it| it.collect::<PyResult<Vec<_>>>())
        .map_err(|_| {
            value_error(
                "an action is 7 numbers (relative: dx dy dz drx dry drz gripper), {\"type\": ..., \"action\": [...]}, or a chunk: a list of them",
            )
        })?;
    if items.is_empty() {
        return Err(value_error("the policy returned an empty chunk of actions"));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, a)| parse_action(a).map_err(|e| value_error(format!("chunk action {i}: {e}"))))
        .collect()
}

/// The simulated play table of one scene, with its cameras when built with `render=True`.
#[pyclass(unsendable, module = "playtable._playtable")]
struct World {
    env: Env,
    table: &'static TaskTable,
    start: Option<Snapshot>,
}

#[pymethods]
impl World {
    #[new]
    #[pyo3(signature = (scene = "D", render = true))]
    fn new(scene: &str, render: bool) -> PyResult<World> {
        let scene = Scene::load(scene).map_err(value_error)?;
        let env = Env::new(&scene, render).map_err(runtime_error)?;
        Ok(World {
            env,
            table: TaskTable::bundled(),
            start: None,
        })
    }

    /// Resets to the neutral robot and a seeded random block layout.
    fn reset_random(&mut self, seed: u64) -> PyResult<()> {
        self.env.world.reset_random(seed).map_err(runtime_error)?;
        self.start = Some(self.env.world.snapshot());
        Ok(())
    }

    /// Resets from CALVIN's robot_obs (15) and scene_obs (24).
    fn reset_obs(&mut self, robot_obs: Vec<f32>, scene_obs: Vec<f32>) -> PyResult<()> {
        self.env
            .world
            .reset_from_obs(&robot_obs, &scene_obs)
            .map_err(value_error)?;
        self.start = Some(self.env.world.snapshot());
        Ok(())
    }

    /// Resets to a CALVIN symbolic state given as JSON (`{"led": 0, "slider": "right", ...}`).
    fn reset_state(&mut self, state_json: &str) -> PyResult<()> {
        let state: SymState = serde_json::from_str(state_json)
            .map_err(|e| value_error(format!("symbolic state: {e}")))?;
        let (r, s) =
            playtable::sim::chains::reset_vectors(&self.env.world, &state).map_err(value_error)?;
        self.reset_obs(r.to_vec(), s)
    }

    /// Applies one action of the form `kind` (cartesian_rel, cartesian_abs, joint_rel,
    /// joint_abs) for one control step.
    fn step(&mut self, kind: &str, action: Vec<f64>) -> PyResult<()> {
        let a = Action::from_parts(kind, &action).map_err(value_error)?;
        self.env.step(&a);
        Ok(())
    }

    /// CALVIN's robot state vector (15, float32).
    fn robot_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        f32_array(py, &self.env.world.robot_obs())
    }

    /// CALVIN's scene state vector (24, float32).
    fn scene_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        f32_array(py, &self.env.world.scene_obs())
    }

    /// `{"rgb_obs": {...}, "depth_obs": {...}}` for every camera; empty without a renderer.
    fn images<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let images: Vec<CameraImage> = self.env.images().map_err(runtime_error)?;
        let views: Vec<CameraObs<'_>> = images.iter().map(|im| im.view()).collect();
        let d = PyDict::new(py);
        add_images(py, &d, &views)?;
        Ok(d)
    }

    /// `{name: (height, width)}` of the scene's cameras.
    fn camera_shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, c) in &self.env.world.scene.cameras {
            d.set_item(name, (c.height, c.width))?;
        }
        Ok(d)
    }

    /// The tasks completed between the last reset and now.
    fn completed(&self) -> Vec<String> {
        let Some(start) = &self.start else {
            return Vec::new();
        };
        let now = self.env.world.snapshot();
        self.table
            .tasks
            .iter()
            .filter(|t| matches!(t.check.is_done(start, &now), Ok(true)))
            .map(|t| t.name.clone())
            .collect()
    }

    /// Whether `task` is done since the last reset: `None` when it is, else the reason.
    fn explain_task(&self, task: &str) -> PyResult<Option<String>> {
        let t = self
            .table
            .get(task)
            .ok_or_else(|| value_error(format!("unknown task `{task}`")))?;
        let start = self
            .start
            .as_ref()
            .ok_or_else(|| runtime_error("reset the world first"))?;
        match t.check.evaluate(start, &self.env.world.snapshot()) {
            Ok(Verdict::Done) => Ok(None),
            Ok(Verdict::NotDone(why)) => Ok(Some(why)),
            Err(e) => Err(value_error(e)),
        }
    }

    /// The contact snapshot (blocks, what they and the robot touch, joints, lights) as JSON.
    fn snapshot_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.env.world.snapshot()).map_err(runtime_error)
    }

    /// Seconds of simulated time per control step.
    fn control_period(&self) -> f64 {
        self.env.world.scene.control_period()
    }
}

/// A Python object with CALVIN's `reset()` / `step(obs, instruction)`, as a playtable policy.
struct PyPolicy {
    obj: Py<PyAny>,
    needs_images: bool,
    shared: Arc<Shared>,
}

/// What the policies of one evaluation share with the thread that started it.
#[derive(Default)]
struct Shared {
    /// Set on Ctrl-C or the first exception: every policy refuses to go on.
    cancel: AtomicBool,
    /// The first exception a policy raised, to raise again to the caller.
    error: Mutex<Option<PyErr>>,
}

/// The evaluation stops taking new chains once a policy failed or Ctrl-C came.
impl playtable::eval::Observer for Shared {
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
}

impl PyPolicy {
    fn fail(&self, e: PyErr, what: &str) -> PolicyError {
        let msg = Python::with_gil(|py| {
            format!(
                "policy.{what} raised {}",
                e.value(py)
                    .repr()
                    .map(|r| r.to_string())
                    .unwrap_or_default()
            )
        });
        if let Ok(mut slot) = self.shared.error.lock() {
            slot.get_or_insert(e);
        }
        self.shared.cancel.store(true, Ordering::SeqCst);
        PolicyError(msg)
    }
}

impl Policy for PyPolicy {
    fn needs_images(&self) -> bool {
        self.needs_images
    }

    fn reset(&mut self) {
        let r = Python::with_gil(|py| -> PyResult<()> {
            let obj = self.obj.bind(py);
            if obj.hasattr("reset")? {
                obj.call_method0("reset")?;
            }
            Ok(())
        });
        if let Err(e) = r {
            // Reported by the next step, which the runner always calls after a reset.
            let _ = self.fail(e, "reset");
        }
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        playtable::policy::first_action(self, obs, instruction)
    }

    fn try_chunk(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        if self.shared.cancel.load(Ordering::SeqCst) {
            return Err(PolicyError("the evaluation was stopped".into()));
        }
        let r = Python::with_gil(|py| -> PyResult<Vec<Action>> {
            let d = PyDict::new(py);
            d.set_item("robot_obs", f32_array(py, obs.robot_obs))?;
            d.set_item("scene_obs", f32_array(py, obs.scene_obs))?;
            if self.needs_images {
                add_images(py, &d, obs.cameras)?;
            }
            let answer = self.obj.bind(py).call_method1("step", (d, instruction))?;
            parse_chunk(&answer)
        });
        r.map_err(|e| self.fail(e, "step"))
    }
}

fn make_policy(obj: &Bound<'_, PyAny>, shared: &Arc<Shared>) -> PyResult<PyPolicy> {
    if !obj.hasattr("step")? {
        return Err(value_error(
            "a policy has a method step(obs, instruction) (and optionally reset())",
        ));
    }
    let needs_images = match obj.getattr("needs_images") {
        Ok(v) if v.is_callable() => v.call0()?.is_truthy()?,
        Ok(v) => v.is_truthy()?,
        Err(_) => true,
    };
    Ok(PyPolicy {
        obj: obj.clone().unbind(),
        needs_images,
        shared: shared.clone(),
    })
}

/// Runs CALVIN's long-horizon protocol with a Python policy, in this process; returns what
/// `results.json` holds. See `playtable.evaluate` for the arguments.
#[pyfunction]
#[pyo3(signature = (policy, scene = "D", chains = 1000, seed = 0, sequences = None, jobs = 1, record = "failures", out = None, max_recordings = 10, policy_name = None, shard = None))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    policy: Bound<'py, PyAny>,
    scene: &str,
    chains: usize,
    seed: u64,
    sequences: Option<PathBuf>,
    jobs: usize,
    record: &str,
    out: Option<PathBuf>,
    max_recordings: usize,
    policy_name: Option<String>,
    shard: Option<(usize, usize)>,
) -> PyResult<Bound<'py, PyAny>> {
    use playtable::eval::{Evaluator, RecordMode};
    if let Some((i, n)) = shard {
        if n == 0 || i >= n {
            return Err(value_error(format!(
                "shard=({i}, {n}): expected (I, N) with 0 <= I < N"
            )));
        }
    }
    let record = match record {
        "none" => RecordMode::None,
        "failures" => RecordMode::Failures,
        "all" => RecordMode::All,
        other => {
            return Err(value_error(format!(
                "record=`{other}`: expected \"none\", \"failures\" or \"all\""
            )))
        }
    };
    // A policy by name, as `--policy` names it (built in, onnx:PATH), runs in Rust.
    let spec: Option<String> = policy.extract::<String>().ok();
    // A class is a factory even though it has a `step` attribute.
    let is_policy = spec.is_none() && policy.hasattr("step")? && !policy.is_instance_of::<PyType>();
    if spec.is_none() && !is_policy && !policy.is_callable() {
        return Err(value_error(
            "policy: expected an object with step(obs, instruction), a callable that makes one per chain, or a policy name (\"scripted\", \"onnx:PATH\")",
        ));
    }
    if is_policy && jobs > 1 {
        return Err(value_error(
            "jobs > 1 runs chains at once, so each needs its own policy: pass a callable that returns a new policy (e.g. the class), or jobs=1",
        ));
    }
    let name = policy_name.unwrap_or_else(|| {
        let obj = if is_policy {
            policy.get_type().into_any()
        } else {
            policy.clone()
        };
        obj.getattr("__name__")
            .and_then(|n| n.extract::<String>())
            .unwrap_or_else(|_| "python".into())
    });
    let scene_obj = Scene::load(scene).map_err(value_error)?;
    let temp = out.is_none();
    let out = out.unwrap_or_else(|| {
        std::env::temp_dir().join(format!(
            "playtable-py-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0)
        ))
    });
    let shared = Arc::new(Shared::default());
    let target: Py<PyAny> = policy.clone().unbind();
    let make = |_chain: usize| -> Result<Box<dyn Policy>, PolicyError> {
        Python::with_gil(|py| {
            let obj = target.bind(py);
            let p = if is_policy {
                make_policy(obj, &shared)
            } else {
                obj.call0().and_then(|o| make_policy(&o, &shared))
            };
            p.map(|p| Box::new(p) as Box<dyn Policy>)
                .map_err(|e| PolicyError(e.to_string()))
        })
    };
    let mut evaluator = Evaluator::new(scene_obj, scene);
    evaluator = match &spec {
        Some(spec) => evaluator.named(spec),
        None => evaluator.policy(name, make),
    };
    evaluator = evaluator
        .seed(seed)
        .jobs(jobs.max(1))
        .shard(shard)
        .record(if temp { RecordMode::None } else { record }, max_recordings)
        .out(&out)
        .observer(&*shared);
    evaluator = match &sequences {
        Some(p) => {
            let text = playtable::sim::input::read_text(
                p,
                playtable::sim::input::limits::SEQUENCES,
                "chain list",
            )
            .map_err(value_error)?;
            let list = playtable::sim::chains::parse_sequences(&text, TaskTable::bundled())
                .map_err(|e| value_error(format!("{}: {e}", p.display())))?;
            evaluator.chain_list(list)
        }
        None => evaluator.chains(chains),
    };
    // The run goes on in another thread so that this one, the only one Python delivers
    // signals to, can watch for Ctrl-C.
    let mut interrupted: Option<PyErr> = None;
    let result = std::thread::scope(|s| {
        let handle = s.spawn(|| evaluator.run());
        while !handle.is_finished() {
            py.allow_threads(|| std::thread::sleep(std::time::Duration::from_millis(20)));
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    shared.cancel.store(true, Ordering::SeqCst);
                    interrupted = Some(e);
                }
            }
        }
        handle.join()
    });
    let cleanup = || {
        if temp {
            let _ = std::fs::remove_dir_all(&out);
        }
    };
    if let Some(e) = interrupted {
        cleanup();
        if e.is_instance_of::<PyKeyboardInterrupt>(py) && !temp {
            let note = format!(
                "evaluation stopped; finished chains are in {} and rerunning the same call resumes",
                out.join("chains.progress.jsonl").display()
            );
            let _ = e.value(py).call_method1("add_note", (note,));
        }
        return Err(e);
    }
    let result = match result {
        Ok(r) => r,
        Err(_) => {
            cleanup();
            return Err(runtime_error("the evaluation thread panicked"));
        }
    };
    match result {
        Ok(outcome) => {
            cleanup();
            let report = serde_json::to_value(&outcome.report).map_err(runtime_error)?;
            let v = from_json(py, &report)?;
            if !temp {
                v.set_item("out", out.display().to_string())?;
            }
            Ok(v)
        }
        Err(e) => {
            cleanup();
            let err = runtime_error(format!("{e:#}"));
            if let Some(cause) = shared.error.lock().ok().and_then(|mut s| s.take()) {
                err.set_cause(py, Some(cause));
            }
            Err(err)
        }
    }
}

/// The task table: a list of dicts with name, category, instruction, variants.
/// Combines the outputs of `shard=(I, N)` runs into one in `out` (chains.jsonl, results.json)
/// and returns its results.json, as `playtable eval merge` does.
#[pyfunction]
fn merge<'py>(py: Python<'py>, dirs: Vec<PathBuf>, out: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let merged = py
        .allow_threads(|| playtable::eval::merge(&dirs, &out))
        .map_err(|e| value_error(format!("{e:#}")))?;
    let report = serde_json::to_value(&merged.report).map_err(runtime_error)?;
    from_json(py, &report)
}

#[pyfunction]
fn tasks(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let v = serde_json::to_value(&TaskTable::bundled().tasks).map_err(runtime_error)?;
    from_json(py, &v)
}

/// The eval instruction of `task` first, then its variants.
#[pyfunction]
fn instructions(task: &str) -> PyResult<Vec<String>> {
    let table = TaskTable::bundled();
    let t = table.get(task).ok_or_else(|| {
        value_error(format!(
            "unknown task `{task}`: playtable.tasks() lists them"
        ))
    })?;
    let mut out = vec![t.instruction.clone()];
    out.extend(t.variants.iter().cloned());
    Ok(out)
}

/// Every task's verdict between two states, as `playtable tasks explain --json`.
#[pyfunction]
#[pyo3(signature = (start_robot_obs, start_scene_obs, end_robot_obs, end_scene_obs, scene = "D"))]
fn explain<'py>(
    py: Python<'py>,
    start_robot_obs: Vec<f32>,
    start_scene_obs: Vec<f32>,
    end_robot_obs: Vec<f32>,
    end_scene_obs: Vec<f32>,
    scene: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let scene = Scene::load(scene).map_err(value_error)?;
    let mut world = playtable::sim::World::new(&scene).map_err(runtime_error)?;
    let v = playtable::eval::explain(
        &mut world,
        TaskTable::bundled(),
        (&start_robot_obs, &start_scene_obs),
        (&end_robot_obs, &end_scene_obs),
    )
    .map_err(value_error)?;
    from_json(py, &serde_json::to_value(&v).map_err(runtime_error)?)
}

#[pymodule]
fn _playtable(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // lavapipe complains on every renderer start without a runtime dir, as the CLI knows.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("playtable-runtime-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
            // Removed when the interpreter exits: nothing is left behind in the temp folder.
            let py = m.py();
            let rmtree = py.import("shutil")?.getattr("rmtree")?;
            py.import("atexit")?.call_method1(
                "register",
                (rmtree, dir.to_string_lossy().into_owned(), true),
            )?;
        }
    }
    m.add_class::<World>()?;
    m.add_class::<vector::VecWorld>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(instructions, m)?)?;
    m.add_function(wrap_pyfunction!(explain, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
