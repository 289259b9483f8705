//! The two peer scenes, described once and written for both renderers: a `render` scene file
//! (TOML, the mesh as glTF) and a JSON description the Mitsuba driver turns into a
//! `mi.load_dict` dictionary (the mesh as PLY, the map in Mitsuba's texel placement).

use anyhow::Result;
use glam::Vec3;
use ibl_assets::glb::glb_container;
use ibl_image::atomic::write_bytes_atomically;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Image size (square) and samples per pixel of every peer render (the issue's).
pub const SIZE: u32 = 256;
/// Camera samples per pixel.
pub const SPP: u32 = 64;

/// The camera both scenes share (the `bench render` scene's).
pub const FROM: Vec3 = Vec3::new(0.0, 1.2, 3.2);
/// Where the camera looks.
pub const TO: Vec3 = Vec3::new(0.0, 0.45, 0.0);
/// Full vertical field of view, degrees.
pub const FOV_Y: f32 = 40.0;

/// Diffuse albedo of the sphere (analytic or displaced).
pub const SPHERE_ALBEDO: f32 = 0.7;
/// Diffuse albedo of the ground.
pub const GROUND_ALBEDO: f32 = 0.5;
/// Side of the square ground plane centred at the origin.
pub const GROUND_SIZE: f32 = 40.0;

/// What stands on the ground.
pub enum Subject {
    /// The analytic unit-diameter sphere at (0, 0.5, 0).
    Sphere,
    /// A displaced triangle mesh: ours as `.glb`, Mitsuba's as `.ply` (same triangles).
    Mesh { glb: PathBuf, ply: PathBuf },
}

/// One peer scene, with the files each renderer reads.
pub struct PeerScene {
    /// Short name for the tables.
    pub name: &'static str,
    /// What the scene is, for the report.
    pub title: String,
    /// What stands on the ground.
    pub subject: Subject,
    /// Our environment map (any lat-long file `render` reads).
    pub env: PathBuf,
    /// The same light in Mitsuba's texel placement (written by [`super::mitsuba_map`]).
    pub mitsuba_env: PathBuf,
}

fn vec(v: Vec3) -> String {
    format!("[{}, {}, {}]", v.x, v.y, v.z)
}

impl PeerScene {
    /// The `render` scene file (mode direct; the strategy is given on the command line).
    pub fn ibl_toml(&self) -> String {
        let mut s = format!(
            "[camera]\nfrom = {}\nto = {}\nup = [0.0, 1.0, 0.0]\nfov_y = {FOV_Y}\nwidth = {SIZE}\nheight = {SIZE}\n\n\
             [render]\nmode = \"direct\"\nspp = {SPP}\n\n[environment]\nfile = {:?}\n\n",
            vec(FROM),
            vec(TO),
            self.env.display().to_string()
        );
        let albedo = vec(Vec3::splat(SPHERE_ALBEDO));
        match &self.subject {
            Subject::Sphere => writeln!(
                s,
                "[[object]]\nsphere = {{ center = [0.0, 0.5, 0.0], radius = 0.5 }}\nmaterial = {{ type = \"diffuse\", albedo = {albedo} }}\n"
            ),
            Subject::Mesh { glb, .. } => writeln!(
                s,
                "[[object]]\nmesh = {:?}\nmaterial = {{ type = \"diffuse\", albedo = {albedo} }}\n",
                glb.display().to_string()
            ),
        }
        .expect("writing to a String");
        writeln!(
            s,
            "[[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = {GROUND_SIZE} }}\nmaterial = {{ type = \"diffuse\", albedo = {} }}",
            vec(Vec3::splat(GROUND_ALBEDO))
        )
        .expect("writing to a String");
        s
    }

    /// The JSON description for the Mitsuba driver (`peers/mitsuba_driver.py` builds the
    /// dictionary: perspective sensor, box filter, `direct` with one emitter and one BSDF
    /// sample, `envmap`, diffuse BSDFs, a `rectangle` ground of the same extent).
    pub fn mitsuba_json(&self) -> String {
        let subject = match &self.subject {
            Subject::Sphere => {
                r#"{"type": "sphere", "center": [0.0, 0.5, 0.0], "radius": 0.5}"#.to_string()
            }
            Subject::Mesh { ply, .. } => {
                format!(r#"{{"type": "ply", "file": {:?}}}"#, path_str(ply))
            }
        };
        format!(
            r#"{{"from": {}, "to": {}, "up": [0.0, 1.0, 0.0], "fov_y": {FOV_Y}, "size": {SIZE}, "spp": {SPP},
"env": {:?}, "subject": {subject}, "subject_albedo": {SPHERE_ALBEDO},
"ground_half_size": {}, "ground_albedo": {GROUND_ALBEDO}}}
"#,
            vec(FROM),
            vec(TO),
            path_str(&self.mitsuba_env),
            GROUND_SIZE / 2.0
        )
    }
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// Segments round the displaced sphere and latitude bands from pole to pole: 2·S·(B − 1)
/// triangles = 1 002 528, the issue's count, in near-square cells (2π/S ≈ π/B).
const SEGMENTS: usize = 1062;
const BANDS: usize = 473;

/// Radius, centre and relief of the displaced sphere. The relief vanishes at the poles like
/// sin θ, so near the south pole the surface is at most ~0.001 below the undisplaced sphere's
/// bottom: 2·10⁻³ of lift keeps every triangle above the ground (tested).
const RADIUS: f32 = 0.5;
const RELIEF: f32 = 0.06;
const CENTRE: Vec3 = Vec3::new(0.0, RADIUS + 2e-3, 0.0);

/// The relief at polar angle θ and azimuth φ, in [−1, 1]: a few smooth bumps, vanishing at
/// the poles so that the fans there stay regular.
fn relief(theta: f32, phi: f32) -> f32 {
    let s = theta.sin();
    s * (0.5 * (7.0 * phi).sin() * (5.0 * theta).sin()
        + 0.3 * (13.0 * phi + 3.0 * theta).cos() * (11.0 * theta).sin()
        + 0.2 * (29.0 * phi).sin() * (23.0 * theta).cos())
}

/// The displaced sphere as an indexed mesh: vertex positions and triangles (counter-clockwise
/// seen from outside). Deterministic: the same floats on every run.
pub fn displaced_sphere() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut verts = Vec::with_capacity(2 + SEGMENTS * (BANDS - 1));
    let point = |theta: f32, phi: f32| {
        let r = RADIUS * (1.0 + RELIEF * relief(theta, phi));
        CENTRE
            + r * Vec3::new(
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            )
    };
    verts.push(point(0.0, 0.0));
    for b in 1..BANDS {
        let theta = std::f32::consts::PI * b as f32 / BANDS as f32;
        for s in 0..SEGMENTS {
            verts.push(point(
                theta,
                std::f32::consts::TAU * s as f32 / SEGMENTS as f32,
            ));
        }
    }
    let south = verts.len() as u32;
    verts.push(point(std::f32::consts::PI, 0.0));
    // Ring r (1 ≤ r < BANDS) vertex s.
    let at = |r: usize, s: usize| (1 + (r - 1) * SEGMENTS + s % SEGMENTS) as u32;
    let mut tris = Vec::with_capacity(2 * SEGMENTS * (BANDS - 1));
    for s in 0..SEGMENTS {
        tris.push([0, at(1, s), at(1, s + 1)]);
    }
    for r in 1..BANDS - 1 {
        for s in 0..SEGMENTS {
            let (a, b, c, d) = (at(r, s), at(r + 1, s), at(r + 1, s + 1), at(r, s + 1));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    for s in 0..SEGMENTS {
        tris.push([south, at(BANDS - 1, s + 1), at(BANDS - 1, s)]);
    }
    (verts, tris)
}

/// Writes the mesh as a binary glTF without normals (ours then shades it flat, as glTF
/// says) and as a binary little-endian PLY without normals (Mitsuba is told `face_normals`).
pub fn write_mesh(verts: &[Vec3], tris: &[[u32; 3]], glb: &Path, ply: &Path) -> Result<()> {
    let mut pos = Vec::with_capacity(verts.len() * 12);
    for v in verts {
        for c in v.to_array() {
            pos.extend_from_slice(&c.to_le_bytes());
        }
    }
    let mut idx = Vec::with_capacity(tris.len() * 12);
    for t in tris {
        for i in t {
            idx.extend_from_slice(&i.to_le_bytes());
        }
    }
    let (lo, hi) = verts.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &v| (lo.min(v), hi.max(v)),
    );
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": {}, "type": "VEC3", "min": {}, "max": {}}},
{{"bufferView": 1, "componentType": 5125, "count": {}, "type": "SCALAR"}}],
"bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {}}}, {{"buffer": 0, "byteOffset": {}, "byteLength": {}}}],
"buffers": [{{"byteLength": {}}}]}}"#,
        verts.len(),
        vec(lo),
        vec(hi),
        tris.len() * 3,
        pos.len(),
        pos.len(),
        idx.len(),
        pos.len() + idx.len()
    );
    let mut bin = pos.clone();
    bin.extend_from_slice(&idx);
    write_bytes_atomically(glb, &glb_container(&json, &bin))?;

    let mut p = format!(
        "ply\nformat binary_little_endian 1.0\ncomment ibl bench peers: displaced sphere\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        verts.len(),
        tris.len()
    )
    .into_bytes();
    p.extend_from_slice(&pos);
    for t in tris {
        p.push(3);
        for i in t {
            p.extend_from_slice(&i.to_le_bytes());
        }
    }
    write_bytes_atomically(ply, &p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_displaced_sphere_is_closed_has_the_issues_count_and_stays_above_the_ground() {
        let (verts, tris) = displaced_sphere();
        assert_eq!(tris.len(), 1_002_528);
        // Closed and consistently oriented: every directed edge appears once, its reverse
        // once, and the signed volume is that of a ball of about the radius.
        let mut edges = std::collections::HashMap::new();
        let mut volume = 0.0f64;
        for t in &tris {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0u32) += 1;
            }
            let [a, b, c] = t.map(|i| (verts[i as usize] - CENTRE).as_dvec3());
            volume += a.dot(b.cross(c)) / 6.0;
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}→{b} used {n} times");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}→{b} has no twin");
        }
        let ball = 4.0 / 3.0 * std::f64::consts::PI * f64::from(RADIUS).powi(3);
        assert!(
            (volume / ball - 1.0).abs() < 0.05,
            "volume {volume} vs {ball}"
        );
        let lowest = verts.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        assert!(lowest > 0.0, "the mesh dips to y = {lowest}");
    }
}
