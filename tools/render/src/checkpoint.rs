//! Checkpoints: a stopped render's exact sums, so that `--resume` continues it to an image
//! bit-identical to a straight render. The format is documented in docs/checkpoint.md.
//!
//! A checkpoint names what it belongs to — a digest of the scene's files and of every option
//! that changes the image, the seed, the resolution — and is refused for anything else; its
//! size is checked against its header before anything is allocated, and a checksum over all
//! of it catches corruption.

use anyhow::{Context, Result, bail};
use ibl_integrator::{Accumulators, PixelSum, RenderOptions};
use ibl_scene::Scene;
use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

/// The first bytes of every checkpoint.
pub const MAGIC: [u8; 8] = *b"IBLCKPT\0";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;
/// Magic, version, width, height, spp, seed, digest.
const HEADER_LEN: u64 = 8 + 4 + 4 + 4 + 4 + 8 + 32;
/// Per pixel: R, G, B sums (i128 each), hits (u32), little-endian.
const RECORD_LEN: u64 = 3 * 16 + 4;
/// BLAKE3 of everything before it.
const CHECKSUM_LEN: u64 = 32;

/// What a checkpoint belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Identity {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Seed of the sample streams.
    pub seed: u64,
    /// [`digest`] of the scene's files and the image-changing options.
    pub digest: [u8; 32],
}

impl Identity {
    /// The identity of rendering `scene` with `opts`; reads every input file of the scene.
    pub fn of(scene: &Scene, opts: &RenderOptions) -> Result<Identity> {
        Ok(Identity {
            width: scene.camera.width,
            height: scene.camera.height,
            seed: opts.seed,
            digest: digest(scene, opts)?,
        })
    }
}

/// The checkpoint written beside `output`: its name with `.ckpt` appended.
pub fn path_for(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".ckpt");
    PathBuf::from(s)
}

/// BLAKE3 over the bytes of every file the scene reads (the scene file first, each
/// length-prefixed so that file boundaries count) and every option that changes the image.
/// Not the spp (a checkpoint continues to any spp), nor the threads (they change nothing).
pub fn digest(scene: &Scene, opts: &RenderOptions) -> Result<[u8; 32]> {
    let mut h = blake3::Hasher::new();
    h.update(b"ibl render digest 1\0");
    for input in &scene.inputs {
        let mut f =
            File::open(input).with_context(|| format!("cannot read {}", input.display()))?;
        let len = f
            .metadata()
            .with_context(|| format!("cannot read {}", input.display()))?
            .len();
        h.update(&len.to_le_bytes());
        let copied = std::io::copy(&mut (&mut f).take(len), &mut h)
            .with_context(|| format!("cannot read {}", input.display()))?;
        if copied != len {
            bail!("{}: changed while it was read", input.display());
        }
    }
    let options = format!(
        "mode={:?} strategy={:?} ris={},{} compensated={} max_distance={:08x} ro_exponent={:08x} width={} height={} seed={}",
        opts.mode,
        opts.strategy,
        opts.ris.env,
        opts.ris.brdf,
        opts.compensated,
        opts.max_distance.to_bits(),
        opts.ro_exponent.to_bits(),
        scene.camera.width,
        scene.camera.height,
        opts.seed,
    );
    h.update(options.as_bytes());
    Ok(*h.finalize().as_bytes())
}

/// Writes `acc` as the checkpoint of `id` to `path`, atomically.
pub fn write(path: &Path, id: &Identity, acc: &Accumulators) -> Result<()> {
    ibl_atomic::write_atomically(path, |w| {
        let mut out = Hashing {
            inner: w,
            hash: blake3::Hasher::new(),
        };
        out.write_all(&header(id, acc.spp()))?;
        for y in 0..acc.height() {
            for x in 0..acc.width() {
                out.write_all(&record(acc.get(x, y)))?;
            }
        }
        let sum = out.hash.finalize();
        out.inner.write_all(sum.as_bytes())?;
        Ok(())
    })
    .with_context(|| format!("cannot write the checkpoint {}", path.display()))
}

/// Reads the checkpoint at `path`, refusing one that is not of `want`, corrupt or truncated.
pub fn read(path: &Path, want: &Identity) -> Result<Accumulators> {
    read_checked(path, want).with_context(|| format!("checkpoint {}", path.display()))
}

fn read_checked(path: &Path, want: &Identity) -> Result<Accumulators> {
    let file = File::open(path).context("cannot open it")?;
    let len = file.metadata().context("cannot read it")?.len();
    let mut r = BufReader::new(file);
    let mut hash = blake3::Hasher::new();
    let mut head = [0u8; HEADER_LEN as usize];
    if len < HEADER_LEN + CHECKSUM_LEN {
        bail!("truncated: {len} bytes, shorter than any checkpoint");
    }
    r.read_exact(&mut head).context("cannot read its header")?;
    hash.update(&head);
    let (found, spp) = parse_header(&head)?;
    if (found.width, found.height) != (want.width, want.height) {
        bail!(
            "it is of a {}x{} image, this render is {}x{}",
            found.width,
            found.height,
            want.width,
            want.height
        );
    }
    let expected = HEADER_LEN + u64::from(want.width) * u64::from(want.height) * RECORD_LEN;
    if len != expected + CHECKSUM_LEN {
        bail!(
            "truncated or damaged: {len} bytes, a {}x{} checkpoint has {}",
            want.width,
            want.height,
            expected + CHECKSUM_LEN
        );
    }
    let mut acc = Accumulators::new(want.width, want.height)?;
    let mut rec = [0u8; RECORD_LEN as usize];
    for y in 0..want.height {
        for x in 0..want.width {
            r.read_exact(&mut rec).context("cannot read its sums")?;
            hash.update(&rec);
            acc.set(x, y, parse_record(&rec));
        }
    }
    let mut sum = [0u8; CHECKSUM_LEN as usize];
    r.read_exact(&mut sum).context("cannot read its checksum")?;
    if sum != *hash.finalize().as_bytes() {
        bail!("corrupt: its checksum does not match its content");
    }
    if found.seed != want.seed {
        bail!(
            "it was rendered with seed {}, this render uses seed {}",
            found.seed,
            want.seed
        );
    }
    if found.digest != want.digest {
        bail!(
            "it was rendered from other scene files or with other options (mode, strategy, --ris, --compensated, --max-distance, RO exponent)"
        );
    }
    acc.set_spp(spp).context("corrupt")?;
    Ok(acc)
}

fn header(id: &Identity, spp: u32) -> Vec<u8> {
    let mut h = Vec::with_capacity(HEADER_LEN as usize);
    h.extend_from_slice(&MAGIC);
    h.extend_from_slice(&VERSION.to_le_bytes());
    h.extend_from_slice(&id.width.to_le_bytes());
    h.extend_from_slice(&id.height.to_le_bytes());
    h.extend_from_slice(&spp.to_le_bytes());
    h.extend_from_slice(&id.seed.to_le_bytes());
    h.extend_from_slice(&id.digest);
    h
}

/// The identity and spp a header states; fails on a wrong magic or version.
fn parse_header(h: &[u8; HEADER_LEN as usize]) -> Result<(Identity, u32)> {
    if h[..8] != MAGIC {
        bail!("not an ibl checkpoint (wrong magic bytes)");
    }
    let u32_at = |i: usize| u32::from_le_bytes(h[i..i + 4].try_into().expect("4 bytes"));
    let version = u32_at(8);
    if version != VERSION {
        bail!("format version {version}; this render reads version {VERSION}");
    }
    let id = Identity {
        width: u32_at(12),
        height: u32_at(16),
        seed: u64::from_le_bytes(h[24..32].try_into().expect("8 bytes")),
        digest: h[32..64].try_into().expect("32 bytes"),
    };
    Ok((id, u32_at(20)))
}

fn record(p: &PixelSum) -> [u8; RECORD_LEN as usize] {
    let mut r = [0u8; RECORD_LEN as usize];
    for c in 0..3 {
        r[16 * c..16 * (c + 1)].copy_from_slice(&p.rgb[c].to_le_bytes());
    }
    r[48..].copy_from_slice(&p.hits.to_le_bytes());
    r
}

fn parse_record(r: &[u8; RECORD_LEN as usize]) -> PixelSum {
    let channel =
        |c: usize| i128::from_le_bytes(r[16 * c..16 * (c + 1)].try_into().expect("16 bytes"));
    PixelSum {
        rgb: [channel(0), channel(1), channel(2)],
        hits: u32::from_le_bytes(r[48..].try_into().expect("4 bytes")),
    }
}

/// A writer that hashes what passes through it.
struct Hashing<W: Write> {
    inner: W,
    hash: blake3::Hasher,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_sums() -> Accumulators {
        let mut acc = Accumulators::new(19, 5).unwrap();
        for y in 0..5 {
            for x in 0..19 {
                let v = i128::from(x) - 7;
                acc.set(
                    x,
                    y,
                    PixelSum {
                        rgb: [v << 90, -v, i128::from(y) * 3],
                        hits: (x + y) % 4,
                    },
                );
            }
        }
        acc.set_spp(3).unwrap();
        acc
    }

    const ID: Identity = Identity {
        width: 19,
        height: 5,
        seed: 42,
        digest: [7; 32],
    };

    #[test]
    fn round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.exr.ckpt");
        let acc = sample_sums();
        write(&p, &ID, &acc).unwrap();
        assert_eq!(
            std::fs::metadata(&p).unwrap().len(),
            HEADER_LEN + 19 * 5 * RECORD_LEN + CHECKSUM_LEN
        );
        assert_eq!(read(&p, &ID).unwrap(), acc);
    }

    #[test]
    fn foreign_corrupt_and_truncated_checkpoints_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ckpt");
        write(&p, &ID, &sample_sums()).unwrap();
        let err = |want: &Identity| format!("{:#}", read(&p, want).unwrap_err());
        let e = err(&Identity { seed: 43, ..ID });
        assert!(e.contains("seed 42") && e.contains("a.ckpt"), "{e}");
        let e = err(&Identity {
            digest: [8; 32],
            ..ID
        });
        assert!(e.contains("other scene files or with other options"), "{e}");
        let e = err(&Identity { width: 20, ..ID });
        assert!(e.contains("19x5"), "{e}");
        let good = std::fs::read(&p).unwrap();
        // Every single flipped bit is caught (checksum, or the header checks before it).
        for i in [0, 9, 13, 21, 30, 40, 64, 100, good.len() - 1] {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            std::fs::write(&p, &bad).unwrap();
            assert!(read(&p, &ID).is_err(), "flip at byte {i} went unnoticed");
        }
        for cut in [0, 10, 63, 64, 200, good.len() - 1] {
            std::fs::write(&p, &good[..cut]).unwrap();
            let e = err(&ID);
            assert!(e.contains("truncated"), "cut at {cut}: {e}");
        }
        // A header claiming a huge image is refused by the resolution check, before any
        // allocation (this one would need 2^32·52 bytes).
        let mut huge = good.clone();
        huge[12..20].copy_from_slice(&[0, 0, 1, 0, 0, 0, 1, 0]);
        std::fs::write(&p, &huge).unwrap();
        assert!(err(&ID).contains("65536x65536"));
        std::fs::write(&p, b"P6\n").unwrap();
        assert!(err(&ID).contains("truncated"));
        std::fs::write(&p, [b'x'; 200]).unwrap();
        assert!(err(&ID).contains("not an ibl checkpoint"));
    }
}
