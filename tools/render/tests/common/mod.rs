//! What the `render` CLI tests share: running the binary and reading its messages.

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
