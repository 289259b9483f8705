//! The light a scene is lit by: the environment map and the analytic lights, loaded from the
//! scene's descriptions or given as values, with the environment's samplers built once.

use anyhow::{Context, Result};
use ibl_core::{Rgb, Vec3};
use ibl_envmap::ball::BallOptions;
use ibl_envmap::{EnvMap, Mapping, SamplerKind, Transform};
use ibl_scene::{BallDesc, EnvironmentDesc, EnvironmentSource, LightDesc, Scene};
use std::sync::OnceLock;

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
    /// A disc at infinity of uniform radiance, sampled uniformly over its cone (and hit by
    /// BRDF samples that land in it, weighted by MIS).
    Sun(Sun),
}

/// A disc light at infinity: radiance `radiance` from every direction within the cone of
/// half-angle acos(`cos_max`) about `axis`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Toward the disc's centre (unit).
    pub axis: Vec3,
    /// Cosine of the half-angle.
    pub cos_max: f32,
    /// Radiance inside the cone.
    pub radiance: Rgb,
}

impl Sun {
    /// A sun toward `direction` (any length) of half-angle `angular_radius_deg`.
    pub fn new(direction: Vec3, angular_radius_deg: f32, radiance: Rgb) -> Sun {
        Sun {
            axis: direction.normalize(),
            cos_max: angular_radius_deg.to_radians().cos().min(1.0 - 1e-7),
            radiance,
        }
    }

    /// The cone's solid angle 2π(1 − cos θmax).
    pub fn solid_angle(&self) -> f32 {
        std::f32::consts::TAU * (1.0 - self.cos_max)
    }

    /// Whether world direction `d` (unit) lies in the cone.
    #[inline]
    pub fn contains(&self, d: Vec3) -> bool {
        d.dot(self.axis) >= self.cos_max
    }

    /// The radiance arriving from `d` (unit): `radiance` inside the cone, 0 outside.
    #[inline]
    pub fn eval(&self, d: Vec3) -> Rgb {
        if self.contains(d) {
            self.radiance
        } else {
            Rgb::ZERO
        }
    }

    /// The density of [`Self::sample`]: uniform over the cone, 1 / solid angle, 0 outside.
    #[inline]
    pub fn pdf(&self, d: Vec3) -> f32 {
        if self.contains(d) {
            1.0 / self.solid_angle()
        } else {
            0.0
        }
    }

    /// A direction uniformly distributed over the cone: cos θ uniform in [cos θmax, 1].
    /// Rounding can put a draw at the very edge a few ulps outside the cone (where
    /// [`Self::pdf`] and [`Self::eval`] say 0); such a draw is pulled onto the axis side by
    /// 10⁻⁶ rad at most, so that every draw is one the sun's pdf covers.
    #[inline]
    pub fn sample(&self, u: ibl_core::Vec2) -> Vec3 {
        let cos_t = 1.0 - u.x as f64 * (1.0 - self.cos_max as f64);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (s, c) = (std::f64::consts::TAU * u.y as f64).sin_cos();
        let f = ibl_core::Frame::from_normal(self.axis);
        let (t, b, n) = (f.to_world(Vec3::X), f.to_world(Vec3::Y), self.axis);
        let d = t.as_dvec3() * (sin_t * c) + b.as_dvec3() * (sin_t * s) + n.as_dvec3() * cos_t;
        let mut d = d.normalize().as_vec3();
        for _ in 0..4 {
            if self.contains(d) {
                break;
            }
            d = (d + self.axis * 1e-6).normalize();
        }
        d
    }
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
    /// The environment's radiance (a uniform white sky unless the scene says otherwise).
    pub env: EnvMap,
    /// Camera rays that miss show black instead of the environment.
    pub hide_env: bool,
    /// Point, directional and sun lights.
    pub lights: Vec<AnalyticLight>,
    /// The environment with the renderer's sampler, plain (0) and MIS-compensated (1), each
    /// built on first use; they share `env`'s texels.
    sampled: [OnceLock<EnvMap>; 2],
}

impl Lighting {
    /// Lighting from values: `env` (its own sampling choices are replaced by the renderer's,
    /// see [`Self::sampled_env`]), whether camera rays show it, the analytic lights.
    pub fn new(env: EnvMap, hide_env: bool, lights: Vec<AnalyticLight>) -> Lighting {
        Lighting {
            env,
            hide_env,
            lights,
            sampled: [OnceLock::new(), OnceLock::new()],
        }
    }

    /// Loads the scene's environment map (a file, or its constant) and converts its light
    /// descriptions. Errors name the scene and the file.
    pub fn from_scene(scene: &Scene) -> Result<Lighting> {
        let e = &scene.environment;
        let env = load_environment(e).with_context(|| match &e.source {
            EnvironmentSource::File { path, .. } => format!(
                "{}: cannot load the environment {}",
                scene.source.display(),
                path.display()
            ),
            EnvironmentSource::Constant(_) => format!("{}: [environment]", scene.source.display()),
        })?;
        Ok(Lighting::new(env, e.hide, analytic_lights(scene)))
    }

    /// The radiance the suns send along world direction `d` (unit), each weighted by the power
    /// heuristic of a BRDF sample of density `pdf_brdf` against that sun's cone sampling: what
    /// a BRDF-sampled direction adds for the suns it lands in.
    #[inline]
    pub(crate) fn suns_hit(&self, d: Vec3, pdf_brdf: f32) -> Rgb {
        let mut acc = Rgb::ZERO;
        for l in &self.lights {
            if let AnalyticLight::Sun(sun) = l
                && sun.contains(d)
            {
                let p = sun.pdf(d);
                acc += sun.radiance * (pdf_brdf * pdf_brdf / (pdf_brdf * pdf_brdf + p * p));
            }
        }
        acc
    }

    /// The environment with the sampler renders use, built now if not yet (in the set-up, not
    /// in the first render thread to sample). The sampler inverts CDFs rather than using alias
    /// tables (CDF inversion keeps the sampler's stratification), and weights cells by the
    /// *filtered* map, because radiance is looked up bilinearly: with texel weights, the `env`
    /// strategy would never sample the rim that filtering spreads around a bright texel (44 %
    /// of a one-texel sun's light). With `compensated`, samples follow the MIS-compensated
    /// density (for the strategies that pair them with BRDF samples).
    pub fn sampled_env(&self, compensated: bool) -> &EnvMap {
        self.sampled[usize::from(compensated)].get_or_init(|| {
            let env = self
                .env
                .clone()
                .with_sampling(SamplerKind::Cdf, compensated, true);
            env.prepare();
            env
        })
    }
}

/// The environment a description names: its constant times the scale, or its file loaded
/// with the description's transform.
fn load_environment(e: &EnvironmentDesc) -> Result<EnvMap> {
    let t = Transform {
        rotate_y_deg: e.rotate_y,
        rotate_deg: e.rotate.into(),
        scale: e.scale,
        mirror: e.mirror,
    };
    Ok(match &e.source {
        EnvironmentSource::Constant(c) => EnvMap::constant(*c * e.scale),
        EnvironmentSource::File { path, mapping } => {
            let mapping = mapping
                .as_deref()
                .map(str::parse::<Mapping>)
                .transpose()
                .context("[environment] mapping")?;
            load_file(path, mapping, &e.ball, &t)?
        }
    })
}

/// The scene's analytic lights.
pub(crate) fn analytic_lights(scene: &Scene) -> Vec<AnalyticLight> {
    scene.lights.iter().map(analytic).collect()
}

/// A light description as the light it describes.
fn analytic(l: &LightDesc) -> AnalyticLight {
    match *l {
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
        LightDesc::Sun {
            direction,
            angular_radius,
            radiance,
        } => AnalyticLight::Sun(Sun::new(direction.into(), angular_radius, radiance.into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibl_core::Vec4;

    /// The sun's cone sampler draws what its pdf says (χ²), and the pdf integrates to 1.
    #[test]
    fn the_sun_sampler_matches_its_pdf() {
        use ibl_core::chi2::{Chi2Config, chi2_test};
        for (deg, axis) in [
            (0.53f32, Vec3::new(0.3, 0.8, -0.5)),
            (12.0, Vec3::new(-1.0, 0.2, 0.1)),
        ] {
            let sun = Sun::new(axis, deg, Rgb::ONE);
            // Bins over a cap a little wider than the cone, around its axis.
            let s_cap = 0.5 * (1.0 - (2.0 * deg).to_radians().cos()) as f64;
            let cfg = Chi2Config {
                axis: sun.axis,
                s_max: s_cap,
                samples: 200_000,
                tests_in_suite: 2,
                ..Default::default()
            };
            chi2_test(
                &cfg,
                |i| Some(sun.sample(ibl_core::SampleStream::from_seed(3, i).next_2d())),
                |d| sun.pdf(d) as f64,
            )
            .unwrap_or_else(|e| panic!("{deg}°: {e}"));
            // ∫ pdf dω over the sphere, midpoint rule in (cos θ, φ) about world +Y (not the
            // cone's axis, so the rule does not follow the cone's edge).
            let (nt, np) = (4000usize, 4000usize);
            let mut acc = 0.0f64;
            for a in 0..nt {
                let c = 1.0 - 2.0 * (a as f64 + 0.5) / nt as f64;
                let s = (1.0 - c * c).sqrt();
                for b in 0..np {
                    let phi = std::f64::consts::TAU * (b as f64 + 0.5) / np as f64;
                    let d = Vec3::new((s * phi.cos()) as f32, c as f32, (s * phi.sin()) as f32);
                    acc += sun.pdf(d) as f64;
                }
            }
            let integral = acc * 4.0 * std::f64::consts::PI / (nt * np) as f64;
            // The rule's error at the cone's edge: about one cell's width around the rim.
            let tol = 3.0 * (2.0 / nt as f64 + std::f64::consts::TAU / np as f64)
                / (deg.to_radians() as f64);
            assert!(
                (integral - 1.0).abs() < tol.max(1e-3),
                "{deg}°: ∫pdf = {integral}"
            );
        }
    }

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
        let lighting = Lighting::from_scene(&scene).unwrap();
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
