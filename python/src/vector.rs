//! `VecWorld`: N worlds of one scene stepped with one call and rendered in one submission,
//! their observations as batched arrays; `playtable.VectorEnv` (Python) is built on it.

use numpy::ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use playtable::env::render_worlds;
use playtable::render::Renderer;
use playtable::sim::chains::SymState;
use playtable::sim::{Action, Scene, Snapshot, TaskTable, World};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{runtime_error, value_error};

/// N worlds of one scene with one renderer for all their cameras.
#[pyclass(unsendable, module = "playtable._playtable")]
pub struct VecWorld {
    scene: Scene,
    worlds: Vec<World>,
    /// The state at each world's last reset (its tasks are judged from there).
    starts: Vec<Option<Snapshot>>,
    /// Each world's steps since its last reset.
    elapsed: Vec<u64>,
    /// Episodes are truncated at this many steps (never without it).
    max_episode_steps: Option<u64>,
    renderer: Option<Renderer>,
    threads: usize,
    table: &'static TaskTable,
}

impl VecWorld {
    fn index(&self, i: usize) -> PyResult<usize> {
        if i < self.worlds.len() {
            Ok(i)
        } else {
            Err(value_error(format!(
                "world {i} of a vector of {} worlds",
                self.worlds.len()
            )))
        }
    }

    /// An error unless `tasks` has one entry per world, each `None` or a task of the table.
    fn check_tasks(&self, tasks: &[Option<String>]) -> PyResult<()> {
        if tasks.len() != self.worlds.len() {
            return Err(value_error(format!(
                "tasks: expected {} entries (one per world)",
                self.worlds.len()
            )));
        }
        match tasks.iter().flatten().find(|t| self.table.get(t).is_none()) {
            Some(name) => Err(value_error(format!("unknown task `{name}`"))),
            None => Ok(()),
        }
    }

    /// A fresh world in slot `i` (a reset is then bit-identical to a new world's), reset by
    /// `reset`.
    fn fresh(&mut self, i: usize, reset: impl FnOnce(&mut World) -> PyResult<()>) -> PyResult<()> {
        let i = self.index(i)?;
        let mut world = World::new(&self.scene).map_err(runtime_error)?;
        reset(&mut world)?;
        self.starts[i] = Some(world.snapshot());
        self.elapsed[i] = 0;
        self.worlds[i] = world;
        Ok(())
    }
}

#[pymethods]
impl VecWorld {
    #[new]
    #[pyo3(signature = (num_envs, scene = "D", render = true, threads = 1, max_episode_steps = None))]
    fn new(
        num_envs: usize,
        scene: &str,
        render: bool,
        threads: usize,
        max_episode_steps: Option<u64>,
    ) -> PyResult<VecWorld> {
        if num_envs == 0 {
            return Err(value_error("num_envs: expected at least 1 world"));
        }
        if threads == 0 {
            return Err(value_error("threads: expected at least 1"));
        }
        let scene = Scene::load(scene).map_err(value_error)?;
        let worlds = (0..num_envs)
            .map(|_| World::new(&scene))
            .collect::<Result<Vec<_>, _>>()
            .map_err(runtime_error)?;
        let renderer = if render {
            Some(Renderer::new().map_err(runtime_error)?)
        } else {
            None
        };
        Ok(VecWorld {
            scene,
            starts: vec![None; num_envs],
            elapsed: vec![0; num_envs],
            max_episode_steps,
            worlds,
            renderer,
            threads,
            table: TaskTable::bundled(),
        })
    }

    /// Number of worlds.
    #[getter]
    fn num_envs(&self) -> usize {
        self.worlds.len()
    }

    /// Rebuilds world `i` and resets it to the neutral robot and a seeded random layout.
    fn reset_random(&mut self, i: usize, seed: u64) -> PyResult<()> {
        self.fresh(i, |w| w.reset_random(seed).map_err(runtime_error))
    }

    /// Rebuilds world `i` and resets it from CALVIN's robot_obs and scene_obs.
    fn reset_obs(&mut self, i: usize, robot_obs: Vec<f32>, scene_obs: Vec<f32>) -> PyResult<()> {
        self.fresh(i, |w| {
            w.reset_from_obs(&robot_obs, &scene_obs)
                .map_err(value_error)
        })
    }

    /// Rebuilds world `i` and resets it to a CALVIN symbolic state given as JSON.
    fn reset_state(&mut self, i: usize, state_json: &str) -> PyResult<()> {
        let state: SymState = serde_json::from_str(state_json)
            .map_err(|e| value_error(format!("symbolic state: {e}")))?;
        self.fresh(i, |w| {
            let (r, s) = playtable::sim::chains::reset_vectors(w, &state).map_err(value_error)?;
            w.reset_from_obs(&r, &s).map_err(value_error)
        })
    }

    /// Steps every world whose `mask` entry is true (all when no mask) by its row of
    /// `actions` (N x len, actions of the form `kind`), on `threads` threads: the worlds are
    /// independent, so the result does not depend on the number of threads.
    ///
    /// With `tasks` (one name or `None` per world), every world is then judged as
    /// [`VecWorld::judge`] does, in the same call and thread as its step while its state is
    /// still in the cache, and the step's outcome returned as Gymnasium's vector API has it:
    /// rewards (1 where a stepped world's task is done), terminated (the same), truncated (a
    /// stepped world at `max_episode_steps` steps since its reset), the tasks each world
    /// completed since its reset, and the worlds whose episode ended. `VectorEnv.step` doing
    /// this work itself, judging from Python, cost 47 us a call more than the bare step with
    /// one world (7 us this way; docs/speed.md).
    #[pyo3(signature = (kind, actions, mask = None, tasks = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        kind: &str,
        actions: PyReadonlyArray2<'_, f64>,
        mask: Option<Vec<bool>>,
        tasks: Option<Vec<Option<String>>>,
    ) -> PyResult<Option<Outcome<'py>>> {
        let n = self.worlds.len();
        let a = actions.as_array();
        if a.nrows() != n {
            return Err(value_error(format!(
                "actions: expected {n} rows (one per world), got {}",
                a.nrows()
            )));
        }
        if mask.as_ref().is_some_and(|m| m.len() != n) {
            return Err(value_error(format!(
                "mask: expected {n} entries (one per world)"
            )));
        }
        if let Some(tasks) = &tasks {
            self.check_tasks(tasks)?;
        }
        let parsed = (0..n)
            .map(|i| {
                if mask.as_ref().is_some_and(|m| !m[i]) {
                    return Ok(None);
                }
                let row: Vec<f64> = a.row(i).to_vec();
                Action::from_parts(kind, &row)
                    .map(Some)
                    .map_err(|e| value_error(format!("world {i}: {e}")))
            })
            .collect::<PyResult<Vec<Option<Action>>>>()?;
        let table = self.table;
        let judge = tasks.is_some();
        let mut work: Vec<Work> = self
            .worlds
            .iter_mut()
            .zip(&self.starts)
            .zip(parsed)
            .zip(tasks.into_iter().flatten().chain(std::iter::repeat(None)))
            .map(|(((world, start), action), task)| Work {
                world,
                start: start.as_ref(),
                action,
                task,
                verdict: (false, Vec::new()),
            })
            .collect();
        let per_thread = n.div_ceil(self.threads).max(1);
        let run = |chunk: &mut [Work]| {
            for w in chunk.iter_mut() {
                if let Some(action) = &w.action {
                    w.world.step(action);
                }
                if judge {
                    w.verdict = judge_world(table, w.world, w.start, w.task.as_deref());
                }
            }
        };
        py.allow_threads(|| {
            if n <= per_thread {
                // One thread's worth: stepped here, not on a thread spawned for it (a spawn
                // and join cost 0.03-0.1 ms a step, a few percent of a world-step).
                run(&mut work);
            } else {
                std::thread::scope(|s| {
                    for chunk in work.chunks_mut(per_thread) {
                        s.spawn(move || run(chunk));
                    }
                })
            }
        });
        let mut rewards = Vec::with_capacity(n);
        let mut terminated = Vec::with_capacity(n);
        let mut truncated = Vec::with_capacity(n);
        let mut completed = Vec::with_capacity(n);
        let mut ended = Vec::new();
        for (i, (w, elapsed)) in work.into_iter().zip(&mut self.elapsed).enumerate() {
            let stepped = w.action.is_some();
            *elapsed += u64::from(stepped);
            if !judge {
                continue;
            }
            let (done, names) = w.verdict;
            let done = stepped && done;
            let late = stepped && self.max_episode_steps.is_some_and(|m| *elapsed >= m);
            rewards.push(f64::from(u8::from(done)));
            terminated.push(done);
            truncated.push(late);
            completed.push(PyList::new(py, names)?.into_any().unbind());
            if done || late {
                ended.push(i);
            }
        }
        if !judge {
            return Ok(None);
        }
        Ok(Some((
            rewards.into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
            completed.into_pyarray(py),
            ended,
        )))
    }

    /// Robot state vectors, N x 15 (float32).
    fn robot_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        stack(self.worlds.iter().map(|w| w.robot_obs().to_vec())).into_pyarray(py)
    }

    /// Scene state vectors, N x 24 (float32).
    fn scene_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        stack(self.worlds.iter().map(|w| w.scene_obs())).into_pyarray(py)
    }

    /// Every world's cameras in one submission: `{"rgb_obs": {"rgb_NAME": N x H x W x 3
    /// uint8}, "depth_obs": {"depth_NAME": N x H x W float32}}`; empty without a renderer.
    fn images<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let Some(renderer) = self.renderer.as_mut() else {
            return Ok(out);
        };
        let refs: Vec<&World> = self.worlds.iter().collect();
        let mut images = render_worlds(renderer, &refs).map_err(runtime_error)?;
        let rgb = PyDict::new(py);
        let depth = PyDict::new(py);
        let n = images.len();
        let cameras: Vec<(String, usize, usize)> = images[0]
            .iter()
            .map(|c| {
                (
                    c.name.clone(),
                    c.frame.width as usize,
                    c.frame.height as usize,
                )
            })
            .collect();
        for (c, (name, w, h)) in cameras.into_iter().enumerate() {
            // The first world's buffers become the batch's (taken, not copied: with one world
            // that is the whole batch); the others are appended to them.
            let first = &mut images[0][c].frame;
            let mut colours = std::mem::take(&mut first.rgb);
            let mut depths = std::mem::take(&mut first.depth);
            colours.reserve_exact((n - 1) * h * w * 3);
            depths.reserve_exact((n - 1) * h * w);
            for world in &images[1..] {
                colours.extend_from_slice(&world[c].frame.rgb);
                depths.extend_from_slice(&world[c].frame.depth);
            }
            let colours = Array4::from_shape_vec((n, h, w, 3), colours).map_err(runtime_error)?;
            let depths = Array3::from_shape_vec((n, h, w), depths).map_err(runtime_error)?;
            rgb.set_item(format!("rgb_{name}"), colours.into_pyarray(py))?;
            depth.set_item(format!("depth_{name}"), depths.into_pyarray(py))?;
        }
        out.set_item("rgb_obs", rgb)?;
        out.set_item("depth_obs", depth)?;
        Ok(out)
    }

    /// Judges every world from one snapshot each: whether its task (`None`: no task) is
    /// done since its last reset, and every task it completed since then.
    fn judge<'py>(&self, py: Python<'py>, tasks: Vec<Option<String>>) -> PyResult<Verdicts<'py>> {
        self.check_tasks(&tasks)?;
        let judged =
            self.worlds
                .iter()
                .zip(&self.starts)
                .zip(&tasks)
                .map(|((world, start), task)| {
                    judge_world(self.table, world, start.as_ref(), task.as_deref())
                });
        verdicts(py, judged)
    }
}

/// Per world, whether its task is done (a bool array) and the names of the tasks it
/// completed (an object array of lists).
type Verdicts<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<PyObject>>);

/// A judged step: rewards, terminated, truncated, the tasks completed (per world) and the
/// worlds whose episode ended.
type Outcome<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<PyObject>>,
    Vec<usize>,
);

fn verdicts<'py>(
    py: Python<'py>,
    judged: impl Iterator<Item = (bool, Vec<String>)>,
) -> PyResult<Verdicts<'py>> {
    let mut done = Vec::new();
    let mut names = Vec::new();
    for (d, n) in judged {
        done.push(d);
        names.push(PyList::new(py, n)?.into_any().unbind());
    }
    Ok((done.into_pyarray(py), names.into_pyarray(py)))
}

/// One world's share of a step: its action (`None`: not stepped) and its task to judge.
struct Work<'a> {
    world: &'a mut World,
    start: Option<&'a Snapshot>,
    action: Option<Action>,
    task: Option<String>,
    verdict: (bool, Vec<String>),
}

/// Whether `task` is done in `world` since `start` (never before a first reset), and every
/// task of `table` completed since then.
fn judge_world(
    table: &TaskTable,
    world: &World,
    start: Option<&Snapshot>,
    task: Option<&str>,
) -> (bool, Vec<String>) {
    let Some(start) = start else {
        return (false, Vec::new());
    };
    let now = world.snapshot();
    let names: Vec<String> = table
        .tasks
        .iter()
        .filter(|t| matches!(t.check.is_done(start, &now), Ok(true)))
        .map(|t| t.name.clone())
        .collect();
    let done = task.is_some_and(|t| names.iter().any(|n| n == t));
    (done, names)
}

/// Rows of equal length as an N x len array.
fn stack(rows: impl Iterator<Item = Vec<f32>>) -> Array2<f32> {
    let rows: Vec<Vec<f32>> = rows.collect();
    let len = rows.first().map_or(0, Vec::len);
    let flat: Vec<f32> = rows.into_iter().flatten().collect();
    Array2::from_shape_vec((flat.len() / len.max(1), len), flat)
        .expect("every world of one scene has vectors of one length")
}
