//! glTF 2.0 import (`.gltf` with external or embedded buffers, `.glb`).
//!
//! Walks the default scene's node hierarchy (matrix or TRS transforms), takes every triangle
//! primitive (lists, strips and fans), its normals (flat ones are generated when missing, as
//! the glTF spec requires), first UV set and base-colour factor and texture, and the first
//! camera (perspective or orthographic).
//!
//! The file is untrusted. The `gltf` crate parses and validates the JSON, but we read the file,
//! split `.glb` chunks, resolve URIs ([`crate::uri`]) and read accessors
//! ([`crate::gltf_accessor`]) ourselves, so that every length, offset and index is checked
//! against the data before it is used: `gltf::import` trusts a `.glb`'s length fields, reads
//! any path a URI names, and its accessor reader panics on bad strides and counts. The node
//! hierarchy is walked with an explicit stack; a node reached twice (a cycle, or a child
//! with two parents — glTF requires disjoint trees) and hierarchies deeper than
//! [`MAX_NODE_DEPTH`] are errors.

use crate::builder::{ModelCamera, SceneBuilder};
use crate::gltf_accessor::{Want, read_floats, read_indices};
use crate::gltf_material::Materials;
use crate::material::MaterialId;
use crate::mesh::Mesh;
use crate::uri::{self, UriSource};
use crate::{gltf_accessor, input_file};
use anyhow::{Context, Result, bail, ensure};
use gltf::Semantic;
use gltf::accessor::Dimensions;
use gltf::mesh::Mode;
use ibl_core::{Mat4, Vec2, Vec3};
use std::path::Path;

/// The deepest node hierarchy accepted. Real models nest a few dozen levels; the limit only
/// stops hostile files, and is far below what the explicit stack could hold.
pub const MAX_NODE_DEPTH: usize = 1024;

/// Imports `path` into the builder with the object transform `xform`; `material` overrides
/// the file's materials. Unsupported content that changes the look is reported as one
/// warning in the builder.
pub(crate) fn import(
    path: &Path,
    xform: Mat4,
    material: Option<MaterialId>,
    b: &mut SceneBuilder,
) -> Result<()> {
    let name = path.display();
    let bytes = input_file::read(path)?;
    let (json, bin) = if bytes.starts_with(b"glTF") {
        split_glb(&bytes).with_context(|| format!("{name}: malformed .glb"))?
    } else {
        (&bytes[..], None)
    };
    let doc = parse_document(json).with_context(|| format!("{name}: invalid glTF"))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let buffers = load_buffers(&doc, dir, bin, b).with_context(|| name.to_string())?;
    let mut imp = Importer {
        path,
        dir,
        buffers,
        materials: Materials::new(material),
    };
    imp.walk(&doc, xform, b)?;
    if let Some(w) = imp.materials.ignored.warning(path, &doc) {
        b.warn(w);
    }
    Ok(())
}

/// The JSON and the optional BIN chunk of a `.glb`, every length checked against the file
/// before it is used.
fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>)> {
    let u32_at = |at: usize| -> Option<usize> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let (Some(version), Some(length)) = (u32_at(4), u32_at(8)) else {
        bail!("the file is shorter than the 12-byte header");
    };
    ensure!(version == 2, "GLB version {version} (only 2 is supported)");
    ensure!(
        length <= bytes.len() && length >= 12,
        "the header gives a length of {length} bytes, but the file has {}",
        bytes.len()
    );
    let (mut json, mut bin, mut at) = (None, None, 12);
    while at < length {
        let (Some(len), Some(ty)) = (u32_at(at).filter(|_| length - at >= 8), u32_at(at + 4))
        else {
            bail!("chunk header at byte {at} is cut off");
        };
        let start = at + 8;
        ensure!(
            len <= length.saturating_sub(start),
            "chunk at byte {at} claims {len} bytes, but only {} remain",
            length.saturating_sub(start)
        );
        let data = &bytes[start..start + len];
        match (&(ty as u32).to_le_bytes(), json.is_some()) {
            (b"JSON", false) => json = Some(data),
            (b"BIN\0", true) if bin.is_none() => bin = Some(data),
            (b"JSON", true) | (b"BIN\0", _) => bail!("unexpected chunk at byte {at}"),
            _ => {} // unknown chunk types are skipped, as the spec says
        }
        at = start + len;
    }
    match json {
        Some(j) => Ok((j, bin)),
        None => bail!("no JSON chunk"),
    }
}

/// Parses and validates the JSON. The `gltf` crate's validation indexes the POSITION
/// accessor before checking its index, so attribute indices are checked first.
fn parse_document(json: &[u8]) -> Result<gltf::Document> {
    let root: gltf::json::Root = gltf::json::deserialize::from_slice(json)
        .map_err(|e| anyhow::anyhow!("malformed JSON: {e}"))?;
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (sem, idx) in &prim.attributes {
                ensure!(
                    idx.value() < n,
                    "meshes[{m}].primitives[{p}].attributes[{:?}]: accessor {} does not exist ({n} accessors)",
                    match sem {
                        gltf::json::validation::Checked::Valid(s) => s.to_string(),
                        gltf::json::validation::Checked::Invalid => "?".into(),
                    },
                    idx.value()
                );
            }
        }
    }
    gltf::Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(errs) => {
            let shown: Vec<String> = errs
                .iter()
                .take(5)
                .map(|(p, e)| format!("{p}: {e}"))
                .collect();
            let more = errs.len().saturating_sub(5);
            let tail = if more > 0 {
                format!(" (and {more} more)")
            } else {
                String::new()
            };
            anyhow::anyhow!("{}{tail}", shown.join("; "))
        }
        e => anyhow::anyhow!("{e}"),
    })
}

/// Every buffer's bytes: the GLB BIN chunk, a data: URI or a file beside the model. A file
/// must be as long as the buffer's `byteLength` (up to 3 bytes of padding more), so a URI
/// pointed at some unrelated file fails on its length.
fn load_buffers(
    doc: &gltf::Document,
    dir: &Path,
    bin: Option<&[u8]>,
    b: &mut SceneBuilder,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::with_capacity(doc.buffers().len());
    for buf in doc.buffers() {
        let i = buf.index();
        let want = buf.length();
        let data = match buf.source() {
            gltf::buffer::Source::Bin => {
                let data = bin.with_context(|| format!("buffer {i}: the .glb has no BIN chunk"))?;
                ensure!(
                    data.len() >= want,
                    "buffer {i}: byteLength is {want}, but the BIN chunk has {} bytes",
                    data.len()
                );
                data.to_vec()
            }
            gltf::buffer::Source::Uri(u) => {
                let what = format!("buffer {i} (uri {u:?})");
                match uri::resolve(u, dir).with_context(|| what.clone())? {
                    UriSource::Data(d) => {
                        ensure!(
                            d.len() >= want,
                            "{what}: byteLength is {want}, but the data: URI holds {} bytes",
                            d.len()
                        );
                        d
                    }
                    UriSource::File(p) => {
                        let d = input_file::read(&p).with_context(|| what.clone())?;
                        ensure!(
                            (want..=want.saturating_add(3)).contains(&d.len()),
                            "{what}: {} has {} bytes, but the buffer's byteLength is {want}",
                            p.display(),
                            d.len()
                        );
                        b.input(&p);
                        d
                    }
                }
            }
        };
        out.push(data);
    }
    Ok(out)
}

struct Importer<'a> {
    path: &'a Path,
    dir: &'a Path,
    buffers: Vec<Vec<u8>>,
    materials: Materials,
}

impl Importer<'_> {
    /// Depth-first over the scene's trees (children in file order, as a recursive walk
    /// would), with an explicit stack.
    fn walk(&mut self, doc: &gltf::Document, xform: Mat4, b: &mut SceneBuilder) -> Result<()> {
        let name = self.path.display();
        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let roots: Vec<usize> = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(scene) => scene.nodes().map(|n| n.index()).collect(),
            None => parentless(&nodes),
        };
        let mut seen = vec![false; nodes.len()];
        let mut stack: Vec<(usize, Mat4, usize)> =
            roots.iter().rev().map(|&r| (r, xform, 1)).collect();
        while let Some((i, parent, depth)) = stack.pop() {
            ensure!(
                depth <= MAX_NODE_DEPTH,
                "{name}: node {i} is nested {depth} levels deep (the limit is {MAX_NODE_DEPTH})"
            );
            ensure!(
                !std::mem::replace(&mut seen[i], true),
                "{name}: node {i} is reached twice (a cycle, or a node with two parents: glTF node hierarchies must be disjoint trees)"
            );
            let world = self.node(&nodes[i], parent, b)?;
            let children: Vec<usize> = nodes[i].children().map(|c| c.index()).collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world, depth + 1)));
        }
        Ok(())
    }

    /// Imports one node's camera and mesh; returns its world transform.
    fn node(&mut self, node: &gltf::Node, parent: Mat4, b: &mut SceneBuilder) -> Result<Mat4> {
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        ensure!(
            world.is_finite(),
            "{}: node {} has a non-finite transform",
            self.path.display(),
            node.index()
        );
        if let Some(cam) = node.camera()
            && b.model_camera.is_none()
        {
            b.model_camera = Some(self.camera(&cam, world)?);
        }
        if node.skin().is_some() {
            self.materials
                .ignored
                .add("skins (rendered in the bind pose)");
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                self.primitive(&mesh, &prim, world, b)?;
            }
        }
        Ok(world)
    }

    /// A node's camera in world space: perspective (yfov, aspect) or orthographic (ymag, with
    /// the aspect xmag/ymag).
    fn camera(&self, cam: &gltf::Camera, world: Mat4) -> Result<ModelCamera> {
        let (fov_y_deg, ortho_ymag, aspect) = match cam.projection() {
            gltf::camera::Projection::Perspective(p) => {
                (p.yfov().to_degrees(), None, p.aspect_ratio())
            }
            gltf::camera::Projection::Orthographic(o) => {
                let (x, y) = (o.xmag().abs(), o.ymag().abs());
                ensure!(
                    x.is_finite() && y.is_finite() && x > 0.0 && y > 0.0,
                    "{}: camera {}: orthographic xmag {} and ymag {} must be non-zero and finite",
                    self.path.display(),
                    cam.index(),
                    o.xmag(),
                    o.ymag()
                );
                (0.0, Some(y), Some(x / y))
            }
        };
        Ok(ModelCamera {
            from: world.transform_point3(Vec3::ZERO),
            forward: world.transform_vector3(-Vec3::Z).normalize_or_zero(),
            up: world.transform_vector3(Vec3::Y).normalize_or_zero(),
            fov_y_deg,
            ortho_ymag,
            aspect: aspect.filter(|a| a.is_finite() && *a > 0.0),
        })
    }

    fn primitive(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        world: Mat4,
        b: &mut SceneBuilder,
    ) -> Result<()> {
        let name = format!(
            "{} mesh {} primitive {}",
            self.path.display(),
            mesh.name().unwrap_or(&mesh.index().to_string()),
            prim.index()
        );
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.materials.ignored.add("point and line primitives");
            return Ok(());
        }
        if prim.morph_targets().len() > 0 {
            self.materials.ignored.add("morph targets");
        }
        if prim.get(&Semantic::Colors(0)).is_some() {
            self.materials.ignored.add("vertex colours (COLOR_0)");
        }
        let bufs = &self.buffers;
        let positions: Vec<Vec3> = match prim.get(&Semantic::Positions) {
            Some(a) => read_floats::<3>(&a, Dimensions::Vec3, Want::Float, bufs)
                .with_context(|| format!("{name}: POSITION"))?
                .into_iter()
                .map(Vec3::from)
                .collect(),
            None => bail!("{name}: has no POSITION attribute"),
        };
        let normals: Vec<Vec3> = match prim.get(&Semantic::Normals) {
            Some(a) => read_floats::<3>(&a, Dimensions::Vec3, Want::Float, bufs)
                .with_context(|| format!("{name}: NORMAL"))?
                .into_iter()
                .map(Vec3::from)
                .collect(),
            None => Vec::new(),
        };
        let uvs: Vec<Vec2> = match prim.get(&Semantic::TexCoords(0)) {
            Some(a) => read_floats::<2>(&a, Dimensions::Vec2, Want::FloatOrUnorm, bufs)
                .with_context(|| format!("{name}: TEXCOORD_0"))?
                .into_iter()
                .map(Vec2::from)
                .collect(),
            None => Vec::new(),
        };
        let flat: Vec<u32> = match prim.indices() {
            Some(a) => read_indices(&a, bufs).with_context(|| format!("{name}: indices"))?,
            None => {
                ensure!(
                    positions.len() <= u32::MAX as usize,
                    "{name}: {} vertices are more than 32-bit indices reach",
                    positions.len()
                );
                (0..positions.len() as u32).collect()
            }
        };
        let indices = triangulate(mode, &flat);
        let material = self.materials.of(
            prim,
            &Source {
                path: self.path,
                dir: self.dir,
                buffers: bufs,
            },
            b,
        )?;
        b.mesh(
            Mesh {
                name,
                positions,
                normals,
                uvs,
                indices,
                material,
            },
            world,
            false,
        )
    }
}

/// Where a glTF file's images come from: its directory and its loaded buffers.
pub(crate) struct Source<'a> {
    /// The glTF file (for messages).
    pub path: &'a Path,
    /// Its directory (relative URIs).
    pub dir: &'a Path,
    /// Its buffers' bytes.
    pub buffers: &'a [Vec<u8>],
}

impl Source<'_> {
    /// The encoded bytes of an image stored in a buffer view or a data: URI, or the file a
    /// URI names.
    pub fn image(&self, image: &gltf::Image) -> Result<UriSource> {
        match image.source() {
            gltf::image::Source::View { view, .. } => Ok(UriSource::Data(
                gltf_accessor::view_bytes(&view, self.buffers)?.to_vec(),
            )),
            gltf::image::Source::Uri { uri, .. } => {
                uri::resolve(uri, self.dir).with_context(|| format!("uri {uri:?}"))
            }
        }
    }
}

/// Nodes that are nobody's child: the roots when a file has no scene.
fn parentless(nodes: &[gltf::Node]) -> Vec<usize> {
    let mut is_child = vec![false; nodes.len()];
    for n in nodes {
        for c in n.children() {
            is_child[c.index()] = true;
        }
    }
    (0..nodes.len()).filter(|&i| !is_child[i]).collect()
}

/// Triangle lists, strips and fans as index triples (strips alternate winding).
fn triangulate(mode: Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (2..idx.len())
            .map(|i| {
                if i % 2 == 0 {
                    [idx[i - 2], idx[i - 1], idx[i]]
                } else {
                    [idx[i - 1], idx[i - 2], idx[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..idx.len())
            .map(|i| [idx[0], idx[i - 1], idx[i]])
            .collect(),
        _ => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(chunks: &[(&[u8; 4], &[u8])], length_override: Option<u32>) -> Vec<u8> {
        let mut body = Vec::new();
        for (ty, data) in chunks {
            body.extend_from_slice(&(data.len() as u32).to_le_bytes());
            body.extend_from_slice(*ty);
            body.extend_from_slice(data);
        }
        let len = length_override.unwrap_or(12 + body.len() as u32);
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    #[test]
    fn glb_chunks_are_checked_against_the_file() {
        let ok = glb(
            &[(b"JSON", b"{}  "), (b"XTRA", b"zz"), (b"BIN\0", b"abcd")],
            None,
        );
        assert_eq!(split_glb(&ok).unwrap(), (&b"{}  "[..], Some(&b"abcd"[..])));
        let huge = glb(&[(b"JSON", b"{}  ")], Some(u32::MAX));
        let e = split_glb(&huge).unwrap_err().to_string();
        assert!(e.contains("4294967295"), "{e}");
        let mut lying = glb(&[(b"JSON", b"{}  ")], None);
        lying[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(
            split_glb(&lying)
                .unwrap_err()
                .to_string()
                .contains("claims")
        );
        assert!(split_glb(&glb(&[(b"BIN\0", b"abcd")], None)).is_err());
        assert!(split_glb(&ok[..10]).is_err());
        assert!(split_glb(&glb(&[], Some(4))).is_err());
    }
}
