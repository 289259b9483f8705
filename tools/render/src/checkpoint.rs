//! Checkpoints: a stopped render's exact sums, so that `--resume` continues it to an image
//! bit-identical to a straight render. The format is documented in docs/checkpoint.md.
//!
//! A checkpoint names what it belongs to — a digest of the scene's files and of every option
//! that changes the image, the seed, the resolution — and is refused for anything else; its
//! size is checked against its header before anything is allocated, and a checksum over all
//! of it catches corruption.

use anyhow::{Context, Result, bail};
use ibl_integrator::{Accumulators, AovSet, CatcherSum, Crop, PixelSum, RenderOptions};
use ibl_scene::Scene;
use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

/// The first bytes of every checkpoint.
pub const MAGIC: [u8; 8] = *b"IBLCKPT\0";
/// The format version this build reads and writes. 2 added the sample range, the crop and
/// the frame (partials of `render --samples`, `--crop`, `--frame`); 3 the passes (`--aov`)
/// and how the colour can be cut out (for `render merge --alpha`); 4 the shadow catchers'
/// sums in every pixel's record. Older versions are refused with a message that says so.
pub const VERSION: u32 = 4;
/// Magic, version, width, height, spp, seed, digest (the fields of every version).
const HEADER_V1_LEN: u64 = 8 + 4 + 4 + 4 + 4 + 8 + 32;
/// Those, then the first sample, the crop (x0, y0, x1, y1), whether the scene is animated
/// and its frame, the passes (`AovSet` bits) and the cut-out kind ([`Cutout`]).
const HEADER_LEN: u64 = HEADER_V1_LEN + 4 + 16 + 4 + 4 + 4 + 4;
/// Per pixel: R, G, B sums (i128 each), hits (u32), catcher samples (u32), the catcher's lit
/// and unshadowed luminance sums (i128 each), then each summed pass channel's sum (i128, in
/// the passes' canonical order), little-endian.
const RECORD_LEN: u64 = 3 * 16 + 4 + 4 + 2 * 16;
/// Bytes per pass channel per pixel.
const AOV_CHANNEL_LEN: u64 = 16;
/// BLAKE3 of everything before it.
const CHECKSUM_LEN: u64 = 32;

/// What a checkpoint belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Identity {
    /// Image (frame) width.
    pub width: u32,
    /// Image (frame) height.
    pub height: u32,
    /// Seed of the sample streams.
    pub seed: u64,
    /// [`digest`] of the scene's files and the image-changing options.
    pub digest: [u8; 32],
    /// The animation frame rendered (`None` for a still scene).
    pub frame: Option<u32>,
    /// The passes summed beside the beauty.
    pub aovs: AovSet,
    /// Whether camera rays that miss add no colour ([`crate::display::misses_are_transparent`]),
    /// so the coverage A can cut the image out (`--alpha`). Implied by the digest; recorded so that
    /// `render merge`, which has no scene, can check `--alpha`.
    pub cutout: bool,
    /// Whether the scene has shadow catchers or holdouts ([[object]] role): their cut-out is
    /// the point of the render, so a PNG gets alpha without `--alpha`. Implied by the digest;
    /// recorded for `render merge`.
    pub stand_ins: bool,
}

impl Identity {
    /// The identity of rendering `frame` of `scene` with `opts`; reads every input file of
    /// the scene.
    pub fn of(scene: &Scene, opts: &RenderOptions, frame: Option<u32>) -> Result<Identity> {
        Ok(Identity {
            width: scene.camera.width,
            height: scene.camera.height,
            seed: opts.seed,
            digest: digest(scene, opts)?,
            frame,
            aovs: opts.aovs,
            cutout: crate::display::misses_are_transparent(scene, opts.mode),
            stand_ins: scene.has_stand_ins(),
        })
    }
}

/// A checkpoint's content: whose it is, and the sums (with their crop and sample range).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partial {
    /// What it belongs to.
    pub id: Identity,
    /// The sums.
    pub acc: Accumulators,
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

/// Writes `acc` (any crop and sample range) as the checkpoint of `id` to `path`, atomically.
pub fn write(path: &Path, id: &Identity, acc: &Accumulators) -> Result<()> {
    if acc.frame_size() != (id.width, id.height) || acc.aovs() != id.aovs {
        bail!("internal: sums of another frame size or passes than the checkpoint's");
    }
    ibl_atomic::write_atomically(path, |w| {
        let mut out = Hashing {
            inner: w,
            hash: blake3::Hasher::new(),
        };
        out.write_all(&header(id, acc))?;
        for y in 0..acc.height() {
            for x in 0..acc.width() {
                out.write_all(&record(acc.get(x, y)))?;
                for c in acc.aov_sums(x, y) {
                    out.write_all(&c.to_le_bytes())?;
                }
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
    let found = read_any(path)?;
    check_identity(&found.id, want).with_context(|| format!("checkpoint {}", path.display()))?;
    Ok(found.acc)
}

/// Reads the checkpoint at `path` whatever it belongs to (for `render merge`, which compares
/// the parts with each other), refusing a corrupt or truncated one.
pub fn read_any(path: &Path) -> Result<Partial> {
    read_checked(path).with_context(|| format!("checkpoint {}", path.display()))
}

/// What a checkpoint's header says about its sums: identity, crop and sample range. Read
/// without the sums (for `render merge` to check how parts tile before adding any).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PartInfo {
    /// What it belongs to.
    pub id: Identity,
    /// The window of the frame.
    pub crop: Crop,
    /// The samples of each pixel.
    pub samples: std::ops::Range<u32>,
}

/// The header of the checkpoint at `path`, with its length checked against it (the sums'
/// checksum is checked when they are read).
pub fn read_header(path: &Path) -> Result<PartInfo> {
    let check = || -> Result<PartInfo> {
        let file = File::open(path).context("cannot open it")?;
        let len = file.metadata().context("cannot read it")?.len();
        let (head, h) = read_head(&mut BufReader::new(file), len)?;
        check_length(&head, &h, len)?;
        Ok(PartInfo {
            id: h.id,
            crop: h.crop,
            samples: h.first..h.first + h.spp,
        })
    };
    check().with_context(|| format!("checkpoint {}", path.display()))
}

/// What [`remove_if_covered`] did with the checkpoint beside a completed image.
#[derive(Debug, PartialEq, Eq)]
pub enum Cleanup {
    /// There was none.
    Absent,
    /// It was removed: the image holds every sample it held.
    Removed,
    /// It was left in place, for this reason: it holds work the image does not.
    Kept(String),
}

/// Removes the checkpoint at `path` once the image of `acc` (written, complete) holds all of
/// its work: the same render (`id`), the same window, its samples within the image's. Anything
/// else — another render's, more samples, an unreadable file — is kept, since work already
/// done is never thrown away. Only the header is read: what it states is what is decided on.
pub fn remove_if_covered(path: &Path, id: &Identity, acc: &Accumulators) -> Result<Cleanup> {
    if !path.exists() {
        return Ok(Cleanup::Absent);
    }
    let info = match read_header(path) {
        Ok(info) => info,
        Err(e) => return Ok(Cleanup::Kept(format!("{e:#}"))),
    };
    if let Err(e) = check_identity(&info.id, id) {
        return Ok(Cleanup::Kept(format!("{e:#}")));
    }
    let held = acc.samples();
    if info.crop != acc.crop() {
        return Ok(Cleanup::Kept(format!(
            "it is of crop {}, the image of crop {}",
            info.crop,
            acc.crop()
        )));
    }
    if info.samples.start < held.start || info.samples.end > held.end {
        return Ok(Cleanup::Kept(format!(
            "it holds samples {:?}, the image {held:?}",
            info.samples
        )));
    }
    std::fs::remove_file(path)
        .with_context(|| format!("cannot remove the finished checkpoint {}", path.display()))?;
    Ok(Cleanup::Removed)
}

/// Fails, saying what differs, unless `found` is `want`.
pub fn check_identity(found: &Identity, want: &Identity) -> Result<()> {
    if (found.width, found.height) != (want.width, want.height) {
        bail!(
            "it is of a {}x{} image, this render is {}x{}",
            found.width,
            found.height,
            want.width,
            want.height
        );
    }
    if found.seed != want.seed {
        bail!(
            "it was rendered with seed {}, this render uses seed {}",
            found.seed,
            want.seed
        );
    }
    if found.frame != want.frame {
        bail!(
            "it is of {}, this render is of {}",
            frame_name(found.frame),
            frame_name(want.frame)
        );
    }
    if found.aovs != want.aovs {
        bail!(
            "it holds passes {}, not passes {} (--aov)",
            found.aovs,
            want.aovs
        );
    }
    if found.digest != want.digest {
        bail!(
            "it was rendered from other scene files or with other options (mode, strategy, --ris, --compensated, --max-distance, RO exponent)"
        );
    }
    Ok(())
}

/// "frame K" or "a still scene".
pub fn frame_name(frame: Option<u32>) -> String {
    frame.map_or("a still scene".into(), |k| format!("frame {k}"))
}

/// What a header states besides the sums.
struct Header {
    id: Identity,
    spp: u32,
    first: u32,
    crop: Crop,
}

/// Reads and parses the header of a file of `len` bytes; returns its bytes. The version is
/// read first, so that an older build's checkpoint is named as such, not as truncated.
fn read_head(r: &mut impl Read, len: u64) -> Result<(Vec<u8>, Header)> {
    if len < 12 {
        bail!("truncated: {len} bytes, shorter than any checkpoint");
    }
    let mut head = vec![0u8; HEADER_LEN as usize];
    r.read_exact(&mut head[..12])
        .context("cannot read its header")?;
    parse_version(&head)?;
    if len < HEADER_LEN + CHECKSUM_LEN {
        bail!("truncated: {len} bytes, shorter than any checkpoint");
    }
    r.read_exact(&mut head[12..])
        .context("cannot read its header")?;
    let h = parse_header(&head)?;
    Ok((head, h))
}

/// Fails unless the file's `len` is what its header says.
fn check_length(head: &[u8], h: &Header, len: u64) -> Result<()> {
    // The length is checked against the header before anything is allocated: a damaged
    // header cannot ask for more memory than the file's own size.
    let (w, h_px) = (h.crop.width(), h.crop.height());
    let record = RECORD_LEN + h.id.aovs.summed_channel_count() as u64 * AOV_CHANNEL_LEN;
    let expected = head.len() as u64 + u64::from(w) * u64::from(h_px) * record;
    if len != expected + CHECKSUM_LEN {
        bail!(
            "truncated or damaged: {len} bytes, a checkpoint of {w}x{h_px} pixels (crop {} of a {}x{} frame) has {}",
            h.crop,
            h.id.width,
            h.id.height,
            expected + CHECKSUM_LEN
        );
    }
    Ok(())
}

fn read_checked(path: &Path) -> Result<Partial> {
    let file = File::open(path).context("cannot open it")?;
    let len = file.metadata().context("cannot read it")?.len();
    let mut r = BufReader::new(file);
    let (head, h) = read_head(&mut r, len)?;
    check_length(&head, &h, len)?;
    let mut hash = blake3::Hasher::new();
    hash.update(&head);
    let (w, h_px) = (h.crop.width(), h.crop.height());
    let mut acc =
        Accumulators::window(h.id.width, h.id.height, h.crop, h.first)?.with_aovs(h.id.aovs)?;
    let mut rec = [0u8; RECORD_LEN as usize];
    let mut channel = [0u8; AOV_CHANNEL_LEN as usize];
    for y in 0..h_px {
        for x in 0..w {
            r.read_exact(&mut rec).context("cannot read its sums")?;
            hash.update(&rec);
            acc.set(x, y, parse_record(&rec));
            for c in acc.aov_sums_mut(x, y) {
                r.read_exact(&mut channel).context("cannot read its sums")?;
                hash.update(&channel);
                *c = i128::from_le_bytes(channel);
            }
        }
    }
    let mut sum = [0u8; CHECKSUM_LEN as usize];
    r.read_exact(&mut sum).context("cannot read its checksum")?;
    if sum != *hash.finalize().as_bytes() {
        bail!("corrupt: its checksum does not match its content");
    }
    acc.set_spp(h.spp).context("corrupt")?;
    Ok(Partial { id: h.id, acc })
}

fn header(id: &Identity, acc: &Accumulators) -> Vec<u8> {
    let mut h = Vec::with_capacity(HEADER_LEN as usize);
    h.extend_from_slice(&MAGIC);
    h.extend_from_slice(&VERSION.to_le_bytes());
    h.extend_from_slice(&id.width.to_le_bytes());
    h.extend_from_slice(&id.height.to_le_bytes());
    h.extend_from_slice(&acc.spp().to_le_bytes());
    h.extend_from_slice(&id.seed.to_le_bytes());
    h.extend_from_slice(&id.digest);
    h.extend_from_slice(&acc.first_sample().to_le_bytes());
    let c = acc.crop();
    for v in [c.x0, c.y0, c.x1, c.y1] {
        h.extend_from_slice(&v.to_le_bytes());
    }
    h.extend_from_slice(&u32::from(id.frame.is_some()).to_le_bytes());
    h.extend_from_slice(&id.frame.unwrap_or(0).to_le_bytes());
    h.extend_from_slice(&u32::from(id.aovs.bits()).to_le_bytes());
    h.extend_from_slice(&(u32::from(id.cutout) | u32::from(id.stand_ins) << 1).to_le_bytes());
    h
}

/// Fails on a wrong magic or a version other than [`VERSION`] (an older one by name).
fn parse_version(h: &[u8]) -> Result<()> {
    if h[..8] != MAGIC {
        bail!("not an ibl checkpoint (wrong magic bytes)");
    }
    let version = u32::from_le_bytes(h[8..12].try_into().expect("4 bytes"));
    if (1..VERSION).contains(&version) {
        bail!(
            "format version {version}, written by an older build of render (before passes and shadow catchers); this build reads version {VERSION} only: render it again, or finish it with the build that wrote it"
        );
    }
    if version != VERSION {
        bail!("format version {version}; this render reads version {VERSION}");
    }
    Ok(())
}

/// What a header states. Fails on a crop outside the frame, a sample range past `u32`, or
/// an unknown frame flag, pass or cut-out flag.
fn parse_header(h: &[u8]) -> Result<Header> {
    let u32_at = |i: usize| u32::from_le_bytes(h[i..i + 4].try_into().expect("4 bytes"));
    let (width, height, spp) = (u32_at(12), u32_at(16), u32_at(20));
    let seed = u64::from_le_bytes(h[24..32].try_into().expect("8 bytes"));
    let digest = h[32..64].try_into().expect("32 bytes");
    let crop = Crop {
        x0: u32_at(68),
        y0: u32_at(72),
        x1: u32_at(76),
        y1: u32_at(80),
    };
    let frame = match u32_at(84) {
        0 => None,
        1 => Some(u32_at(88)),
        f => bail!("damaged header: frame flag {f}"),
    };
    let first = u32_at(64);
    let Some(aovs) = u8::try_from(u32_at(92)).ok().and_then(AovSet::from_bits) else {
        bail!("damaged header: passes {:#x}", u32_at(92));
    };
    // Bit 0: misses add no colour; bit 1: the scene has stand-ins (which implies bit 0).
    let (cutout, stand_ins) = match u32_at(96) {
        0 => (false, false),
        1 => (true, false),
        3 => (true, true),
        f => bail!("damaged header: cut-out flags {f}"),
    };
    crop.check_inside(width, height).context("damaged header")?;
    if first.checked_add(spp).is_none() {
        bail!(
            "damaged header: samples {first} + {spp} exceed {}",
            u32::MAX
        );
    }
    let id = Identity {
        width,
        height,
        seed,
        digest,
        frame,
        aovs,
        cutout,
        stand_ins,
    };
    Ok(Header {
        id,
        spp,
        first,
        crop,
    })
}

fn record(p: &PixelSum) -> [u8; RECORD_LEN as usize] {
    let mut r = [0u8; RECORD_LEN as usize];
    for c in 0..3 {
        r[16 * c..16 * (c + 1)].copy_from_slice(&p.rgb[c].to_le_bytes());
    }
    r[48..52].copy_from_slice(&p.hits.to_le_bytes());
    r[52..56].copy_from_slice(&p.catchers.to_le_bytes());
    r[56..72].copy_from_slice(&p.catcher.lit.to_le_bytes());
    r[72..88].copy_from_slice(&p.catcher.unshadowed.to_le_bytes());
    r
}

fn parse_record(r: &[u8; RECORD_LEN as usize]) -> PixelSum {
    let i128_at = |i: usize| i128::from_le_bytes(r[i..i + 16].try_into().expect("16 bytes"));
    let u32_at = |i: usize| u32::from_le_bytes(r[i..i + 4].try_into().expect("4 bytes"));
    PixelSum {
        rgb: [i128_at(0), i128_at(16), i128_at(32)],
        hits: u32_at(48),
        catchers: u32_at(52),
        catcher: CatcherSum {
            lit: i128_at(56),
            unshadowed: i128_at(72),
        },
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

    fn fill(acc: &mut Accumulators, spp: u32) {
        for y in 0..acc.height() {
            for x in 0..acc.width() {
                let v = i128::from(x) - 7;
                acc.set(
                    x,
                    y,
                    PixelSum {
                        rgb: [v << 90, -v, i128::from(y) * 3],
                        hits: (x + y) % 2,
                        catchers: x % 2,
                        catcher: CatcherSum {
                            lit: v << 70,
                            unshadowed: -v,
                        },
                    },
                );
            }
        }
        acc.set_spp(spp).unwrap();
    }

    fn sample_sums() -> Accumulators {
        let mut acc = Accumulators::new(19, 5).unwrap();
        fill(&mut acc, 3);
        acc
    }

    const ID: Identity = Identity {
        width: 19,
        height: 5,
        seed: 42,
        digest: [7; 32],
        frame: None,
        aovs: AovSet::EMPTY,
        cutout: false,
        stand_ins: false,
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
    fn a_partial_keeps_its_crop_sample_range_and_frame() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("part.ckpt");
        let crop = Crop {
            x0: 3,
            y0: 1,
            x1: 11,
            y1: 4,
        };
        let mut acc = Accumulators::window(19, 5, crop, 8).unwrap();
        fill(&mut acc, 5);
        let id = Identity {
            frame: Some(17),
            ..ID
        };
        write(&p, &id, &acc).unwrap();
        let back = read_any(&p).unwrap();
        assert_eq!(back.id, id);
        assert_eq!(back.acc, acc);
        assert_eq!(back.acc.samples(), 8..13);
        assert_eq!(back.acc.crop(), crop);
        // Another frame (or a still scene) is refused, naming both.
        let e = format!("{:#}", read(&p, &ID).unwrap_err());
        assert!(e.contains("frame 17") && e.contains("a still scene"), "{e}");
    }

    #[test]
    fn passes_round_trip_and_must_match() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("aov.ckpt");
        // `shadow` is derived from every record's catcher sums: it adds no channel.
        let aovs = AovSet::parse("albedo,depth,shadow,specular").unwrap();
        let mut acc = sample_sums().with_aovs(aovs).unwrap();
        let spp = acc.spp();
        for y in 0..acc.height() {
            for x in 0..acc.width() {
                for (c, v) in acc.aov_sums_mut(x, y).iter_mut().enumerate() {
                    *v = (i128::from(x * 31 + y) << (c * 9)) - 5;
                }
            }
        }
        acc.set_spp(spp).unwrap();
        let id = Identity {
            aovs,
            cutout: true,
            stand_ins: true,
            ..ID
        };
        write(&p, &id, &acc).unwrap();
        assert_eq!(
            std::fs::metadata(&p).unwrap().len(),
            HEADER_LEN + 19 * 5 * (RECORD_LEN + 7 * AOV_CHANNEL_LEN) + CHECKSUM_LEN
        );
        let back = read_any(&p).unwrap();
        assert_eq!((back.id, &back.acc), (id, &acc));
        // Asked with other passes (or none), it is refused, naming both lists.
        let e = format!("{:#}", read(&p, &ID).unwrap_err());
        assert!(
            e.contains("passes albedo,depth,shadow,specular") && e.contains("passes none"),
            "{e}"
        );
    }

    #[test]
    fn older_versions_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("old.ckpt");
        write(&p, &ID, &sample_sums()).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        for v in [1u32, 2, 3] {
            bytes[8..12].copy_from_slice(&v.to_le_bytes());
            std::fs::write(&p, &bytes).unwrap();
            let e = format!("{:#}", read(&p, &ID).unwrap_err());
            assert!(
                e.contains(&format!("format version {v}, written by an older build")),
                "{e}"
            );
        }
        // Even a version-1 file shorter than a version-4 header is named by its version.
        bytes.truncate(HEADER_V1_LEN as usize + 10);
        std::fs::write(&p, &bytes).unwrap();
        let e = format!("{:#}", read(&p, &ID).unwrap_err());
        assert!(e.contains("older build"), "{e}");
        bytes[8..12].copy_from_slice(&5u32.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        let e = format!("{:#}", read(&p, &ID).unwrap_err());
        assert!(e.contains("format version 5"), "{e}");
    }

    #[test]
    fn a_checkpoint_is_removed_only_when_the_image_holds_all_its_samples() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.exr.ckpt");
        let image = |spp| {
            let mut acc = Accumulators::new(19, 5).unwrap();
            fill(&mut acc, spp);
            acc
        };
        assert_eq!(
            remove_if_covered(&p, &ID, &image(3)).unwrap(),
            Cleanup::Absent
        );
        // Samples 0..3 held, an image of 0..5: covered, removed.
        write(&p, &ID, &sample_sums()).unwrap();
        assert_eq!(
            remove_if_covered(&p, &ID, &image(5)).unwrap(),
            Cleanup::Removed
        );
        assert!(!p.exists());
        // Exactly the image's samples: removed too.
        write(&p, &ID, &sample_sums()).unwrap();
        assert_eq!(
            remove_if_covered(&p, &ID, &image(3)).unwrap(),
            Cleanup::Removed
        );
        // Kept, each for its reason: more samples than the image, another seed, another
        // window, samples the image starts after, a file that is not a checkpoint.
        let kept =
            |acc: &Accumulators, want: &Identity| match remove_if_covered(&p, want, acc).unwrap() {
                Cleanup::Kept(why) => {
                    assert!(p.exists());
                    why
                }
                other => panic!("{other:?}"),
            };
        write(&p, &ID, &image(5)).unwrap();
        assert!(kept(&image(3), &ID).contains("0..5"));
        assert!(kept(&image(5), &Identity { seed: 9, ..ID }).contains("seed 42"));
        let crop = Crop {
            x0: 0,
            y0: 0,
            x1: 4,
            y1: 5,
        };
        let mut window = Accumulators::window(19, 5, crop, 0).unwrap();
        fill(&mut window, 5);
        assert!(kept(&window, &ID).contains("crop"));
        let mut later = Accumulators::window(19, 5, Crop::full(19, 5), 1).unwrap();
        fill(&mut later, 5);
        assert!(kept(&later, &ID).contains("1..6"));
        std::fs::write(&p, b"not a checkpoint").unwrap();
        assert!(kept(&image(5), &ID).contains("not an ibl checkpoint"));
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
        for i in [
            0,
            9,
            13,
            21,
            30,
            40,
            64,
            70,
            85,
            93,
            96,
            100,
            good.len() - 1,
        ] {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            std::fs::write(&p, &bad).unwrap();
            assert!(read(&p, &ID).is_err(), "flip at byte {i} went unnoticed");
        }
        for cut in [0, 10, 63, 64, 91, 200, good.len() - 1] {
            std::fs::write(&p, &good[..cut]).unwrap();
            let e = err(&ID);
            assert!(e.contains("truncated"), "cut at {cut}: {e}");
        }
        // A header claiming a huge image is refused by the length check, before any
        // allocation (this one would need 2^32·88 bytes).
        let mut huge = good.clone();
        huge[12..20].copy_from_slice(&[0, 0, 1, 0, 0, 0, 1, 0]);
        huge[76..84].copy_from_slice(&[0, 0, 1, 0, 0, 0, 1, 0]);
        std::fs::write(&p, &huge).unwrap();
        assert!(err(&ID).contains("65536x65536"), "{}", err(&ID));
        // A crop outside the frame is a damaged header.
        let mut outside = good.clone();
        outside[76..80].copy_from_slice(&20u32.to_le_bytes());
        std::fs::write(&p, &outside).unwrap();
        assert!(err(&ID).contains("outside the 19x5 frame"), "{}", err(&ID));
        std::fs::write(&p, b"P6\n").unwrap();
        assert!(err(&ID).contains("truncated"));
        std::fs::write(&p, [b'x'; 200]).unwrap();
        assert!(err(&ID).contains("not an ibl checkpoint"));
    }
}
