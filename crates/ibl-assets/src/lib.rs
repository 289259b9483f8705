//! The generated assets of ibl's shipped scenes, made from code so that every byte under
//! `scenes/` has a known origin (ours) and can be regenerated:
//!
//! - `probes/sky.hdr`: a captured-style HDR sky with a small, very bright sun ([`sky`]);
//! - `models/knot.obj` + `knot.mtl`, `models/knot.glb`: a (2, 3) torus knot as OBJ with Phong
//!   materials and as binary glTF with a texture and a camera ([`knot`]);
//! - `materials/gold.ibrdf`: a measured-style pack ([`gold`]);
//! - `plates/insert.png`: the background plate of `scenes/insert.toml`, the sky seen through
//!   its camera ([`plate`]).
//!
//! `cargo xtask gen-scenes` writes them into `scenes/`; the tidy test `xtask/tests/tidy.rs`
//! writes them into a temporary folder and checks that `scenes/` holds the same bytes.
//!
//! ```
//! // The sky: a lat-long map twice as wide as high whose sun outshines the sky by far.
//! let sky = ibl_assets::sky::sky(ibl_assets::SKY_WIDTH)?;
//! assert_eq!((sky.width, sky.height), (512, 256));
//! let brightest = sky.pixels.iter().map(|p| p.x).fold(0.0, f32::max);
//! let zenith = sky.get(0, 0).x;
//! assert!(brightest == 2400.0 && zenith < 1.0, "{brightest} {zenith}");
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod glb;
pub mod gold;
pub mod knot;
pub mod plate;
pub mod sky;

use anyhow::{Context, Result};
use ibl_atomic::write_bytes_atomically;
use std::path::Path;

/// The width of the shipped sky (`probes/sky.hdr` is `SKY_WIDTH` × `SKY_WIDTH`/2).
pub const SKY_WIDTH: usize = 512;

/// Every generated file, relative to the scenes folder, in the order [`write_all`] writes them.
pub const GENERATED: [&str; 6] = [
    "probes/sky.hdr",
    "models/knot.obj",
    "models/knot.mtl",
    "models/knot.glb",
    "materials/gold.ibrdf",
    "plates/insert.png",
];

/// The folders of `scenes/` that hold generated files only.
pub const GENERATED_FOLDERS: [&str; 4] = ["probes", "models", "materials", "plates"];

/// Writes every file of [`GENERATED`] under `scenes_dir` (creating its subfolders), each
/// atomically.
pub fn write_all(scenes_dir: &Path) -> Result<()> {
    for d in GENERATED_FOLDERS {
        let sub = scenes_dir.join(d);
        std::fs::create_dir_all(&sub)
            .with_context(|| format!("cannot create {}", sub.display()))?;
    }
    sky::write_sky(&scenes_dir.join(GENERATED[0]), SKY_WIDTH)?;
    let knot = knot::Knot::shipped();
    let (obj, mtl) = knot.obj_and_mtl()?;
    write_bytes_atomically(&scenes_dir.join(GENERATED[1]), obj.as_bytes())?;
    write_bytes_atomically(&scenes_dir.join(GENERATED[2]), mtl.as_bytes())?;
    write_bytes_atomically(&scenes_dir.join(GENERATED[3]), &knot.glb()?)?;
    write_bytes_atomically(&scenes_dir.join(GENERATED[4]), &gold::gold_pack()?)?;
    plate::write_insert_plate(&scenes_dir.join(GENERATED[5]))
}
