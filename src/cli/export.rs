//! `playtable export`: a recording's camera images as a GIF or PNG frames, labelled.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::replay::open_recording;

/// The options of `playtable export`.
#[derive(clap::Args)]
pub struct ExportCommand {
    /// The recording (.mcap).
    file: PathBuf,
    /// Write an animated GIF.
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Write one PNG per exported step into this folder.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Export every N-th step.
    #[arg(long, default_value_t = 1)]
    every: usize,
}

impl ExportCommand {
    pub fn run(self) -> Result<()> {
        export(
            &self.file,
            self.gif.as_deref(),
            self.frames.as_deref(),
            self.every,
        )
    }
}

fn export(file: &Path, gif: Option<&Path>, frames: Option<&Path>, every: usize) -> Result<()> {
    anyhow::ensure!(
        gif.is_some() || frames.is_some(),
        "export: give --gif FILE and/or --frames DIR"
    );
    let rec = open_recording(file)?;
    let images = playtable::export::frames(&rec, every)?;
    if let Some(dir) = frames {
        playtable::export::write_frames(&images, dir)?;
        outln!("{}: {} frames", dir.display(), images.len());
    }
    if let Some(path) = gif {
        let fps = rec
            .scene(None)
            .map(|s| (1.0 / s.control_period() / every.max(1) as f64).round() as u32)
            .unwrap_or(30);
        playtable::export::write_gif(&images, path, fps)?;
        outln!("{}: {} frames", path.display(), images.len());
    }
    Ok(())
}
