//! The MERL BRDF database's `.binary` format (Matusik et al. 2003), read exactly as the
//! reference reader `BRDFRead.cpp` does, and written (tests and demo scenes generate files in
//! this layout from known functions; real MERL files are 35 MB and not in the repository).
//!
//! Layout (little-endian): three `i32` dimensions whose product must be 90·90·180 = 1 458 000,
//! then 3·1 458 000 `f64`: all red, then all green, then all blue. Entry
//! `φd + 180·θd + 16 200·θh` holds bin (θh, θd, φd), where θh is binned by the square-root
//! warp ⌊90·√(2θh/π)⌋, θd linearly over [0, π/2) and φd linearly over [0, π) (φd < 0 is
//! shifted by π: reciprocity). Channels are scaled by 1/1500, 1.15/1500 and 1.66/1500.
//!
//! Negative entries mean "no data" (directions the gonioreflectometer could not reach). They
//! must not leak into renders, so each such channel value is filled with the mean of its valid
//! neighbours in the (θh, θd, φd) grid, breadth-first outward from the measured region: the
//! result is continuous where data exists and never negative. NaN or infinite entries are an
//! error (a corrupt file, not missing data).

use anyhow::{Context, Result, bail};
use ibl_core::{Rgb, Vec3};
use std::io::Read;
use std::path::Path;

use crate::half_diff::{HalfDiff, HalfDiffTable, from_half_diff};

/// θh bins.
pub const THETA_H_RES: usize = 90;
/// θd bins.
pub const THETA_D_RES: usize = 90;
/// φd bins over [0, π).
pub const PHI_D_RES: usize = 180;
/// Entries per channel.
pub const ENTRIES: usize = THETA_H_RES * THETA_D_RES * PHI_D_RES;
/// Exact file size of a MERL `.binary`.
pub const FILE_BYTES: usize = 12 + 3 * ENTRIES * 8;
/// Per-channel scale from stored values to fr.
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];

/// A MERL file after import: the table (fr, no-data filled) and how many (entry, channel)
/// values had no data.
#[derive(Clone, Debug)]
pub struct MerlData {
    /// The BRDF in half/difference layout at MERL's resolution.
    pub table: HalfDiffTable,
    /// Number of entries (bins) with at least one negative channel.
    pub no_data_entries: u64,
}

/// The bin-centre half/difference angles of MERL entry (θh, θd, φd).
pub fn bin_centre(ih: usize, id: usize, ip: usize) -> HalfDiff {
    HalfDiff {
        theta_h: crate::half_diff::theta_h_centre(ih, THETA_H_RES),
        phi_h: 0.0,
        theta_d: (id as f32 + 0.5) / THETA_D_RES as f32 * std::f32::consts::FRAC_PI_2,
        phi_d: (ip as f32 + 0.5) / PHI_D_RES as f32 * std::f32::consts::PI,
    }
}

/// Reads a MERL `.binary` file. The header and the file size are checked before the data
/// is read (one read of exactly the expected size).
pub fn read(path: &Path) -> Result<MerlData> {
    let ctx = || format!("{} is not a valid MERL .binary file", path.display());
    let open_ctx = || format!("cannot read MERL file {}", path.display());
    let mut f = std::fs::File::open(path).with_context(open_ctx)?;
    let len = f.metadata().with_context(open_ctx)?.len();
    if len < 12 {
        return Err(anyhow::anyhow!(
            "file is {len} bytes, too short for the 12-byte header"
        ))
        .with_context(ctx);
    }
    let mut header = [0u8; 12];
    f.read_exact(&mut header).with_context(ctx)?;
    check_header(&header, len).with_context(ctx)?;
    let mut bytes = vec![0u8; FILE_BYTES];
    bytes[..12].copy_from_slice(&header);
    f.read_exact(&mut bytes[12..]).with_context(ctx)?;
    parse(&bytes).with_context(ctx)
}

/// Checks the three dimensions and the total size.
fn check_header(h: &[u8], len: u64) -> Result<()> {
    let dim = |k: usize| i32::from_le_bytes(h[4 * k..4 * k + 4].try_into().unwrap());
    let dims = [dim(0), dim(1), dim(2)];
    // Three i32s can multiply past i64 (found by `cargo xtask fuzz merl`): saturate.
    let product = dims.iter().fold(1i64, |p, &d| p.saturating_mul(d as i64));
    if dims.iter().any(|&d| d <= 0) || product != ENTRIES as i64 {
        bail!(
            "dimensions {}×{}×{} (product {product}) do not match 90×90×180 = {ENTRIES}",
            dims[0],
            dims[1],
            dims[2]
        );
    }
    if len != FILE_BYTES as u64 {
        bail!(
            "file is {len} bytes, expected {FILE_BYTES} (12-byte header + 3 × {ENTRIES} doubles){}",
            if len < FILE_BYTES as u64 {
                ": truncated"
            } else {
                ": trailing data"
            }
        );
    }
    Ok(())
}

/// Parses the bytes of a MERL `.binary` file.
pub fn parse(bytes: &[u8]) -> Result<MerlData> {
    if bytes.len() < 12 {
        bail!(
            "file is {} bytes, too short for the 12-byte header",
            bytes.len()
        );
    }
    check_header(&bytes[..12], bytes.len() as u64)?;
    let data = &bytes[12..];
    let mut channels = vec![vec![0f32; ENTRIES]; 3];
    let mut valid = vec![vec![true; ENTRIES]; 3];
    let mut no_data = vec![false; ENTRIES];
    for (c, chan) in channels.iter_mut().enumerate() {
        for (i, v) in chan.iter_mut().enumerate() {
            let k = (c * ENTRIES + i) * 8;
            let x = f64::from_le_bytes(data[k..k + 8].try_into().unwrap());
            if !x.is_finite() {
                let (ih, rest) = (i / (THETA_D_RES * PHI_D_RES), i % (THETA_D_RES * PHI_D_RES));
                bail!(
                    "entry {i} (θh bin {ih}, θd bin {}, φd bin {}) of the {} channel is {x}",
                    rest / PHI_D_RES,
                    rest % PHI_D_RES,
                    ["red", "green", "blue"][c]
                );
            }
            if x < 0.0 {
                valid[c][i] = false;
                no_data[i] = true;
            } else {
                *v = (x * SCALE[c]) as f32;
            }
        }
    }
    for c in 0..3 {
        fill_no_data(&mut channels[c], &mut valid[c])?;
    }
    let values: Vec<Rgb> = (0..ENTRIES)
        .map(|i| Rgb::new(channels[0][i], channels[1][i], channels[2][i]))
        .collect();
    Ok(MerlData {
        table: HalfDiffTable::new([THETA_H_RES, THETA_D_RES, PHI_D_RES], values)?,
        no_data_entries: no_data.iter().filter(|&&b| b).count() as u64,
    })
}

/// Neighbours of entry `i` in the (θh, θd, φd) grid (φd wraps: the axis is periodic in π).
fn neighbours(i: usize, out: &mut Vec<usize>) {
    out.clear();
    let (ih, rest) = (i / (THETA_D_RES * PHI_D_RES), i % (THETA_D_RES * PHI_D_RES));
    let (id, ip) = (rest / PHI_D_RES, rest % PHI_D_RES);
    let at = |h: usize, d: usize, p: usize| (h * THETA_D_RES + d) * PHI_D_RES + p;
    if ih > 0 {
        out.push(at(ih - 1, id, ip));
    }
    if ih + 1 < THETA_H_RES {
        out.push(at(ih + 1, id, ip));
    }
    if id > 0 {
        out.push(at(ih, id - 1, ip));
    }
    if id + 1 < THETA_D_RES {
        out.push(at(ih, id + 1, ip));
    }
    out.push(at(ih, id, (ip + PHI_D_RES - 1) % PHI_D_RES));
    out.push(at(ih, id, (ip + 1) % PHI_D_RES));
}

/// Fills invalid entries breadth-first: each ring of invalid entries next to valid ones takes
/// the mean of its valid neighbours, then becomes valid for the next ring.
fn fill_no_data(values: &mut [f32], valid: &mut [bool]) -> Result<()> {
    if valid.iter().all(|&v| v) {
        return Ok(());
    }
    if !valid.iter().any(|&v| v) {
        bail!("every entry of a channel is negative (no data at all)");
    }
    let mut nb = Vec::with_capacity(6);
    let mut frontier: Vec<usize> = Vec::new();
    let mut queued = vec![false; values.len()];
    for i in 0..values.len() {
        if !valid[i] {
            neighbours(i, &mut nb);
            if nb.iter().any(|&j| valid[j]) {
                frontier.push(i);
                queued[i] = true;
            }
        }
    }
    while !frontier.is_empty() {
        let filled: Vec<f32> = frontier
            .iter()
            .map(|&i| {
                neighbours(i, &mut nb);
                let (mut s, mut n) = (0.0f32, 0u32);
                for &j in &nb {
                    if valid[j] {
                        s += values[j];
                        n += 1;
                    }
                }
                s / n as f32
            })
            .collect();
        for (&i, &v) in frontier.iter().zip(&filled) {
            values[i] = v;
            valid[i] = true;
        }
        let mut next = Vec::new();
        for &i in &frontier {
            neighbours(i, &mut nb);
            for &j in &nb {
                if !valid[j] && !queued[j] {
                    queued[j] = true;
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    Ok(())
}

/// Writes raw MERL data (`values` = all red, then green, then blue, unscaled), with the given
/// header dimensions, atomically. Meant for tests and generated demo materials; `dims` and the
/// value count are written as given so that malformed files can be produced on purpose.
pub fn write_raw(path: &Path, dims: [i32; 3], values: &[f64]) -> Result<()> {
    let mut buf = Vec::with_capacity(12 + values.len() * 8);
    for d in dims {
        buf.extend_from_slice(&d.to_le_bytes());
    }
    for v in values {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    ibl_atomic::write_bytes_atomically(path, &buf)
}

/// The raw (unscaled) MERL values of `f(ωi, ωo)` sampled at the bin centres (φh = 0), in file
/// order. `f` returns fr; it is divided by the channel scales.
pub fn raw_from_fn(f: impl Fn(Vec3, Vec3) -> Rgb) -> Vec<f64> {
    let mut raw = vec![0f64; 3 * ENTRIES];
    for ih in 0..THETA_H_RES {
        for id in 0..THETA_D_RES {
            for ip in 0..PHI_D_RES {
                let i = (ih * THETA_D_RES + id) * PHI_D_RES + ip;
                let (wi, wo) = from_half_diff(bin_centre(ih, id, ip));
                let v = f(wi, wo);
                for c in 0..3 {
                    raw[c * ENTRIES + i] = v[c] as f64 / SCALE[c];
                }
            }
        }
    }
    raw
}

/// Writes a MERL `.binary` of `f(ωi, ωo)` sampled at the bin centres.
pub fn write_fn(path: &Path, f: impl Fn(Vec3, Vec3) -> Rgb) -> Result<()> {
    write_raw(
        path,
        [THETA_H_RES as i32, THETA_D_RES as i32, PHI_D_RES as i32],
        &raw_from_fn(f),
    )
}
