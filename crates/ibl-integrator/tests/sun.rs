//! A sun light (a disc at infinity) renders the closed form under every strategy: a diffuse
//! plane of albedo ρ facing the sun at angle γ, the cone wholly above the horizon, reflects
//! Lo = ρ · L · sin²α · cos γ. Under `brdf` and `mis` the BRDF samples that land in the cone
//! count the sun (MIS against its cone sampling); a wrong weight would show as a bias here.

use ibl_integrator::{RenderOptions, render};
use ibl_scene::{Scene, Strategy};

#[test]
fn a_sun_lights_a_plane_as_the_closed_form_under_every_strategy() {
    // A small sun (the cone sampler dominates) and a wide one, where the BRDF samples' share
    // is large, so that a wrong weight on either side of MIS shows.
    sun_case(6.0, ibl_core::Vec3::new(0.3, 1.0, 0.2));
    sun_case(40.0, ibl_core::Vec3::new(0.1, 1.0, 0.05));
}

fn sun_case(alpha_deg: f32, axis: ibl_core::Vec3) {
    let dir = tempfile::tempdir().unwrap();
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
    let path = dir.path().join("sun.toml");
    std::fs::write(&path, toml).unwrap();
    let scene = Scene::load(&path).unwrap();
    let expected = albedo * radiance * alpha_deg.to_radians().sin().powi(2) * axis.y;
    for strategy in [
        Strategy::Brdf,
        Strategy::Env,
        Strategy::Mis,
        Strategy::Product,
    ] {
        let opts = RenderOptions {
            strategy,
            progress: false,
            ..RenderOptions::from_scene(&scene)
        };
        let (film, _) = render(&scene, &opts).unwrap();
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
