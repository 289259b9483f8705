//! `cargo xtask gen-scenes`: writes the assets the shipped scenes use, from code, so that every
//! byte under `scenes/` has a known origin (ours) and can be regenerated.
//!
//! - `scenes/probes/sky.hdr`: a captured-style HDR sky — gradient, haze, soft clouds, a dark
//!   ground, and a small sun about 100 000× brighter than the sky (the "small bright source").
//! - `scenes/models/knot.obj` + `.mtl`: a (2, 3) torus knot with normals and UVs, Phong materials.
//! - `scenes/models/knot.glb`: the same knot as binary glTF with an embedded base-colour texture
//!   and a perspective camera.
//! - `scenes/materials/gold.ibrdf`: a measured-style pack, made by `brdf-pack` from a MERL-format
//!   file generated from a known function (a Fresnel-tinted microfacet lobe).

use anyhow::{Context, Result, bail};
use ibl_core::{Rgb, Vec2, Vec3};
use ibl_image::atomic::write_bytes_atomically;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (xtask lives one level below it).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask has a parent")
        .to_path_buf()
}

/// Writes every generated scene asset.
pub fn run() -> Result<()> {
    let root = repo_root().join("scenes");
    for d in ["probes", "models", "materials"] {
        std::fs::create_dir_all(root.join(d))?;
    }
    write_sky(&root.join("probes/sky.hdr"), 512)?;
    let knot = torus_knot(240, 18);
    write_obj(&root.join("models"), &knot)?;
    write_glb(&root.join("models/knot.glb"), &knot)?;
    write_measured(&root.join("materials/gold.ibrdf"))?;
    println!(
        "wrote scenes/probes/sky.hdr, scenes/models/knot.{{obj,mtl,glb}}, scenes/materials/gold.ibrdf"
    );
    Ok(())
}

/// Direction (OpenEXR lat-long convention) of texel centre (i, j) of a w × h map.
fn latlong_dir(i: usize, j: usize, w: usize, h: usize) -> Vec3 {
    let (u, v) = ((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
    let phi = (0.5 - u) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    Vec3::new(
        theta.sin() * phi.sin(),
        theta.cos(),
        theta.sin() * phi.cos(),
    )
}

/// The sun's direction in the default sky (toward the sun): high in the back-left, so the
/// spheres cast contact shadows toward the camera-right.
pub const SUN_DIR: Vec3 = Vec3::new(-0.45, 0.62, -0.64);
/// The sun's angular radius (degrees).
const SUN_RADIUS_DEG: f32 = 1.6;

fn hash2(x: i32, y: i32) -> f32 {
    let h = ibl_core::hash::hash_words(&[x as u32, y as u32, 17]);
    h as f32 / u32::MAX as f32
}

/// Smooth value noise, tiling in x with period `px`.
fn value_noise(p: Vec2, px: i32) -> f32 {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let at = |x: i32, y: i32| hash2(x.rem_euclid(px), y);
    let (x0, y0) = (x0 as i32, y0 as i32);
    let a = at(x0, y0) + (at(x0 + 1, y0) - at(x0, y0)) * sx;
    let b = at(x0, y0 + 1) + (at(x0 + 1, y0 + 1) - at(x0, y0 + 1)) * sx;
    a + (b - a) * sy
}

pub(crate) fn write_sky(path: &Path, w: usize) -> Result<()> {
    let h = w / 2;
    let sun = SUN_DIR.normalize();
    let cos_sun = SUN_RADIUS_DEG.to_radians().cos();
    let mut img = ibl_image::Image::new(w, h)?;
    for j in 0..h {
        for i in 0..w {
            let d = latlong_dir(i, j, w, h);
            let c = if d.y >= 0.0 {
                let zenith = Rgb::new(0.18, 0.32, 0.75);
                let horizon = Rgb::new(0.75, 0.8, 0.9);
                let t = d.y.powf(0.45);
                let mut c = horizon * (1.0 - t) + zenith * t;
                // Clouds: fBm over the sky's azimuth/elevation, thicker toward the horizon.
                let uv = Vec2::new(i as f32 / w as f32 * 24.0, j as f32 / h as f32 * 12.0);
                let n = value_noise(uv, 24) * 0.5
                    + value_noise(uv * 2.0, 48) * 0.3
                    + value_noise(uv * 4.0, 96) * 0.2;
                let cloud = ((n - 0.55) * 4.0).clamp(0.0, 1.0) * (1.0 - d.y).powf(0.5);
                c = c * (1.0 - cloud) + Rgb::splat(1.1) * cloud;
                // Forward-scattering glow around the sun.
                let g = d.dot(sun).max(0.0);
                c += Rgb::new(1.0, 0.85, 0.6) * (2.5 * g.powi(64) + 0.4 * g.powi(8));
                if d.dot(sun) >= cos_sun {
                    c = Rgb::new(2_400.0, 2_150.0, 1_800.0);
                }
                c
            } else {
                // Ground: dark, warm, slightly varying.
                let uv = Vec2::new(i as f32 / w as f32 * 64.0, j as f32 / h as f32 * 32.0);
                Rgb::new(0.22, 0.18, 0.13)
                    * (0.7 + 0.6 * value_noise(uv, 64))
                    * (0.4 + 0.6 * (-d.y).powf(0.3))
            };
            img.set(i, j, c.extend(1.0));
        }
    }
    ibl_image::write(path, &img, &Default::default())
}

/// A triangle mesh with normals and texture coordinates.
pub struct Knot {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    uvs: Vec<Vec2>,
    indices: Vec<[u32; 3]>,
}

/// A (2, 3) torus knot tube around the origin, resting on y = 0, about 2 units across.
fn torus_knot(segments: usize, sides: usize) -> Knot {
    let (p, q) = (2.0f32, 3.0f32);
    let curve = |t: f32| {
        let r = 2.0 + (q * t).cos();
        Vec3::new(r * (p * t).cos(), -(q * t).sin(), r * (p * t).sin()) * 0.3
    };
    let tube = 0.16;
    let mut k = Knot {
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: Vec::new(),
        indices: Vec::new(),
    };
    for s in 0..=segments {
        let t = s as f32 / segments as f32 * std::f32::consts::TAU;
        let c = curve(t);
        let tangent = (curve(t + 1e-3) - curve(t - 1e-3)).normalize();
        let n0 = (curve(t + 1e-3) + curve(t - 1e-3) - 2.0 * c).normalize_or(Vec3::Y);
        let b = tangent.cross(n0).normalize();
        let n = b.cross(tangent);
        for a in 0..=sides {
            let ang = a as f32 / sides as f32 * std::f32::consts::TAU;
            let dir = n * ang.cos() + b * ang.sin();
            k.positions.push(c + dir * tube);
            k.normals.push(dir);
            k.uvs.push(Vec2::new(
                s as f32 / segments as f32 * 8.0,
                a as f32 / sides as f32,
            ));
        }
    }
    let ring = sides as u32 + 1;
    for s in 0..segments as u32 {
        for a in 0..sides as u32 {
            let (i0, i1, i2, i3) = (
                s * ring + a,
                (s + 1) * ring + a,
                (s + 1) * ring + a + 1,
                s * ring + a + 1,
            );
            k.indices.push([i0, i2, i1]);
            k.indices.push([i0, i3, i2]);
        }
    }
    // Outward winding check and resting on the ground.
    let min_y = k
        .positions
        .iter()
        .map(|p| p.y)
        .fold(f32::INFINITY, f32::min);
    for p in &mut k.positions {
        p.y -= min_y;
    }
    let [a, b, c] = k.indices[0].map(|i| k.positions[i as usize]);
    if (b - a)
        .cross(c - a)
        .dot(k.normals[k.indices[0][0] as usize])
        < 0.0
    {
        for t in &mut k.indices {
            t.swap(1, 2);
        }
    }
    k
}

fn write_obj(dir: &Path, k: &Knot) -> Result<()> {
    use std::fmt::Write;
    let mut s = String::from(
        "# (2, 3) torus knot, generated by `cargo xtask gen-scenes`\nmtllib knot.mtl\no knot\n",
    );
    for p in &k.positions {
        writeln!(s, "v {:.6} {:.6} {:.6}", p.x, p.y, p.z)?;
    }
    for n in &k.normals {
        writeln!(s, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z)?;
    }
    for t in &k.uvs {
        writeln!(s, "vt {:.6} {:.6}", t.x, 1.0 - t.y)?;
    }
    // First half of the tube in one material, second half in the other.
    let half = k.indices.len() / 2;
    for (n, t) in k.indices.iter().enumerate() {
        if n == 0 {
            s.push_str("usemtl copper\n");
        } else if n == half {
            s.push_str("usemtl porcelain\n");
        }
        let [a, b, c] = t.map(|i| i + 1);
        writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
    }
    write_bytes_atomically(&dir.join("knot.obj"), s.as_bytes())?;
    let mtl = "# Phong materials for knot.obj (Kd diffuse, Ks specular, Ns exponent)\n\
               newmtl copper\nKd 0.12 0.05 0.03\nKs 0.75 0.45 0.3\nNs 120\n\n\
               newmtl porcelain\nKd 0.7 0.7 0.68\nKs 0.25 0.25 0.25\nNs 800\n";
    write_bytes_atomically(&dir.join("knot.mtl"), mtl.as_bytes())
}

/// A checker texture for the glTF knot, as PNG bytes.
fn checker_png() -> Result<Vec<u8>> {
    let n = 64u32;
    let img = image::RgbImage::from_fn(n, n, |x, y| {
        if (x / 8 + y / 8) % 2 == 0 {
            image::Rgb([200, 60, 40])
        } else {
            image::Rgb([235, 225, 200])
        }
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

fn write_glb(path: &Path, k: &Knot) -> Result<()> {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut push = |bytes: &[u8], bin: &mut Vec<u8>| {
        let off = bin.len();
        bin.extend_from_slice(bytes);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(format!(
            r#"{{"buffer": 0, "byteOffset": {off}, "byteLength": {}}}"#,
            bytes.len()
        ));
    };
    let f32s = |v: &mut Vec<u8>, xs: &[f32]| {
        xs.iter()
            .for_each(|x| v.extend_from_slice(&x.to_le_bytes()))
    };
    let mut pos = Vec::new();
    let mut nrm = Vec::new();
    let mut uv = Vec::new();
    let mut idx = Vec::new();
    for p in &k.positions {
        f32s(&mut pos, &p.to_array());
    }
    for n in &k.normals {
        f32s(&mut nrm, &n.to_array());
    }
    for t in &k.uvs {
        f32s(&mut uv, &t.to_array());
    }
    for t in &k.indices {
        for i in t {
            idx.extend_from_slice(&i.to_le_bytes());
        }
    }
    push(&pos, &mut bin);
    push(&nrm, &mut bin);
    push(&uv, &mut bin);
    push(&idx, &mut bin);
    push(&checker_png()?, &mut bin);
    let (lo, hi) = k.positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(a, b), p| (a.min(*p), b.max(*p)),
    );
    let nv = k.positions.len();
    let json = format!(
        r#"{{"asset": {{"version": "2.0", "generator": "ibl xtask gen-scenes"}},
"scene": 0, "scenes": [{{"nodes": [0, 1]}}],
"nodes": [{{"mesh": 0, "rotation": [0, 0.3826834, 0, 0.9238795]}},
          {{"camera": 0, "translation": [0, 1.6, 3.6], "rotation": [-0.1736482, 0, 0, 0.9848078]}}],
"cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.7, "aspectRatio": 1.5, "znear": 0.01}}}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}}, "indices": 3, "material": 0}}]}}],
"materials": [{{"pbrMetallicRoughness": {{"baseColorFactor": [1, 1, 1, 1], "baseColorTexture": {{"index": 0}}, "metallicFactor": 0}}}}],
"textures": [{{"source": 0}}],
"images": [{{"bufferView": 4, "mimeType": "image/png"}}],
"accessors": [
  {{"bufferView": 0, "componentType": 5126, "count": {nv}, "type": "VEC3", "min": [{}, {}, {}], "max": [{}, {}, {}]}},
  {{"bufferView": 1, "componentType": 5126, "count": {nv}, "type": "VEC3"}},
  {{"bufferView": 2, "componentType": 5126, "count": {nv}, "type": "VEC2"}},
  {{"bufferView": 3, "componentType": 5125, "count": {}, "type": "SCALAR"}}],
"bufferViews": [{}],
"buffers": [{{"byteLength": {}}}]}}"#,
        lo.x,
        lo.y,
        lo.z,
        hi.x,
        hi.y,
        hi.z,
        k.indices.len() * 3,
        views.join(", "),
        bin.len()
    );
    let out = glb_container(&json, &bin);
    write_bytes_atomically(path, &out)
}

/// Wraps glTF JSON and its binary buffer into a `.glb` (both chunks padded to 4 bytes).
pub(crate) fn glb_container(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = Vec::with_capacity(28 + j.len() + bin.len());
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + j.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(bin);
    out
}

/// A gold-like measured material: Schlick-Fresnel-tinted GGX (α = 0.18) plus a faint diffuse
/// term, sampled into MERL's layout and packed by `brdf-pack`.
fn write_measured(path: &Path) -> Result<()> {
    let f0 = Rgb::new(1.0, 0.78, 0.34);
    let alpha = 0.18f32;
    let f = move |wi: Vec3, wo: Vec3| -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        let h = (wi + wo).normalize();
        let a2 = alpha * alpha;
        let d = a2 / (std::f32::consts::PI * (h.z * h.z * (a2 - 1.0) + 1.0).powi(2));
        let g1 = |w: Vec3| 2.0 * w.z / (w.z + (a2 + (1.0 - a2) * w.z * w.z).sqrt());
        let fresnel = f0 + (Rgb::ONE - f0) * (1.0 - wi.dot(h)).powi(5);
        fresnel * (d * g1(wi) * g1(wo) / (4.0 * wi.z * wo.z)) + Rgb::new(0.02, 0.015, 0.005)
    };
    let tmp = tempfile::tempdir()?;
    let merl = tmp.path().join("gold.binary");
    ibl_brdf::merl::write_fn(&merl, f)?;
    let status = Command::new(env!("CARGO"))
        .args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "brdf-pack",
            "--",
            "pack",
        ])
        .arg(&merl)
        .arg(path)
        .args([
            "--from",
            "merl",
            "--layout",
            "half-diff",
            "--res",
            "90,32,64",
            "--precision",
            "f16",
        ])
        .status()
        .context("cannot run brdf-pack")?;
    if !status.success() {
        bail!("brdf-pack failed on the generated MERL file");
    }
    Ok(())
}
