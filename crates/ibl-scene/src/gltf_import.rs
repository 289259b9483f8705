//! glTF 2.0 import (`.gltf` with external or embedded buffers, `.glb`).
//!
//! Walks the default scene's node hierarchy (matrix or TRS transforms), takes every triangle
//! primitive (lists, strips and fans), its normals (flat ones are generated when missing, as
//! the glTF spec requires), first UV set and base-colour factor and texture, and the first
//! perspective camera.

use crate::file::{ModelCamera, SceneBuilder};
use crate::material::{Material, MaterialId};
use crate::mesh::Mesh;
use crate::texture::{Texture, TextureId};
use anyhow::{Context, Result, bail};
use gltf::mesh::Mode;
use ibl_core::color::srgb8_to_linear_table;
use ibl_core::{Mat3, Mat4, Rgb, Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;

/// Imports `path` into the builder with the object transform `xform`; `material` overrides
/// the file's materials.
pub(crate) fn import(
    path: &Path,
    xform: Mat4,
    material: Option<MaterialId>,
    b: &mut SceneBuilder,
) -> Result<()> {
    let (doc, buffers, images) =
        gltf::import(path).with_context(|| format!("{}: cannot load glTF", path.display()))?;
    let mut ctx = Importer {
        path,
        buffers: &buffers,
        images: &images,
        material,
        materials: HashMap::new(),
        textures: HashMap::new(),
    };
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => doc.nodes().collect(), // no scene: every node, as a flat list
    };
    let flat = doc.default_scene().is_none() && doc.scenes().next().is_none();
    for node in roots {
        ctx.visit(&node, xform, b, !flat)?;
    }
    Ok(())
}

struct Importer<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    images: &'a [gltf::image::Data],
    material: Option<MaterialId>,
    materials: HashMap<Option<usize>, MaterialId>,
    textures: HashMap<usize, TextureId>,
}

impl Importer<'_> {
    fn visit(
        &mut self,
        node: &gltf::Node,
        parent: Mat4,
        b: &mut SceneBuilder,
        recurse: bool,
    ) -> Result<()> {
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            bail!(
                "{}: node {} has a non-finite transform",
                self.path.display(),
                node.index()
            );
        }
        if let Some(cam) = node.camera()
            && b.model_camera.is_none()
            && let gltf::camera::Projection::Perspective(p) = cam.projection()
        {
            b.model_camera = Some(ModelCamera {
                from: world.transform_point3(Vec3::ZERO),
                forward: world.transform_vector3(-Vec3::Z).normalize_or_zero(),
                up: world.transform_vector3(Vec3::Y).normalize_or_zero(),
                fov_y_deg: p.yfov().to_degrees(),
                aspect: p.aspect_ratio().filter(|a| a.is_finite() && *a > 0.0),
            });
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                self.primitive(&mesh, &prim, world, b)?;
            }
        }
        if recurse {
            for child in node.children() {
                self.visit(&child, world, b, true)?;
            }
        }
        Ok(())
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
            return Ok(()); // points and lines have no area to shade
        }
        let reader = prim.reader(|buf| self.buffers.get(buf.index()).map(|d| &d.0[..]));
        let positions: Vec<Vec3> = match reader.read_positions() {
            Some(p) => p.map(Vec3::from).collect(),
            None => bail!("{name}: has no POSITION attribute"),
        };
        let normals: Vec<Vec3> = reader
            .read_normals()
            .map(|n| n.map(Vec3::from).collect())
            .unwrap_or_default();
        let uvs: Vec<Vec2> = reader
            .read_tex_coords(0)
            .map(|t| t.into_f32().map(Vec2::from).collect())
            .unwrap_or_default();
        let flat: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..positions.len() as u32).collect(),
        };
        let indices = triangulate(mode, &flat);
        let nmat = Mat3::from_mat4(world).inverse().transpose();
        let positions = positions
            .into_iter()
            .map(|p| world.transform_point3(p))
            .collect();
        let normals = normals.into_iter().map(|n| nmat * n).collect();
        let material = match self.material {
            Some(m) => m,
            None => self.material_of(prim, b)?,
        };
        b.add_mesh(
            Mesh {
                name,
                positions,
                normals,
                uvs,
                indices,
                material,
            },
            false,
        )
    }

    fn material_of(&mut self, prim: &gltf::Primitive, b: &mut SceneBuilder) -> Result<MaterialId> {
        let mat = prim.material();
        if let Some(&id) = self.materials.get(&mat.index()) {
            return Ok(id);
        }
        let pbr = mat.pbr_metallic_roughness();
        let [r, g, bl, _] = pbr.base_color_factor();
        let texture = match pbr.base_color_texture() {
            Some(info) => {
                if info.tex_coord() != 0 {
                    eprintln!(
                        "warning: {}: base-colour texture uses TEXCOORD_{}; using TEXCOORD_0",
                        self.path.display(),
                        info.tex_coord()
                    );
                }
                Some(self.texture(info.texture().source().index(), b)?)
            }
            None => None,
        };
        let id = b.add_material(Material::Diffuse {
            albedo: Rgb::new(r, g, bl),
            texture,
        });
        self.materials.insert(mat.index(), id);
        Ok(id)
    }

    fn texture(&mut self, image: usize, b: &mut SceneBuilder) -> Result<TextureId> {
        if let Some(&id) = self.textures.get(&image) {
            return Ok(id);
        }
        let data = self
            .images
            .get(image)
            .with_context(|| format!("{}: image {image} is missing", self.path.display()))?;
        let tex = decode_image(data)
            .with_context(|| format!("{}: image {image}", self.path.display()))?;
        let id = b.add_texture(tex);
        self.textures.insert(image, id);
        Ok(id)
    }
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

/// A decoded glTF image as a linear texture (base colour is sRGB-encoded; float images are
/// taken as linear).
fn decode_image(d: &gltf::image::Data) -> Result<Texture> {
    use gltf::image::Format as F;
    let lut = srgb8_to_linear_table();
    let (w, h) = (d.width as usize, d.height as usize);
    let n = w * h;
    let p = &d.pixels;
    let u16_at = |i: usize| u16::from_le_bytes([p[2 * i], p[2 * i + 1]]) as f32 / 65535.0;
    let f32_at =
        |i: usize| f32::from_le_bytes([p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]]);
    let srgb = ibl_core::color::srgb_to_linear;
    let (channels, bytes) = match d.format {
        F::R8 => (1, 1),
        F::R8G8 => (2, 1),
        F::R8G8B8 => (3, 1),
        F::R8G8B8A8 => (4, 1),
        F::R16 => (1, 2),
        F::R16G16 => (2, 2),
        F::R16G16B16 => (3, 2),
        F::R16G16B16A16 => (4, 2),
        F::R32G32B32FLOAT => (3, 4),
        F::R32G32B32A32FLOAT => (4, 4),
    };
    if p.len() < n * channels * bytes {
        bail!("pixel data is shorter than {w}x{h}");
    }
    let texel = |i: usize, c: usize| -> f32 {
        let k = i * channels + c.min(channels - 1);
        match bytes {
            1 => lut[p[k] as usize],
            2 => srgb(u16_at(k)),
            _ => f32_at(k),
        }
    };
    let texels = (0..n)
        .map(|i| {
            if channels < 3 {
                Rgb::splat(texel(i, 0))
            } else {
                Rgb::new(texel(i, 0), texel(i, 1), texel(i, 2))
            }
        })
        .collect();
    Texture::new(w, h, texels)
}
