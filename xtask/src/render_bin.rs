//! The workspace's tool binaries that benchmarks and reports time as whole processes.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::process::Command;

/// The `render` binary beside this xtask binary, built first in the same profile (release
/// under the `cargo xtask` alias) so that what is timed is what users run.
pub(crate) fn render_binary() -> Result<PathBuf> {
    tool_binary("render")
}

/// The binary of the workspace tool `package` beside this xtask binary, built first in the
/// same profile.
pub(crate) fn tool_binary(package: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the xtask binary")?;
    let dir = exe.parent().context("the xtask binary has no directory")?;
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--quiet", "-p", package]);
    if dir.file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    let status = cmd
        .status()
        .with_context(|| format!("cannot run cargo to build the {package} binary"))?;
    if !status.success() {
        bail!("building the {package} binary failed");
    }
    let bin = dir.join(format!("{package}{}", std::env::consts::EXE_SUFFIX));
    if !bin.is_file() {
        bail!(
            "{}: the {package} binary is missing after the build",
            bin.display()
        );
    }
    Ok(bin)
}
