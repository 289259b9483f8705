//! Every loader that reads an untrusted file, by the name the fuzzer and the regression
//! corpus (`tests/corpus/<target>/`) use for it. Each takes the file's path and returns what
//! the renderer would: an error naming the file, never a panic.

use anyhow::Result;
use std::path::Path;

/// One loader: a name (`cargo xtask fuzz NAME`), the extension its files carry, and the call.
pub struct Target {
    /// The target's name.
    pub name: &'static str,
    /// The extension of its input files (no dot).
    pub ext: &'static str,
    /// Loads a file the way the renderer does.
    pub load: fn(&Path) -> Result<()>,
}

fn scene(p: &Path) -> Result<()> {
    ibl_scene::Scene::load(p).map(drop)
}

/// An MTL file is only ever loaded through an OBJ: a one-triangle OBJ in a temporary
/// directory names it by its absolute path, so the MTL's own references (textures) resolve
/// beside the MTL as they would in a model.
fn mtl(p: &Path) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let abs = std::path::absolute(p)?;
    let host = dir.path().join("host.obj");
    std::fs::write(
        &host,
        format!(
            "mtllib {}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            abs.display()
        ),
    )?;
    scene(&host)
}

fn envmap(p: &Path) -> Result<()> {
    ibl_envmap::EnvMap::load(p, None, &ibl_envmap::Transform::default()).map(drop)
}

/// The loaders, in the order `cargo xtask fuzz all` runs them.
pub const TARGETS: &[Target] = &[
    Target {
        name: "scene-toml",
        ext: "toml",
        load: scene,
    },
    Target {
        name: "gltf",
        ext: "gltf",
        load: scene,
    },
    Target {
        name: "glb",
        ext: "glb",
        load: scene,
    },
    Target {
        name: "obj",
        ext: "obj",
        load: scene,
    },
    Target {
        name: "mtl",
        ext: "mtl",
        load: mtl,
    },
    Target {
        name: "merl",
        ext: "binary",
        load: |p| ibl_brdf::merl::read(p).map(drop),
    },
    Target {
        name: "ibrdf",
        ext: "ibrdf",
        load: |p| ibl_brdf::pack::read_pack(p).map(drop),
    },
    Target {
        name: "hdr",
        ext: "hdr",
        load: envmap,
    },
    Target {
        name: "pfm",
        ext: "pfm",
        load: envmap,
    },
    Target {
        name: "exr",
        ext: "exr",
        load: envmap,
    },
    Target {
        name: "png",
        ext: "png",
        load: envmap,
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}
