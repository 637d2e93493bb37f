//! Remote policies over websocket (`ws://HOST:PORT`), speaking openpi's policy-server
//! protocol so that its servers work unchanged: on connect the server sends its metadata (a
//! msgpack map); each request is a msgpack map of the observation (numpy arrays in
//! `msgpack_numpy`'s encoding, the instruction as `prompt`); each reply a map with `actions`,
//! [K, A] or [A]. A text frame is the server's error (openpi's server sends its traceback so).
//! openpi's protocol has no reset message: a new subtask drops what is left of the last chunk
//! and the next request carries the new prompt.
//!
//! One connection per worker: the policies of a run share a pool, each chain borrows one and
//! gives it back. A request that fails in transport (the server died, no reply within the
//! timeout) reconnects and is sent again, a bounded number of times; a reply that is not the
//! protocol's ends the chain at once with what was wrong.

mod connection;
pub mod wire;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use playtable_sim::Action;

use self::connection::{Connection, Failure};
use self::wire::{Array, Entry};
use crate::chunk::ChunkSpec;
use crate::spec::LoadError;
use crate::{CameraObs, Observation, Policy, PolicyError};

/// What a request may carry, by its default key.
pub const OBSERVATION_KEYS: &[&str] = &[
    "rgb_static",
    "rgb_gripper",
    "depth_static",
    "depth_gripper",
    "robot_obs",
    "scene_obs",
    "prompt",
];

/// What is sent unless `send=` says otherwise: CALVIN's policy inputs.
pub const DEFAULT_SEND: &[&str] = &["rgb_static", "rgb_gripper", "robot_obs", "prompt"];

/// The environment variable whose value, when set, is sent as openpi's client sends an API
/// key: `Authorization: Api-Key VALUE` (never part of the policy's name, which results keep).
pub const API_KEY_ENV: &str = "PLAYTABLE_POLICY_API_KEY";

/// Options of a `ws://` policy:
/// `ws://HOST:PORT[/PATH][,send=K+K...][,key.K=NAME][,resize=WxH][,execute=N]
/// [,action_type=T][,timeout=S][,connect_timeout=S][,reconnects=N]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteOptions {
    /// The server's URL.
    pub url: String,
    /// The observation entries sent (of [`OBSERVATION_KEYS`]), in request order.
    pub send: Vec<String>,
    /// Keys renamed for the server: (playtable's key, the server's).
    pub rename: Vec<(String, String)>,
    /// Images resized on the client (width, height) before they are sent.
    pub resize: Option<(u32, u32)>,
    /// Action type of the replies (default `cartesian_rel`).
    pub action_type: Option<String>,
    /// Actions of each chunk executed (default: all).
    pub execute: Option<usize>,
    /// Per-request timeout (default 30 s).
    pub timeout: Duration,
    /// Connect timeout, including the handshake and the server's metadata (default 10 s).
    pub connect_timeout: Duration,
    /// Reconnects per request after a transport failure (default 3).
    pub reconnects: u32,
}

impl RemoteOptions {
    /// Defaults for `url`.
    pub fn new(url: &str) -> RemoteOptions {
        RemoteOptions {
            url: url.to_string(),
            send: DEFAULT_SEND.iter().map(|s| s.to_string()).collect(),
            rename: Vec::new(),
            resize: None,
            action_type: None,
            execute: None,
            timeout: Duration::from_secs(30),
            connect_timeout: Duration::from_secs(10),
            reconnects: 3,
        }
    }

    /// Sets one `KEY=VALUE` option; the error says what was expected.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), String> {
        let seconds = |v: &str| -> Result<Duration, String> {
            v.parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0 && *s < 86_400.0)
                .map(Duration::from_secs_f64)
                .ok_or_else(|| format!("{key}={v}: expected seconds, more than 0"))
        };
        match key {
            "send" => {
                let keys: Vec<String> = value.split('+').map(str::to_string).collect();
                if let Some(bad) = keys
                    .iter()
                    .find(|k| !OBSERVATION_KEYS.contains(&k.as_str()))
                {
                    return Err(format!(
                        "send: `{bad}` is not an observation entry: expected {} joined by +",
                        OBSERVATION_KEYS.join(", ")
                    ));
                }
                self.send = keys;
            }
            "resize" => {
                let (w, h) = value
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                    .filter(|(w, h): &(u32, u32)| (1..=4096).contains(w) && (1..=4096).contains(h))
                    .ok_or_else(|| {
                        format!("resize={value}: expected WIDTHxHEIGHT, e.g. 224x224")
                    })?;
                self.resize = Some((w, h));
            }
            "action_type" => {
                ChunkSpec::action_type(value)?;
                self.action_type = Some(value.to_string());
            }
            "execute" => {
                self.execute = Some(value.parse().ok().filter(|n| *n > 0).ok_or_else(|| {
                    format!("execute={value}: expected a whole number of at least 1")
                })?)
            }
            "timeout" => self.timeout = seconds(value)?,
            "connect_timeout" => self.connect_timeout = seconds(value)?,
            "reconnects" => {
                self.reconnects = value
                    .parse()
                    .ok()
                    .filter(|n| *n <= 100)
                    .ok_or_else(|| format!("reconnects={value}: expected 0 to 100"))?
            }
            k if k.starts_with("key.") => {
                let from = &k[4..];
                if !OBSERVATION_KEYS.contains(&from) {
                    return Err(format!(
                        "{k}: `{from}` is not an observation entry: expected one of {}",
                        OBSERVATION_KEYS.join(", ")
                    ));
                }
                if value.is_empty() {
                    return Err(format!("{k}: expected the server's name for it"));
                }
                self.rename.retain(|(f, _)| f != from);
                self.rename.push((from.to_string(), value.to_string()));
            }
            other => {
                return Err(format!(
                    "unknown option `{other}`: expected send, key.ENTRY, resize, execute, \
                     action_type, timeout, connect_timeout or reconnects"
                ))
            }
        }
        Ok(())
    }

    fn wire_key(&self, key: &str) -> String {
        self.rename
            .iter()
            .find(|(from, _)| from == key)
            .map_or_else(|| key.to_string(), |(_, to)| to.clone())
    }
}

/// What the policies of one run share: the options, the server's metadata and the idle
/// connections.
#[derive(Debug)]
pub struct RemoteServer {
    options: RemoteOptions,
    chunk: ChunkSpec,
    api_key: Option<String>,
    metadata: String,
    idle: Mutex<Vec<Connection>>,
}

impl RemoteServer {
    /// Connects once, so that a server that is not there fails the run before it starts.
    pub fn connect(options: &RemoteOptions) -> Result<RemoteServer, LoadError> {
        let api_key = std::env::var(API_KEY_ENV).ok().filter(|k| !k.is_empty());
        let action_type = match &options.action_type {
            Some(t) => ChunkSpec::action_type(t).map_err(|message| LoadError::Option {
                spec: options.url.clone(),
                message,
            })?,
            None => "cartesian_rel",
        };
        let conn =
            Connection::open(options, api_key.as_deref()).map_err(|e| LoadError::Remote {
                url: options.url.clone(),
                message: e.to_string(),
            })?;
        Ok(RemoteServer {
            chunk: ChunkSpec {
                action_type,
                execute: options.execute,
            },
            metadata: conn.metadata().to_string(),
            options: options.clone(),
            api_key,
            idle: Mutex::new(vec![conn]),
        })
    }

    /// The server's metadata, as text.
    pub fn metadata(&self) -> &str {
        &self.metadata
    }

    /// Whether requests carry camera images.
    pub fn needs_images(&self) -> bool {
        self.options
            .send
            .iter()
            .any(|k| k.starts_with("rgb_") || k.starts_with("depth_"))
    }

    /// A policy for one chain.
    pub fn policy(self: &Arc<Self>) -> RemotePolicy {
        RemotePolicy {
            server: Arc::clone(self),
            conn: None,
        }
    }

    fn request(&self, obs: &Observation<'_>, instruction: &str) -> Result<Vec<u8>, PolicyError> {
        let mut entries = Vec::with_capacity(self.options.send.len());
        for key in &self.options.send {
            let entry = match key.as_str() {
                "robot_obs" => Entry::Array(Array::f32(vec![15], obs.robot_obs)),
                "scene_obs" => Entry::Array(Array::f32(vec![obs.scene_obs.len()], obs.scene_obs)),
                "prompt" => Entry::Text(instruction.to_string()),
                k => {
                    let (rgb, name) = match k.split_once('_') {
                        Some(("rgb", n)) => (true, n),
                        Some((_, n)) => (false, n),
                        None => (false, k),
                    };
                    let cam = obs.cameras.iter().find(|c| c.name == name).ok_or_else(|| {
                        PolicyError(format!(
                            "`{k}`: the observation has no `{name}` camera image"
                        ))
                    })?;
                    image_entry(cam, rgb, self.options.resize)
                }
            };
            entries.push((self.options.wire_key(key), entry));
        }
        Ok(wire::encode(entries))
    }

    /// The actions of a reply.
    fn actions(&self, reply: &rmpv::Value) -> Result<Vec<Action>, String> {
        let actions = wire::get(reply, "actions")
            .ok_or_else(|| format!("a reply without `actions` (a {})", wire::kind(reply)))?;
        let (shape, values) = wire::numbers(actions).map_err(|e| format!("`actions`: {e}"))?;
        let len = match shape.as_slice() {
            [a] | [_, a] | [1, _, a] if self.chunk.lengths().contains(a) => *a,
            _ => {
                return Err(format!(
                    "`actions` has shape {shape:?}: expected [{a}] or [K, {a}] of {}",
                    self.chunk.action_type,
                    a = self.chunk.lengths_text()
                ))
            }
        };
        self.chunk
            .actions(&values, len, "reply `actions`")
            .map_err(|e| e.0)
    }
}

/// One image entry, resized when asked (bilinear for colour, nearest for depth).
fn image_entry(cam: &CameraObs<'_>, rgb: bool, resize: Option<(u32, u32)>) -> Entry {
    let (w, h) = (cam.width, cam.height);
    match (rgb, resize) {
        (true, Some((tw, th))) if (tw, th) != (w, h) => {
            let img = image::RgbImage::from_raw(w, h, cam.rgb.to_vec())
                .unwrap_or_else(|| image::RgbImage::new(w, h));
            let out = image::imageops::resize(&img, tw, th, image::imageops::FilterType::Triangle);
            Entry::Array(Array::u8(vec![th as usize, tw as usize, 3], out.into_raw()))
        }
        (true, _) => Entry::Array(Array::u8(vec![h as usize, w as usize, 3], cam.rgb.to_vec())),
        (false, Some((tw, th))) if (tw, th) != (w, h) => {
            let mut out = Vec::with_capacity(tw as usize * th as usize);
            for y in 0..th {
                let sy = (u64::from(y) * u64::from(h) / u64::from(th)) as usize;
                for x in 0..tw {
                    let sx = (u64::from(x) * u64::from(w) / u64::from(tw)) as usize;
                    out.push(cam.depth[sy * w as usize + sx]);
                }
            }
            Entry::Array(Array::f32(vec![th as usize, tw as usize], &out))
        }
        (false, _) => Entry::Array(Array::f32(vec![h as usize, w as usize], cam.depth)),
    }
}

/// One chain's policy asking a [`RemoteServer`]; it holds one connection from the pool while
/// it lives and gives it back when dropped.
#[derive(Debug)]
pub struct RemotePolicy {
    server: Arc<RemoteServer>,
    conn: Option<Connection>,
}

impl RemotePolicy {
    fn connection(&mut self) -> Result<&mut Connection, Failure> {
        if self.conn.is_none() {
            let pooled = self.server.idle.lock().ok().and_then(|mut p| p.pop());
            self.conn = Some(match pooled {
                Some(c) => c,
                None => Connection::open(&self.server.options, self.server.api_key.as_deref())?,
            });
        }
        Ok(self.conn.as_mut().expect("just set"))
    }
}

impl Drop for RemotePolicy {
    fn drop(&mut self) {
        if let (Some(c), Ok(mut pool)) = (self.conn.take(), self.server.idle.lock()) {
            pool.push(c);
        }
    }
}

impl Policy for RemotePolicy {
    fn needs_images(&self) -> bool {
        self.server.needs_images()
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        crate::first_action(self, obs, instruction)
    }

    fn try_chunk(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        let request = self.server.request(obs, instruction)?;
        let url = self.server.options.url.clone();
        let mut attempt = 0;
        loop {
            let reply = self.connection().and_then(|c| c.infer(&request));
            match reply {
                Ok(v) => {
                    return self
                        .server
                        .actions(&v)
                        .map_err(|e| PolicyError(format!("{url}: {e}")))
                }
                Err(Failure::Transport(why)) if attempt < self.server.options.reconnects => {
                    attempt += 1;
                    self.conn = None;
                    // A short, growing pause: a restarting server gets time to come back.
                    std::thread::sleep(Duration::from_millis(200 * u64::from(attempt)));
                    let _ = why;
                }
                Err(Failure::Transport(why)) => {
                    self.conn = None;
                    return Err(PolicyError(format!(
                        "{url}: {why} (after {attempt} reconnects; finished chains are kept and \
                         rerunning the same command resumes)"
                    )));
                }
                Err(Failure::Protocol(why)) => {
                    self.conn = None;
                    return Err(PolicyError(format!("{url}: {why}")));
                }
            }
        }
    }
}
