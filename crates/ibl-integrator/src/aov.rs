//! Passes (AOVs) computed from the beauty's own camera samples: each camera sample adds its
//! first hit's albedo, normal, depth and position, and its direct light split by BRDF lobe,
//! to exact per-pixel sums beside the beauty's ([`crate::PixelSum`]), quantized the same way,
//! so that passes, like the beauty, do not depend on threads, passes, crops or shards.
//!
//! A camera sample that misses adds nothing (0) to every pass: a pass is the mean over all of
//! the pixel's samples, coverage-weighted at edges exactly as the beauty's RGB is, and divided
//! by the beauty's A it gives the mean over the hits. Definitions: docs/passes.md.

use crate::World;
use crate::accumulator::{mean, quantize};
use crate::direct::Terms;
use ibl_brdf::{Brdf, Phong};
use ibl_core::{INV_PI, Rgb, Vec3};
use ibl_scene::{Aov, AovSet, Material, MaterialId, RenderOptions, Scene, SurfacePoint};
use std::ops::AddAssign;

/// Where each pass's channels lie among a pixel's pass sums: the canonical order of
/// [`Aov::ALL`], each pass's channels side by side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layout {
    set: AovSet,
    /// By `Aov as usize`: the pass's first channel, if the set holds it.
    offset: [Option<u8>; Aov::ALL.len()],
    /// Channels per pixel.
    stride: usize,
}

impl Layout {
    pub fn new(set: AovSet) -> Layout {
        let mut offset = [None; Aov::ALL.len()];
        let mut stride = 0;
        for a in set.iter().filter(|a| a.is_summed()) {
            offset[a as usize] = Some(stride as u8);
            stride += a.channels().1.len();
        }
        Layout {
            set,
            offset,
            stride,
        }
    }

    pub fn set(&self) -> AovSet {
        self.set
    }

    /// Channels per pixel (0 for no passes).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Adds one sample's value of `aov` to a pixel's sums, if the set holds it.
    #[inline]
    fn add<const N: usize>(&self, px: &mut [i128], aov: Aov, v: [f32; N]) {
        if let Some(o) = self.offset[aov as usize] {
            for (s, v) in px[o as usize..o as usize + N].iter_mut().zip(v) {
                *s += i128::from(quantize(v));
            }
        }
    }
}

/// The exact pass sums of every pixel of an [`crate::Accumulators`]: `stride` integers per
/// pixel, in the pixel order of its `PixelSum`s (tile by tile).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct AovSums {
    pub layout: Layout,
    pub sums: Vec<i128>,
}

impl AovSums {
    /// Zero sums of `set` for `pixels` pixels; an error rather than an abort when the memory
    /// cannot be had.
    pub fn new(set: AovSet, pixels: usize) -> anyhow::Result<AovSums> {
        let layout = Layout::new(set);
        let n = pixels
            .checked_mul(layout.stride)
            .ok_or_else(|| anyhow::anyhow!("too many pixels for passes {set}"))?;
        let mut sums = Vec::new();
        if sums.try_reserve_exact(n).is_err() {
            anyhow::bail!(
                "cannot allocate the sums of passes {set} ({} MiB)",
                (n * size_of::<i128>()) >> 20
            );
        }
        sums.resize(n, 0);
        Ok(AovSums { layout, sums })
    }

    /// The sums of pixel `i` (storage order).
    pub fn pixel(&self, i: usize) -> &[i128] {
        let s = self.layout.stride;
        &self.sums[i * s..(i + 1) * s]
    }

    /// The sums of pixel `i` (storage order), mutable.
    pub fn pixel_mut(&mut self, i: usize) -> &mut [i128] {
        let s = self.layout.stride;
        &mut self.sums[i * s..(i + 1) * s]
    }
}

/// One finished pass: per channel (as [`Aov::channels`] names them), the pixels' means,
/// row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct AovPlanes {
    /// The pass.
    pub aov: Aov,
    /// One plane per channel, `width × height` values each.
    pub planes: Vec<Vec<f32>>,
}

impl AovPlanes {
    /// The planes of every summed pass of `sums` over `spp` samples (all but `shadow`, which
    /// the catcher sums give): `order` lists storage indices in row-major pixel order.
    pub(crate) fn finish(
        sums: &AovSums,
        order: impl Iterator<Item = usize> + Clone,
        spp: u32,
    ) -> Vec<AovPlanes> {
        let layout = &sums.layout;
        layout
            .set
            .iter()
            .filter(|a| a.is_summed())
            .map(|aov| {
                let o = layout.offset[aov as usize].expect("the set holds it") as usize;
                let planes = (0..aov.channels().1.len())
                    .map(|c| {
                        order
                            .clone()
                            .map(|i| mean(sums.pixel(i)[o + c], spp))
                            .collect()
                    })
                    .collect();
                AovPlanes { aov, planes }
            })
            .collect()
    }
}

/// A direct estimate split by BRDF lobe, beside its total: the [`Terms`] the direct
/// estimator sums when the `diffuse` or `specular` pass is asked. The total is summed term by
/// term exactly as the beauty alone is, so the beauty does not change when passes are asked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Lobes {
    pub total: Rgb,
    pub diffuse: Rgb,
    pub specular: Rgb,
}

impl AddAssign for Lobes {
    #[inline]
    fn add_assign(&mut self, o: Lobes) {
        self.total += o.total;
        self.diffuse += o.diffuse;
        self.specular += o.specular;
    }
}

impl Terms for Lobes {
    const ZERO: Lobes = Lobes {
        total: Rgb::ZERO,
        diffuse: Rgb::ZERO,
        specular: Rgb::ZERO,
    };

    #[inline]
    fn term(c: Rgb, brdf: &Brdf, wo: Vec3, wi: impl FnOnce() -> Vec3) -> Lobes {
        let specular = c * specular_share(brdf, wi(), wo);
        Lobes {
            total: c,
            diffuse: c - specular,
            specular,
        }
    }
    #[inline]
    fn total(&self) -> Rgb {
        self.total
    }
}

/// The specular lobe's share of fr(ωi, ωo), per channel: a term c = L·fr·k of the estimate
/// is then L·fr_s·k specular and the rest diffuse. Diffuse: none. Phong: (ks lobe) / fr.
/// Measured: all of it — one table has no lobes to tell apart, and the tables we render
/// (metals, glossy paints) are dominated by their view-dependent reflection, which is what a
/// compositor's specular pass holds.
#[inline]
fn specular_share(brdf: &Brdf, wi: Vec3, wo: Vec3) -> Rgb {
    match brdf {
        Brdf::Diffuse(_) => Rgb::ZERO,
        Brdf::Measured(_) => Rgb::ONE,
        Brdf::Phong(p) => {
            let fs = Phong::new(Rgb::ZERO, p.ks(), p.exponent()).eval(wi, wo);
            let f = p.kd() * INV_PI + fs;
            let share = |s: f32, f: f32| if f > 0.0 { s / f } else { 0.0 };
            Rgb::new(share(fs.x, f.x), share(fs.y, f.y), share(fs.z, f.z))
        }
    }
}

/// How a material's albedo is had at a hit.
#[derive(Clone, Copy, Debug)]
enum AlbedoOf {
    /// Constant over the surface.
    Constant(Rgb),
    /// The textured diffuse colour plus this (a textured Phong's ks).
    Textured(Rgb),
}

/// Directional albedo samples for a measured BRDF's normal-incidence albedo (once per
/// material, and only when the albedo pass is asked): ≈ 10 ms per table, and a relative
/// error far below what a denoiser's guide resolves.
const MEASURED_ALBEDO_SAMPLES: u32 = 1 << 16;

/// The albedo a material reflects at normal incidence, ρ(n) = ∫ fr(ωi, n) cos θi dωi: a
/// diffuse material's albedo; Phong's kd + ks exactly (its lobe about the normal integrates
/// to ks); a measured table's estimated once from its own sampler. One view-independent
/// colour per surface point, as a denoiser's albedo guide wants.
fn normal_incidence_albedo(brdf: &Brdf) -> Rgb {
    match brdf {
        Brdf::Diffuse(d) => d.albedo,
        Brdf::Phong(p) => p.kd() + p.ks(),
        Brdf::Measured(_) => {
            ibl_brdf::energy::directional_albedo(brdf, Vec3::Z, MEASURED_ALBEDO_SAMPLES)
        }
    }
}

/// What the render loop needs to add a camera sample's passes: the layout, the camera's
/// frame for depth, each material's albedo.
pub(crate) struct AovShader<'a> {
    layout: Layout,
    scene: &'a Scene,
    /// The camera's position (on its plane, for an orthographic camera) and forward axis.
    eye: Vec3,
    forward: Vec3,
    albedo: Vec<AlbedoOf>,
    /// Whether the direct light is split by lobe (the `diffuse` or `specular` pass).
    split: bool,
}

impl<'a> AovShader<'a> {
    /// The passes of `opts` over `world`; `None` without passes (the render then does no
    /// per-sample work for them at all).
    pub fn new(world: &'a World, opts: &RenderOptions) -> Option<AovShader<'a>> {
        let set = opts.aovs;
        if set.is_empty() {
            return None;
        }
        let scene = world.scene();
        let albedo = if set.contains(Aov::Albedo) {
            let materials = scene.materials();
            (0..materials.len() as MaterialId)
                .map(|id| match &materials[id as usize] {
                    m if m.is_textured() => AlbedoOf::Textured(match m {
                        Material::Phong { ks, .. } => *ks,
                        _ => Rgb::ZERO,
                    }),
                    _ => AlbedoOf::Constant(normal_incidence_albedo(world.brdf(id))),
                })
                .collect()
        } else {
            Vec::new()
        };
        Some(AovShader {
            layout: Layout::new(set),
            scene,
            eye: scene.camera.from,
            forward: scene.camera.forward,
            albedo,
            split: set.contains(Aov::Diffuse) || set.contains(Aov::Specular),
        })
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Whether the direct light must be split by lobe ([`AovShader::add_lobes`]).
    #[inline]
    pub fn splits(&self) -> bool {
        self.split
    }

    /// Adds a camera sample's first-hit passes at `sp` to its pixel's sums `px`.
    #[inline]
    pub fn add_first_hit(&self, px: &mut [i128], sp: &SurfacePoint) {
        let l = &self.layout;
        if l.set.contains(Aov::Albedo) {
            let a = match self.albedo[sp.material as usize] {
                AlbedoOf::Constant(a) => a,
                AlbedoOf::Textured(extra) => {
                    let m = &self.scene.materials()[sp.material as usize];
                    m.diffuse_at(self.scene.textures(), sp.uv) + extra
                }
            };
            l.add(px, Aov::Albedo, a.to_array());
        }
        l.add(px, Aov::Normal, sp.ns.to_array());
        if l.set.contains(Aov::Depth) {
            // In f64: the difference of two large coordinates keeps its bits.
            let d = sp.p.as_dvec3() - self.eye.as_dvec3();
            l.add(px, Aov::Depth, [d.dot(self.forward.as_dvec3()) as f32]);
        }
        l.add(px, Aov::Position, sp.p.to_array());
    }

    /// Adds a camera sample's direct light, split by lobe, to its pixel's sums `px`.
    #[inline]
    pub fn add_lobes(&self, px: &mut [i128], lobes: &Lobes) {
        self.layout.add(px, Aov::Diffuse, lobes.diffuse.to_array());
        self.layout
            .add(px, Aov::Specular, lobes.specular.to_array());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_place_passes_side_by_side_in_canonical_order() {
        let l = Layout::new(AovSet::parse("specular,depth,albedo").unwrap());
        assert_eq!(l.stride(), 7);
        let mut px = [0i128; 7];
        l.add(&mut px, Aov::Albedo, [1.0, 2.0, 3.0]);
        l.add(&mut px, Aov::Depth, [4.0]);
        l.add(&mut px, Aov::Specular, [5.0, 6.0, 7.0]);
        l.add(&mut px, Aov::Normal, [9.0, 9.0, 9.0]); // not in the set: nothing
        let one = 1i128 << crate::QUANTUM_BITS;
        assert_eq!(px, [1, 2, 3, 4, 5, 6, 7].map(|k| k * one));
        assert_eq!(Layout::new(AovSet::EMPTY).stride(), 0);
    }

    #[test]
    fn lobes_split_phong_by_its_lobes_and_add_up() {
        let (kd, ks, n) = (Rgb::new(0.5, 0.2, 0.0), Rgb::new(0.1, 0.3, 0.6), 20.0);
        let brdf = Brdf::phong(kd, ks, n);
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        let wi = Vec3::new(-0.25, -0.1, 0.95).normalize();
        let c = Rgb::new(2.0, 3.0, 4.0);
        let t = Lobes::term(c, &brdf, wo, || wi);
        // Against the closed form: the share is (ks lobe)/(kd/π + ks lobe).
        let r = ibl_brdf::phong::mirror(wo);
        let lobe = (n + 2.0) / (2.0 * std::f32::consts::PI) * wi.dot(r).powf(n);
        for ch in 0..3 {
            let want = c[ch] * ks[ch] * lobe / (kd[ch] * INV_PI + ks[ch] * lobe);
            assert!((t.specular[ch] - want).abs() <= 1e-5 * c[ch], "{ch}");
            assert!((t.diffuse[ch] + t.specular[ch] - c[ch]).abs() <= 1e-6 * c[ch]);
        }
        assert_eq!(t.total, c);
        let d = Lobes::term(c, &Brdf::diffuse(kd), wo, || wi);
        assert_eq!((d.diffuse, d.specular), (c, Rgb::ZERO));
    }
}
