//! Helpers every CLI test file shares.

// Each test file uses its own subset of these.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `playtable` binary with `args`.
pub fn playtable(args: &[&str]) -> Output {
    playtable_env(args, &[])
}

/// Runs the `playtable` binary with `args` and extra environment variables.
pub fn playtable_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_playtable"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run playtable")
}

/// The command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the command succeeded; its stdout as text.
pub fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A JSON file's value.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Asserts the command failed with exit 1 and a message holding `want`, not a panic; its
/// stderr.
pub fn fails_with(o: &Output, want: &str) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains(want), "expected `{want}` in:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}
