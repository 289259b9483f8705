//! Which file format a path holds: by magic bytes when reading, by extension when writing.

use anyhow::{Context, Result, bail};
use std::io::Read;
use std::path::Path;

/// The supported image file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// OpenEXR.
    Exr,
    /// Radiance RGBE (`.hdr`).
    Hdr,
    /// Portable float map.
    Pfm,
    /// PNG (8 or 16 bits per channel, sRGB).
    Png,
    /// JPEG (8-bit sRGB; read only).
    Jpeg,
}

impl Format {
    /// A short human-readable name for error messages.
    pub fn name(self) -> &'static str {
        match self {
            Format::Exr => "OpenEXR",
            Format::Hdr => "Radiance HDR",
            Format::Pfm => "PFM",
            Format::Png => "PNG",
            Format::Jpeg => "JPEG",
        }
    }

    /// The format named by a path's extension (case-insensitive).
    pub fn from_extension(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        Ok(match ext.as_str() {
            "exr" => Format::Exr,
            "hdr" | "rgbe" | "pic" => Format::Hdr,
            "pfm" => Format::Pfm,
            "png" => Format::Png,
            "jpg" | "jpeg" => Format::Jpeg,
            "" => bail!("no file extension: use .exr, .hdr, .pfm or .png"),
            other => bail!("unknown image extension .{other}: use .exr, .hdr, .pfm or .png"),
        })
    }

    /// The format recognised from the first bytes of a file, if any.
    pub fn from_magic(head: &[u8]) -> Option<Format> {
        if head.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
            Some(Format::Exr)
        } else if head.starts_with(b"#?RADIANCE") || head.starts_with(b"#?RGBE") {
            Some(Format::Hdr)
        } else if head.len() >= 3
            && (head.starts_with(b"PF") || head.starts_with(b"Pf"))
            && head[2].is_ascii_whitespace()
        {
            Some(Format::Pfm)
        } else if head.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some(Format::Png)
        } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
            Some(Format::Jpeg)
        } else {
            None
        }
    }
}

/// Detects the format of an existing file: its magic bytes decide; the extension only names
/// what was expected in the error when they match nothing.
pub(crate) fn detect(path: &Path) -> Result<Format> {
    let mut f = std::fs::File::open(path).context("cannot open the file")?;
    let mut head = [0u8; 16];
    let mut n = 0;
    while n < head.len() {
        let k = f.read(&mut head[n..]).context("cannot read the file")?;
        if k == 0 {
            break;
        }
        n += k;
    }
    if n == 0 {
        bail!("the file is empty");
    }
    if let Some(fmt) = Format::from_magic(&head[..n]) {
        return Ok(fmt);
    }
    match Format::from_extension(path) {
        Ok(fmt) => bail!(
            "the file does not start with a {} signature (truncated or not an image?)",
            fmt.name()
        ),
        Err(_) => bail!("unrecognised image format (not EXR, HDR, PFM, PNG or JPEG)"),
    }
}
