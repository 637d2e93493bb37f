//! Recording rollouts to MCAP: camera images, calibration and the transform tree with
//! Foxglove's protobuf schemas, the state vectors, actions, instructions and task events as
//! JSON with a JSON schema, and a `playtable` metadata record that says how to replay it.
//!
//! Times are simulated: control step `t` is logged at `t` control periods after the reset, so
//! the same rollout gives the same file. A message at step `t` describes the state before the
//! action of step `t`; the action at `t` takes the world to step `t + 1`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::schemas::{
    CameraCalibration, FrameTransform, FrameTransforms, Quaternion, RawImage, Timestamp, Vector3,
};
use foxglove::Encode;
use playtable_sim::chains::SymState;
use playtable_sim::{Action, World};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::env::CameraImage;
use crate::eval::ChainResult;

/// Errors of writing or reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP layer failed.
    #[error("{path}: MCAP: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The file is not a complete playtable recording.
    #[error("{path}: not a playtable recording: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is missing or wrong.
        message: String,
    },
}

/// How the world was reset before step 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// `World::reset_from_obs` with CALVIN's vectors.
    Obs {
        /// Robot state vector.
        robot_obs: Vec<f32>,
        /// Scene state vector.
        scene_obs: Vec<f32>,
    },
    /// `World::reset_random(seed)`.
    Random {
        /// Layout seed.
        seed: u64,
    },
}

/// The evaluation chain a recording comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainMeta {
    /// Index in the chain list.
    pub index: usize,
    /// Initial symbolic state.
    pub state: SymState,
    /// The five tasks.
    pub tasks: Vec<String>,
}

/// What a recording needs to be replayed: the `playtable` metadata record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    /// The scene as it was named on the command line (a bundled name or a path).
    pub scene: String,
    /// The scene's own name.
    pub scene_name: String,
    /// Content hash of the scene file and its assets.
    pub scene_hash: String,
    /// Run seed.
    pub seed: u64,
    /// The reset before step 0.
    pub start: Start,
    /// The chain, for evaluation recordings.
    pub chain: Option<ChainMeta>,
    /// Policy name (`actions` for an action file).
    pub policy: String,
    /// playtable version that wrote the file.
    pub playtable_version: String,
    /// Renderer that made the images (adapter, backend, driver), if any.
    pub renderer: Option<String>,
    /// The scene's `[variation]` as drawn with this seed (`eval --vary`), if any.
    #[serde(default)]
    pub variation_seed: Option<u64>,
}

impl RecordingMeta {
    /// The metadata of a recording of `scene` (as named on the command line, with its own
    /// name and content hash) from `start`, by `policy`; no seed, chain, renderer or
    /// variation until set.
    pub fn new(
        scene: &str,
        scene_name: &str,
        scene_hash: &str,
        start: Start,
        policy: &str,
    ) -> RecordingMeta {
        RecordingMeta {
            scene: scene.to_string(),
            scene_name: scene_name.to_string(),
            scene_hash: scene_hash.to_string(),
            seed: 0,
            start,
            chain: None,
            policy: policy.to_string(),
            playtable_version: env!("CARGO_PKG_VERSION").to_string(),
            renderer: None,
            variation_seed: None,
        }
    }
}

/// Name of the metadata record and of its JSON key.
pub const META_NAME: &str = "playtable";

const STATE_SCHEMA: &str = r#"{"type":"object","properties":{"step":{"type":"integer"},"values":{"type":"array","items":{"type":"number"}}},"required":["step","values"]}"#;
const ACTION_SCHEMA: &str = r#"{"type":"object","properties":{"step":{"type":"integer"},"action":{"type":"object","description":"playtable Action: {CartesianRel: [7]} | {CartesianAbs: {position, orientation, gripper}} | {JointRel: [8]} | {JointAbs: [8]}"}},"required":["step","action"]}"#;
const INSTRUCTION_SCHEMA: &str = r#"{"type":"object","properties":{"step":{"type":"integer"},"subtask":{"type":"integer"},"task":{"type":"string"},"instruction":{"type":"string"}},"required":["step","subtask","task","instruction"]}"#;
const EVENT_SCHEMA: &str = r#"{"type":"object","properties":{"step":{"type":"integer"},"subtask":{"type":"integer"},"task":{"type":"string"},"event":{"type":"string","enum":["started","succeeded","failed","chain_ended"]},"reason":{"type":"string"},"completed":{"type":"integer"}},"required":["step","event"]}"#;

/// Topics of the JSON channels.
pub mod topics {
    /// CALVIN's robot state vector.
    pub const ROBOT_OBS: &str = "/robot_obs";
    /// CALVIN's scene state vector.
    pub const SCENE_OBS: &str = "/scene_obs";
    /// The action applied at a step.
    pub const ACTION: &str = "/action";
    /// The instruction of each subtask.
    pub const INSTRUCTION: &str = "/instruction";
    /// Subtask started / succeeded / failed.
    pub const EVENTS: &str = "/events";
    /// Every body and camera frame.
    pub const TF: &str = "/tf";
}

struct CameraChannels {
    rgb: u16,
    depth: u16,
    calibration: u16,
}

/// Writes one rollout to an MCAP file: to `.NAME.partial` first, renamed to `NAME` by
/// [`Recorder::finish`]. Dropped unfinished (an error, a panic), it removes the partial file,
/// so a file under the final name is always complete.
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    tmp: PathBuf,
    period_ns: u64,
    image_schemas: Option<(u16, u16)>,
    cameras: BTreeMap<String, CameraChannels>,
    json: BTreeMap<&'static str, u16>,
    tf: u16,
    sequence: u32,
}

/// The temporary name a recording is written under until it is complete.
pub fn partial_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial"))
}

impl Recorder {
    /// Starts a recording of a world whose control period is `period_s` seconds.
    pub fn create(
        path: &Path,
        meta: &RecordingMeta,
        period_s: f64,
    ) -> Result<Recorder, RecordError> {
        let tmp = partial_path(path);
        let io = |source| RecordError::Io {
            path: tmp.clone(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(&tmp).map_err(io)?;
        let mut rec = Recorder {
            writer: None,
            path: path.to_path_buf(),
            tmp: tmp.clone(),
            period_ns: (period_s * 1e9).round() as u64,
            image_schemas: None,
            cameras: BTreeMap::new(),
            json: BTreeMap::new(),
            tf: 0,
            sequence: 0,
        };
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("")
            .library(format!("playtable {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| rec.mcap(e))?;
        rec.writer = Some(writer);
        let meta_json = serde_json::to_string(meta).map_err(|e| rec.format(e.to_string()))?;
        let mut fields = BTreeMap::new();
        fields.insert("meta".to_string(), meta_json);
        fields.insert("scene".to_string(), meta.scene_name.clone());
        fields.insert("scene_hash".to_string(), meta.scene_hash.clone());
        fields.insert("policy".to_string(), meta.policy.clone());
        fields.insert("seed".to_string(), meta.seed.to_string());
        if let Some(c) = &meta.chain {
            fields.insert("chain".to_string(), c.index.to_string());
        }
        fields.insert(
            "playtable_version".to_string(),
            meta.playtable_version.clone(),
        );
        if let Some(r) = &meta.renderer {
            fields.insert("renderer".to_string(), r.clone());
        }
        if let Some(v) = meta.variation_seed {
            fields.insert("variation_seed".to_string(), v.to_string());
        }
        let w = rec.writer()?;
        w.write_metadata(&mcap::records::Metadata {
            name: META_NAME.to_string(),
            metadata: fields,
        })
        .map_err(|e| rec.mcap(e))?;
        for (topic, schema) in [
            (topics::ROBOT_OBS, STATE_SCHEMA),
            (topics::SCENE_OBS, STATE_SCHEMA),
            (topics::ACTION, ACTION_SCHEMA),
            (topics::INSTRUCTION, INSTRUCTION_SCHEMA),
            (topics::EVENTS, EVENT_SCHEMA),
        ] {
            let id = rec.add_json_channel(topic, schema)?;
            rec.json.insert(topic, id);
        }
        let tf_schema = rec.add_protobuf_schema::<FrameTransforms>()?;
        rec.tf = rec.add_channel(tf_schema, topics::TF, "protobuf")?;
        Ok(rec)
    }

    /// An MCAP writer error, with its causes: mcap's own text for an I/O failure does not
    /// say which (`No space left on device` is the source's).
    fn mcap(&self, e: impl std::error::Error) -> RecordError {
        let mut message = e.to_string();
        let mut source = e.source();
        while let Some(s) = source {
            message.push_str(&format!(": {s}"));
            source = s.source();
        }
        RecordError::Mcap {
            path: self.tmp.clone(),
            message,
        }
    }

    fn format(&self, message: String) -> RecordError {
        RecordError::Format {
            path: self.tmp.clone(),
            message,
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        let err = self.format("the recording is already finished".into());
        self.writer.as_mut().ok_or(err)
    }

    fn add_json_channel(&mut self, topic: &str, schema: &str) -> Result<u16, RecordError> {
        let name = format!("playtable{}", topic.replace('/', "."));
        let id = self
            .writer()?
            .add_schema(&name, "jsonschema", schema.as_bytes());
        let id = id.map_err(|e| self.mcap(e))?;
        self.add_channel(id, topic, "json")
    }

    fn add_protobuf_schema<T: Encode>(&mut self) -> Result<u16, RecordError> {
        let schema = T::get_schema().ok_or_else(|| self.format("a schema is missing".into()))?;
        let id = self
            .writer()?
            .add_schema(&schema.name, &schema.encoding, &schema.data);
        id.map_err(|e| self.mcap(e))
    }

    fn add_channel(
        &mut self,
        schema: u16,
        topic: &str,
        encoding: &str,
    ) -> Result<u16, RecordError> {
        let id = self
            .writer()?
            .add_channel(schema, topic, encoding, &BTreeMap::new());
        id.map_err(|e| self.mcap(e))
    }

    fn time(&self, step: u64) -> u64 {
        step * self.period_ns
    }

    fn write(&mut self, channel: u16, step: u64, data: &[u8]) -> Result<(), RecordError> {
        let time = self.time(step);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        self.sequence += 1;
        let r = self.writer()?.write_to_known_channel(&header, data);
        r.map_err(|e| self.mcap(e))
    }

    fn write_json(
        &mut self,
        topic: &'static str,
        step: u64,
        value: &impl Serialize,
    ) -> Result<(), RecordError> {
        let channel = self.json[topic];
        let bytes = serde_json::to_vec(value).map_err(|e| self.format(e.to_string()))?;
        self.write(channel, step, &bytes)
    }

    fn write_proto<T: Encode>(
        &mut self,
        channel: u16,
        step: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(0));
        msg.encode(&mut buf)
            .map_err(|e| self.format(format!("encoding a message: {e}")))?;
        self.write(channel, step, &buf)
    }

    fn camera_channels(&mut self, name: &str) -> Result<(u16, u16, u16), RecordError> {
        if let Some(c) = self.cameras.get(name) {
            return Ok((c.rgb, c.depth, c.calibration));
        }
        let (image, calib) = match self.image_schemas {
            Some(s) => s,
            None => {
                let s = (
                    self.add_protobuf_schema::<RawImage>()?,
                    self.add_protobuf_schema::<CameraCalibration>()?,
                );
                self.image_schemas = Some(s);
                s
            }
        };
        let c = CameraChannels {
            rgb: self.add_channel(image, &format!("/camera/{name}/rgb"), "protobuf")?,
            depth: self.add_channel(image, &format!("/camera/{name}/depth"), "protobuf")?,
            calibration: self.add_channel(
                calib,
                &format!("/camera/{name}/calibration"),
                "protobuf",
            )?,
        };
        let ids = (c.rgb, c.depth, c.calibration);
        self.cameras.insert(name.to_string(), c);
        Ok(ids)
    }

    /// Logs the state at control step `step`: the state vectors, the transform tree and the
    /// camera images with their calibration.
    pub fn observation(
        &mut self,
        step: u64,
        world: &World,
        images: &[CameraImage],
    ) -> Result<(), RecordError> {
        let robot_obs = world.robot_obs();
        let scene_obs = world.scene_obs();
        // Serialized from f32 directly, so numbers are written in their shortest exact form.
        #[derive(Serialize)]
        struct State<'a> {
            step: u64,
            values: &'a [f32],
        }
        self.write_json(
            topics::ROBOT_OBS,
            step,
            &State {
                step,
                values: &robot_obs,
            },
        )?;
        self.write_json(
            topics::SCENE_OBS,
            step,
            &State {
                step,
                values: &scene_obs,
            },
        )?;
        let stamp = Some(self.timestamp(step));
        let mut transforms: Vec<FrameTransform> = world
            .body_poses()
            .into_iter()
            .map(|(name, pose)| {
                transform(
                    stamp,
                    &name,
                    pose.translation.to_array(),
                    pose.rotation.to_array(),
                )
            })
            .collect();
        for im in images {
            let (t, q) = optical_pose(&im.spec);
            transforms.push(transform(stamp, &camera_frame(&im.name), t, q));
        }
        let tf = self.tf;
        self.write_proto(tf, step, &FrameTransforms { transforms })?;
        for im in images {
            let (rgb, depth, calib) = self.camera_channels(&im.name)?;
            let f = &im.frame;
            let frame_id = camera_frame(&im.name);
            let color = RawImage {
                timestamp: stamp,
                frame_id: frame_id.clone(),
                width: f.width,
                height: f.height,
                encoding: "rgb8".into(),
                step: f.width * 3,
                data: f.rgb.clone().into(),
            };
            self.write_proto(rgb, step, &color)?;
            let depth_bytes: Vec<u8> = f.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
            let depth_msg = RawImage {
                timestamp: stamp,
                frame_id: frame_id.clone(),
                width: f.width,
                height: f.height,
                encoding: "32FC1".into(),
                step: f.width * 4,
                data: depth_bytes.into(),
            };
            self.write_proto(depth, step, &depth_msg)?;
            let k = im.spec.intrinsics();
            let (fx, fy, cx, cy) = (k.fx as f64, k.fy as f64, k.cx as f64, k.cy as f64);
            let calibration = CameraCalibration {
                timestamp: stamp,
                frame_id,
                width: f.width,
                height: f.height,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            };
            self.write_proto(calib, step, &calibration)?;
        }
        Ok(())
    }

    fn timestamp(&self, step: u64) -> Timestamp {
        let ns = self.time(step);
        Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
    }

    /// Logs the action applied at control step `step`.
    pub fn action(&mut self, step: u64, action: &Action) -> Result<(), RecordError> {
        #[derive(Serialize)]
        struct Step<'a> {
            step: u64,
            action: &'a Action,
        }
        self.write_json(topics::ACTION, step, &Step { step, action })
    }

    /// Logs the start of a subtask and its instruction.
    pub fn subtask(
        &mut self,
        step: u64,
        subtask: usize,
        task: &str,
        instruction: &str,
    ) -> Result<(), RecordError> {
        self.write_json(
            topics::INSTRUCTION,
            step,
            &json!({"step": step, "subtask": subtask, "task": task, "instruction": instruction}),
        )?;
        self.write_json(
            topics::EVENTS,
            step,
            &json!({"step": step, "subtask": subtask, "task": task, "event": "started"}),
        )
    }

    /// Logs a subtask's end: `failure` holds the reason when it failed.
    pub fn subtask_ended(
        &mut self,
        step: u64,
        subtask: usize,
        task: &str,
        failure: Option<&str>,
    ) -> Result<(), RecordError> {
        let mut v = json!({"step": step, "subtask": subtask, "task": task,
            "event": if failure.is_some() { "failed" } else { "succeeded" }});
        if let Some(why) = failure {
            v["reason"] = json!(why);
        }
        self.write_json(topics::EVENTS, step, &v)
    }

    /// Logs the chain's outcome.
    pub fn outcome(&mut self, result: &ChainResult) -> Result<(), RecordError> {
        let step: u64 = result.steps.iter().map(|s| *s as u64).sum();
        self.write_json(
            topics::EVENTS,
            step,
            &json!({"step": step, "event": "chain_ended", "completed": result.completed}),
        )
    }

    /// Completes the file and moves it to its final name.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let mut writer = self
            .writer
            .take()
            .ok_or_else(|| self.format("finished twice".into()))?;
        writer.finish().map_err(|e| self.mcap(e))?;
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| self.mcap(e.into_error()))?;
        let io = |source| RecordError::Io {
            path: self.tmp.clone(),
            source,
        };
        file.sync_all().map_err(io)?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|source| RecordError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.path.clone())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            // Unfinished: never leave a file that could pass for a recording.
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The transform-tree frame of a camera (optical convention: x right, y down, z forward).
pub fn camera_frame(name: &str) -> String {
    format!("camera/{name}")
}

fn transform(stamp: Option<Timestamp>, child: &str, t: [f32; 3], q: [f32; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: stamp,
        parent_frame_id: "world".into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 {
            x: t[0] as f64,
            y: t[1] as f64,
            z: t[2] as f64,
        }),
        rotation: Some(Quaternion {
            x: q[0] as f64,
            y: q[1] as f64,
            z: q[2] as f64,
            w: q[3] as f64,
        }),
    }
}

/// The world pose of a camera's optical frame: the renderer's OpenGL camera (y up, looking
/// down -z) turned half a turn about its x axis.
fn optical_pose(spec: &playtable_render::CameraSpec) -> ([f32; 3], [f32; 4]) {
    let world_from_gl = spec.view().inverse();
    let flip = glam::Mat4::from_diagonal(glam::Vec4::new(1.0, -1.0, -1.0, 1.0));
    let (_, rotation, translation) = (world_from_gl * flip).to_scale_rotation_translation();
    (translation.to_array(), rotation.normalize().to_array())
}
