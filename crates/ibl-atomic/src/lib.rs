//! Atomic file output: write a temporary file beside the target, then rename it over.
//!
//! A rename within one directory is atomic on POSIX file systems, so readers see either the
//! old file or the complete new one, and a failed encoder leaves nothing behind (the temporary
//! file is deleted when dropped). Every crate and tool that writes files goes through here (the
//! tidy test `xtask/tests/tidy.rs` holds them to it); it is a crate of its own, depending on
//! nothing of ours, so that writing a BRDF pack or a report does not pull in image codecs.
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("report.txt");
//! ibl_atomic::write_bytes_atomically(&path, b"first")?;
//! // An encoder that fails half-way leaves the old file whole and no temporary behind.
//! let failed = ibl_atomic::write_atomically(&path, |w| {
//!     w.write_all(b"half of the second")?;
//!     anyhow::bail!("the encoder gave up")
//! });
//! assert!(failed.is_err());
//! assert_eq!(std::fs::read(&path)?, b"first");
//! assert_eq!(std::fs::read_dir(dir.path())?.count(), 1);
//! # Ok::<(), anyhow::Error>(())
//! ```

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Runs `encode` on a buffered temporary file in `path`'s directory and renames the result to
/// `path` only if encoding succeeded, after flushing it to disk (so that a crash right after
/// the rename cannot leave an empty file under the name). The file gets ordinary permissions
/// (0666 less the umask), not the owner-only ones of a temporary file.
pub fn write_atomically(
    path: &Path,
    encode: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    write_via_temporary(path, true, encode)
}

/// Writes `bytes` to `path` atomically (see [`write_atomically`]); errors name the file.
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_via_temporary(path, true, |w| Ok(w.write_all(bytes)?))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes `bytes` to `path` atomically but without the flush to disk: for scratch files that
/// matter only while the process runs (a fuzzer's input, rewritten thousands of times a
/// second), where a crash loses nothing worth keeping and an fsync per write would cost more
/// than the work. Readers still never see a partial file.
pub fn write_scratch_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_via_temporary(path, false, |w| Ok(w.write_all(bytes)?))
        .with_context(|| format!("cannot write {}", path.display()))
}

fn write_via_temporary(
    path: &Path,
    durable: bool,
    encode: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = temporary_beside(path, dir)?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        encode(&mut w)?;
        w.flush().context("cannot flush the output")?;
    }
    if durable {
        tmp.as_file()
            .sync_all()
            .with_context(|| format!("cannot flush {} to disk", path.display()))?;
    }
    tmp.persist(path)
        .map_err(|e| e.error)
        .context("cannot move the temporary file into place")?;
    Ok(())
}

/// A new temporary file in `dir`, named after `path`'s file name.
fn temporary_beside(path: &Path, dir: &Path) -> Result<tempfile::NamedTempFile> {
    let name = path
        .file_name()
        .with_context(|| "the output path has no file name")?
        .to_string_lossy()
        .into_owned();
    // Named after the target so a stray one is recognisable, but short enough that a
    // target name near the file-system limit (255 bytes) still leaves room for it.
    let short: String = name.chars().take(64).collect();
    let prefix = format!(".{short}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    builder
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_whole_with_ordinary_permissions() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.bin");
        write_bytes_atomically(&p, b"first").unwrap();
        write_bytes_atomically(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        #[cfg(unix)]
        {
            // The same mode as a file created the ordinary way (0666 less the umask).
            use std::os::unix::fs::PermissionsExt;
            let plain = dir.path().join("plain");
            std::fs::write(&plain, b"").unwrap();
            let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode(&p), mode(&plain));
            std::fs::remove_file(&plain).unwrap();
        }
        // A name at the usual 255-byte limit still gets a temporary beside it.
        let long = dir.path().join("n".repeat(250) + ".bin");
        write_bytes_atomically(&long, b"long").unwrap();
        assert_eq!(std::fs::read(&long).unwrap(), b"long");
        std::fs::remove_file(&long).unwrap();
        // The scratch variant replaces the file whole too.
        write_scratch_atomically(&p, b"scratch").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"scratch");
        write_bytes_atomically(&p, b"second").unwrap();
        // A failing encoder leaves the old file and no temporary behind.
        let r = write_atomically(&p, |_| anyhow::bail!("encoder failed"));
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
