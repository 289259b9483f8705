//! Wavefront OBJ/MTL import through `tobj` (one index per vertex); we triangulate the
//! polygons ourselves ([`triangulate`]): tobj's fan makes a large polygon a fan of slivers
//! that all hold its first vertex, which no box hierarchy can trace quickly.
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
        triangulate: false,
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
        let indices = triangles(m);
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

/// The mesh's faces as triangles: triangles as they are; points, lines and quads as tobj's
/// own triangulation makes them (degenerate triangles for points and lines, which the
/// renderer drops; a quad's two triangles from its first vertex); polygons of 5 or more
/// vertices by [`triangulate`].
fn triangles(m: &tobj::Mesh) -> Vec<[u32; 3]> {
    if m.face_arities.is_empty() {
        return m
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
    }
    let mut out = Vec::with_capacity(m.indices.len());
    let mut at = 0;
    for &k in &m.face_arities {
        let Some(f) = m.indices.get(at..at + k as usize) else {
            break; // tobj keeps arities and indices in step; nothing to add past its end
        };
        at += k as usize;
        match *f {
            [a] => out.push([a, a, a]),
            [a, b] => out.push([a, b, b]),
            [a, b, c] => out.push([a, b, c]),
            [a, b, c, d] => out.extend([[a, b, c], [a, c, d]]),
            _ => triangulate(f, &mut out),
        }
    }
    out
}

/// Triangulates the polygon `loop_` (vertex indices in order, assumed convex, as tobj's
/// fan assumes too) by repeatedly cutting off every other vertex: triangles
/// `(v₀, v₁, v₂), (v₂, v₃, v₄), …`, then the same on the remaining `v₀, v₂, v₄, …`. Each
/// vertex is in O(log n) triangles and the triangles of each round are about twice the
/// size of the last, so they overlap little, where a fan makes n − 2 slivers that all hold
/// `v₀`. Winding is kept; n − 2 triangles, as a fan.
fn triangulate(loop_: &[u32], out: &mut Vec<[u32; 3]>) {
    let mut ring = loop_.to_vec();
    while ring.len() >= 3 {
        let m = ring.len();
        if m == 3 {
            out.push([ring[0], ring[1], ring[2]]);
            break;
        }
        for j in 0..m / 2 {
            out.push([ring[2 * j], ring[2 * j + 1], ring[(2 * j + 2) % m]]);
        }
        ring = ring.iter().step_by(2).copied().collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed area of triangle `t` of the regular n-gon's vertices (unit circle, CCW).
    fn area(t: &[u32; 3], n: usize) -> f64 {
        let p = |i: u32| {
            let a = f64::from(i) / n as f64 * std::f64::consts::TAU;
            (a.cos(), a.sin())
        };
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        0.5 * ((b.0 - a.0) * (c.1 - a.1) - (c.0 - a.0) * (b.1 - a.1))
    }

    fn check_tiling(tris: &[[u32; 3]], n: usize) {
        let p = |i: u32| {
            let a = f64::from(i) / n as f64 * std::f64::consts::TAU;
            (a.cos(), a.sin())
        };
        // Edge function of a → b at q (positive on the left, inside for CCW).
        let edge = |a: (f64, f64), b: (f64, f64), q: (f64, f64)| {
            (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0)
        };
        let inside = |t: &[u32; 3], q, slack: f64| {
            (0..3).all(|k| edge(p(t[k]), p(t[(k + 1) % 3]), q) > slack)
        };
        for i in 0..60 {
            for j in 0..60 {
                let q = (f64::from(i) / 29.5 - 1.0, f64::from(j) / 29.5 - 1.0);
                let strict = tris.iter().filter(|t| inside(t, q, 1e-12)).count();
                let loose = tris.iter().filter(|t| inside(t, q, -1e-12)).count();
                let in_poly = (0..n as u32).all(|k| edge(p(k), p((k + 1) % n as u32), q) > 1e-12);
                assert!(strict <= 1, "{n}: {q:?} inside {strict} triangles");
                assert!(!in_poly || loose >= 1, "{n}: {q:?} in no triangle");
            }
        }
    }

    #[test]
    fn polygons_are_tiled_by_n_minus_2_triangles_each_vertex_in_few() {
        // A regular n-gon: the triangles keep the winding (positive areas), sum to the
        // polygon's area (a tiling of a convex polygon by its own vertices), and no vertex
        // is in more than 2·log₂ n + 2 of them (a fan puts v₀ in all n − 2).
        for n in [5usize, 6, 7, 8, 9, 16, 17, 100, 1000, 200_000] {
            let poly: Vec<u32> = (0..n as u32).collect();
            let mut out = Vec::new();
            triangulate(&poly, &mut out);
            assert_eq!(out.len(), n - 2, "{n}");
            let mut total = 0.0;
            let mut uses = vec![0u32; n];
            for t in &out {
                let a = area(t, n);
                assert!(a > 0.0, "{n}: {t:?} has area {a}");
                total += a;
                for &v in t {
                    uses[v as usize] += 1;
                }
            }
            let want = 0.5 * n as f64 * (std::f64::consts::TAU / n as f64).sin();
            assert!(
                (total - want).abs() < 1e-9 * want.max(1.0),
                "{n}: {total} vs {want}"
            );
            let most = *uses.iter().max().expect("n > 0");
            assert!(
                f64::from(most) <= 2.0 * (n as f64).log2() + 2.0,
                "{n}: {most}"
            );
            // A tiling, not just the right total: a grid of points, each strictly inside at
            // most one triangle, and each inside the polygon inside (or on) one.
            if n <= 100 {
                check_tiling(&out, n);
            }
        }
    }

    #[test]
    fn faces_keep_tobj_triangulation_up_to_quads() {
        // Arities 1..=4 as tobj's own triangulation makes them, then a pentagon.
        let m = tobj::Mesh {
            indices: vec![0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14],
            face_arities: vec![1, 2, 3, 4, 5],
            ..Default::default()
        };
        let want = [
            [0, 0, 0],
            [1, 2, 2],
            [3, 4, 5],
            [6, 7, 8],
            [6, 8, 9],
            [10, 11, 12],
            [12, 13, 14],
            [10, 12, 14],
        ];
        assert_eq!(triangles(&m), want);
    }
}
