//! ONNX models as policies (`onnx:PATH`), run in-process by `tract-onnx` (pure Rust, CPU).
//!
//! The contract, matched by tensor name (docs/policies.md has the table):
//!
//! | input | shape | type |
//! |---|---|---|
//! | `robot_obs` | [1, 15] | f32 |
//! | `scene_obs` | [1, 6 + 6 per block] (24 in CALVIN's scenes) | f32 |
//! | `rgb_static`, `rgb_gripper` | [1, H, W, 3] (200x200, 84x84) | u8 |
//! | `depth_static`, `depth_gripper` | [1, H, W] or [1, H, W, 1] (metres) | f32 |
//! | `task_index` | [1] | i64, the index in `playtable tasks list` |
//! | `instruction_embedding` | [1, D] | f32, from the embeddings file |
//!
//! and one output `action`, [1, A] or a chunk [1, K, A] of f32, where A is the length of the
//! action type (7 for `cartesian_rel`, 7 or 8 for `cartesian_abs`, 8 for the joint types). A
//! symbolic dimension (a batch axis exported as dynamic) is fixed to the contract's size.
//!
//! The model is loaded, checked and optimized once per run ([`OnnxModel::load`]); each chain's
//! policy shares the optimized plan. Inference is single-threaded and deterministic: the same
//! model and inputs give bit-identical actions on every run, and on every x86-64 machine with
//! AVX2 and FMA ([`crate::kernels`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use playtable_sim::{Action, TaskTable};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use crate::chunk::ChunkSpec;
use crate::spec::{LoadError, OnnxOptions};
use crate::{Embeddings, Observation, Policy, PolicyError};

/// The metadata property (ONNX `metadata_props`) naming the action type.
pub const ACTION_TYPE_KEY: &str = "playtable.action_type";
/// The metadata property with how many actions of a chunk to execute.
pub const EXECUTE_KEY: &str = "playtable.execute";

/// What an input of the model is fed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feed {
    RobotObs,
    SceneObs,
    Rgb(Camera),
    Depth(Camera),
    TaskIndex,
    Embedding,
}

/// The cameras, by their observation names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Camera {
    Static,
    Gripper,
}

impl Camera {
    fn name(self) -> &'static str {
        match self {
            Camera::Static => "static",
            Camera::Gripper => "gripper",
        }
    }

    /// CALVIN's image size (height, width).
    fn size(self) -> (usize, usize) {
        match self {
            Camera::Static => (200, 200),
            Camera::Gripper => (84, 84),
        }
    }
}

impl Feed {
    fn from_name(name: &str) -> Option<Feed> {
        Some(match name {
            "robot_obs" => Feed::RobotObs,
            "scene_obs" => Feed::SceneObs,
            "rgb_static" => Feed::Rgb(Camera::Static),
            "rgb_gripper" => Feed::Rgb(Camera::Gripper),
            "depth_static" => Feed::Depth(Camera::Static),
            "depth_gripper" => Feed::Depth(Camera::Gripper),
            "task_index" => Feed::TaskIndex,
            "instruction_embedding" => Feed::Embedding,
            _ => return None,
        })
    }
}

/// The input names of the contract, for error messages.
const INPUT_NAMES: &str = "robot_obs, scene_obs, rgb_static, rgb_gripper, depth_static, \
                           depth_gripper, task_index, instruction_embedding";

/// One input of a loaded model: what feeds it, and the exact shape it was fixed to.
#[derive(Debug, Clone)]
struct Input {
    name: String,
    feed: Feed,
    shape: Vec<usize>,
}

/// A loaded, checked and optimized ONNX policy model, shared by the chains of a run.
#[derive(Debug)]
pub struct OnnxModel {
    path: PathBuf,
    plan: Arc<TypedSimplePlan>,
    inputs: Vec<Input>,
    chunk: ChunkSpec,
    action_len: usize,
    embeddings: Option<Embeddings>,
    /// FNV-1a of the model's bytes and the embeddings file's.
    hash: String,
}

impl OnnxModel {
    /// Loads the model at `options.path`, checks its inputs and output against the contract
    /// and optimizes it for the contract's shapes.
    pub fn load(options: &OnnxOptions) -> Result<OnnxModel, LoadError> {
        let path = &options.path;
        let model_err = |reason: String| LoadError::Model {
            path: path.clone(),
            reason,
        };
        let bytes = std::fs::read(path).map_err(|source| LoadError::Read {
            path: path.clone(),
            source,
        })?;
        // Before tract first asks the CPU what it has: the same kernels on every machine.
        crate::kernels::pin().map_err(&model_err)?;
        let onnx = tract_onnx::onnx();
        let proto = onnx
            .proto_model_for_read(&mut bytes.as_slice())
            .map_err(|e| model_err(format!("not an ONNX model: {e:#}")))?;
        let dir = path.parent().and_then(Path::to_str);
        let mut model = onnx
            .parse(&proto, dir)
            .map_err(|e| model_err(format!("{e:#}")))?
            .model;

        let property = |key: &str| -> Option<String> {
            let t = model
                .properties
                .get(&format!("onnx.metadata_props.{key}"))?;
            t.try_as_plain_ram()
                .ok()?
                .to_scalar::<String>()
                .ok()
                .cloned()
        };
        let contract = |message: String| LoadError::Contract {
            path: path.clone(),
            message,
        };
        let action_type = match options
            .action_type
            .clone()
            .or_else(|| property(ACTION_TYPE_KEY))
        {
            None => "cartesian_rel",
            Some(t) => ChunkSpec::action_type(&t).map_err(contract)?,
        };
        let execute = match options.execute {
            Some(n) => Some(n),
            None => match property(EXECUTE_KEY) {
                None => None,
                Some(s) => Some(s.trim().parse::<usize>().ok().filter(|n| *n > 0).ok_or_else(
                    || contract(format!("metadata {EXECUTE_KEY} = `{s}`: expected a whole number of at least 1")),
                )?),
            },
        };
        let mut hash = playtable_sim::hash::Fnv1a::default();
        hash.part(&bytes);
        let embeddings = match options.embeddings.as_deref() {
            Some(p) => {
                let (e, text) = Embeddings::read(p)?;
                hash.part(text.as_bytes());
                Some(e)
            }
            None => None,
        };

        let mut inputs = Vec::new();
        let outlets = model
            .input_outlets()
            .map_err(|e| model_err(format!("{e:#}")))?
            .to_vec();
        for (ix, outlet) in outlets.iter().enumerate() {
            let name = model.node(outlet.node).name.clone();
            let feed = Feed::from_name(&name).ok_or_else(|| {
                contract(format!(
                    "input `{name}` is not in the contract: expected inputs named {INPUT_NAMES}"
                ))
            })?;
            let (dtype, expected) = contract_shape(feed, embeddings.as_ref());
            let fact = model
                .input_fact(ix)
                .map_err(|e| model_err(format!("{e:#}")))?
                .clone();
            if let Some(dt) = fact.datum_type.concretize() {
                if dt != dtype {
                    return Err(contract(format!(
                        "input `{name}` is {dt:?}: expected {dtype:?}"
                    )));
                }
            }
            let shape = fix_shape(&name, &fact, &expected).map_err(contract)?;
            if feed == Feed::Embedding && embeddings.is_none() {
                return Err(contract(format!(
                    "input `{name}` needs an embeddings file: onnx:{},embeddings=FILE",
                    path.display()
                )));
            }
            model
                .set_input_fact(ix, InferenceFact::dt_shape(dtype, shape.clone()))
                .map_err(|e| model_err(format!("{e:#}")))?;
            inputs.push(Input { name, feed, shape });
        }
        if inputs.is_empty() {
            return Err(contract(format!(
                "the model has no inputs: expected some of {INPUT_NAMES}"
            )));
        }

        let outputs = model
            .output_outlets()
            .map_err(|e| model_err(format!("{e:#}")))?
            .to_vec();
        let output_name = |o: &OutletId| {
            model
                .outlet_label(*o)
                .map(str::to_string)
                .unwrap_or_else(|| model.node(o.node).name.clone())
        };
        let names: Vec<String> = outputs.iter().map(output_name).collect();
        let Some(action_ix) = names.iter().position(|n| n == "action") else {
            return Err(contract(format!(
                "no output named `action` (the model's outputs: {})",
                names.join(", ")
            )));
        };
        model
            .select_output_outlets(&[outputs[action_ix]])
            .map_err(|e| model_err(format!("{e:#}")))?;
        let typed = model.into_optimized().map_err(|e| {
            model_err(format!(
                "cannot be prepared for the contract's shapes: {e:#}"
            ))
        })?;
        let out_fact = typed
            .output_fact(0)
            .map_err(|e| model_err(format!("{e:#}")))?
            .clone();
        let chunk = ChunkSpec {
            action_type,
            execute,
        };
        let out_shape: Option<Vec<usize>> = out_fact.shape.as_concrete().map(|s| s.to_vec());
        let action_len = match out_shape.as_deref() {
            Some([1, a]) | Some([1, _, a]) if chunk.lengths().contains(a) => *a,
            _ => {
                return Err(contract(format!(
                    "output `action` has shape {}: expected [1, {a}] or a chunk [1, K, {a}] of {action_type}",
                    out_shape.map_or_else(|| format!("{:?}", out_fact.shape), |s| format!("{s:?}")),
                    a = chunk.lengths_text()
                )))
            }
        };
        if out_fact.datum_type != f32::datum_type() {
            return Err(contract(format!(
                "output `action` is {:?}: expected F32",
                out_fact.datum_type
            )));
        }
        if let (Some([1, k, _]), Some(n)) = (out_shape.as_deref(), execute) {
            if n > *k {
                return Err(contract(format!(
                    "execute {n}: the model's chunk has only {k} actions"
                )));
            }
        }
        let plan = typed
            .into_runnable()
            .map_err(|e| model_err(format!("{e:#}")))?;
        Ok(OnnxModel {
            path: path.clone(),
            plan,
            inputs,
            chunk,
            action_len,
            embeddings,
            hash: hash.hex(),
        })
    }

    /// FNV-1a hash of the model file and the embeddings file.
    pub fn content_hash(&self) -> &str {
        &self.hash
    }

    /// Whether the model has an image input (the cameras are rendered only then).
    pub fn needs_images(&self) -> bool {
        self.inputs
            .iter()
            .any(|i| matches!(i.feed, Feed::Rgb(_) | Feed::Depth(_)))
    }

    /// The model's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A policy running this model, for one chain.
    pub fn policy(self: &Arc<Self>) -> OnnxPolicy {
        OnnxPolicy {
            model: Arc::clone(self),
        }
    }

    /// The model's action chunk for one observation: the first `execute` actions of it.
    fn act(&self, obs: &Observation<'_>, instruction: &str) -> Result<Vec<Action>, PolicyError> {
        let mut feeds: TVec<TValue> = TVec::new();
        for input in &self.inputs {
            feeds.push(self.tensor(input, obs, instruction)?.into());
        }
        let out = self.plan.run(feeds).map_err(|e| {
            PolicyError(format!("{}: inference failed: {e:#}", self.path.display()))
        })?;
        let view = out[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| PolicyError(format!("output `action`: {e:#}")))?;
        let values: Vec<f64> = view.iter().map(|x| f64::from(*x)).collect();
        self.chunk
            .actions(&values, self.action_len, "output `action`")
    }

    /// The tensor for one input.
    fn tensor(
        &self,
        input: &Input,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Tensor, PolicyError> {
        let wrong = |got: String| {
            PolicyError(format!(
                "input `{}`: the model takes {:?}, the observation has {got}",
                input.name, input.shape
            ))
        };
        let f32_tensor = |data: &[f32]| -> Result<Tensor, PolicyError> {
            if data.len() != input.shape.iter().product::<usize>() {
                return Err(wrong(format!("{} numbers", data.len())));
            }
            Tensor::from_shape(&input.shape, data).map_err(|e| PolicyError(format!("{e:#}")))
        };
        match input.feed {
            Feed::RobotObs => f32_tensor(obs.robot_obs),
            Feed::SceneObs => f32_tensor(obs.scene_obs),
            Feed::Rgb(cam) | Feed::Depth(cam) => {
                let view = obs
                    .cameras
                    .iter()
                    .find(|c| c.name == cam.name())
                    .ok_or_else(|| wrong(format!("no `{}` camera image", cam.name())))?;
                let (h, w) = (view.height as usize, view.width as usize);
                if input.shape[1] != h || input.shape[2] != w {
                    return Err(wrong(format!("a {w}x{h} image")));
                }
                if matches!(input.feed, Feed::Rgb(_)) {
                    Tensor::from_shape(&input.shape, view.rgb)
                        .map_err(|e| PolicyError(format!("{e:#}")))
                } else {
                    f32_tensor(view.depth)
                }
            }
            Feed::TaskIndex => {
                let index = TaskTable::bundled()
                    .tasks
                    .iter()
                    .position(|t| t.instruction == instruction)
                    .ok_or_else(|| {
                        PolicyError(format!(
                            "input `task_index`: `{instruction}` is no task's instruction"
                        ))
                    })?;
                Tensor::from_shape(&input.shape, &[index as i64])
                    .map_err(|e| PolicyError(format!("{e:#}")))
            }
            Feed::Embedding => {
                let e = self.embeddings.as_ref().ok_or_else(|| {
                    PolicyError("input `instruction_embedding`: no embeddings file".into())
                })?;
                let v = e.get(instruction).ok_or_else(|| {
                    PolicyError(format!(
                        "input `instruction_embedding`: the embeddings file has no vector for `{instruction}`"
                    ))
                })?;
                f32_tensor(v)
            }
        }
    }
}

/// The type and shape the contract gives an input.
fn contract_shape(feed: Feed, embeddings: Option<&Embeddings>) -> (DatumType, Vec<Option<usize>>) {
    match feed {
        Feed::RobotObs => (f32::datum_type(), vec![Some(1), Some(15)]),
        // The length follows the scene (6 + 6 per block): checked against the observation.
        Feed::SceneObs => (f32::datum_type(), vec![Some(1), None]),
        Feed::Rgb(cam) => {
            let (h, w) = cam.size();
            (u8::datum_type(), vec![Some(1), Some(h), Some(w), Some(3)])
        }
        Feed::Depth(cam) => {
            let (h, w) = cam.size();
            (f32::datum_type(), vec![Some(1), Some(h), Some(w)])
        }
        Feed::TaskIndex => (i64::datum_type(), vec![Some(1)]),
        Feed::Embedding => (
            f32::datum_type(),
            vec![Some(1), embeddings.map(|e| e.dim())],
        ),
    }
}

/// The concrete shape of an input: the model's declared dimensions where they are numbers
/// (which must match the contract's), the contract's where they are symbolic.
fn fix_shape(
    name: &str,
    fact: &InferenceFact,
    expected: &[Option<usize>],
) -> Result<Vec<usize>, String> {
    let show = |dims: &[Option<usize>]| {
        let parts: Vec<String> = dims
            .iter()
            .map(|d| d.map_or_else(|| "N".to_string(), |n| n.to_string()))
            .collect();
        format!("[{}]", parts.join(", "))
    };
    let mut expected = expected.to_vec();
    // Depth may come with a trailing channel axis.
    let declared: Vec<Option<usize>> = fact
        .shape
        .dims()
        .map(|d| {
            d.concretize()
                .and_then(|t| t.to_i64().ok())
                .and_then(|n| usize::try_from(n).ok())
        })
        .collect();
    if name.starts_with("depth_") && declared.len() == 4 {
        expected.push(Some(1));
    }
    if fact.shape.is_open() && declared.is_empty() {
        // Rank unknown: the contract's shape.
    } else if declared.len() != expected.len() {
        return Err(format!(
            "input `{name}` has rank {} ({}): expected {}",
            declared.len(),
            show(&declared),
            show(&expected)
        ));
    }
    let mut shape = Vec::with_capacity(expected.len());
    for (i, want) in expected.iter().enumerate() {
        let got = declared.get(i).copied().flatten();
        match (got, *want) {
            (Some(g), Some(w)) if g != w => {
                return Err(format!(
                    "input `{name}` has shape {}: expected {}",
                    show(&declared),
                    show(&expected)
                ))
            }
            (Some(g), _) => shape.push(g),
            (None, Some(w)) => shape.push(w),
            (None, None) => {
                return Err(format!(
                    "input `{name}`: dimension {i} is symbolic and the contract does not fix it \
                     (expected {})",
                    show(&expected)
                ))
            }
        }
    }
    Ok(shape)
}

/// One chain's policy running an [`OnnxModel`].
#[derive(Debug)]
pub struct OnnxPolicy {
    model: Arc<OnnxModel>,
}

impl Policy for OnnxPolicy {
    fn needs_images(&self) -> bool {
        self.model.needs_images()
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        crate::first_action(self, obs, instruction)
    }

    fn try_chunk(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        self.model.act(obs, instruction)
    }
}
