//! `playtable inspect`: a recording's scene, chain, subtasks, outcomes and channels.

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde_json::json;

use super::replay::open_recording;

/// The options of `playtable inspect`.
#[derive(clap::Args)]
pub struct InspectCommand {
    /// The recording (.mcap).
    file: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

impl InspectCommand {
    pub fn run(self) -> Result<()> {
        inspect(&self.file, self.json)
    }
}

fn inspect(file: &Path, as_json: bool) -> Result<()> {
    let rec = open_recording(file)?;
    let m = &rec.meta;
    let period = rec
        .scene(None)
        .map(|s| s.control_period())
        .unwrap_or(1.0 / 30.0);
    let mut subtasks = Vec::new();
    for ins in &rec.instructions {
        let i = ins["subtask"].as_u64();
        let start = ins["step"].as_u64().unwrap_or(0);
        let end = rec.events.iter().find(|e| {
            e["subtask"].as_u64() == i && (e["event"] == "succeeded" || e["event"] == "failed")
        });
        subtasks.push(json!({
            "subtask": i,
            "task": ins["task"],
            "instruction": ins["instruction"],
            "outcome": end.map(|e| e["event"].clone()).unwrap_or(json!("unfinished")),
            "reason": end.and_then(|e| e.get("reason").cloned()),
            "start_step": start,
            "steps": end.and_then(|e| e["step"].as_u64()).map(|e| e - start),
        }));
    }
    let report = json!({
        "file": file,
        "meta": m,
        "steps": rec.actions.len(),
        "duration_s": rec.duration_ns as f64 * 1e-9,
        "subtasks": subtasks,
        "channels": rec.channels,
    });
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!("{}", file.display());
    outln!(
        "  scene {} ({}, hash {}), policy {}, seed {}, playtable {}",
        m.scene_name,
        m.scene,
        m.scene_hash,
        m.policy,
        m.seed,
        m.playtable_version
    );
    if let Some(r) = &m.renderer {
        outln!("  renderer {r}");
    }
    if let Some(c) = &m.chain {
        outln!("  chain {} from {:?}", c.index, c.state);
    }
    outln!(
        "  {} control steps, {:.2} s simulated ({:.1} Hz)",
        rec.actions.len(),
        rec.duration_ns as f64 * 1e-9,
        1.0 / period
    );
    for s in &subtasks {
        outln!(
            "  subtask {} {}: {} in {} steps (from step {}) — \"{}\"{}",
            s["subtask"].as_u64().map(|i| i + 1).unwrap_or(0),
            s["task"].as_str().unwrap_or(""),
            s["outcome"].as_str().unwrap_or(""),
            s["steps"]
                .as_u64()
                .map(|v| v.to_string())
                .unwrap_or("?".into()),
            s["start_step"],
            s["instruction"].as_str().unwrap_or(""),
            s["reason"]
                .as_str()
                .map(|r| format!(" ({r})"))
                .unwrap_or_default()
        );
    }
    outln!("  channels:");
    for (topic, c) in &rec.channels {
        outln!(
            "    {topic:<28} {:<26} {:>6} messages ({})",
            c.schema,
            c.messages,
            c.encoding
        );
    }
    Ok(())
}
