//! Helpers shared by the integration tests in `tests/tests/`: where the shared real-world
//! assets live (with a loud notice when they are absent), and small scene-writing helpers.

pub mod loaders;

use ibl_scene::Strategy;
use std::path::{Path, PathBuf};

/// Every direct-lighting estimator: each strategy, and `mis` and `product` also with the
/// MIS-compensated environment density (the scene default).
pub const ESTIMATORS: [(Strategy, bool); 6] = [
    (Strategy::Brdf, false),
    (Strategy::Env, false),
    (Strategy::Mis, false),
    (Strategy::Mis, true),
    (Strategy::Product, false),
    (Strategy::Product, true),
];

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The shared real-world assets: `$IBL_SHARED_ASSETS`, else `../shared/assets` beside the
/// checkout.
pub fn shared_assets_dir() -> PathBuf {
    match std::env::var_os("IBL_SHARED_ASSETS") {
        Some(p) => PathBuf::from(p),
        None => repo_root().join("../shared/assets"),
    }
}

/// A file under the shared assets, or `None` with a visible notice on stderr when the
/// assets are not there (CI has them; a bare clone may not).
pub fn shared_asset(rel: &str) -> Option<PathBuf> {
    let p = shared_assets_dir().join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "NOTICE: shared asset {} is absent; skipping the part of this test that needs it",
            p.display()
        );
        None
    }
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write test file");
    p
}

/// What a render must equal: each pixel the exact sums of its samples, each traced and
/// shaded one by one from its own stream through [`ibl_integrator::Estimator`] and added in
/// index order to an [`ibl_integrator::PixelSum`], then divided by the spp. The tile loop
/// groups this work for the CPU and splits it into passes; tests compare its film with this
/// bit for bit (the sums are exact integers, so any order of the additions gives the same).
pub fn plain_sample_loop(
    world: &ibl_integrator::World,
    opts: &ibl_integrator::RenderOptions,
) -> Vec<glam::Vec4> {
    let est = ibl_integrator::Estimator::new(world, opts).expect("estimator");
    let scene = world.scene();
    let cam = &scene.camera;
    let mut out = Vec::with_capacity((cam.width * cam.height) as usize);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let mut sum = ibl_integrator::PixelSum::default();
            for i in 0..opts.spp {
                let mut stream = ibl_core::SampleStream::new(opts.seed, x, y, i);
                let ray = cam.ray(x, y, stream.next_2d());
                match scene.intersect(&ray) {
                    Some(sp) => sum.add(est.shade(&sp, -ray.d, &mut stream).0, true),
                    None => sum.add(est.miss(&ray), false),
                }
            }
            out.push(sum.mean(opts.spp));
        }
    }
    out
}

/// Asserts that `pixels` (a rendered film) equal [`plain_sample_loop`] bit for bit; `what`
/// names the case in the failure message.
pub fn assert_is_plain_sample_loop(
    pixels: &[glam::Vec4],
    world: &ibl_integrator::World,
    opts: &ibl_integrator::RenderOptions,
    what: &str,
) {
    let want = plain_sample_loop(world, opts);
    assert_eq!(pixels.len(), want.len(), "{what}");
    for (i, (got, want)) in pixels.iter().zip(&want).enumerate() {
        assert_eq!(
            got.to_array().map(f32::to_bits),
            want.to_array().map(f32::to_bits),
            "{what}, pixel {i}: {got} vs {want}"
        );
    }
}

/// The world of `scene` (its environment and BRDF packs loaded), for tests whose scenes load.
pub fn world(scene: ibl_scene::Scene) -> ibl_integrator::World {
    ibl_integrator::World::from_scene(scene)
        .expect("the scene resolves")
        .0
}

/// The world of scene-file `text` (paths relative to `dir`), built without writing the text
/// to a file.
pub fn world_from_toml(text: &str, dir: &std::path::Path) -> ibl_integrator::World {
    world(ibl_scene::Scene::from_toml_str(text, dir).expect("the scene parses"))
}
