//! Reading recordings back: the metadata, the per-step state vectors and actions, the task
//! events; bit-exact verification against a fresh simulation.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use playtable_sim::{Action, Scene, World};
use serde::Serialize;
use serde_json::Value;

use crate::record::{topics, RecordError, RecordingMeta, Start, META_NAME};

/// One channel of a recording.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelSummary {
    /// Schema name (`foxglove.RawImage`, `playtable.robot_obs`, ...).
    pub schema: String,
    /// Message encoding (`protobuf`, `json`).
    pub encoding: String,
    /// Messages on it.
    pub messages: u64,
}

/// A recording read into memory, less its images (see [`Recording::images`]).
#[derive(Debug, Clone)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// How it was made.
    pub meta: RecordingMeta,
    /// The action of each control step, in step order.
    pub actions: Vec<Action>,
    /// `robot_obs` at steps 0..=N.
    pub robot_obs: Vec<Vec<f32>>,
    /// `scene_obs` at steps 0..=N.
    pub scene_obs: Vec<Vec<f32>>,
    /// Task events (`/events`) in order.
    pub events: Vec<Value>,
    /// Instructions (`/instruction`) in order.
    pub instructions: Vec<Value>,
    /// Channels by topic.
    pub channels: BTreeMap<String, ChannelSummary>,
    /// Log time of the last message (ns).
    pub duration_ns: u64,
    bytes: Vec<u8>,
}

fn bad(path: &Path, message: impl Into<String>) -> RecordError {
    RecordError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Every chunk's CRC is checked as it is decompressed.
const CHECK_CRCS: mcap::read::Options = mcap::read::Options::ValidateChunkCrcs;

/// Checks the data section's CRC (MCAP's Data End record): it covers every byte from the start
/// of the file to that record, so a flipped byte anywhere in the chunks, their headers or the
/// records between them is found. A file whose writer left it 0 is not checked.
fn check_data_crc(bytes: &[u8]) -> Result<(), String> {
    // Footer record: opcode, length, summary start, summary offset start, summary CRC.
    const MAGIC: usize = 8;
    const FOOTER: usize = 1 + 8 + 8 + 8 + 4;
    const DATA_END: usize = 1 + 8 + 4;
    let incomplete = || "incomplete MCAP file: no footer".to_string();
    let footer = bytes
        .len()
        .checked_sub(MAGIC + FOOTER)
        .ok_or_else(incomplete)?;
    if bytes[footer] != 0x02 {
        return Err(incomplete());
    }
    let u64_at = |at: usize| {
        bytes
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    };
    let summary_start = u64_at(footer + 9).ok_or_else(incomplete)? as usize;
    let end = if summary_start == 0 {
        footer
    } else {
        summary_start
    };
    let data_end = end
        .checked_sub(DATA_END)
        .filter(|&d| d < bytes.len() && bytes[d] == 0x0f)
        .ok_or_else(|| {
            "damaged MCAP file: no Data End record where the footer points".to_string()
        })?;
    let saved = u32::from_le_bytes(
        bytes[data_end + 9..data_end + 13]
            .try_into()
            .expect("4 bytes"),
    );
    if saved != 0 {
        let computed = crc32fast::hash(&bytes[..data_end]);
        if computed != saved {
            return Err(format!(
                "damaged MCAP file: data section CRC {computed:08x}, the file says {saved:08x}"
            ));
        }
    }
    Ok(())
}

/// A message without the `PATH: ` its error already starts with (the caller adds it).
fn strip_path(message: &str, path: &Path) -> String {
    let prefix = format!("{}: ", path.display());
    message.strip_prefix(&prefix).unwrap_or(message).to_string()
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn json_field(path: &Path, topic: &str, v: &Value, field: &str) -> Result<u64, RecordError> {
    v[field].as_u64().ok_or_else(|| {
        bad(
            path,
            format!("a `{topic}` message has no integer `{field}`"),
        )
    })
}

fn floats(path: &Path, topic: &str, v: &Value) -> Result<Vec<f32>, RecordError> {
    serde_json::from_value(v["values"].clone())
        .map_err(|e| bad(path, format!("a `{topic}` message: `values`: {e}")))
}

impl Recording {
    /// Reads a recording; refuses files that are cut short or were not written by playtable.
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let bytes = playtable_sim::input::read_bytes(
            path,
            playtable_sim::input::limits::RECORDING,
            "MCAP recording",
        )
        .map_err(|e| bad(path, strip_path(&e.to_string(), path)))?;
        // A complete MCAP file ends with its footer and the magic; a cut one does not. Any
        // byte changed in the data section fails its CRC, checked before anything is parsed.
        check_data_crc(&bytes).map_err(|m| bad(path, m))?;
        let summary = mcap::Summary::read(&bytes)
            .map_err(|e| bad(path, format!("incomplete or damaged MCAP file ({e})")))?
            .ok_or_else(|| bad(path, "incomplete MCAP file: no summary section"))?;
        let index = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == META_NAME)
            .ok_or_else(|| bad(path, format!("no `{META_NAME}` metadata record")))?;
        let record = mcap::read::metadata(&bytes, index).map_err(|e| mcap_err(path, e))?;
        let meta_text = record
            .metadata
            .get("meta")
            .ok_or_else(|| bad(path, "the metadata record has no `meta` field"))?;
        let meta: RecordingMeta = serde_json::from_str(meta_text)
            .map_err(|e| bad(path, format!("metadata `meta`: {e}")))?;
        let mut rec = Recording {
            path: path.to_path_buf(),
            meta,
            actions: Vec::new(),
            robot_obs: Vec::new(),
            scene_obs: Vec::new(),
            events: Vec::new(),
            instructions: Vec::new(),
            channels: BTreeMap::new(),
            duration_ns: 0,
            bytes: Vec::new(),
        };
        for m in mcap::MessageStream::new_with_options(&bytes, CHECK_CRCS.into())
            .map_err(|e| mcap_err(path, e))?
        {
            let m = m.map_err(|e| bad(path, format!("damaged message data ({e})")))?;
            let topic = m.channel.topic.as_str();
            let entry = rec
                .channels
                .entry(topic.to_string())
                .or_insert_with(|| ChannelSummary {
                    schema: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    encoding: m.channel.message_encoding.clone(),
                    messages: 0,
                });
            entry.messages += 1;
            rec.duration_ns = rec.duration_ns.max(m.log_time);
            if m.channel.message_encoding != "json" {
                continue;
            }
            let v: Value = serde_json::from_slice(&m.data)
                .map_err(|e| bad(path, format!("a `{topic}` message is not JSON: {e}")))?;
            let expect_step = |len: usize, v: &Value| -> Result<(), RecordError> {
                let step = json_field(path, topic, v, "step")?;
                if step != len as u64 {
                    return Err(bad(
                        path,
                        format!("`{topic}`: expected step {len}, found step {step}"),
                    ));
                }
                Ok(())
            };
            match topic {
                topics::ROBOT_OBS => {
                    expect_step(rec.robot_obs.len(), &v)?;
                    rec.robot_obs.push(floats(path, topic, &v)?);
                }
                topics::SCENE_OBS => {
                    expect_step(rec.scene_obs.len(), &v)?;
                    rec.scene_obs.push(floats(path, topic, &v)?);
                }
                topics::ACTION => {
                    expect_step(rec.actions.len(), &v)?;
                    let a: Action = serde_json::from_value(v["action"].clone())
                        .map_err(|e| bad(path, format!("`{topic}`: {e}")))?;
                    rec.actions.push(a);
                }
                topics::EVENTS => rec.events.push(v),
                topics::INSTRUCTION => rec.instructions.push(v),
                _ => {}
            }
        }
        if rec.robot_obs.len() != rec.actions.len() + 1
            || rec.scene_obs.len() != rec.robot_obs.len()
        {
            return Err(bad(
                path,
                format!(
                    "{} actions need {} states, found {} robot_obs and {} scene_obs",
                    rec.actions.len(),
                    rec.actions.len() + 1,
                    rec.robot_obs.len(),
                    rec.scene_obs.len()
                ),
            ));
        }
        rec.bytes = bytes;
        Ok(rec)
    }

    /// Loads the recorded scene (`scene` overrides where to find it) and refuses it when its
    /// content differs from the recorded one.
    pub fn scene(&self, scene: Option<&str>) -> Result<Scene, ReplayError> {
        let spec = scene.unwrap_or(&self.meta.scene);
        let scene = Scene::load(spec)?;
        let hash = scene.content_hash()?;
        if hash != self.meta.scene_hash {
            return Err(ReplayError::SceneChanged {
                spec: spec.to_string(),
                recorded: self.meta.scene_hash.clone(),
                found: hash,
            });
        }
        Ok(match self.meta.variation_seed {
            Some(v) => scene.varied(v),
            None => scene,
        })
    }

    /// A fresh world of the recorded scene at the recorded step 0.
    pub fn start_world(&self, scene: &Scene) -> Result<World, ReplayError> {
        let mut world = World::new(scene)?;
        match &self.meta.start {
            Start::Obs {
                robot_obs,
                scene_obs,
            } => world.reset_from_obs(robot_obs, scene_obs)?,
            Start::Random { seed } => world.reset_random(*seed)?,
        }
        Ok(world)
    }

    /// Re-simulates every recorded action from the recorded start and compares each step's
    /// `robot_obs` and `scene_obs` bit for bit.
    pub fn verify(&self, scene: &Scene) -> Result<Verification, ReplayError> {
        let mut world = self.start_world(scene)?;
        let compare = |world: &World, step: usize| -> Option<Divergence> {
            let vectors: [(&str, Vec<f32>, &[f32]); 2] = [
                (
                    "robot_obs",
                    world.robot_obs().to_vec(),
                    &self.robot_obs[step],
                ),
                ("scene_obs", world.scene_obs(), &self.scene_obs[step]),
            ];
            for (what, now, then) in vectors {
                if now.len() != then.len() {
                    return Some(Divergence {
                        step,
                        what: what.to_string(),
                        index: now.len().min(then.len()),
                        recorded: f32::NAN,
                        replayed: f32::NAN,
                    });
                }
                if let Some(i) = (0..now.len()).find(|&i| now[i].to_bits() != then[i].to_bits()) {
                    return Some(Divergence {
                        step,
                        what: what.to_string(),
                        index: i,
                        recorded: then[i],
                        replayed: now[i],
                    });
                }
            }
            None
        };
        if let Some(d) = compare(&world, 0) {
            return Ok(Verification {
                steps: self.actions.len(),
                divergence: Some(d),
            });
        }
        for (i, a) in self.actions.iter().enumerate() {
            world.step(a);
            if let Some(d) = compare(&world, i + 1) {
                return Ok(Verification {
                    steps: self.actions.len(),
                    divergence: Some(d),
                });
            }
        }
        Ok(Verification {
            steps: self.actions.len(),
            divergence: None,
        })
    }

    /// The recorded colour images of camera `name`, in step order, as (width, height, rgb).
    pub fn images(&self, name: &str) -> Result<Vec<(u32, u32, Vec<u8>)>, RecordError> {
        use foxglove::Decode;
        let topic = format!("/camera/{name}/rgb");
        let mut out = Vec::new();
        let stream = mcap::MessageStream::new_with_options(&self.bytes, CHECK_CRCS.into())
            .map_err(|e| mcap_err(&self.path, e))?;
        for m in stream {
            let m = m.map_err(|e| mcap_err(&self.path, e))?;
            if m.channel.topic != topic {
                continue;
            }
            let data: Cow<'_, [u8]> = m.data;
            let img = foxglove::schemas::RawImage::decode(&data[..])
                .map_err(|e| bad(&self.path, format!("`{topic}`: {e}")))?;
            out.push((img.width, img.height, img.data.to_vec()));
        }
        Ok(out)
    }

    /// Names of the cameras with colour images, static cameras first as the renderer orders
    /// them (by topic).
    pub fn cameras(&self) -> Vec<String> {
        self.channels
            .keys()
            .filter_map(|t| {
                t.strip_prefix("/camera/")
                    .and_then(|r| r.strip_suffix("/rgb"))
            })
            .map(String::from)
            .collect()
    }
}

/// The first place a replay differs from its recording.
#[derive(Debug, Clone, Serialize)]
pub struct Divergence {
    /// Control step.
    pub step: usize,
    /// `robot_obs` or `scene_obs`.
    pub what: String,
    /// Element index.
    pub index: usize,
    /// The recorded value.
    pub recorded: f32,
    /// The replayed value.
    pub replayed: f32,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "step {}: {}[{}] recorded {:?} (bits {:08x}), replayed {:?} (bits {:08x})",
            self.step,
            self.what,
            self.index,
            self.recorded,
            self.recorded.to_bits(),
            self.replayed,
            self.replayed.to_bits()
        )
    }
}

/// The result of [`Recording::verify`].
#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    /// Actions replayed.
    pub steps: usize,
    /// The first divergence, if any.
    pub divergence: Option<Divergence>,
}

/// Errors of replaying a recording.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The scene could not be loaded or built.
    #[error(transparent)]
    Sim(#[from] playtable_sim::SimError),
    /// The scene's content hash could not be computed.
    #[error("scene: {0}")]
    Scene(String),
    /// The scene is not the one recorded.
    #[error("scene `{spec}` has changed since the recording (content hash {found}, recorded {recorded}): replaying it would not reproduce the recording; pass --scene with the recorded scene")]
    SceneChanged {
        /// Where the scene was loaded from.
        spec: String,
        /// The recorded hash.
        recorded: String,
        /// The hash of the scene found.
        found: String,
    },
}
