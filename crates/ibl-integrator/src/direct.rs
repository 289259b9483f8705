//! Direct illumination: Lo = ∫ Lin · fr · V · cos θ dω from the environment, plus the analytic
//! lights, with four interchangeable strategies for the environment term.
//!
//! All four are unbiased estimators of the same integral (the tests check that they agree):
//! - `brdf`: ωi from the BRDF's sampler (the classic);
//! - `env`: ωi from the environment's sampler;
//! - `mis`: one of each, weighted by the power heuristic (Veach);
//! - `product`: resampled importance sampling (Talbot et al. 2005) of the unshadowed product
//!   Le·fr·cos from candidates drawn from both samplers, weighted by the balance heuristic over
//!   the candidate mixture, so that one shadow ray serves the best of several directions. The
//!   BRDF candidates keep it robust where the lobe is sharper than the map's texels, the
//!   environment candidates where the light is smaller than the lobe.

use crate::lighting::{AnalyticLight, Lighting};
use crate::materials::Materials;
use ibl_brdf::{Brdf, BrdfSample};
use ibl_core::lanes::{self, Frames, Vec3s};
use ibl_core::ray::offset_origin;
use ibl_core::{Frame, Ray, Rgb, SampleStream, Vec2, Vec3, luminance};
use ibl_envmap::{EnvMap, EnvSample};
use ibl_scene::{RisCandidates, Scene, Strategy, SurfacePoint};
use std::borrow::Cow;

/// The direct-illumination estimator's state for one render. Its shadow rays are tested
/// against all the scene's geometry, or with `STAND_INS` against the shadow catchers and
/// holdouts alone: the light a catcher would receive without the synthetic objects (the
/// denominator of its shadow, [`crate::catcher`]). A type parameter rather than a field, so
/// that the usual estimator carries no test of it per ray.
#[derive(Clone, Copy)]
pub(crate) struct Direct<'a, const STAND_INS: bool = false> {
    pub scene: &'a Scene,
    pub lighting: &'a Lighting,
    /// The environment with the sampler this render uses (plain or compensated).
    pub env: &'a EnvMap,
    pub materials: &'a Materials,
    pub strategy: Strategy,
    pub ris: RisCandidates,
}

/// What a direct estimate is summed into: the beauty alone ([`Rgb`]: the terms, nothing
/// else, so its path is what it was before passes existed), or the beauty with its split by
/// BRDF lobe (`aov::Lobes`), which needs each term's direction and BRDF. Every technique's
/// result is one term: one light direction.
pub(crate) trait Terms: Copy + std::ops::AddAssign {
    /// No light.
    const ZERO: Self;
    /// The term `c` of light arriving from local direction `wi()` at a point of `brdf`
    /// seen from `wo` (`wi` is only evaluated by the split).
    fn term(c: Rgb, brdf: &Brdf, wo: Vec3, wi: impl FnOnce() -> Vec3) -> Self;
    /// The beauty's value: all the terms.
    fn total(&self) -> Rgb;
}

impl Terms for Rgb {
    const ZERO: Rgb = Rgb::ZERO;

    #[inline(always)]
    fn term(c: Rgb, _: &Brdf, _: Vec3, _: impl FnOnce() -> Vec3) -> Rgb {
        c
    }

    #[inline(always)]
    fn total(&self) -> Rgb {
        *self
    }
}

/// Power heuristic (β = 2) weight of a technique with density `a` against one with `b`.
#[inline]
fn power(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

/// Where the environment's shadow rays from one surface point start: they all leave on the
/// side `ng` points to (`visible` traces no other), and `offset_origin` depends on the
/// direction only through that side, so one origin serves every such ray of the point.
#[derive(Clone, Copy)]
struct ShadowOrigin {
    /// `offset_origin(p, p_error, ng, ng)`: the same bits as for any `dir` with `dir·ng > 0`.
    o: Vec3,
    /// The point's (two-sided, viewer-facing) geometric normal.
    ng: Vec3,
}

impl ShadowOrigin {
    #[inline]
    fn new(sp: &SurfacePoint) -> Self {
        ShadowOrigin {
            o: offset_origin(sp.p, sp.p_error, sp.ng, sp.ng),
            ng: sp.ng,
        }
    }
}

/// A BRDF draw and its world direction.
struct BrdfDraw {
    bs: BrdfSample,
    /// `bs.wi` in world space.
    dir: Vec3,
}

/// The environment draw of the stream's next dimension: `drawn` when the caller made it from
/// a clone of the stream (the dimension is then only passed over), else drawn here.
#[inline]
fn draw_env(env: &EnvMap, s: &mut SampleStream, drawn: Option<EnvSample>) -> EnvSample {
    match drawn {
        Some(e) => {
            s.skip(1);
            e
        }
        None => env.sample(s.next_2d()),
    }
}

impl<'a> Direct<'a> {
    /// The same estimator with its shadow rays tested against the stand-ins alone.
    pub fn against_stand_ins(self) -> Direct<'a, true> {
        Direct {
            scene: self.scene,
            lighting: self.lighting,
            env: self.env,
            materials: self.materials,
            strategy: self.strategy,
            ris: self.ris,
        }
    }
}

impl<'a, const STAND_INS: bool> Direct<'a, STAND_INS> {
    /// Whether the environment is visible from `from` along world `d`.
    // Always inlined, as `brdf_contribution` and `suns_hit`: the group's phases had left
    // these small functions out of line (sphere scene 0.973–0.978: docs/speed.md).
    #[inline(always)]
    fn visible(&self, from: &ShadowOrigin, d: Vec3, rays: &mut u32) -> bool {
        if d.dot(from.ng) <= 0.0 {
            return false;
        }
        *rays += 1;
        !self.occluded(&Ray::new(from.o, d, f32::INFINITY))
    }

    /// Whether the geometry the shadow rays are tested against blocks `ray`.
    #[inline(always)]
    fn occluded(&self, ray: &Ray) -> bool {
        if STAND_INS {
            self.scene.occluded_by_stand_ins(ray)
        } else {
            self.scene.occluded(ray)
        }
    }

    /// The radiance camera rays that miss the scene see, along each of `dirs` into `out`,
    /// as one SIMD batch ([`EnvMap::eval_batch`]: the values of `eval`).
    #[inline]
    pub fn backgrounds(&self, dirs: &[Vec3], out: &mut [Rgb]) {
        if self.lighting.hide_env {
            out.fill(Rgb::ZERO);
        } else {
            self.env.eval_batch(dirs, out);
        }
    }

    /// How many of a stream's draws (as it stands when `shade` starts) come before the
    /// strategy's one environment draw, for a caller that draws several samples'
    /// environment at once ([`EnvMap::sample_batch`]) and hands each its draw
    /// ([`Self::shade`]'s `drawn`); `None` for strategies without exactly one environment
    /// draw.
    #[inline]
    pub fn env_draw_ahead(&self) -> Option<u32> {
        match self.strategy {
            Strategy::Env => Some(0),
            Strategy::Mis => Some(1), // after the BRDF draw's
            Strategy::Brdf | Strategy::Product => None,
        }
    }

    /// One estimate of Lo toward `wo` at `sp`; returns (radiance, shadow rays traced).
    /// `drawn` is the environment draw of the numbers [`Self::env_draw_ahead`] names when the
    /// caller has made it (`env.sample(u)`, bit for bit), else `None` and it is drawn here.
    pub fn shade(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        drawn: Option<EnvSample>,
    ) -> (Rgb, u32) {
        self.shade_terms::<Rgb>(sp, wo, s, drawn)
    }

    /// [`Direct::shade`] summed into `T`: the same draws, rays and additions whatever `T`.
    pub fn shade_terms<T: Terms>(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        s: &mut SampleStream,
        drawn: Option<EnvSample>,
    ) -> (T, u32) {
        let brdf = self.materials.brdf(self.scene, sp.material, sp.uv);
        let brdf: &Brdf = &brdf;
        let frame = Frame::from_normal(sp.ns);
        let wo_l = frame.to_local(wo);
        let mut rays = 0;
        if wo_l.z <= 0.0 {
            // The interpolated normal faces away from the viewer: nothing is reflected.
            return (T::ZERO, 0);
        }
        let from = &ShadowOrigin::new(sp);
        let mut lo: T = match self.strategy {
            Strategy::Brdf => {
                self.sample_brdf(from, &frame, brdf, wo_l, s.next_2d(), false, &mut rays)
            }
            Strategy::Env => {
                let e = draw_env(self.env, s, drawn);
                self.sample_env(from, &frame, brdf, wo_l, e, false, &mut rays)
            }
            Strategy::Mis => {
                let ub = s.next_2d();
                // The environment draw first: it is a chain of dependent table and texel
                // loads, which the CPU then overlaps with the BRDF technique's independent
                // work instead of waiting for it at the end (measured: docs/speed.md).
                let e = draw_env(self.env, s, drawn);
                let mut both: T = self.sample_brdf(from, &frame, brdf, wo_l, ub, true, &mut rays);
                both += self.sample_env(from, &frame, brdf, wo_l, e, true, &mut rays);
                both
            }
            Strategy::Product => self.sample_product(from, &frame, brdf, wo_l, s, &mut rays),
        };
        self.add_analytic_lights(&mut lo, sp, &frame, brdf, wo_l, s, &mut rays);
        (lo, rays)
    }

    /// Whether [`Self::shade_group`] takes this strategy: those with a BRDF draw whose
    /// direction the environment is looked up along (`brdf`, `mis`).
    pub fn shades_groups(&self) -> bool {
        matches!(self.strategy, Strategy::Brdf | Strategy::Mis)
    }

    /// [`Self::shade_terms`] for a group of camera samples, in phases across the group:
    /// every sample's BRDF draw; a prefetch of what the draws' environment lookups will read;
    /// the draws' shadow rays; then the environment along all the visible draws as one SIMD
    /// batch ([`EnvMap::eval_pdf_batch`] for `mis`,
    /// [`EnvMap::eval_batch`] for `brdf`: each lookup is a chain of dependent loads, and side
    /// by side in lanes they overlap, as the environment draws do: docs/speed.md); then each
    /// sample's terms. Every sample takes the same draws, rays and additions as alone, so
    /// each result is bit for bit `shade_terms`'s. `hits[k]`: sample k's surface point and
    /// the direction toward the viewer, `None` for a sample not shaded here (its result is
    /// no light and no rays); `next[k]`: stream k's next 2D draw, made for the group at once
    /// (the BRDF draw's numbers; the stream passes over them); `drawn[k]` as for
    /// `shade_terms`. Strategies [`Self::shades_groups`] only.
    pub fn shade_group<T: Terms, const G: usize>(
        &self,
        hits: [Option<(&SurfacePoint, Vec3)>; G],
        s: &mut [SampleStream; G],
        next: &[Vec2; G],
        drawn: &[Option<EnvSample>; G],
    ) -> [(T, u32); G] {
        assert!(self.shades_groups(), "{:?} is shaded alone", self.strategy);
        let mis = self.strategy == Strategy::Mis;
        let mut out = [(T::ZERO, 0u32); G];
        // The group's geometry in lanes, a step for all samples at a time (SIMD: the same
        // values as one at a time, `ibl_core::lanes`): frames, the viewer in them, the
        // shadow rays' origins, and the cosine-weighted draws diffuse BRDFs take. The lanes'
        // state stays in arrays to the end: assembled into per-sample structs, its copies
        // cost more than the arithmetic saved (failed store forwards; docs/speed.md).
        let at = |f: fn(&SurfacePoint) -> Vec3| {
            Vec3s::<G>::gather(|k| hits[k].map_or(Vec3::Z, |(sp, _)| f(sp)))
        };
        let ng = at(|sp| sp.ng);
        let frames = Frames::from_normals(&at(|sp| sp.ns));
        let wo = frames.to_local(&Vec3s::gather(|k| hits[k].map_or(Vec3::Z, |(_, wo)| wo)));
        let origins = lanes::offset_origins(&at(|sp| sp.p), &at(|sp| sp.p_error), &ng, &ng);
        let cosine = lanes::square_to_cosine_hemisphere(next);
        let from = |k: usize| ShadowOrigin {
            o: origins.lane(k),
            ng: ng.lane(k),
        };
        // Per sample: its BRDF (None: not shaded), mis's environment draw, the BRDF draw.
        let mut brdfs: [Option<Cow<'a, Brdf>>; G] = std::array::from_fn(|_| None);
        let mut env = [EnvSample::NONE; G];
        let (mut wi, mut weight, mut pdf) = (Vec3s::<G>::ZERO, [Rgb::ZERO; G], [0.0f32; G]);
        let mut drew = [false; G];
        for k in 0..G {
            let Some((sp, _)) = hits[k] else { continue };
            let wo = wo.lane(k);
            if wo.z <= 0.0 {
                continue; // facing away: nothing reflected, nothing drawn (as `shade_terms`)
            }
            let brdf = self.materials.brdf(self.scene, sp.material, sp.uv);
            s[k].skip(1);
            // mis: the environment technique's draw, in the stream's order.
            if mis {
                env[k] = draw_env(self.env, &mut s[k], drawn[k]);
            }
            let bs = match &*brdf {
                Brdf::Diffuse(d) => d.sample_drawn(wo, cosine.lane(k)),
                b => b.sample(wo, next[k]),
            };
            if let Some(bs) = bs {
                (wi.x[k], wi.y[k], wi.z[k]) = (bs.wi.x, bs.wi.y, bs.wi.z);
                (weight[k], pdf[k], drew[k]) = (bs.weight, bs.pdf, true);
            }
            brdfs[k] = Some(brdf);
        }
        // The draws' world directions, in lanes; packed, with the samples they belong to.
        let world = frames.to_world(&wi);
        let (mut dirs, mut owner, mut m) = ([Vec3::ZERO; G], [0usize; G], 0);
        for k in (0..G).filter(|&k| drew[k]) {
            (dirs[m], owner[m]) = (world.lane(k), k);
            m += 1;
        }
        // The lookups' texels (and densities) are fetched while the shadow rays are traced:
        // over a mesh the rays take long enough to hide the misses (measured: docs/speed.md).
        self.env.prefetch_lookups(&dirs[..m], mis);
        let n_drawn = m;
        m = 0;
        for j in 0..n_drawn {
            let k = owner[j];
            if self.visible(&from(k), dirs[j], &mut out[k].1) {
                (dirs[m], owner[m]) = (dirs[j], k);
                m += 1;
            }
        }
        // The environment along the visible draws: radiance and, for mis, density.
        let looked = self.lookups::<G>(&dirs[..m], mis);
        let mut along = [None; G];
        (0..m).for_each(|j| along[owner[j]] = Some(looked[j]));
        for k in 0..G {
            let (Some(brdf), Some((sp, _))) = (&brdfs[k], hits[k]) else {
                continue;
            };
            let brdf: &Brdf = brdf;
            let (wo, frame, from) = (wo.lane(k), frames.lane(k), from(k));
            let rays = &mut out[k].1;
            let mut lo: T = match along[k] {
                Some(looked) => {
                    let lit = BrdfDraw {
                        bs: BrdfSample {
                            wi: wi.lane(k),
                            weight: weight[k],
                            pdf: pdf[k],
                        },
                        dir: world.lane(k),
                    };
                    T::term(self.brdf_contribution(&lit, looked, mis), brdf, wo, || {
                        lit.bs.wi
                    })
                }
                None => T::ZERO,
            };
            if mis {
                lo += self.sample_env(&from, &frame, brdf, wo, env[k], true, rays);
            }
            self.add_analytic_lights(&mut lo, sp, &frame, brdf, wo, &mut s[k], rays);
            out[k].0 = lo;
        }
        out
    }

    /// Adds the analytic lights' terms to `lo`, one shadow ray each, in the lights' order
    /// (each added in turn: the same sums as before the group path). Suns draw a direction
    /// in their cone from the dimensions after the strategy's, so scenes without suns draw
    /// exactly what they drew before.
    #[allow(clippy::too_many_arguments)]
    fn add_analytic_lights<T: Terms>(
        &self,
        lo: &mut T,
        sp: &SurfacePoint,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        s: &mut SampleStream,
        rays: &mut u32,
    ) {
        for light in &self.lighting.lights {
            let u = match light {
                AnalyticLight::Sun(_) => s.next_2d(),
                _ => Vec2::ZERO,
            };
            *lo += self.analytic(sp, f, brdf, wo, light, u, rays);
        }
    }

    /// The BRDF-sampling estimator with the BRDF draw from `u` (MIS-weighted against
    /// environment sampling when `mis`).
    #[allow(clippy::too_many_arguments)]
    fn sample_brdf<T: Terms>(
        &self,
        from: &ShadowOrigin,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        u: Vec2,
        mis: bool,
        rays: &mut u32,
    ) -> T {
        let Some(lit) = self.brdf_dir(f, brdf, wo, u) else {
            return T::ZERO;
        };
        if !self.visible(from, lit.dir, rays) {
            return T::ZERO;
        }
        let env = if mis {
            self.env.eval_pdf(lit.dir)
        } else {
            (self.env.eval(lit.dir), 0.0)
        };
        T::term(self.brdf_contribution(&lit, env, mis), brdf, wo, || {
            lit.bs.wi
        })
    }

    /// The BRDF draw from `u` and its world direction (`None`: no draw).
    #[inline]
    fn brdf_dir(&self, f: &Frame, brdf: &Brdf, wo: Vec3, u: Vec2) -> Option<BrdfDraw> {
        let bs = brdf.sample(wo, u)?;
        Some(BrdfDraw {
            bs,
            dir: f.to_world(bs.wi),
        })
    }

    /// The contribution of a visible BRDF draw, given the environment's radiance and (for
    /// `mis`, MIS-weighted against environment sampling) its sampling density along it:
    /// `env.eval_pdf(lit.dir)`, or `(env.eval(lit.dir), _)` without `mis`.
    #[inline(always)]
    fn brdf_contribution(&self, lit: &BrdfDraw, (le, pe): (Rgb, f32), mis: bool) -> Rgb {
        if mis {
            le * lit.bs.weight * power(lit.bs.pdf, pe) + self.suns_hit(lit)
        } else {
            le * lit.bs.weight + self.suns_hit(lit)
        }
    }

    /// The environment along `dirs` (at most `G`) as one SIMD batch: radiance and, for
    /// `mis`, sampling density (0 without).
    fn lookups<const G: usize>(&self, dirs: &[Vec3], mis: bool) -> [(Rgb, f32); G] {
        let m = dirs.len();
        let mut looked = [(Rgb::ZERO, 0.0f32); G];
        if mis {
            self.env.eval_pdf_batch(dirs, &mut looked[..m]);
        } else {
            let mut le = [Rgb::ZERO; G];
            self.env.eval_batch(dirs, &mut le[..m]);
            (0..m).for_each(|j| looked[j].0 = le[j]);
        }
        looked
    }

    /// What a visible BRDF draw gets from the suns whose cones it lands in (MIS against the
    /// suns' own cone sampling, in `analytic`).
    #[inline(always)]
    fn suns_hit(&self, lit: &BrdfDraw) -> Rgb {
        self.lighting.suns_hit(lit.dir, lit.bs.pdf) * lit.bs.weight
    }

    /// The environment-sampling estimator of the environment draw `e` (MIS-weighted against
    /// BRDF sampling when `mis`).
    #[allow(clippy::too_many_arguments)]
    fn sample_env<T: Terms>(
        &self,
        from: &ShadowOrigin,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        e: EnvSample,
        mis: bool,
        rays: &mut u32,
    ) -> T {
        if !(e.pdf > 0.0) {
            return T::ZERO;
        }
        let wi = f.to_local(e.dir);
        if wi.z <= 0.0 {
            return T::ZERO;
        }
        let (fr, pb) = if mis {
            brdf.eval_pdf(wi, wo)
        } else {
            (brdf.eval(wi, wo), 0.0)
        };
        if fr == Rgb::ZERO || e.radiance == Rgb::ZERO || !self.visible(from, e.dir, rays) {
            return T::ZERO;
        }
        let w = if mis { power(e.pdf, pb) } else { 1.0 };
        T::term(e.radiance * fr * (wi.z * w / e.pdf), brdf, wo, || wi)
    }

    /// Resampled importance sampling of Le·fr·cos with candidates from both samplers.
    fn sample_product<T: Terms>(
        &self,
        from: &ShadowOrigin,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        s: &mut SampleStream,
        rays: &mut u32,
    ) -> T {
        let env = &self.env;
        let (me, mb) = (self.ris.env, self.ris.brdf.max(1));
        let m = (me + mb) as f32;
        // q(x) = (M_e p_e(x) + M_b p_b(x)) / M: the candidate mixture's density.
        let q = |pe: f32, pb: f32| (me as f32 * pe + mb as f32 * pb) / m;
        let mut total = 0.0f32;
        let mut chosen: Option<(Vec3, Rgb, f32)> = None; // (world dir, unshadowed contribution, target)
        let u_select = s.next_1d();
        // Weighted reservoir over the candidates with one uniform number: candidate k replaces
        // the choice with probability w_k / Σ_{j≤k} w_j, tested by rescaling u as it goes.
        let mut u = u_select;
        let mut consider = |dir: Vec3,
                            contrib: Rgb,
                            weight: f32,
                            total: &mut f32,
                            chosen: &mut Option<(Vec3, Rgb, f32)>| {
            if !(weight > 0.0) || !weight.is_finite() {
                return;
            }
            *total += weight;
            let p = weight / *total;
            if u < p {
                *chosen = Some((dir, contrib, luminance(contrib)));
                u /= p;
            } else {
                u = (u - p) / (1.0 - p);
            }
            u = u.min(ibl_core::ONE_MINUS_EPSILON);
        };
        // Environment candidates drawn a few at a time, as one batch, before any is weighed:
        // each draw is a chain of dependent table and texel loads, and independent draws side
        // by side overlap (measured: docs/speed.md). Same draws in the same order.
        const AHEAD: usize = 4;
        let mut drawn = 0;
        while drawn < me {
            let n = (me - drawn).min(AHEAD as u32) as usize;
            let us: [Vec2; AHEAD] =
                std::array::from_fn(|k| if k < n { s.next_2d() } else { Vec2::ZERO });
            let mut draws = [EnvSample::NONE; AHEAD];
            env.sample_batch(&us[..n], &mut draws[..n]);
            drawn += n as u32;
            for &e in &draws[..n] {
                if !(e.pdf > 0.0) {
                    continue;
                }
                let wi = f.to_local(e.dir);
                if wi.z <= 0.0 {
                    continue;
                }
                let (fr, pb) = brdf.eval_pdf(wi, wo);
                let contrib = e.radiance * fr * wi.z;
                let target = luminance(contrib);
                consider(
                    e.dir,
                    contrib,
                    target / q(e.pdf, pb),
                    &mut total,
                    &mut chosen,
                );
            }
        }
        for _ in 0..mb {
            let Some(bs) = brdf.sample(wo, s.next_2d()) else {
                continue;
            };
            let dir = f.to_world(bs.wi);
            let (le, pe) = env.eval_pdf(dir);
            let contrib = le * bs.weight * bs.pdf;
            let target = luminance(contrib);
            consider(
                dir,
                contrib,
                target / q(pe, bs.pdf),
                &mut total,
                &mut chosen,
            );
        }
        let Some((dir, contrib, target)) = chosen else {
            return T::ZERO;
        };
        if !self.visible(from, dir, rays) {
            return T::ZERO;
        }
        // f(y)/p̂(y) · (1/M) Σ w_i
        T::term(contrib * (total / (m * target)), brdf, wo, || {
            f.to_local(dir)
        })
    }

    /// One shadow ray to an analytic light (`u` places it in a sun's cone).
    #[allow(clippy::too_many_arguments)]
    fn analytic<T: Terms>(
        &self,
        sp: &SurfacePoint,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        light: &AnalyticLight,
        u: Vec2,
        rays: &mut u32,
    ) -> T {
        // The shadow ray: its direction and extent, and the light's contribution along it.
        let (ray, e) = match *light {
            AnalyticLight::Sun(sun) => return self.sun(sp, f, brdf, wo, &sun, u, rays),
            AnalyticLight::Point {
                position,
                intensity,
            } => {
                let d = position - sp.p;
                let dist2 = d.length_squared();
                if !(dist2 > 0.0) {
                    return T::ZERO;
                }
                // The ray runs from the offset origin to the light itself (a point in free
                // space, so no offset at that end): direction and tmax are both measured from
                // the origin the ray really starts at, so it ends exactly at the light.
                let o = offset_origin(sp.p, sp.p_error, sp.ng, d);
                let to_light = position - o;
                let dist = to_light.length();
                (Ray::new(o, to_light / dist, dist), intensity / dist2)
            }
            AnalyticLight::Directional {
                direction,
                irradiance,
            } => {
                let o = offset_origin(sp.p, sp.p_error, sp.ng, direction);
                (Ray::new(o, direction, f32::INFINITY), irradiance)
            }
        };
        let wi = f.to_local(ray.d);
        if wi.z <= 0.0 || ray.d.dot(sp.ng) <= 0.0 {
            return T::ZERO;
        }
        let fr = brdf.eval(wi, wo);
        if fr == Rgb::ZERO {
            return T::ZERO;
        }
        *rays += 1;
        if self.occluded(&ray) {
            return T::ZERO;
        }
        T::term(fr * e * wi.z, brdf, wo, || wi)
    }

    /// A sun sampled uniformly over its cone, weighted by the power heuristic against the
    /// BRDF sample of `brdf` and `mis` (which counts suns, `sample_brdf`); alone (weight 1)
    /// under `env` and `product`, whose BRDF draws do not count them.
    #[allow(clippy::too_many_arguments)]
    fn sun<T: Terms>(
        &self,
        sp: &SurfacePoint,
        f: &Frame,
        brdf: &Brdf,
        wo: Vec3,
        sun: &crate::lighting::Sun,
        u: Vec2,
        rays: &mut u32,
    ) -> T {
        let dir = sun.sample(u);
        let p = sun.pdf(dir);
        let wi = f.to_local(dir);
        if !(p > 0.0) || wi.z <= 0.0 {
            return T::ZERO;
        }
        let (fr, pb) = brdf.eval_pdf(wi, wo);
        if fr == Rgb::ZERO || !self.visible(&ShadowOrigin::new(sp), dir, rays) {
            return T::ZERO;
        }
        let w = match self.strategy {
            Strategy::Brdf | Strategy::Mis => power(p, pb),
            Strategy::Env | Strategy::Product => 1.0,
        };
        T::term(sun.radiance * fr * (wi.z * w / p), brdf, wo, || wi)
    }
}
