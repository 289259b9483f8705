//! A sun light (a disc at infinity) renders the closed form under every strategy: a diffuse
//! plane of albedo ρ facing the sun at angle γ, the cone wholly above the horizon, reflects
//! Lo = ρ · L · sin²α · cos γ. Under `brdf` and `mis` the BRDF samples that land in the cone
//! count the sun (MIS against its cone sampling); a wrong weight would show as a bias here.

use ibl_integrator::{RenderOptions, World, render};
use ibl_scene::{Scene, Strategy};

#[test]
fn a_sun_lights_a_plane_as_the_closed_form_under_every_strategy() {
    // A small sun (the cone sampler dominates) and a wide one, where the BRDF samples' share
    // is large, so that a wrong weight on either side of MIS shows.
    sun_case(6.0, ibl_core::Vec3::new(0.3, 1.0, 0.2));
    sun_case(40.0, ibl_core::Vec3::new(0.1, 1.0, 0.05));
}

fn sun_case(alpha_deg: f32, axis: ibl_core::Vec3) {
    let (albedo, radiance) = (0.5f32, 400.0f32);
    let axis = axis.normalize();
    let toml = format!(
        "[camera]\nfrom = [0.0, 3.0, 0.0]\nto = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\nfov_y = 20.0\nwidth = 32\nheight = 32\n\
         [render]\nmode = \"direct\"\nspp = 8\n\
         [environment]\nconstant = [0.0, 0.0, 0.0]\n\
         [[light]]\ntype = \"sun\"\ndirection = [{}, {}, {}]\nangular_radius = {alpha_deg}\nradiance = [{radiance}, {radiance}, {radiance}]\n\
         [[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 20.0 }}\n\
         material = {{ type = \"diffuse\", albedo = [{albedo}, {albedo}, {albedo}] }}\n",
        axis.x, axis.y, axis.z
    );
    // Built in memory: the scene names no file.
    let scene = Scene::from_toml_str(&toml, std::path::Path::new(".")).unwrap();
    let (world, _) = World::from_scene(scene).unwrap();
    let scene = world.scene();
    let expected = albedo * radiance * alpha_deg.to_radians().sin().powi(2) * axis.y;
    for strategy in [
        Strategy::Brdf,
        Strategy::Env,
        Strategy::Mis,
        Strategy::Product,
    ] {
        let opts = RenderOptions {
            strategy,
            ..scene.settings.clone()
        };
        let (film, _) = render(&world, &opts).unwrap();
        // Pixels are independent estimates (their own sample streams): a t-test on their mean.
        let v: Vec<f64> = film.pixels.iter().map(|p| p.x as f64).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let se = (var / n).sqrt();
        let t = (mean - expected as f64) / se.max(1e-12);
        eprintln!(
            "{alpha_deg}° {strategy:?}: mean {mean:.5} expected {expected:.5} (se {se:.2e}, t {t:.2})"
        );
        assert!(t.abs() < 5.0, "{strategy:?}: {mean} vs {expected}, t = {t}");
    }
}

/// A map with a sun renders (diffuse sphere on a plane, direct lighting) the same as the
/// extracted sun light plus the cleaned map: a t-test at 5σ on every 8×8 block's mean.
#[test]
fn an_extracted_sun_with_the_cleaned_map_renders_as_the_original() {
    use ibl_core::Vec3;
    use ibl_envmap::lights::{ExtractOptions, extract_lights, lights_toml};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A smooth sky with a 2° sun (texels 4×4 supersampled at its edge).
    let (w, h) = (512usize, 256usize);
    let axis = Vec3::new(0.5, 0.7, 0.4).normalize();
    let mut img = ibl_image::Image::new(w, h).unwrap();
    for j in 0..h {
        for i in 0..w {
            let mut acc = Vec3::ZERO;
            for k in 0..16 {
                let u = (i as f32 + ((k % 4) as f32 + 0.5) / 4.0) / w as f32;
                let v = (j as f32 + ((k / 4) as f32 + 0.5) / 4.0) / h as f32;
                let (st, ct) = (v * std::f32::consts::PI).sin_cos();
                let phi = (0.5 - u) * std::f32::consts::TAU;
                let dir = Vec3::new(st * phi.sin(), ct, st * phi.cos());
                let sky = Vec3::new(0.4 + 0.2 * dir.y, 0.5 + 0.2 * dir.x, 0.6);
                let sun = if dir.dot(axis) >= 2f32.to_radians().cos() {
                    2000.0
                } else {
                    0.0
                };
                acc += (sky + Vec3::splat(sun)) / 16.0;
            }
            img.set(i, j, acc.extend(1.0));
        }
    }
    ibl_image::write(&d.join("orig.pfm"), &img, &Default::default()).unwrap();
    let ex = extract_lights(&img, &ExtractOptions::default()).unwrap();
    assert_eq!(ex.lights.len(), 1);
    ibl_image::write(&d.join("clean.pfm"), &ex.cleaned, &Default::default()).unwrap();
    let body = "[camera]\nfrom = [0.0, 1.2, 3.2]\nto = [0.0, 0.45, 0.0]\nfov_y = 40.0\nwidth = 32\nheight = 32\n\
                [render]\nmode = \"direct\"\nspp = 64\n\
                [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\nmaterial = { type = \"diffuse\", albedo = [0.7, 0.7, 0.7] }\n\
                [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 40.0 }\nmaterial = { type = \"diffuse\", albedo = [0.5, 0.5, 0.5] }\n";
    std::fs::write(
        d.join("orig.toml"),
        format!("{body}[environment]\nfile = \"orig.pfm\"\nhide = true\n"),
    )
    .unwrap();
    std::fs::write(
        d.join("clean.toml"),
        format!(
            "{body}[environment]\nfile = \"clean.pfm\"\nhide = true\n{}",
            lights_toml(&ex.lights)
        ),
    )
    .unwrap();
    let film = |name: &str| {
        let scene = Scene::load(&d.join(name)).unwrap();
        let opts = scene.settings.clone();
        let (world, _) = World::from_scene(scene).unwrap();
        render(&world, &opts).unwrap().0
    };
    let (a, b) = (film("orig.toml"), film("clean.toml"));
    let mut worst = 0.0f64;
    for by in 0..4 {
        for bx in 0..4 {
            let px = |f: &ibl_integrator::Film| -> Vec<f64> {
                (0..64)
                    .map(|k| f.at(bx * 8 + k % 8, by * 8 + k / 8).x as f64)
                    .collect()
            };
            let (va, vb) = (px(&a), px(&b));
            let stats = |v: &[f64]| {
                let m = v.iter().sum::<f64>() / 64.0;
                (m, v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 63.0)
            };
            let ((ma, sa), (mb, sb)) = (stats(&va), stats(&vb));
            let t = (ma - mb) / ((sa + sb) / 64.0).sqrt().max(1e-9);
            worst = worst.max(t.abs());
            assert!(t.abs() < 5.0, "block ({bx}, {by}): {ma} vs {mb}, t = {t}");
        }
    }
    eprintln!("worst block t = {worst:.2}");
}
