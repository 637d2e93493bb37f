//! `playtable validate`: every problem of a scene file, located.

use anyhow::Result;
use serde_json::json;

use super::Exit;

/// The options of `playtable validate`.
#[derive(clap::Args)]
pub struct ValidateCommand {
    /// A scene .toml file, or a bundled scene name.
    scene: String,
    /// Print JSON: {"valid": bool, "problems": [{path, line, column, field, message}]}.
    #[arg(long)]
    json: bool,
}

impl ValidateCommand {
    pub fn run(self) -> Result<()> {
        validate(&self.scene, self.json)
    }
}

fn validate(spec: &str, as_json: bool) -> Result<()> {
    let problems = playtable::sim::validate::check(spec);
    if as_json {
        outln!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"valid": problems.is_empty(), "problems": problems})
            )?
        );
    } else if problems.is_empty() {
        outln!("{spec}: valid");
    }
    if problems.is_empty() {
        return Ok(());
    }
    let list: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
    let summary = format!(
        "{}\n{} problem{} found",
        list.join("\n"),
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    );
    Err(Exit(1, if as_json { String::new() } else { summary }).into())
}
