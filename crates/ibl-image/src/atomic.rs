//! Atomic file output: write a temporary file beside the target, then rename it over.
//!
//! A rename within one directory is atomic on POSIX file systems, so readers see either the
//! old file or the complete new one, and a failed encoder leaves nothing behind (the temporary
//! file is deleted when dropped).

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Runs `encode` on a buffered temporary file in `path`'s directory and renames the result to
/// `path` only if encoding succeeded.
pub(crate) fn write_atomically(
    path: &Path,
    encode: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| "the output path has no file name")?
        .to_string_lossy()
        .into_owned();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        encode(&mut w)?;
        w.flush().context("cannot flush the output")?;
    }
    tmp.as_file().sync_all().ok();
    tmp.persist(path)
        .map_err(|e| e.error)
        .context("cannot move the temporary file into place")?;
    Ok(())
}
