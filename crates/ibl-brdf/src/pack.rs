//! The `.ibrdf` pack: our versioned binary format for tabulated BRDFs, made by `brdf-pack`
//! and loaded by the renderer with one read. The byte layout is documented in
//! `docs/brdf-pack-format.md`; in short: a 64-byte little-endian header (magic, version,
//! layout, precision, resolution, no-data count, payload size and CRC-32, header CRC-32) and
//! the table values, RGB-interleaved in table order, as f16 or f32. The sampling tables are not
//! stored: they are rebuilt on load (milliseconds), which keeps packs small and leaves nothing
//! in the file that could disagree with the values.

use anyhow::{Context, Result, bail};
use ibl_core::Rgb;
use std::io::Read;
use std::path::Path;

use crate::half_diff::HalfDiffTable;
use crate::tabulated::{InOutTable, Table, Tabulated};

/// The 8-byte magic number (PNG-style: the CR LF and ^Z catch text-mode mangling).
pub const MAGIC: [u8; 8] = *b"IBRDF\r\n\x1a";
/// The format version this build writes and reads.
pub const VERSION: u16 = 1;
/// Header size in bytes.
pub const HEADER_BYTES: usize = 64;
/// Largest axis resolution accepted.
pub const MAX_AXIS: u32 = 4096;
/// Largest number of RGB entries accepted (2²⁶: 768 MB of f32 in memory).
pub const MAX_ENTRIES: u64 = 1 << 26;
/// The file extension of packs.
pub const EXTENSION: &str = "ibrdf";

/// Storage precision of the values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// IEEE half (11-bit mantissa, max 65504): half the size, ~0.05 % relative error.
    F16,
    /// IEEE single.
    F32,
}

impl Precision {
    fn code(self) -> u8 {
        match self {
            Precision::F16 => 1,
            Precision::F32 => 2,
        }
    }
    /// Bytes per stored number.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F16 => 2,
            Precision::F32 => 4,
        }
    }
}

/// What the table was made from (informational).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// Unknown or other.
    Unknown,
    /// A MERL `.binary` file.
    Merl,
    /// The analytic Phong model.
    Phong,
    /// The analytic diffuse model.
    Diffuse,
    /// Cornell PCG scattered measurements.
    Cornell,
}

impl Source {
    fn code(self) -> u8 {
        match self {
            Source::Unknown => 0,
            Source::Merl => 1,
            Source::Phong => 2,
            Source::Diffuse => 3,
            Source::Cornell => 4,
        }
    }
    fn from_code(c: u8) -> Source {
        match c {
            1 => Source::Merl,
            2 => Source::Phong,
            3 => Source::Diffuse,
            4 => Source::Cornell,
            _ => Source::Unknown,
        }
    }
}

/// Table layout codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutKind {
    /// `fr[θi][φi][θo][φo]`.
    InOut,
    /// `fr[θh][θd][φd]`.
    HalfDiff,
}

/// A validated pack header.
#[derive(Clone, Debug, PartialEq)]
pub struct PackInfo {
    /// Format version.
    pub version: u16,
    /// Table layout.
    pub layout: LayoutKind,
    /// Value precision.
    pub precision: Precision,
    /// Provenance.
    pub source: Source,
    /// In/out: [nθi, nφi, nθo, nφo]; half/difference: [nθh, nθd, nφd, 1].
    pub res: [u32; 4],
    /// Entries of the source that had no data (filled before packing).
    pub no_data_entries: u64,
    /// Payload size in bytes.
    pub payload_bytes: u64,
}

impl PackInfo {
    /// Number of RGB entries.
    pub fn entries(&self) -> u64 {
        self.res.iter().map(|&r| r as u64).product()
    }
    /// Whole file size.
    pub fn file_bytes(&self) -> u64 {
        HEADER_BYTES as u64 + self.payload_bytes
    }
}

fn encode_header(info: &PackInfo, payload_crc: u32) -> [u8; HEADER_BYTES] {
    let mut h = [0u8; HEADER_BYTES];
    h[0..8].copy_from_slice(&MAGIC);
    h[8..10].copy_from_slice(&info.version.to_le_bytes());
    h[10..12].copy_from_slice(&(HEADER_BYTES as u16).to_le_bytes());
    h[12] = match info.layout {
        LayoutKind::InOut => 1,
        LayoutKind::HalfDiff => 2,
    };
    h[13] = info.precision.code();
    h[14] = 3;
    h[15] = info.source.code();
    for (k, r) in info.res.iter().enumerate() {
        h[16 + 4 * k..20 + 4 * k].copy_from_slice(&r.to_le_bytes());
    }
    h[32..40].copy_from_slice(&info.no_data_entries.to_le_bytes());
    h[40..48].copy_from_slice(&info.payload_bytes.to_le_bytes());
    h[48..52].copy_from_slice(&payload_crc.to_le_bytes());
    let crc = crc32fast::hash(&h[0..60]);
    h[60..64].copy_from_slice(&crc.to_le_bytes());
    h
}

/// Decodes and validates a header; returns it and the payload CRC.
fn decode_header(h: &[u8; HEADER_BYTES]) -> Result<(PackInfo, u32)> {
    if h[0..8] != MAGIC {
        bail!("not an .ibrdf pack (bad magic number)");
    }
    let u16_at = |k: usize| u16::from_le_bytes([h[k], h[k + 1]]);
    let u32_at = |k: usize| u32::from_le_bytes(h[k..k + 4].try_into().unwrap());
    let u64_at = |k: usize| u64::from_le_bytes(h[k..k + 8].try_into().unwrap());
    let stored = u32_at(60);
    if crc32fast::hash(&h[0..60]) != stored {
        bail!("header checksum mismatch: the pack is corrupt");
    }
    let version = u16_at(8);
    if version != VERSION {
        bail!(
            "pack format version {version} is not supported (this build reads version {VERSION})"
        );
    }
    if u16_at(10) as usize != HEADER_BYTES {
        bail!("header size {} is not {HEADER_BYTES}", u16_at(10));
    }
    let layout = match h[12] {
        1 => LayoutKind::InOut,
        2 => LayoutKind::HalfDiff,
        c => bail!("unknown layout code {c}"),
    };
    let precision = match h[13] {
        1 => Precision::F16,
        2 => Precision::F32,
        c => bail!("unknown precision code {c}"),
    };
    if h[14] != 3 {
        bail!("{} colour channels (only 3 are supported)", h[14]);
    }
    let res = [u32_at(16), u32_at(20), u32_at(24), u32_at(28)];
    if res.iter().any(|&r| r == 0 || r > MAX_AXIS) {
        bail!("resolution {res:?} out of range (each axis 1..={MAX_AXIS})");
    }
    if layout == LayoutKind::HalfDiff && res[3] != 1 {
        bail!(
            "half/difference pack with a fourth axis of {} (must be 1)",
            res[3]
        );
    }
    let info = PackInfo {
        version,
        layout,
        precision,
        source: Source::from_code(h[15]),
        res,
        no_data_entries: u64_at(32),
        payload_bytes: u64_at(40),
    };
    let entries = info.entries();
    if entries > MAX_ENTRIES {
        bail!("{entries} entries exceed the limit of {MAX_ENTRIES}");
    }
    let expect = entries * 3 * precision.bytes() as u64;
    if info.payload_bytes != expect {
        bail!(
            "header says the payload is {} bytes, but resolution {res:?} at {precision:?} needs {expect}",
            info.payload_bytes
        );
    }
    Ok((info, u32_at(48)))
}

/// Reads and validates only the header of a pack (and checks the file size against it).
pub fn read_info(path: &Path) -> Result<PackInfo> {
    let (info, _, _) = open_checked(path)?;
    Ok(info)
}

fn open_checked(path: &Path) -> Result<(PackInfo, u32, std::fs::File)> {
    let ctx = || format!("cannot load BRDF pack {}", path.display());
    let mut f = std::fs::File::open(path).with_context(ctx)?;
    let len = f.metadata().with_context(ctx)?.len();
    if len < HEADER_BYTES as u64 {
        return Err(anyhow::anyhow!(
            "file is {len} bytes, shorter than the {HEADER_BYTES}-byte header (truncated or not a pack)"
        ))
        .with_context(ctx);
    }
    let mut h = [0u8; HEADER_BYTES];
    f.read_exact(&mut h).with_context(ctx)?;
    let (info, crc) = decode_header(&h).with_context(ctx)?;
    if len != info.file_bytes() {
        return Err(anyhow::anyhow!(
            "file is {len} bytes but its header describes {} bytes ({})",
            info.file_bytes(),
            if len < info.file_bytes() {
                "truncated"
            } else {
                "trailing data"
            }
        ))
        .with_context(ctx);
    }
    Ok((info, crc, f))
}

/// Loads a pack: one read of the payload after the header and file size are validated, a
/// checksum check, then the sampler is rebuilt. Corrupt or truncated packs are errors naming
/// the file.
pub fn read_pack(path: &Path) -> Result<(PackInfo, Tabulated)> {
    let ctx = || format!("cannot load BRDF pack {}", path.display());
    let (info, crc, mut f) = open_checked(path)?;
    let mut payload = vec![0u8; info.payload_bytes as usize];
    f.read_exact(&mut payload).with_context(ctx)?;
    if crc32fast::hash(&payload) != crc {
        return Err(anyhow::anyhow!(
            "payload checksum mismatch: the pack is corrupt"
        ))
        .with_context(ctx);
    }
    let values: Vec<Rgb> = match info.precision {
        Precision::F32 => payload
            .chunks_exact(12)
            .map(|c| {
                let g = |k: usize| f32::from_le_bytes(c[k..k + 4].try_into().unwrap());
                Rgb::new(g(0), g(4), g(8))
            })
            .collect(),
        Precision::F16 => {
            // Bulk conversion (SIMD where the CPU has it): most of a pack's decode time.
            use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};
            let bits: Vec<u16> = payload
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect();
            let mut floats = vec![0f32; bits.len()];
            bits.as_slice()
                .reinterpret_cast::<half::f16>()
                .convert_to_f32_slice(&mut floats);
            floats
                .chunks_exact(3)
                .map(|c| Rgb::new(c[0], c[1], c[2]))
                .collect()
        }
    };
    let r = info.res.map(|x| x as usize);
    let table = match info.layout {
        LayoutKind::InOut => Table::InOut(InOutTable::new(r, values).with_context(ctx)?),
        LayoutKind::HalfDiff => {
            Table::HalfDiff(HalfDiffTable::new([r[0], r[1], r[2]], values).with_context(ctx)?)
        }
    };
    Ok((
        info.clone(),
        Tabulated::new(table).with_no_data(info.no_data_entries),
    ))
}

/// Loads a pack (see [`read_pack`]).
pub fn load_pack(path: &Path) -> Result<Tabulated> {
    Ok(read_pack(path)?.1)
}

/// Encodes a table as pack bytes. Fails if a value does not fit the precision.
pub fn encode(
    table: &Table,
    precision: Precision,
    source: Source,
    no_data: u64,
) -> Result<Vec<u8>> {
    let (layout, res) = match table {
        Table::InOut(t) => (LayoutKind::InOut, t.res().map(|r| r as u32)),
        Table::HalfDiff(t) => {
            let [a, b, c] = t.res();
            (LayoutKind::HalfDiff, [a as u32, b as u32, c as u32, 1])
        }
    };
    if res.iter().any(|&r| r > MAX_AXIS) {
        bail!("resolution {res:?} exceeds {MAX_AXIS} per axis");
    }
    let values = table.values();
    let mut payload = Vec::with_capacity(values.len() * 3 * precision.bytes());
    for (i, v) in values.iter().enumerate() {
        for c in 0..3 {
            let x = v[c];
            match precision {
                Precision::F32 => payload.extend_from_slice(&x.to_le_bytes()),
                Precision::F16 => {
                    let h = half::f16::from_f32(x);
                    if !h.is_finite() {
                        bail!(
                            "entry {i} value {x} does not fit f16 (max 65504): use --precision f32"
                        );
                    }
                    payload.extend_from_slice(&h.to_le_bytes());
                }
            }
        }
    }
    let info = PackInfo {
        version: VERSION,
        layout,
        precision,
        source,
        res,
        no_data_entries: no_data,
        payload_bytes: payload.len() as u64,
    };
    let mut out = encode_header(&info, crc32fast::hash(&payload)).to_vec();
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Writes a pack atomically (temporary file in the target directory, then rename). Returns the
/// number of bytes written.
pub fn write_pack(
    path: &Path,
    table: &Table,
    precision: Precision,
    source: Source,
    no_data: u64,
) -> Result<u64> {
    let bytes = encode(table, precision, source, no_data)?;
    ibl_atomic::write_bytes_atomically(path, &bytes)?;
    Ok(bytes.len() as u64)
}
