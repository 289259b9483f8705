//! Far cameras must not make surfaces shadow themselves (issue #12): a lone convex sphere,
//! analytic or a triangle mesh, has AO exactly 1 and, diffuse under a uniform sky, radiance
//! a·L, whatever the camera's distance and wherever the scene sits.
//!
//! Why exactly: a convex surface can block none of the directions above its own tangent plane,
//! and AO counts directions below the geometric surface as blocked. The analytic sphere's
//! shading normal *is* its geometric normal; the mesh sphere is written with flat (per-face)
//! normals, so there too the cosine lobe AO draws around the shading normal lies wholly above
//! the geometric surface. (With interpolated normals part of the lobe dips below the facet and
//! AO < 1 would be the right answer.) Every occlusion ray must therefore be unoccluded, and
//! each covered pixel's RGB equals its coverage A bit for bit (RGB is premultiplied: a pixel
//! averages 1 over its hits and 0 over its misses, exactly as A counts them).

use ibl_integrator::World;
use ibl_integrator::render;
use ibl_scene::Strategy;
use ibl_tests::write_file;
use std::fmt::Write as _;
use std::path::Path;

/// Camera distances from the sphere's centre, in radii.
const DISTANCES: [f32; 5] = [2.0, 20.0, 200.0, 2_000.0, 20_000.0];
/// Where the sphere sits: at the origin, and far out (camera moved with it).
const SHIFTS: [[f32; 3]; 2] = [[0.0; 3], [1.0e4; 3]];

/// A latitude-longitude triangle sphere (20 592 triangles) with one normal per face, as OBJ.
fn mesh_sphere_obj(radius: f32) -> String {
    let (rings, segments) = (100usize, 104usize);
    let mut obj = String::new();
    let vertex = |i: usize, j: usize| {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        let phi = std::f64::consts::TAU * j as f64 / segments as f64;
        let r = radius as f64;
        let v = [
            r * theta.sin() * phi.cos(),
            r * theta.cos(),
            r * theta.sin() * phi.sin(),
        ];
        v.map(|c| c as f32)
    };
    // Vertices: the poles once, the rings between them.
    let mut index = vec![vec![0usize; segments]; rings + 1];
    let mut positions = Vec::new();
    for (i, row) in index.iter_mut().enumerate() {
        for (j, slot) in row.iter_mut().enumerate() {
            if (i == 0 || i == rings) && j > 0 {
                *slot = if i == 0 { 1 } else { positions.len() };
                continue;
            }
            positions.push(vertex(i, j));
            *slot = positions.len();
        }
    }
    for p in &positions {
        writeln!(obj, "v {:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
    }
    let mut faces = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b) = (index[i][j], index[i][(j + 1) % segments]);
            let (c, d) = (index[i + 1][j], index[i + 1][(j + 1) % segments]);
            // Counter-clockwise seen from outside; the pole rows have one triangle per segment.
            if i > 0 {
                faces.push([a, d, b]);
            }
            if i + 1 < rings {
                faces.push([a, c, d]);
            }
        }
    }
    for (k, f) in faces.iter().enumerate() {
        let p = f.map(|i| glam::Vec3::from_array(positions[i - 1]));
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        writeln!(obj, "vn {:?} {:?} {:?}", n.x, n.y, n.z).unwrap();
        let k = k + 1;
        writeln!(obj, "f {}//{k} {}//{k} {}//{k}", f[0], f[1], f[2]).unwrap();
    }
    assert!(faces.len() >= 20_000);
    obj
}

#[derive(Clone, Copy, Debug)]
enum Shape {
    Analytic,
    Mesh,
}

/// The scene: one sphere of `radius` at `shift`, the camera `dist` radii away along +Z with
/// the field of view fitted to the sphere (plus a margin, so that edge pixels exist too).
fn scene(dir: &Path, case: Case, extra: &str, material: &str) -> World {
    let (shape, radius, dist, shift) = case;
    let [x, y, z] = shift;
    let fov = 2.4 * (1.0 / dist).asin().to_degrees();
    let object = match shape {
        Shape::Analytic => {
            format!("sphere = {{ center = [{x:?}, {y:?}, {z:?}], radius = {radius:?} }}")
        }
        Shape::Mesh => {
            let obj = dir.join(format!("sphere-{radius}.obj"));
            if !obj.exists() {
                write_file(
                    dir,
                    obj.file_name().unwrap().to_str().unwrap(),
                    mesh_sphere_obj(radius),
                );
            }
            format!(
                "mesh = {:?}\ntranslate = [{x:?}, {y:?}, {z:?}]",
                obj.display().to_string()
            )
        }
    };
    let cz = z + dist * radius;
    let text = format!(
        "[camera]\nfrom = [{x:?}, {y:?}, {cz:?}]\nto = [{x:?}, {y:?}, {z:?}]\nfov_y = {fov:?}\n\
         width = 20\nheight = 20\n{extra}\n[[object]]\n{object}\n{material}\n"
    );
    // The scene text is parsed in memory; only the mesh sphere is a file (OBJ import).
    ibl_tests::world_from_toml(&text, dir)
}

/// The mesh sphere's radius at `shift`. Far out, f32 rounds vertex coordinates near 1.7·10⁴ to
/// ±4.9·10⁻⁴, more than a unit sphere's 20 000 facets bulge (≈ 1.8·10⁻⁴ each): a unit mesh
/// sphere there is no longer convex and truly occludes itself at grazing angles. At radius 100
/// the facets bulge by 1.8·10⁻², and the mesh stays convex after rounding.
fn mesh_radius(shift: [f32; 3]) -> f32 {
    if shift[0] == 0.0 { 1.0 } else { 100.0 }
}

/// (shape, radius, camera distance in radii, shift).
type Case = (Shape, f32, f32, [f32; 3]);

fn cases() -> Vec<Case> {
    let mut v = Vec::new();
    for shift in SHIFTS {
        for dist in DISTANCES {
            v.push((Shape::Analytic, 1.0, dist, shift));
            v.push((Shape::Mesh, mesh_radius(shift), dist, shift));
        }
    }
    v
}

#[test]
fn a_lone_convex_sphere_has_ao_exactly_one_from_any_distance() {
    let dir = tempfile::tempdir().unwrap();
    for case in cases() {
        let (shape, radius, dist, shift) = case;
        let s = scene(dir.path(), case, "[render]\nspp = 4\nmode = \"ao\"", "");
        let o = s.scene().settings.clone();
        let (film, stats) = render(&s, &o).unwrap();
        let covered = film.pixels.iter().filter(|p| p.w > 0.0).count();
        assert!(
            covered > 40 && covered < 400,
            "{shape:?} at {dist}: {covered} covered"
        );
        assert!(stats.shadow_rays > 0);
        let dark = film.pixels.iter().filter(|p| p.x != p.w).count();
        assert_eq!(
            dark, 0,
            "{shape:?} r = {radius} at distance {dist}, shift {shift:?}: {dark} pixels with AO < 1"
        );
    }
}

#[test]
fn a_diffuse_sphere_under_a_uniform_sky_reflects_albedo_times_sky() {
    let dir = tempfile::tempdir().unwrap();
    let (albedo, sky) = ([0.8f32, 0.5, 0.25], 2.0f32);
    let [ar, ag, ab] = albedo;
    let extra = format!(
        "[render]\nspp = 8\nmode = \"direct\"\n[environment]\nconstant = [{sky:?}, {sky:?}, {sky:?}]\n"
    );
    let material =
        format!("material = {{ type = \"diffuse\", albedo = [{ar:?}, {ag:?}, {ab:?}] }}");
    for case in cases() {
        let (shape, radius, dist, shift) = case;
        let s = scene(dir.path(), case, &extra, &material);
        for st in ibl_tests::ESTIMATORS {
            let mut o = s.scene().settings.clone();
            o.strategy = st.0;
            o.compensated = st.1;
            let (film, _) = render(&s, &o).unwrap();
            let what = format!("{shape:?} r = {radius} at {dist}, shift {shift:?}, {st:?}");
            check_furnace(&film.pixels, albedo, sky, st.0, &what);
        }
    }
}

/// Every covered pixel is A·a·L + (1 − A)·L (its hits see a·L, its misses the sky).
///
/// `brdf`: cosine sampling of a diffuse BRDF makes every sample exactly a·L (fr·cos/pdf =
/// a/π·cos/(cos/π)), so each pixel is within float rounding of it: 1e-5 relative (a few ulps
/// of the sums of ≤ 8 samples and of the estimator's products). The environment-sampling
/// strategies are unbiased but not exact (directions below the surface or weighted by MIS
/// scatter around a·L), so their *mean over the fully covered pixels* must be a·L within 5
/// standard errors of that mean (measured from the pixels' own spread) plus 1e-4 for rounding;
/// self-shadowing, which removes light in a fraction of the rays everywhere, biases it down by
/// tens of percent (the bug: 25 % at 200 radii).
fn check_furnace(px: &[glam::Vec4], albedo: [f32; 3], sky: f32, st: Strategy, what: &str) {
    let covered: Vec<_> = px.iter().filter(|p| p.w > 0.0).collect();
    assert!(covered.len() > 40, "{what}");
    for (c, &albedo) in albedo.iter().enumerate() {
        let want = |a: f32| a * albedo * sky + (1.0 - a) * sky;
        if st == Strategy::Brdf {
            for p in &covered {
                let got = p.to_array()[c];
                assert!(
                    (got - want(p.w)).abs() <= 1e-5 * sky,
                    "{what}: channel {c}: {got} vs {}",
                    want(p.w)
                );
            }
        } else {
            let full: Vec<f64> = covered
                .iter()
                .filter(|p| p.w == 1.0)
                .map(|p| p.to_array()[c] as f64)
                .collect();
            assert!(full.len() > 20, "{what}");
            let n = full.len() as f64;
            let mean = full.iter().sum::<f64>() / n;
            let var = full.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
            let se = (var / n).sqrt();
            let exact = (albedo * sky) as f64;
            assert!(
                (mean - exact).abs() <= 5.0 * se + 1e-4,
                "{what}: channel {c}: mean {mean} vs {exact} (se {se})"
            );
        }
    }
}
