//! What identifies a run (`run.json`) and what it scored (`results.json`), as types.

use serde::{Deserialize, Serialize};

use super::timing::TimeSummary;

use super::Scores;

/// What identifies a run: resumed and merged outputs must agree on all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunId {
    /// Scene name.
    pub scene: String,
    /// FNV-1a hash of the scene file and the assets it names.
    pub scene_hash: String,
    /// Policy name.
    pub policy: String,
    /// FNV-1a hash of the policy's files (an ONNX model and its embeddings), so a resumed
    /// run refuses a changed model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_hash: Option<String>,
    /// The instruction sets of the kernels tract runs an ONNX policy with
    /// (`x86_64,avx,avx2,fma,f16c`, docs/policies.md): other kernels may give other last bits,
    /// so a run is not resumed or merged across them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_kernels: Option<String>,
    /// Run seed.
    pub seed: u64,
    /// Chains in the full list.
    pub chains: usize,
    /// FNV-1a hash of the full chain list.
    pub chain_list_hash: String,
    /// `I/N` when sharded.
    pub shard: Option<(usize, usize)>,
    /// Whether cameras were rendered.
    pub render: bool,
    /// Whether each chain saw its seeded [variation] (`--vary`).
    #[serde(default)]
    pub vary: bool,
    /// What the run writes besides its results (a dataset's format and options).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
}

impl RunId {
    /// What differs between two runs, in words (`policy scripted vs noop`); empty when they
    /// are the same run.
    pub fn differences(&self, other: &RunId) -> Vec<String> {
        let mut out = Vec::new();
        let mut differ = |what: &str, a: String, b: String| {
            if a != b {
                out.push(format!("{what} {a} vs {b}"));
            }
        };
        differ("scene", self.scene.clone(), other.scene.clone());
        differ(
            "scene hash",
            self.scene_hash.clone(),
            other.scene_hash.clone(),
        );
        differ("policy", self.policy.clone(), other.policy.clone());
        differ(
            "policy hash",
            self.policy_hash.clone().unwrap_or_else(|| "none".into()),
            other.policy_hash.clone().unwrap_or_else(|| "none".into()),
        );
        differ(
            "policy kernels",
            self.policy_kernels.clone().unwrap_or_else(|| "none".into()),
            other
                .policy_kernels
                .clone()
                .unwrap_or_else(|| "none".into()),
        );
        differ("seed", self.seed.to_string(), other.seed.to_string());
        differ("chains", self.chains.to_string(), other.chains.to_string());
        differ(
            "chain list hash",
            self.chain_list_hash.clone(),
            other.chain_list_hash.clone(),
        );
        let shard = |s: Option<(usize, usize)>| match s {
            Some((i, n)) => format!("{i}/{n}"),
            None => "none".into(),
        };
        differ("shard", shard(self.shard), shard(other.shard));
        differ("render", self.render.to_string(), other.render.to_string());
        differ("vary", self.vary.to_string(), other.vary.to_string());
        differ(
            "output",
            self.output.clone().unwrap_or_else(|| "none".into()),
            other.output.clone().unwrap_or_else(|| "none".into()),
        );
        out
    }
}

/// A finished run's report: the `results.json` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// success@1..5, average length, per task, steps.
    #[serde(flatten)]
    pub scores: Scores,
    /// Wall time of the run (of this invocation, for a resumed run; summed over shards for a
    /// merged one).
    pub wall_seconds: f64,
    /// Control steps simulated per wall second by this invocation.
    pub steps_per_second: f64,
    /// Policy name.
    pub policy: String,
    /// Scene name.
    pub scene: String,
    /// The scene's content hash.
    pub scene_hash: String,
    /// Run seed.
    pub seed: u64,
    /// `I/N` when sharded.
    pub shard: Option<(usize, usize)>,
    /// Whether cameras were rendered.
    pub render: bool,
    /// The renderer (adapter, backend, driver), when one was used.
    pub renderer: Option<String>,
    /// playtable version that ran it.
    pub playtable_version: String,
    /// The scene's control period (s): one control step of simulated time.
    pub control_period_s: f64,
    /// The policy's calls timed by this invocation (one per action or chunk it returned;
    /// summed over shards for a merged run): count, wall seconds, mean, p50, p99.
    #[serde(default)]
    pub policy_time: TimeSummary,
    /// The simulator's control steps timed alongside (physics, cameras, task check).
    #[serde(default)]
    pub simulator_time: TimeSummary,
}

impl RunReport {
    /// The report of run `id` with `scores`: `steps_run` control steps simulated in `wall`
    /// seconds by this invocation.
    pub fn new(
        id: &RunId,
        scores: Scores,
        wall: f64,
        steps_run: u64,
        renderer: Option<String>,
        control_period_s: f64,
    ) -> RunReport {
        RunReport {
            scores,
            wall_seconds: wall,
            steps_per_second: if wall > 0.0 {
                steps_run as f64 / wall
            } else {
                0.0
            },
            policy: id.policy.clone(),
            scene: id.scene.clone(),
            scene_hash: id.scene_hash.clone(),
            seed: id.seed,
            shard: id.shard,
            render: id.render,
            renderer,
            playtable_version: env!("CARGO_PKG_VERSION").to_string(),
            control_period_s,
            policy_time: TimeSummary::default(),
            simulator_time: TimeSummary::default(),
        }
    }

    /// Sets the timed policy calls and simulator steps.
    pub fn with_times(mut self, policy: TimeSummary, simulator: TimeSummary) -> RunReport {
        self.policy_time = policy;
        self.simulator_time = simulator;
        self
    }

    /// Mean wall time per policy call (s), when calls were timed.
    pub fn policy_seconds_per_call(&self) -> Option<f64> {
        (self.policy_time.calls > 0).then_some(self.policy_time.mean_seconds)
    }
}
