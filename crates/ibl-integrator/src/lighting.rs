//! The light a scene is lit by: the environment map and the analytic lights, built from the
//! scene's descriptions.

use anyhow::{Context, Result};
use ibl_core::{Rgb, Vec3};
use ibl_envmap::ball::BallOptions;
use ibl_envmap::{EnvMap, Mapping, SamplerKind, Transform};
use ibl_scene::{BallDesc, EnvironmentSource, LightDesc, Scene};

/// An analytic light, sampled explicitly with one shadow ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnalyticLight {
    /// Radiant intensity `intensity` (W/sr) from `position`.
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity.
        intensity: Rgb,
    },
    /// Irradiance `irradiance` on a surface facing `direction` (unit, toward the light).
    Directional {
        /// Toward the light.
        direction: Vec3,
        /// Irradiance.
        irradiance: Rgb,
    },
}

/// Loads an environment file: a raw ball photo through [`ibl_envmap::ball`] when the scene
/// gives ball keys (or says `mapping = "mirrorball"`), as envmap-convert reads it; any other
/// map by its recorded or inferred kind.
fn load_file(
    path: &std::path::Path,
    mapping: Option<Mapping>,
    ball: &BallDesc,
    t: &Transform,
) -> Result<EnvMap> {
    let disc = matches!(mapping, None | Some(Mapping::MirrorBall | Mapping::Angular));
    if disc && (ball.any() || mapping == Some(Mapping::MirrorBall)) {
        let opts = BallOptions {
            crop: ball.crop.map(|[x, y, r]| (x, y, r)),
            detect: ball.detect,
            fov_deg: ball.fov,
            reflectance: ball.reflectance.map(Vec3::from),
        };
        let m = mapping.unwrap_or(Mapping::MirrorBall);
        return ibl_envmap::ball::load_ball(path, m, &opts, t, &mut |_| {});
    }
    if ball.any() {
        anyhow::bail!(
            "[environment] crop, detect, ball_fov and ball_reflectance apply to mirror-ball or angular maps"
        );
    }
    EnvMap::load(path, mapping, t)
}

/// Everything that emits light in a render.
pub struct Lighting {
    /// The environment (a uniform white sky unless the scene says otherwise).
    pub env: EnvMap,
    /// Camera rays that miss show black instead of the environment.
    pub hide_env: bool,
    /// Point and directional lights.
    pub lights: Vec<AnalyticLight>,
}

impl Lighting {
    /// Loads the scene's environment map and converts its light descriptions. The environment
    /// sampler inverts CDFs rather than using alias tables (CDF inversion keeps the sampler's
    /// stratification), and weights cells by the *filtered* map, because radiance is looked up
    /// bilinearly: with texel weights, the `env` strategy would never sample the rim that
    /// filtering spreads around a bright texel (44 % of a one-texel sun's light).
    /// With `compensated`, environment samples follow the MIS-compensated density (for the
    /// strategies that pair them with BRDF samples). The sampler is built once, with all of it.
    pub fn from_scene(scene: &Scene, compensated: bool) -> Result<Lighting> {
        let e = &scene.environment;
        let t = Transform {
            rotate_y_deg: e.rotate_y,
            rotate_deg: e.rotate.into(),
            scale: e.scale,
            mirror: e.mirror,
        };
        let env = match &e.source {
            EnvironmentSource::Constant(c) => EnvMap::constant(*c * e.scale),
            EnvironmentSource::File { path, mapping } => {
                let mapping = mapping
                    .as_deref()
                    .map(str::parse::<Mapping>)
                    .transpose()
                    .with_context(|| {
                        format!("{}: [environment] mapping", scene.source.display())
                    })?;
                load_file(path, mapping, &e.ball, &t)
                    .with_context(|| {
                        format!(
                            "{}: cannot load the environment {}",
                            scene.source.display(),
                            path.display()
                        )
                    })?
                    .with_sampling(SamplerKind::Cdf, compensated, true)
            }
        };
        let lights = scene
            .lights
            .iter()
            .map(|l| match *l {
                LightDesc::Point {
                    position,
                    intensity,
                } => AnalyticLight::Point {
                    position: position.into(),
                    intensity: intensity.into(),
                },
                LightDesc::Directional {
                    direction,
                    irradiance,
                } => AnalyticLight::Directional {
                    direction: Vec3::from(direction).normalize(),
                    irradiance: irradiance.into(),
                },
            })
            .collect();
        // Build the sampler here, in the set-up, not in the first render thread to sample.
        env.prepare();
        Ok(Lighting {
            env,
            hide_env: e.hide,
            lights,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibl_core::Vec4;

    /// `[environment] rotate` (and the ball keys) build the same map as envmap-convert's
    /// `--rotate` (the same `Transform` through the same loader), lookup for lookup.
    #[test]
    fn environment_rotate_and_ball_keys_are_the_tools_transform() {
        let dir = std::env::temp_dir().join(format!("ibl-lighting-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = ibl_image::Image::new(64, 64).unwrap();
        for (k, p) in img.pixels.iter_mut().enumerate() {
            let (x, y) = ((k % 64) as f32 / 64.0, (k / 64) as f32 / 64.0);
            *p = Vec4::new(1.0 + x, 1.0 + y * y, 2.0 - x * y, 1.0);
        }
        ibl_image::write(&dir.join("ball.pfm"), &img, &Default::default()).unwrap();
        let toml = "[environment]\nfile = \"ball.pfm\"\nrotate = [24.0, -10.0, 1.0]\nrotate_y = 30.0\n\
                    crop = [32.0, 31.0, 30.0]\nball_reflectance = [0.6, 0.65, 0.7]\n\
                    [[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n";
        std::fs::write(dir.join("scene.toml"), toml).unwrap();
        let scene = Scene::load(&dir.join("scene.toml")).unwrap();
        let lighting = Lighting::from_scene(&scene, false).unwrap();
        let t = Transform {
            rotate_y_deg: 30.0,
            rotate_deg: Vec3::new(24.0, -10.0, 1.0),
            ..Transform::default()
        };
        let opts = BallOptions {
            crop: Some((32.0, 31.0, 30.0)),
            reflectance: Some(Vec3::new(0.6, 0.65, 0.7)),
            ..Default::default()
        };
        let tool = ibl_envmap::ball::load_ball(
            &dir.join("ball.pfm"),
            Mapping::MirrorBall,
            &opts,
            &t,
            &mut |_| {},
        )
        .unwrap();
        for k in 0..200 {
            let u = ibl_core::Vec2::new((k as f32 + 0.5) / 200.0, (k as f32 * 0.618).fract());
            let d = ibl_core::warp::square_to_uniform_sphere(u);
            assert_eq!(lighting.env.eval(d), tool.eval(d), "{d}");
        }
        // A constant sky cannot take ball keys.
        std::fs::write(
            dir.join("bad.toml"),
            "[environment]\nconstant = [1.0, 1.0, 1.0]\ndetect = true\n",
        )
        .unwrap();
        let e = Scene::load(&dir.join("bad.toml")).err().expect("accepted");
        assert!(format!("{e:#}").contains("need a `file`"), "{e:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
