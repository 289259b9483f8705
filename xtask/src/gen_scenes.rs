//! `cargo xtask gen-scenes`: writes the assets the shipped scenes use, from code, so that every
//! byte under `scenes/` has a known origin (ours) and can be regenerated. The generator itself
//! is the `ibl-assets` library, shared with the benchmarks and the tidy test that checks
//! `scenes/` against it.

use anyhow::Result;
use std::path::{Path, PathBuf};

/// The repository root (xtask lives one level below it).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask has a parent")
        .to_path_buf()
}

/// Writes every generated scene asset.
pub fn run() -> Result<()> {
    ibl_assets::write_all(&repo_root().join("scenes"))?;
    println!("wrote scenes/{}", ibl_assets::GENERATED.join(", scenes/"));
    Ok(())
}
