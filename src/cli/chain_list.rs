//! Which chains a command runs: the generated list or a `--sequences` file (`eval`, `chains`).

use std::path::PathBuf;

use anyhow::Result;
use playtable::sim::chains::{self, Chain};
use playtable::sim::input::{limits, read_text};
use playtable::sim::TaskTable;

/// The chain list's options.
#[derive(clap::Args)]
pub struct ChainListArgs {
    /// Number of chains: the first N of the generated list (default 1000) or of the
    /// `--sequences` file (default: all of it); at most 1000000.
    #[arg(long, value_parser = parse_chains)]
    pub chains: Option<usize>,
    /// Seed of the chain list (and of seeded policies).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A chain list in CALVIN's published format instead of a generated one.
    #[arg(long)]
    pub sequences: Option<PathBuf>,
}

impl ChainListArgs {
    /// The chains, in order.
    pub fn list(&self) -> Result<Vec<Chain>> {
        let table = TaskTable::bundled();
        Ok(match &self.sequences {
            Some(p) => {
                let text = read_text(p, limits::SEQUENCES, "chain list")?;
                let mut list = chains::parse_sequences(&text, table)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
                if let Some(n) = self.chains {
                    list.truncate(n);
                }
                list
            }
            None => chains::generate(table, self.chains.unwrap_or(1000), self.seed),
        })
    }
}

/// `--chains`: a whole number from 1 to 1000000 (a million chains is days of simulation; the
/// bound keeps a typo from allocating terabytes).
fn parse_chains(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=1_000_000).contains(&n) => Ok(n),
        _ => Err(format!(
            "expected a whole number from 1 to 1000000, got `{s}`"
        )),
    }
}
