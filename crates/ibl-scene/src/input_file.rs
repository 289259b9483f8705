//! Reading an untrusted input file whole: its size is checked before anything is allocated.

use anyhow::{Result, bail};
use std::io::Read;
use std::path::Path;

/// The largest model, buffer or material file read (1 GiB). A `.glb` cannot describe more
/// than 4 GiB anyway, and a hostile length field must not decide how much we allocate.
pub(crate) const MAX_INPUT_BYTES: u64 = 1 << 30;

/// The bytes of `path`. Errors say what went wrong (the caller adds who referred to the
/// file); the path itself is in every message.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>> {
    let name = path.display();
    // Before opening: opening a FIFO would block, and a device has no size.
    let meta = std::fs::metadata(path).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if !meta.is_file() {
        bail!("{name}: not a regular file");
    }
    let file = std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let meta = file
        .metadata()
        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if meta.len() > MAX_INPUT_BYTES {
        bail!(
            "{name}: {} bytes is more than the limit of {MAX_INPUT_BYTES}",
            meta.len()
        );
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // `take`: the file may grow between the size check and the read.
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        bail!("{name}: grew beyond the limit of {MAX_INPUT_BYTES} bytes while being read");
    }
    Ok(bytes)
}
