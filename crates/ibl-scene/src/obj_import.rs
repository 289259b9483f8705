//! Wavefront OBJ/MTL import through `tobj` (triangulated, one index per vertex).
//!
//! Materials: `Kd` (diffuse), `Ks` and `Ns` (Phong when Ks is non-zero), `map_Kd` (diffuse
//! texture, resolved relative to the OBJ). Missing normals get angle-weighted smooth normals;
//! OBJ's texture origin (bottom-left) is flipped to glTF's (top-left).

use crate::file::SceneBuilder;
use crate::material::{Material, MaterialId};
use crate::mesh::Mesh;
use anyhow::{Context, Result, anyhow};
use ibl_core::{Mat3, Mat4, Rgb, Vec2, Vec3};
use std::path::Path;

/// Imports `path` into the builder with the object transform `xform`; `material` overrides
/// the file's materials.
pub(crate) fn import(
    path: &Path,
    xform: Mat4,
    material: Option<MaterialId>,
    b: &mut SceneBuilder,
) -> Result<()> {
    if !path.is_file() {
        anyhow::bail!("{}: no such file", path.display());
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, mtl) = tobj::load_obj(path, &opts)
        .map_err(|e| anyhow!("{}: malformed OBJ: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let file_materials: Vec<MaterialId> = match (material, mtl) {
        (Some(_), _) => Vec::new(),
        (None, Ok(mats)) => {
            let mut ids = Vec::with_capacity(mats.len());
            for m in &mats {
                let kd = m.diffuse.map_or(Rgb::splat(0.8), Rgb::from);
                let ks = m.specular.map_or(Rgb::ZERO, Rgb::from);
                let texture = match &m.diffuse_texture {
                    Some(t) => {
                        // MTL options (`-bm 1 file.png`) precede the file name.
                        let file = t.split_whitespace().last().unwrap_or(t);
                        Some(b.texture_file(&dir.join(file)).with_context(|| {
                            format!("{}: material `{}` map_Kd", path.display(), m.name)
                        })?)
                    }
                    None => None,
                };
                let mat = if ks.max_element() > 0.0 {
                    Material::Phong {
                        kd,
                        ks,
                        exponent: m.shininess.unwrap_or(1.0).max(0.0),
                        kd_texture: texture,
                    }
                } else {
                    Material::Diffuse {
                        albedo: kd,
                        texture,
                    }
                };
                ids.push(b.add_material(mat));
            }
            ids
        }
        (None, Err(e)) => anyhow::bail!(
            "{}: cannot load its material library (mtllib): {e}; give the object a `material` in a scene file to render it without",
            path.display()
        ),
    };
    let nmat = Mat3::from_mat4(xform).inverse().transpose();
    let mut fallback = None;
    for model in models {
        let m = &model.mesh;
        let name = format!("{} object `{}`", path.display(), model.name);
        let positions: Vec<Vec3> = m
            .positions
            .chunks_exact(3)
            .map(|p| xform.transform_point3(Vec3::new(p[0], p[1], p[2])))
            .collect();
        let normals: Vec<Vec3> = m
            .normals
            .chunks_exact(3)
            .map(|n| nmat * Vec3::new(n[0], n[1], n[2]))
            .collect();
        let uvs: Vec<Vec2> = m
            .texcoords
            .chunks_exact(2)
            .map(|t| Vec2::new(t[0], 1.0 - t[1]))
            .collect();
        let indices: Vec<[u32; 3]> = m
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let mat = match (material, m.material_id) {
            (Some(id), _) => id,
            (None, Some(i)) if i < file_materials.len() => file_materials[i],
            _ => *fallback.get_or_insert_with(|| b.add_material(Material::default_diffuse())),
        };
        b.add_mesh(
            Mesh {
                name,
                positions,
                normals,
                uvs,
                indices,
                material: mat,
            },
            true,
        )?;
    }
    Ok(())
}
