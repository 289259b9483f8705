//! Per-camera-sample estimators.
//!
//! Each takes the surface point a camera ray found and the sample stream of that camera
//! sample, and returns an unbiased single-sample estimate plus the number of rays it traced.

use crate::accumulator::PixelSum;
use crate::aov::{AovShader, Lobes};
use crate::catcher::shade_catcher;
use crate::direct::{Direct, Terms};
use crate::{RenderOptions, World};
use ibl_core::lanes::{self, Frames, Vec3s};
use ibl_core::ray::offset_origin;
use ibl_core::{Frame, Ray, Rgb, SampleStream, Vec2, Vec3, warp};
use ibl_envmap::EnvSample;
use ibl_scene::{AovSet, Material, MaterialId, Mode, Role, Scene, SurfacePoint};

/// Reflection-occlusion draws below the surface are rejected and redrawn; past this many
/// attempts (a practically impossible event: at least ~half of any lobe around a mirror
/// direction lies above the surface) the sample counts as unoccluded along the mirror
/// direction itself.
const MAX_LOBE_ATTEMPTS: u32 = 64;

/// The estimator of one render mode over a [`World`], with what it needs precomputed.
pub struct Estimator<'a> {
    scene: &'a Scene,
    mode: Mode,
    max_distance: f32,
    /// The reflection-occlusion lobe's exponent per material (RO mode only, else empty).
    ro_exponents: Vec<f32>,
    direct: Option<Direct<'a>>,
    /// The passes asked for (`None`: the beauty alone).
    aov: Option<AovShader<'a>>,
    /// A catcher's two estimators: `direct`, and `direct` with shadow rays against the
    /// catchers and holdouts alone (its unshadowed light); `None` in a scene without
    /// stand-ins.
    stand_ins: Option<(Direct<'a>, Direct<'a, true>)>,
    /// Camera rays that miss contribute nothing (transparent): the scene is composited over
    /// a plate, or has stand-ins for one.
    compositing: bool,
}

impl<'a> Estimator<'a> {
    /// The estimator for `opts.mode` over `world`, after checking `opts`
    /// ([`RenderOptions::validate`]); for direct illumination this builds the environment's
    /// sampler for the strategy if the world has not yet. No file is read.
    pub fn new(world: &'a World, opts: &RenderOptions) -> anyhow::Result<Self> {
        opts.validate()?;
        let scene = world.scene();
        if scene.has_stand_ins() && opts.mode != Mode::Direct {
            anyhow::bail!(
                "{}: mode = \"{}\" ([render] mode or --mode): the scene has shadow catchers or holdouts ([[object]] role), which need mode direct (a catcher's shadow is a ratio of direct light)",
                scene.source.display(),
                format!("{:?}", opts.mode).to_lowercase()
            );
        }
        let direct = (opts.mode == Mode::Direct).then(|| {
            let lighting = world.lighting();
            Direct {
                scene,
                lighting,
                env: lighting.sampled_env(opts.compensated && opts.strategy.can_compensate()),
                materials: world.materials(),
                strategy: opts.strategy,
                ris: opts.ris,
            }
        });
        let stand_ins = direct
            .filter(|_| scene.has_stand_ins())
            .map(|d| (d, d.against_stand_ins()));
        Ok(Estimator {
            scene,
            mode: opts.mode,
            max_distance: opts.max_distance,
            ro_exponents: if opts.mode == Mode::Ro {
                ro_exponents(world, opts.ro_exponent)
            } else {
                Vec::new()
            },
            direct,
            aov: AovShader::new(world, opts),
            stand_ins,
            compositing: scene.has_stand_ins() || world.plate().is_some(),
        })
    }

    /// The passes the estimator adds beside the beauty.
    pub fn aovs(&self) -> AovSet {
        self.aov
            .as_ref()
            .map_or(AovSet::EMPTY, |a| a.layout().set())
    }

    /// What adds the passes, when there are any.
    #[inline]
    pub(crate) fn aov_shader(&self) -> Option<&AovShader<'a>> {
        self.aov.as_ref()
    }

    /// A direct-illumination estimate at a hit split by BRDF lobe, its total bit-identical to
    /// [`Estimator::shade_drawn`]'s; returns (lobes, rays traced). Direct mode only (the
    /// options' validation refuses the lobe passes in the others).
    pub(crate) fn shade_lobes(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        drawn: Option<EnvSample>,
    ) -> (Lobes, u32) {
        self.direct
            .as_ref()
            .expect("lobe passes are validated to direct mode")
            .shade_terms::<Lobes>(sp, wo, s, drawn)
    }

    /// The scene the estimator shades.
    #[inline]
    pub fn scene(&self) -> &'a Scene {
        self.scene
    }

    /// The value a camera ray that hits nothing contributes (the visible environment in
    /// direct mode, 0 for the occlusion modes).
    #[inline]
    pub fn miss(&self, ray: &Ray) -> Rgb {
        let mut seen = [Rgb::ZERO];
        self.misses(&[ray.d], &mut seen);
        seen[0]
    }

    /// [`Self::miss`] along each of `dirs` (camera rays' directions) into `out`, the
    /// environment's lookups made as one SIMD batch: the same values.
    #[inline]
    pub fn misses(&self, dirs: &[Vec3], out: &mut [Rgb]) {
        match &self.direct {
            Some(d) if !self.compositing => d.backgrounds(dirs, out),
            _ => out.fill(Rgb::ZERO),
        }
    }

    /// Adds one camera sample that hit `sp` to `sum`, by the role of what it hit: a synthetic
    /// object's estimate ([`Estimator::shade`]) as a hit; a catcher's lit and unshadowed light
    /// to its catcher sums; a holdout nothing (a cut-out). Returns the rays traced. The
    /// beauty's sums only: the passes are added by the tile renderer ([`crate::render_passes`]).
    #[inline]
    pub fn add_hit(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        sum: &mut PixelSum,
    ) -> u32 {
        self.add_hit_with(None, sp, wo, s, None, sum)
    }

    /// [`Estimator::add_hit`] that also adds the sample's passes to its pixel's pass sums:
    /// the first hit's whatever its role, and the direct light split by lobe when asked
    /// (whose total is the value `shade` returns, bit for bit; 0 on catchers and holdouts,
    /// as the beauty's objects there are). `drawn`: the sample's environment draw when the
    /// caller made it ([`Estimator::shade_drawn`]).
    #[inline]
    pub(crate) fn add_hit_with(
        &self,
        passes: Option<(&AovShader, &mut [i128])>,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        drawn: Option<EnvSample>,
        sum: &mut PixelSum,
    ) -> u32 {
        let mut passes = passes;
        if let Some((a, px)) = &mut passes {
            a.add_first_hit(px, sp);
        }
        if let Some((lit, unshadowed)) = &self.stand_ins {
            match self.scene.role(sp.material) {
                Role::Catcher => return shade_catcher(lit, unshadowed, sp, wo, s, drawn, sum),
                Role::Holdout => return 0,
                Role::Visible => {}
            }
        }
        let (v, rays) = match passes {
            Some((a, px)) if a.splits() => {
                let (lobes, rays) = self.shade_lobes(sp, wo, s, drawn);
                a.add_lobes(px, &lobes);
                (lobes.total, rays)
            }
            _ => self.shade_drawn(sp, wo, s, drawn),
        };
        sum.add(v, true);
        rays
    }

    /// Adds a group of camera samples that hit (`hits[k]`: sample k's surface point and the
    /// direction toward the viewer; `None` for a sample that is not added here) to `sum` and
    /// their passes to `px`, exactly as [`Self::add_hit_with`] adds each one: `brdf` and `mis`
    /// without stand-ins shade the group together ([`Direct::shade_group`], the same values),
    /// everything else one sample at a time. `next[k]`: stream k's next 2D draw, made for the
    /// group at once (a lane the group does not shade draws it from its stream, as alone);
    /// `drawn`: the samples' environment draws, as for `add_hit_with`. Returns the rays
    /// traced.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn add_hits<const G: usize>(
        &self,
        shader: Option<&AovShader>,
        px: &mut [i128],
        hits: [Option<(&SurfacePoint, Vec3)>; G],
        s: &mut [SampleStream; G],
        next: &[Vec2; G],
        drawn: &[Option<EnvSample>; G],
        sum: &mut PixelSum,
    ) -> u64 {
        let group = self
            .direct
            .as_ref()
            .filter(|d| d.shades_groups() && self.stand_ins.is_none());
        let Some(d) = group else {
            let mut rays = 0;
            for (k, hit) in hits.iter().enumerate() {
                if let Some((sp, wo)) = hit {
                    let passes = shader.map(|a| (a, &mut *px));
                    rays += u64::from(self.add_hit_with(passes, sp, *wo, &mut s[k], drawn[k], sum));
                }
            }
            return rays;
        };
        if let Some(a) = shader {
            hits.iter()
                .flatten()
                .for_each(|(sp, _)| a.add_first_hit(px, sp));
        }
        match shader {
            Some(a) if a.splits() => {
                add_shaded::<Lobes, G>(d, hits, s, next, drawn, sum, |lobes| a.add_lobes(px, lobes))
            }
            _ => add_shaded::<Rgb, G>(d, hits, s, next, drawn, sum, |_| {}),
        }
    }

    /// Estimate at a hit; returns (value, rays traced).
    #[inline]
    pub fn shade(&self, sp: &SurfacePoint, wo: Vec3, s: &mut SampleStream) -> (Rgb, u32) {
        self.shade_drawn(sp, wo, s, None)
    }

    /// [`Self::shade`] with the sample's environment draw already made (`drawn`: the
    /// environment's `sample` of the numbers [`Self::env_draw_ahead`] names), or `None` to draw it here:
    /// the same value either way.
    #[inline]
    pub fn shade_drawn(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        drawn: Option<EnvSample>,
    ) -> (Rgb, u32) {
        match self.mode {
            Mode::Ao | Mode::Ro => self.occlusion(sp, wo, s),
            Mode::Direct => self
                .direct
                .as_ref()
                .expect("built in Estimator::new for direct mode")
                .shade(sp, wo, s, drawn),
        }
    }

    /// How many of a direct-lighting sample's draws (from where shading starts) come before
    /// its one environment draw, so that a caller can draw several samples' environment
    /// together ([`Self::sample_env_batch`]); `None` when the mode or strategy has no such
    /// draw.
    #[inline]
    pub fn env_draw_ahead(&self) -> Option<u32> {
        self.direct.as_ref()?.env_draw_ahead()
    }

    /// The environment draws of `u` into `out` ([`ibl_envmap::EnvMap::sample_batch`] of the render's
    /// sampler); leaves `out` alone outside direct mode.
    #[inline]
    pub fn sample_env_batch(&self, u: &[Vec2], out: &mut [EnvSample]) {
        if let Some(d) = &self.direct {
            d.env.sample_batch(u, out);
        }
    }

    /// Whether samples are estimated by one occlusion ray each ([`Estimator::occlusion_ray`]):
    /// the AO and RO modes, whose callers may then trace several samples' rays together.
    #[inline]
    pub fn is_occlusion(&self) -> bool {
        matches!(self.mode, Mode::Ao | Mode::Ro)
    }

    /// The occlusion ray of an AO or RO sample at `sp`: the estimate is 1 when nothing blocks
    /// it, 0 otherwise, and 0 without a ray (a direction into the geometric surface, which
    /// blocks it). Other modes have none. [`Estimator::shade`] is this ray traced. `next`:
    /// the stream's next 2D draw when the caller made it (for a group, all lanes at once;
    /// the stream then passes over it), else `None` and it is drawn here: the same ray.
    #[inline]
    pub fn occlusion_ray(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        next: Option<Vec2>,
    ) -> Option<Ray> {
        let mut next = next;
        let mut u = || match next.take() {
            Some(u) => {
                s.skip(1);
                u
            }
            None => s.next_2d(),
        };
        let d = match self.mode {
            Mode::Ao => self.ambient_occlusion_dir(sp, u()),
            Mode::Ro => self.reflection_occlusion_dir(sp, wo, u),
            Mode::Direct => return None,
        };
        if d.dot(sp.ng) <= 0.0 {
            return None;
        }
        let o = offset_origin(sp.p, sp.p_error, sp.ng, d);
        Some(Ray::new(o, d, self.max_distance))
    }

    /// [`Self::occlusion_ray`] of each of a group's first `n` samples that hit (`hits[k]`,
    /// seen along `wo[k]`), the first numbers `next[k]` drawn for the group at once. AO's rays
    /// are made in lanes, a step for all samples at a time (frames, cosine draws, world
    /// directions, origins: `ibl_core::lanes`, the same values); RO's one at a time (its
    /// rejection draws a varying count).
    pub fn occlusion_rays<const G: usize>(
        &self,
        hits: &[Option<SurfacePoint>; G],
        wo: &[Vec3; G],
        s: &mut [SampleStream; G],
        next: &[Vec2; G],
        n: u32,
    ) -> [Option<Ray>; G] {
        let mut rays = [None; G];
        if self.mode != Mode::Ao {
            for k in 0..n as usize {
                if let Some(sp) = &hits[k] {
                    rays[k] = self.occlusion_ray(sp, wo[k], &mut s[k], Some(next[k]));
                }
            }
            return rays;
        }
        // The same gather as `Direct::shade_group`'s, restated: one struct of these lanes
        // shared by both measured 5 % slower on the sphere scene (docs/speed.md).
        let at = |f: fn(&SurfacePoint) -> Vec3| {
            Vec3s::<G>::gather(|k| hits[k].as_ref().map_or(Vec3::Z, f))
        };
        let ng = at(|sp| sp.ng);
        let frames = Frames::from_normals(&at(|sp| sp.ns));
        let d = frames.to_world(&lanes::square_to_cosine_hemisphere(next));
        let o = lanes::offset_origins(&at(|sp| sp.p), &at(|sp| sp.p_error), &ng, &d);
        let side = d.dot(&ng);
        for k in (0..n as usize).filter(|&k| hits[k].is_some()) {
            s[k].skip(1);
            if side[k] > 0.0 {
                rays[k] = Some(Ray::new(o.lane(k), d.lane(k), self.max_distance));
            }
        }
        rays
    }

    /// AO and RO: V = 1 when nothing within `max_distance` blocks the sample's ray.
    #[inline]
    fn occlusion(&self, sp: &SurfacePoint, wo: Vec3, s: &mut SampleStream) -> (Rgb, u32) {
        match self.occlusion_ray(sp, wo, s, None) {
            Some(r) => (occlusion_value(Some(self.scene.occluded(&r))), 1),
            None => (occlusion_value(None), 0),
        }
    }

    /// AO(x) = (1/π)∫ V cos θ dω: with cosine-weighted directions the estimate is just V.
    fn ambient_occlusion_dir(&self, sp: &SurfacePoint, u: Vec2) -> Vec3 {
        let f = Frame::from_normal(sp.ns);
        f.to_world(warp::square_to_cosine_hemisphere(u))
    }

    /// RO(x) = ∫ V cosⁿ(R·ω) dω / ∫ cosⁿ(R·ω) dω over the upper hemisphere: drawing from the
    /// lobe restricted to the hemisphere (rejection, each attempt `u()`'s numbers) makes the
    /// estimate just V.
    fn reflection_occlusion_dir(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        mut u: impl FnMut() -> Vec2,
    ) -> Vec3 {
        let n = self.ro_exponents[sp.material as usize];
        let r = (2.0 * sp.ns.dot(wo) * sp.ns - wo).normalize();
        let f = Frame::from_normal(r);
        for _ in 0..MAX_LOBE_ATTEMPTS {
            let c = f.to_world(warp::square_to_phong_lobe(u(), n));
            if c.dot(sp.ns) > 0.0 {
                return c;
            }
        }
        r
    }
}

/// A group shaded together ([`Direct::shade_group`]) into `T`, each hit sample's total added
/// to `sum` and its terms handed to `passes`; returns the rays traced.
fn add_shaded<T: Terms, const G: usize>(
    d: &Direct,
    hits: [Option<(&SurfacePoint, Vec3)>; G],
    s: &mut [SampleStream; G],
    next: &[Vec2; G],
    drawn: &[Option<EnvSample>; G],
    sum: &mut PixelSum,
    mut passes: impl FnMut(&T),
) -> u64 {
    let shaded = d.shade_group::<T, G>(hits, s, next, drawn);
    let mut rays = 0;
    for (t, r) in (0..G).filter(|&k| hits[k].is_some()).map(|k| shaded[k]) {
        passes(&t);
        sum.add(t.total(), true);
        rays += u64::from(r);
    }
    rays
}

/// The exponent of each material's reflection-occlusion lobe: a Phong material's own, a
/// measured material's equivalent Phong exponent (the lobe of the same spread,
/// [`ibl_brdf::Brdf::phong_exponent`]: what a user expects a glossy table's RO to follow, as
/// a Phong material's does), `fallback` for diffuse materials and tables without a lobe.
fn ro_exponents(world: &World, fallback: f32) -> Vec<f32> {
    let materials = world.scene().materials();
    (0..materials.len() as MaterialId)
        .map(|id| match &materials[id as usize] {
            Material::Phong { exponent, .. } => *exponent,
            Material::Measured { .. } => world.brdf(id).phong_exponent().unwrap_or(fallback),
            Material::Diffuse { .. } => fallback,
        })
        .collect()
}

/// An AO or RO sample's estimate from what its occlusion ray found (`None`: the sample had no
/// ray, its direction pointing into the surface, which blocks it): V as a colour.
#[inline]
pub fn occlusion_value(blocked: Option<bool>) -> Rgb {
    Rgb::splat(f32::from(u8::from(blocked == Some(false))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibl_brdf::{Brdf, Tabulated};
    use ibl_core::{PixelSeeds, Vec4};
    use ibl_envmap::{EnvMap, Mapping, Transform};
    use ibl_scene::{Aov, Strategy};
    use std::sync::Arc;

    /// A group shaded together ([`Estimator::add_hits`]) adds exactly what its samples add
    /// one at a time ([`Estimator::add_hit_with`]): the same sums, passes and ray counts,
    /// bit for bit, for both strategies that shade groups, with and without the lobe
    /// passes, over diffuse, Phong and measured materials, a lat-long map (the batched
    /// lookups' fast path), a sun (BRDF draws that land in its cone) and a point light.
    #[test]
    fn a_group_adds_exactly_what_its_samples_add_alone() {
        let toml = "[camera]\nfrom = [0.0, 1.5, 4.0]\nto = [0.0, 0.4, 0.0]\nfov_y = 45.0\nwidth = 24\nheight = 16\n\
             [render]\nmode = \"direct\"\nspp = 8\n\
             [environment]\nconstant = [1.0, 1.0, 1.0]\n\
             [[light]]\ntype = \"sun\"\ndirection = [0.4, 1.0, 0.3]\nangular_radius = 8.0\nradiance = [30.0, 28.0, 25.0]\n\
             [[light]]\ntype = \"point\"\nposition = [1.0, 2.0, 1.0]\nintensity = [3.0, 3.0, 3.0]\n\
             [[object]]\nsphere = { center = [-0.7, 0.5, 0.0], radius = 0.5 }\nmaterial = { type = \"diffuse\", albedo = [0.7, 0.6, 0.5] }\n\
             [[object]]\nsphere = { center = [0.7, 0.5, 0.0], radius = 0.5 }\nmaterial = { type = \"phong\", kd = [0.3, 0.3, 0.3], ks = [0.5, 0.5, 0.5], exponent = 40.0 }\n\
             [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 8.0 }\nmaterial = { type = \"diffuse\", albedo = [0.5, 0.5, 0.5] }\n";
        let scene = ibl_scene::Scene::from_toml_str(toml, std::path::Path::new(".")).unwrap();
        // A bright, uneven 64×32 sky, so that draws and lookups land on many texels.
        let mut img = ibl_image::Image::new(64, 32).unwrap();
        for (k, p) in img.pixels.iter_mut().enumerate() {
            let (x, y) = ((k % 64) as f32, (k / 64) as f32);
            let sun = if (x - 20.0).abs() < 2.0 && (y - 8.0).abs() < 2.0 {
                50.0
            } else {
                0.0
            };
            *p = Vec4::new(0.2 + sun + x / 64.0, 0.3 + sun, 0.4 + y / 32.0, 1.0);
        }
        let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
        // The plane gets a measured table (a smooth glossy lobe about the mirror direction).
        let table = ibl_brdf::tabulated::InOutTable::from_fn([8, 8, 8, 4], |wi, wo| {
            let r = Vec3::new(-wo.x, -wo.y, wo.z);
            Rgb::splat(0.1 + 2.0 * wi.dot(r).max(0.0).powi(8))
        })
        .unwrap();
        let table = Tabulated::new(ibl_brdf::tabulated::Table::InOut(table));
        let (world, _) = crate::World::builder(scene)
            .environment(env)
            .brdf(2, Brdf::measured(Arc::new(table)))
            .build()
            .unwrap();
        let lobes = AovSet::from_list(&[Aov::Albedo, Aov::Diffuse, Aov::Specular]).unwrap();
        for strategy in [Strategy::Mis, Strategy::Brdf] {
            for aovs in [AovSet::EMPTY, lobes] {
                let opts = RenderOptions {
                    strategy,
                    aovs,
                    ..world.scene().settings.clone()
                };
                let est = Estimator::new(&world, &opts).unwrap();
                let shaded = group_against_alone(&est, opts.seed);
                assert!(shaded > 500, "{strategy:?}: only {shaded} shaded samples");
            }
        }
    }

    /// A group's AO and RO rays made together ([`Estimator::occlusion_rays`], AO's in lanes)
    /// are each sample's [`Estimator::occlusion_ray`], bit for bit, with the streams left at
    /// the same dimension: over spheres, a plane and a tilted triangle, grazing views
    /// included, and a partial group.
    #[test]
    fn a_groups_occlusion_rays_are_each_samples_own() {
        let toml = "[camera]\nfrom = [0.0, 0.6, 4.0]\nto = [0.0, 0.4, 0.0]\nfov_y = 60.0\nwidth = 20\nheight = 14\n\
             [render]\nmode = \"ao\"\nspp = 8\nro_exponent = 30\n\
             [[object]]\nsphere = { center = [-0.7, 0.5, 0.0], radius = 0.5 }\n\
             [[object]]\nsphere = { center = [0.8, 0.3, 0.4], radius = 0.3 }\n\
             [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.1, 1.0, 0.0], size = 8.0 }\n";
        let scene = ibl_scene::Scene::from_toml_str(toml, std::path::Path::new(".")).unwrap();
        let (world, _) = crate::World::builder(scene).build().unwrap();
        const G: usize = 8;
        let mut traced = 0;
        for mode in [Mode::Ao, Mode::Ro] {
            let opts = RenderOptions {
                mode,
                ..world.scene().settings.clone()
            };
            let est = Estimator::new(&world, &opts).unwrap();
            let (scene, cam) = (est.scene(), &world.scene().camera);
            for (x, y) in (0..cam.height).flat_map(|y| (0..cam.width).map(move |x| (x, y))) {
                let pixel = PixelSeeds::new(opts.seed, x, y);
                let n = if (x + y) % 3 == 0 { 5 } else { G as u32 };
                let mut s: [SampleStream; G] = std::array::from_fn(|k| pixel.stream(k as u32));
                let rays: [Ray; G] = std::array::from_fn(|k| cam.ray(x, y, s[k].next_2d()));
                let hit: [Option<SurfacePoint>; G] =
                    std::array::from_fn(|k| scene.intersect(&rays[k]));
                let wo: [Vec3; G] = std::array::from_fn(|k| -rays[k].d);
                let mut alone = s.clone();
                let next = pixel.lanes_2d::<G>(0, 1);
                let group = est.occlusion_rays(&hit, &wo, &mut s, &next, n);
                for k in 0..G {
                    let own = match &hit[k] {
                        Some(sp) if k < n as usize => {
                            est.occlusion_ray(sp, wo[k], &mut alone[k], None)
                        }
                        _ => None,
                    };
                    assert_eq!(group[k], own, "{mode:?}, pixel ({x}, {y}), lane {k}");
                    assert_eq!(s[k].dimension(), alone[k].dimension());
                    traced += usize::from(own.is_some());
                }
            }
        }
        assert!(traced > 1500, "only {traced} rays");
    }

    /// Shades every pixel's first 8 samples as one group and one at a time; asserts that
    /// both add the same; returns how many samples hit.
    fn group_against_alone(est: &Estimator, seed: u64) -> usize {
        const G: usize = 8;
        let scene = est.scene();
        let cam = &scene.camera;
        let shader = est.aov_shader();
        let stride = shader.map_or(0, |a| a.layout().stride());
        let mut shaded = 0;
        for (x, y) in (0..cam.height).flat_map(|y| (0..cam.width).map(move |x| (x, y))) {
            let pixel = PixelSeeds::new(seed, x, y);
            let mut s: [SampleStream; G] = std::array::from_fn(|k| pixel.stream(k as u32));
            let rays: [Ray; G] = std::array::from_fn(|k| cam.ray(x, y, s[k].next_2d()));
            let hit: [Option<SurfacePoint>; G] = std::array::from_fn(|k| scene.intersect(&rays[k]));
            let mut alone = s.clone();
            // The draws as the tile renderer makes them: a dimension for all lanes at once,
            // the environment's as one batch.
            let next = pixel.lanes_2d::<G>(0, 1);
            let drawn = crate::tiles::env_draws(est, &hit, &pixel, 0, 1, G as u32);
            let (mut sum_g, mut sum_a) = (PixelSum::default(), PixelSum::default());
            let (mut px_g, mut px_a) = (vec![0i128; stride], vec![0i128; stride]);
            let hits = std::array::from_fn(|k| hit[k].as_ref().map(|sp| (sp, -rays[k].d)));
            let rays_g = est.add_hits(shader, &mut px_g, hits, &mut s, &next, &drawn, &mut sum_g);
            let mut rays_a = 0;
            for k in 0..G {
                if let Some(sp) = &hit[k] {
                    let passes = shader.map(|a| (a, &mut px_a[..]));
                    let r =
                        est.add_hit_with(passes, sp, -rays[k].d, &mut alone[k], None, &mut sum_a);
                    rays_a += u64::from(r);
                    shaded += 1;
                }
            }
            assert_eq!(sum_g, sum_a, "pixel ({x}, {y})");
            assert_eq!(px_g, px_a, "pixel ({x}, {y}): passes");
            assert_eq!(rays_g, rays_a, "pixel ({x}, {y}): rays");
            assert!(
                (0..G).all(|k| s[k].dimension() == alone[k].dimension()),
                "pixel ({x}, {y}): the streams must end where they end alone"
            );
        }
        shaded
    }
}
