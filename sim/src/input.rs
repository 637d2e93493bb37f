//! Reading the user's files with limits: a regular file only (a FIFO would block, `/dev/zero`
//! never ends, a directory is no file), and no larger than a real file of its kind ever is, so
//! nothing hangs or grows without bound on bad input.

use std::io::Read;
use std::path::Path;

use crate::error::{Result, SimError};

/// Size limits (bytes) of the files playtable reads; no real file comes near them.
pub mod limits {
    /// A scene `.toml` (the bundled ones are under 10 KiB).
    pub const SCENE: u64 = 4 << 20;
    /// A URDF asset (the bundled desk is under 100 KiB).
    pub const URDF: u64 = 16 << 20;
    /// A reset or state file (two vectors).
    pub const STATE: u64 = 1 << 20;
    /// An action file (a million actions of about 100 bytes).
    pub const ACTIONS: u64 = 256 << 20;
    /// One line of an action file.
    pub const ACTION_LINE: usize = 64 << 10;
    /// A chain list in CALVIN's format (the published 1000 chains are 460 KiB).
    pub const SEQUENCES: u64 = 64 << 20;
    /// A run's `chains.jsonl`, `results.json` or `run.json`.
    pub const RUN_FILE: u64 = 1 << 30;
    /// An MCAP recording (a 1800-step chain with both cameras is about 100 MiB).
    pub const RECORDING: u64 = 8 << 30;
}

fn kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Reads `path` (a `what`: "scene file", "action file", ...) whole, refusing anything but a
/// regular file of at most `limit` bytes, with a message that says what it is instead.
pub fn read_bytes(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>> {
    let bad = |message: String| SimError::Input {
        path: path.to_path_buf(),
        message,
    };
    // I/O errors say which kind of file could not be read ("cannot read action file").
    let io = |e: std::io::Error| SimError::Input {
        path: path.to_path_buf(),
        message: format!("cannot read {what}: {e}"),
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(bad(format!(
            "is {}, expected a regular {what}",
            kind(&meta.file_type())
        )));
    }
    if meta.len() > limit {
        return Err(bad(format!(
            "{} bytes, more than a {what} may have ({limit} bytes)",
            meta.len()
        )));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    // The file may grow while it is read: read at most one byte past the limit.
    let mut buf = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut buf).map_err(io)?;
    if buf.len() as u64 > limit {
        return Err(bad(format!(
            "grew past the size a {what} may have ({limit} bytes) while it was read"
        )));
    }
    Ok(buf)
}

/// [`read_bytes`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    String::from_utf8(read_bytes(path, limit, what)?).map_err(|e| SimError::Input {
        path: path.to_path_buf(),
        message: format!(
            "not UTF-8 text (invalid byte at offset {}), expected a {what}",
            e.utf8_error().valid_up_to()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_a_regular_file_or_too_large() {
        let e = read_text(Path::new("/dev/zero"), 10, "scene file").unwrap_err();
        assert!(
            e.to_string()
                .contains("is a character device, expected a regular scene file"),
            "{e}"
        );
        let dir = tempfile::tempdir().unwrap();
        let e = read_text(dir.path(), 10, "scene file").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        let big = dir.path().join("big.toml");
        std::fs::write(&big, vec![b'a'; 11]).unwrap();
        let e = read_text(&big, 10, "scene file").unwrap_err();
        assert!(
            e.to_string()
                .contains("11 bytes, more than a scene file may have (10 bytes)"),
            "{e}"
        );
        let link = dir.path().join("zero.toml");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let e = read_text(&link, 10, "scene file").unwrap_err();
        assert!(e.to_string().contains("is a character device"), "{e}");
        std::fs::write(&big, [0xff, 0xfe]).unwrap();
        let e = read_text(&big, 10, "scene file").unwrap_err();
        assert!(e.to_string().contains("not UTF-8"), "{e}");
    }
}
