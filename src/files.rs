//! Reading the user's input files and writing results atomically.

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context, Result};
use playtable_sim::input::{limits, read_text};
use playtable_sim::Action;
use serde::{Deserialize, Serialize};

/// A reset file: `{"robot_obs": [15 numbers], "scene_obs": [24 numbers]}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetState {
    /// CALVIN's robot state vector.
    pub robot_obs: Vec<f32>,
    /// CALVIN's scene state vector.
    pub scene_obs: Vec<f32>,
}

/// Reads a reset file.
pub fn read_reset(path: &Path) -> Result<ResetState> {
    let text = read_text(path, limits::STATE, "reset file")?;
    // serde_json has no NaN or infinity literals, so finite numbers are all it can hold;
    // lengths are checked by the world on reset.
    serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected {{\"robot_obs\": [15 numbers], \"scene_obs\": [24 numbers]}}",
            path.display()
        )
    })
}

/// Reads an action file: JSON lines, each a bare array of 7 numbers (relative, normalized) or
/// `{"type": ..., "action": [...]}`. Blank lines are skipped.
pub fn read_actions(path: &Path) -> Result<Vec<Action>> {
    let text = read_text(path, limits::ACTIONS, "action file")?;
    parse_actions(&text).with_context(|| format!("{}: invalid action file", path.display()))
}

/// Parses action-file text.
pub fn parse_actions(text: &str) -> Result<Vec<Action>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if line.len() > limits::ACTION_LINE {
            bail!(
                "line {}: {} bytes, more than an action line may have ({} bytes)",
                i + 1,
                line.len(),
                limits::ACTION_LINE
            );
        }
        match Action::from_json(line) {
            Ok(a) => out.push(a),
            Err(e) => bail!("line {}: {e}", i + 1),
        }
    }
    if out.is_empty() {
        bail!("no actions: expected one JSON action per line");
    }
    Ok(out)
}

/// Writes `path` so that a crash never leaves a half-written file under its name: a new path
/// or a regular file is written through a temporary sibling and a rename; a symlink is
/// followed and its target written that way; anything else that exists (a device such as
/// `/dev/null`, a FIFO) is written in place, never replaced; `-` is standard output.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> Result<()>,
) -> Result<()> {
    if path.as_os_str() == "-" {
        let stdout = std::io::stdout();
        let mut lock = stdout.lock();
        write(&mut lock)?;
        return lock.flush().context("writing to standard output");
    }
    // Follow symlinks to the file they name, so the link stays a link.
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path)
            .with_context(|| format!("{}: cannot follow the symlink", path.display()))?,
        _ => path.to_path_buf(),
    };
    match std::fs::metadata(&target) {
        Ok(m) if m.is_dir() => bail!("{}: is a directory, expected a file", path.display()),
        Ok(m) if !m.is_file() => {
            // A device or a FIFO: write into it; renaming over it would replace the node.
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(&target)
                .with_context(|| format!("{}: cannot open for writing", path.display()))?;
            let mut w = std::io::BufWriter::new(file);
            write(&mut w)?;
            return w
                .flush()
                .with_context(|| format!("{}: cannot write", path.display()));
        }
        _ => {}
    }
    let path = target.as_path();
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file path", path.display()))?;
    let tmp = dir.join(format!(".{}.partial", name.to_string_lossy()));
    let result = (|| -> Result<()> {
        let file = std::fs::File::create(&tmp)
            .with_context(|| format!("{}: cannot create", tmp.display()))?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        w.flush()
            .with_context(|| format!("{}: cannot write", tmp.display()))?;
        w.into_inner()
            .map_err(|e| e.into_error())?
            .sync_all()
            .with_context(|| format!("{}: cannot write", tmp.display()))?;
        Ok(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path)
            .with_context(|| format!("{}: cannot move into place", path.display())),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_symlinks_are_written_through_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        // A device: written into, still a device afterwards.
        write_atomically(Path::new("/dev/null"), |w| Ok(w.write_all(b"x")?)).unwrap();
        let m = std::fs::metadata("/dev/null").unwrap();
        assert!(m.file_type().is_char_device());
        // A symlink: its target gets the content, the link stays a link.
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target.jsonl");
        std::fs::write(&target, "old").unwrap();
        let link = dir.path().join("link.jsonl");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_atomically(&link, |w| Ok(w.write_all(b"new")?)).unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        // A directory is refused.
        let e = write_atomically(dir.path(), |w| Ok(w.write_all(b"x")?)).unwrap_err();
        assert!(format!("{e:#}").contains("is a directory"), "{e:#}");
    }

    #[test]
    fn action_errors_name_the_line() {
        let e = parse_actions("[0,0,0,0,0,0,1]\n\n[0,0,0]\n").unwrap_err();
        assert!(
            format!("{e:#}")
                .contains("line 3: invalid action: `cartesian_rel` expects 7 numbers, got 3"),
            "{e:#}"
        );
        let e = parse_actions("").unwrap_err();
        assert!(format!("{e:#}").contains("no actions"), "{e:#}");
    }
}
