//! Wavefront OBJ/MTL import through `tobj` (triangulated, one index per vertex).
//!
//! Materials: `Kd` (diffuse), `Ks` and `Ns` (Phong when Ks is non-zero), `map_Kd` (diffuse
//! texture, resolved relative to its MTL file). Missing normals get angle-weighted smooth normals;
//! OBJ's texture origin (bottom-left) is flipped to glTF's (top-left).
//!
//! The OBJ and every MTL are checked line by line first ([`crate::obj_scan`]), so errors say
//! `file:line`; we read the files ourselves (size-checked) and hand `tobj` the text, so a
//! missing `mtllib` names the file, the OBJ and the line that refers to it. MTL statements
//! that change the look but are not rendered (`map_Bump`, `bump`, `map_d`, `d`, `Ke`, …)
//! become one warning per OBJ.

use crate::builder::SceneBuilder;
use crate::material::{Material, MaterialId};
use crate::mesh::Mesh;
use crate::{input_file, obj_scan};
use anyhow::{Context, Result, anyhow, bail};
use ibl_core::{Mat4, Rgb, Vec2, Vec3};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Imports `path` into the builder with the object transform `xform`; `material` overrides
/// the file's materials.
pub(crate) fn import(
    path: &Path,
    xform: Mat4,
    material: Option<MaterialId>,
    b: &mut SceneBuilder,
) -> Result<()> {
    let name = path.display();
    let text = read_text(path)?;
    let scan = obj_scan::scan_obj(&text).map_err(|e| anyhow!("{name}:{e}"))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let mtl_failure = RefCell::new(None);
    let mtl_files = RefCell::new(Vec::new());
    let loaded = tobj::load_obj_buf(&mut text.as_bytes(), &opts, |lib: &Path| {
        let lib_name = lib.to_string_lossy();
        let line = scan
            .mtllibs
            .iter()
            .find(|(_, n)| *n == lib_name)
            .map_or(0, |l| l.0);
        let mtl_path = dir.join(lib);
        let parsed = read_mtl(&mtl_path).and_then(|text| {
            tobj::load_mtl_buf(&mut text.as_bytes())
                .map_err(|e| anyhow!("{}: malformed MTL: {e}", mtl_path.display()))
        });
        match parsed {
            Ok(r) => {
                mtl_files.borrow_mut().push((mtl_path, r.0.len()));
                Ok(r)
            }
            Err(e) => {
                let e = anyhow!("{name}:{line}: cannot load material library {lib_name}: {e:#}");
                mtl_failure.borrow_mut().get_or_insert(e);
                Err(tobj::LoadError::GenericFailure)
            }
        }
    });
    let (models, mtl) = loaded.map_err(|e| anyhow!("{name}: malformed OBJ: {e}"))?;
    let mtl_files = mtl_files.into_inner();
    for (p, _) in &mtl_files {
        b.input(p);
    }
    let file_materials: Vec<MaterialId> = match (material, mtl) {
        (Some(_), _) => Vec::new(),
        (None, Ok(mats)) => materials(path, &mtl_files, &mats, b)?,
        (None, Err(e)) => match mtl_failure.into_inner() {
            Some(err) => {
                bail!("{err:#} (give the object a `material` in a scene file to render it without)")
            }
            None if scan.mtllibs.is_empty() => Vec::new(),
            None => bail!("{name}: cannot load its material library (mtllib): {e}"),
        },
    };
    add_meshes(path, xform, material, &file_materials, models, b)
}

/// The file as text (invalid UTF-8, e.g. Latin-1 comments, replaced: names and numbers are
/// ASCII).
fn read_text(path: &Path) -> Result<String> {
    let bytes = input_file::read(path)?;
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
    })
}

/// Reads and checks one MTL file.
fn read_mtl(path: &Path) -> Result<String> {
    let text = read_text(path)?;
    obj_scan::scan_mtl(&text).map_err(|e| anyhow!("{}:{e}", path.display()))?;
    Ok(text)
}

/// The scene materials for the MTL materials (`tobj` appends each library's materials in
/// load order; `libs` holds each library's path and material count), and one warning listing
/// what they say that is not rendered. Textures resolve relative to their MTL file.
fn materials(
    path: &Path,
    libs: &[(PathBuf, usize)],
    mats: &[tobj::Material],
    b: &mut SceneBuilder,
) -> Result<Vec<MaterialId>> {
    let mut ids = Vec::with_capacity(mats.len());
    let mut ignored = BTreeSet::new();
    let lib_of = libs
        .iter()
        .flat_map(|(p, n)| std::iter::repeat_n(p.as_path(), *n));
    for (m, lib) in mats.iter().zip(lib_of) {
        let dir = lib.parent().unwrap_or(Path::new("."));
        note_ignored(m, &mut ignored);
        let kd = m.diffuse.map_or(Rgb::splat(0.8), Rgb::from);
        let ks = m.specular.map_or(Rgb::ZERO, Rgb::from);
        let texture = match &m.diffuse_texture {
            Some(t) => {
                // MTL options (`-bm 1 file.png`) precede the file name.
                let file = t.split_whitespace().last().unwrap_or(t);
                Some(b.texture_file(&dir.join(file)).with_context(|| {
                    format!(
                        "{}: material `{}` of {}: map_Kd {file}",
                        path.display(),
                        m.name,
                        lib.display()
                    )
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
        ids.push(b.material(mat));
    }
    if !ignored.is_empty() {
        let list: Vec<String> = ignored.into_iter().collect();
        b.warn(format!(
            "{}: ignored MTL statements the renderer does not support (the image may look different): {}",
            path.display(),
            list.join(", ")
        ));
    }
    Ok(ids)
}

/// Records the MTL statements of `m` that change the look but are not rendered.
fn note_ignored(m: &tobj::Material, out: &mut BTreeSet<String>) {
    let mut add = |s: &str| {
        out.insert(s.to_owned());
    };
    if m.normal_texture.is_some() {
        add("map_Bump/bump");
    }
    if m.dissolve_texture.is_some() {
        add("map_d");
    }
    if m.specular_texture.is_some() {
        add("map_Ks");
    }
    if m.shininess_texture.is_some() {
        add("map_Ns");
    }
    if m.ambient_texture.is_some() {
        add("map_Ka");
    }
    if m.dissolve.is_some_and(|d| d < 1.0) {
        add("d < 1 (transparency)");
    }
    if m.emissive.is_some_and(|e| e.iter().any(|&x| x > 0.0)) {
        add("Ke (emission)");
    }
    for (k, v) in &m.unknown_param {
        // Neutral values of the transparency statements change nothing.
        let neutral = match k.as_str() {
            "Tr" => v.trim().parse::<f32>().is_ok_and(|t| t == 0.0),
            "Tf" => v.split_whitespace().all(|x| x.parse::<f32>() == Ok(1.0)),
            _ => false,
        };
        if !neutral {
            out.insert(k.clone());
        }
    }
}

fn add_meshes(
    path: &Path,
    xform: Mat4,
    material: Option<MaterialId>,
    file_materials: &[MaterialId],
    models: Vec<tobj::Model>,
    b: &mut SceneBuilder,
) -> Result<()> {
    let mut fallback = None;
    for model in models {
        let m = &model.mesh;
        let name = format!("{} object `{}`", path.display(), model.name);
        let positions: Vec<Vec3> = m
            .positions
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect();
        let normals: Vec<Vec3> = m
            .normals
            .chunks_exact(3)
            .map(|n| Vec3::new(n[0], n[1], n[2]))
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
            _ => *fallback.get_or_insert_with(|| b.material(Material::default_diffuse())),
        };
        b.mesh(
            Mesh {
                name,
                positions,
                normals,
                uvs,
                indices,
                material: mat,
            },
            xform,
            true,
        )?;
    }
    Ok(())
}
