//! What the `render` CLI tests share: running the binary and reading its messages.
// Each test binary uses its own part of these.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs `render ARGS` in `dir` to completion.
pub fn render(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_render"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run render")
}

/// What a finished run printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `render ARGS` in `dir`, which must succeed.
pub fn ok(args: &[&str], dir: &Path) {
    let o = render(args, dir);
    assert!(o.status.success(), "render {args:?}: {}", stderr(&o));
}

/// Runs `render ARGS` in `dir`, which must fail; returns its stderr.
pub fn fails(args: &[&str], dir: &Path) -> String {
    let o = render(args, dir);
    assert!(!o.status.success(), "render {args:?} should fail");
    stderr(&o)
}
