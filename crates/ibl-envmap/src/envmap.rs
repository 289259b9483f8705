//! [`EnvMap`]: a loaded, placed, importance-sampled environment.

use crate::chart::Chart;
use crate::cross;
use crate::cube::Cube;
use crate::disc::{Disc, Radial};
use crate::faces;
use crate::grid::{Grid, Placement};
use crate::lanes::{self, Batch, Lanes};
use crate::latlong;
use crate::latlong::LatLong;
use crate::mapping::Mapping;
use crate::mirror_ball;
use crate::sampling::{Sampler, SamplerKind};
use crate::transform::Transform;
use anyhow::{Context, Result, bail};
use glam::{Mat3, Vec2, Vec3, Vec4};
use ibl_core::{INV_4PI, Rgb, warp};
use ibl_image::{AttrValue, Attributes, EnvmapAttr, Image, Loaded};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// Maps with fewer bytes of texels are not prefetched ([`EnvMap::prefetch_lookups`]): a
/// 512×256 map (2 MiB) and its tables stay in cache, and the prefetch's own direction to
/// texel mapping was 7 % of a render's time under one; a 1024×512 map (8 MiB) gained 4–12 %.
const PREFETCH_MIN_BYTES: usize = 4 << 20;

/// A direction drawn by [`EnvMap::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvSample {
    /// World direction toward the environment (unit).
    pub dir: Vec3,
    /// Radiance arriving from `dir` (already scaled).
    pub radiance: Rgb,
    /// Solid-angle density of `dir`; 0 marks a failed draw (skip it).
    pub pdf: f32,
}

impl EnvSample {
    /// A failed draw (pdf 0, no light): what a draw that finds nothing returns, and the
    /// filler of batch buffers before they are drawn into.
    pub const NONE: EnvSample = EnvSample {
        dir: Vec3::Y,
        radiance: Rgb::ZERO,
        pdf: 0.0,
    };
}

/// Where a mirror ball sits in a photograph and how it was seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallView {
    /// Disc centre in pixels (pixel i spans [i, i + 1]).
    pub centre: Vec2,
    /// Disc radius in pixels.
    pub radius: f32,
    /// The full angle the ball subtends from the camera (perspective correction); `None` for
    /// an orthographic view.
    pub fov_deg: Option<f32>,
}

impl BallView {
    /// The disc inscribed in a `w × h` image, orthographic.
    pub fn inscribed(w: usize, h: usize) -> BallView {
        BallView {
            centre: Vec2::new(w as f32 * 0.5, h as f32 * 0.5),
            radius: w.min(h) as f32 * 0.5,
            fov_deg: None,
        }
    }
}

/// The choices an environment's sampler is built with (see [`EnvMap::with_sampling`]).
#[derive(Clone, Copy, Debug, Default)]
struct SamplingChoice {
    kind: SamplerKind,
    compensated: bool,
    filtered: bool,
}

/// The radiance: a constant, or a chart whose texels clones of the map share (a renderer keeps
/// one map with several samplers without copying its texels).
#[derive(Clone)]
enum Source {
    Constant(Rgb),
    Chart(Arc<Chart>),
}

/// An environment map: radiance arriving from every world direction, placed by a
/// [`Transform`], with an exact importance sampler. `Send + Sync`; read-only after
/// construction. Conventions: `docs/envmap.md`. A clone shares the texels (and copies a built
/// sampler): cloning, then [`EnvMap::with_sampling`], gives the same radiance with another
/// sampler at the cost of the sampler alone.
#[derive(Clone)]
pub struct EnvMap {
    source: Source,
    mapping: Option<Mapping>,
    world_from_map: Mat3,
    map_from_world: Mat3,
    /// Whether the transform is the identity (the usual case): lookups skip the matrices.
    unrotated: bool,
    scale: f32,
    /// What the sampler is to be built as.
    sampling: SamplingChoice,
    /// The sampler, built on first use (or by [`EnvMap::prepare`]): a build is a pass over
    /// every texel, and a map that is only looked up (conversion, statistics) or whose
    /// sampling is reconfigured before use never needs the default one.
    sampler: OnceLock<Sampler>,
    bad_texels: usize,
}

/// How far (as a fraction of the radius, plus one pixel) a disc may reach beyond the image: a
/// ball touching the frame is usable, one mostly outside it is a wrong crop.
const DISC_OVERHANG: f32 = 0.02;

/// An error unless the disc lies inside the `w × h` image (within [`DISC_OVERHANG`]): texels
/// outside the image carry no data, so a disc off the image would convert to black.
fn check_disc_inside(view: &BallView, w: usize, h: usize) -> Result<()> {
    let (c, r) = (view.centre, view.radius);
    let slack = DISC_OVERHANG * r + 1.0;
    let over = [r - c.x, c.x + r - w as f32, r - c.y, c.y + r - h as f32]
        .into_iter()
        .fold(0.0f32, f32::max);
    if over > slack {
        bail!(
            "the disc (centre ({:.1}, {:.1}), radius {:.1} px) reaches {over:.1} px beyond the {w}×{h} image: the ball must lie inside the photo (pixels span [0, {w}] × [0, {h}])",
            c.x,
            c.y,
            r
        );
    }
    Ok(())
}

/// The header attribute in which envmap-convert records the kind of map it wrote.
pub const KIND_ATTR: &str = "ibl:kind";

/// The header attributes that record `mapping` (what envmap-convert writes with every map).
pub fn kind_attributes(mapping: Mapping) -> Attributes {
    let mut a = Attributes::new();
    a.set(KIND_ATTR, AttrValue::Text(mapping.name().into()))
        .expect("a valid static attribute");
    a
}

/// The mapping a file records: OpenEXR's `envmap` attribute, else [`KIND_ATTR`]; `None` when
/// it records neither, an error when the recorded kind is not one we know.
pub fn recorded_mapping(loaded: &Loaded) -> Result<Option<Mapping>> {
    match (loaded.envmap, loaded.attributes.get(KIND_ATTR)) {
        (Some(EnvmapAttr::LatLong), _) => Ok(Some(Mapping::LatLong)),
        (Some(EnvmapAttr::Cube), _) => Ok(Some(Mapping::Cube)),
        (None, None) => Ok(None),
        (None, Some(AttrValue::Text(t))) => t
            .parse()
            .map(Some)
            .with_context(|| format!("attribute {KIND_ATTR} = {t:?}")),
        (None, Some(v)) => bail!("attribute {KIND_ATTR} is {v:?}, expected text"),
    }
}

/// The mapping an image's size, name and EXR attribute imply.
pub fn infer_mapping(
    path: Option<&Path>,
    img: &Image,
    attr: Option<EnvmapAttr>,
) -> Result<Mapping> {
    match attr {
        Some(EnvmapAttr::LatLong) => return Ok(Mapping::LatLong),
        Some(EnvmapAttr::Cube) => return Ok(Mapping::Cube),
        None => {}
    }
    let (w, h) = (img.width, img.height);
    if let Some(p) = path
        && w == h
        && faces::has_face_token(p)
    {
        return Ok(Mapping::Faces);
    }
    if w == 2 * h {
        Ok(Mapping::LatLong)
    } else if h == 6 * w {
        Ok(Mapping::Cube)
    } else if cross::CrossLayout::of_size(w, h).is_some() {
        Ok(Mapping::Cross)
    } else if w == h {
        let name = path
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if name.contains("angular") || name.contains("angmap") || name.contains("probe") {
            Ok(Mapping::Angular)
        } else {
            Ok(Mapping::MirrorBall)
        }
    } else {
        bail!(
            "cannot tell the parameterization of a {w}×{h} image (not 2:1, 1:6, a cross, a strip or square); name it explicitly"
        )
    }
}

impl EnvMap {
    /// Loads a map from a file. `mapping` is inferred when `None` (EXR `envmap` attribute,
    /// face token in the name, aspect ratio; square images are mirror balls unless the name
    /// says `angular`/`angmap`/`probe`). For [`Mapping::Faces`], `path` names any one face.
    pub fn load(path: &Path, mapping: Option<Mapping>, t: &Transform) -> Result<EnvMap> {
        let loaded = ibl_image::read(path)?;
        let mapping = match mapping {
            Some(m) => m,
            None => recorded_mapping(&loaded)
                .transpose()
                .unwrap_or_else(|| infer_mapping(Some(path), &loaded.image, loaded.envmap))
                .with_context(|| format!("environment map {}", path.display()))?,
        };
        if mapping == Mapping::Faces {
            let paths = faces::face_paths(path)?;
            let mut imgs = Vec::with_capacity(6);
            for p in &paths {
                if !p.exists() {
                    bail!(
                        "cube face file {} is missing (the set of {})",
                        p.display(),
                        path.display()
                    );
                }
                imgs.push(ibl_image::read(p)?.image);
            }
            return EnvMap::from_faces(&imgs, t)
                .with_context(|| format!("cube faces {} …", paths[0].display()));
        }
        EnvMap::from_image_owned(loaded.image, loaded.envmap, mapping, t)
            .with_context(|| format!("environment map {}", path.display()))
    }

    /// A map from an image in memory. `attr` is the EXR `envmap` attribute: when it names
    /// the mapping, OpenEXR's texel placement is used.
    pub fn from_image(
        img: &Image,
        attr: Option<EnvmapAttr>,
        mapping: Mapping,
        t: &Transform,
    ) -> Result<EnvMap> {
        EnvMap::from_image_owned(img.clone(), attr, mapping, t)
    }

    /// [`Self::from_image`] taking the image by value: its pixel buffer becomes the map's
    /// storage, without a copy.
    pub fn from_image_owned(
        img: Image,
        attr: Option<EnvmapAttr>,
        mapping: Mapping,
        t: &Transform,
    ) -> Result<EnvMap> {
        let (w, h) = (img.width, img.height);
        let (chart, bad) = match mapping {
            Mapping::LatLong => {
                if w != 2 * h {
                    bail!(
                        "wrong aspect ratio for a lat-long map: {w}×{h}, expected width = 2 × height"
                    );
                }
                let (grid, bad) = Grid::from_image_sanitized(img);
                let placement = if attr == Some(EnvmapAttr::LatLong) {
                    Placement::Endpoints
                } else {
                    Placement::Centred
                };
                (Chart::LatLong(LatLong { grid, placement }), bad)
            }
            Mapping::Cube => {
                if h != 6 * w {
                    bail!(
                        "wrong aspect ratio for an OpenEXR cube map: {w}×{h}, expected height = 6 × width"
                    );
                }
                let (grid, bad) = Grid::from_image_sanitized(img);
                let placement = if attr == Some(EnvmapAttr::Cube) {
                    Placement::Endpoints
                } else {
                    Placement::Centred
                };
                (Chart::Cube(Cube::from_openexr(&grid, placement)), bad)
            }
            Mapping::Cross => {
                let mut faces = cross::split(&img)?;
                let bad = faces.iter_mut().map(Grid::sanitize).sum();
                (Chart::Cube(Cube::new(faces, Placement::Centred)), bad)
            }
            Mapping::Faces => {
                bail!("the faces mapping needs six images: use EnvMap::load or EnvMap::from_faces")
            }
            Mapping::MirrorBall | Mapping::Angular => {
                if w != h {
                    bail!(
                        "wrong aspect ratio for a {mapping} image: {w}×{h}, expected a square cropped to the disc"
                    );
                }
                return EnvMap::from_disc_owned(img, mapping, BallView::inscribed(w, h), t);
            }
        };
        Ok(EnvMap::from_chart(chart, Some(mapping), t, bad))
    }

    /// A cube map from six OpenGL-oriented face images, +X −X +Y −Y +Z −Z.
    pub fn from_faces(imgs: &[Image], t: &Transform) -> Result<EnvMap> {
        if imgs.len() != 6 {
            bail!("a cube needs 6 faces, got {}", imgs.len());
        }
        let n = imgs[0].width;
        let mut bad = 0;
        let mut faces = Vec::with_capacity(6);
        for (f, img) in imgs.iter().enumerate() {
            if img.width != n || img.height != n {
                bail!(
                    "cube face {} is {}×{}, expected {n}×{n} like the +X face",
                    crate::cube::FACE_NAMES[f],
                    img.width,
                    img.height
                );
            }
            let mut g = Grid::from_image_rect(img, 0, 0, n, n);
            bad += g.sanitize();
            faces.push(g);
        }
        Ok(EnvMap::from_chart(
            Chart::Cube(Cube::new(faces, Placement::Centred)),
            Some(Mapping::Faces),
            t,
            bad,
        ))
    }

    /// A mirror-ball or angular map from a photo, the disc where `view` says.
    pub fn from_disc(
        img: &Image,
        mapping: Mapping,
        view: BallView,
        t: &Transform,
    ) -> Result<EnvMap> {
        EnvMap::from_disc_owned(img.clone(), mapping, view, t)
    }

    /// [`Self::from_disc`] taking the image by value (no copy).
    pub fn from_disc_owned(
        img: Image,
        mapping: Mapping,
        view: BallView,
        t: &Transform,
    ) -> Result<EnvMap> {
        if !(view.radius >= 1.0 && view.radius.is_finite() && view.centre.is_finite()) {
            bail!("bad disc: centre {:?}, radius {}", view.centre, view.radius);
        }
        check_disc_inside(&view, img.width, img.height)?;
        let radial = match (mapping, view.fov_deg) {
            (Mapping::MirrorBall, None) => Radial::MirrorBall,
            (Mapping::MirrorBall, Some(fov)) => {
                if !(fov > 0.0 && fov < 179.0) {
                    bail!("ball field of view {fov}° is outside (0°, 179°)");
                }
                Radial::Table(mirror_ball::perspective_table(fov, 4096))
            }
            (Mapping::Angular, None) => Radial::Angular,
            (Mapping::Angular, Some(_)) => {
                bail!("a ball field of view applies to mirror balls, not angular maps")
            }
            _ => bail!("{mapping} is not a disc mapping"),
        };
        let (grid, bad) = Grid::from_image_sanitized(img);
        let disc = Disc {
            grid,
            centre: view.centre,
            radius: view.radius,
            radial,
        };
        Ok(EnvMap::from_chart(Chart::Disc(disc), Some(mapping), t, bad))
    }

    /// A uniform environment (sampled uniformly over the sphere).
    pub fn constant(radiance: Rgb) -> EnvMap {
        EnvMap {
            source: Source::Constant(radiance),
            mapping: None,
            world_from_map: Mat3::IDENTITY,
            map_from_world: Mat3::IDENTITY,
            unrotated: true,
            scale: 1.0,
            sampling: SamplingChoice::default(),
            sampler: OnceLock::new(),
            bad_texels: 0,
        }
    }

    fn from_chart(chart: Chart, mapping: Option<Mapping>, t: &Transform, bad: usize) -> EnvMap {
        let world_from_map = t.world_from_map();
        EnvMap {
            source: Source::Chart(Arc::new(chart)),
            mapping,
            world_from_map,
            map_from_world: world_from_map.inverse(),
            unrotated: world_from_map == Mat3::IDENTITY,
            scale: t.scale,
            sampling: SamplingChoice::default(),
            sampler: OnceLock::new(),
            bad_texels: bad,
        }
    }

    /// Samples the MIS-compensated density max(0, L − mean L) (Karlík et al.
    /// 2019) when `on`, or the plain one. Use the compensated sampler only together with BSDF
    /// sampling under MIS: alone it never samples the map's dimmer-than-average part.
    pub fn with_compensated_sampling(self, on: bool) -> EnvMap {
        let c = self.sampling;
        self.with_sampling(c.kind, on, c.filtered)
    }

    /// Samples with the given discrete sampler (alias tables or CDF inversion).
    pub fn with_sampler(self, kind: SamplerKind, compensated: bool) -> EnvMap {
        let filtered = self.sampling.filtered;
        self.with_sampling(kind, compensated, filtered)
    }

    /// Sets all three sampling choices at once (see [`Self::with_sampler`],
    /// [`Self::with_compensated_sampling`], [`Self::with_filtered_sampling`]); the sampler is
    /// built for them on first use, or by [`Self::prepare`].
    pub fn with_sampling(mut self, kind: SamplerKind, compensated: bool, filtered: bool) -> EnvMap {
        self.sampling = SamplingChoice {
            kind,
            compensated,
            filtered,
        };
        self.sampler = OnceLock::new();
        self
    }

    /// Builds the sampler now if it is not built yet, so that the first [`Self::sample`] or
    /// [`Self::pdf`] does not pay for it (a renderer calls this before it starts the clock
    /// and its threads).
    pub fn prepare(&self) {
        self.sampler();
    }

    /// The importance sampler of a map (`None` for a constant environment).
    #[inline]
    fn sampler(&self) -> Option<&Sampler> {
        match &self.source {
            Source::Chart(c) => Some(self.sampler.get_or_init(|| {
                let s = self.sampling;
                Sampler::with_weights(c, s.kind, s.compensated, s.filtered)
            })),
            Source::Constant(_) => None,
        }
    }

    /// Weights the sampler's cells by the bilinearly *filtered* map (`on`) or from
    /// the texels (the default). [`Self::eval`] filters bilinearly, so a texel-weighted sampler
    /// has zero density in the rim of filtered light around a bright texel: fine under MIS with
    /// a BRDF sampler (which covers that rim), but an estimator that samples only the map must
    /// use the filtered weights to stay unbiased.
    pub fn with_filtered_sampling(self, on: bool) -> EnvMap {
        let c = self.sampling;
        self.with_sampling(c.kind, c.compensated, on)
    }

    /// Whether sampling follows the MIS-compensated density.
    pub fn compensated(&self) -> bool {
        matches!(self.source, Source::Chart(_)) && self.sampling.compensated
    }

    /// The parameterization the map was loaded from (`None` for constants).
    pub fn mapping(&self) -> Option<Mapping> {
        self.mapping
    }

    /// Number of texels that were NaN, infinite or negative (and are treated as 0): the
    /// library's warning as a value, for the caller to report.
    pub fn bad_texels(&self) -> usize {
        self.bad_texels
    }

    /// The stored chart (crate-internal access for conversion and statistics).
    pub(crate) fn chart(&self) -> Option<&Chart> {
        match &self.source {
            Source::Chart(c) => Some(c.as_ref()),
            Source::Constant(_) => None,
        }
    }

    /// Map direction → world direction.
    pub fn to_world(&self, d_map: Vec3) -> Vec3 {
        self.world_from_map * d_map
    }

    /// World direction → map direction.
    pub fn to_map(&self, d_world: Vec3) -> Vec3 {
        self.map_from_world * d_world
    }

    /// World direction (any length) → unit map direction (+Z for the zero vector).
    #[inline]
    fn map_dir(&self, dir: Vec3) -> Vec3 {
        if self.unrotated {
            dir.normalize_or(Vec3::Z)
        } else {
            (self.map_from_world * dir).normalize_or(Vec3::Z)
        }
    }

    /// The radiance scale of the transform.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Radiance arriving from world direction `dir` (need not be normalized).
    #[inline]
    pub fn eval(&self, dir: Vec3) -> Rgb {
        match &self.source {
            Source::Constant(c) => *c,
            Source::Chart(chart) => {
                let d = self.map_dir(dir);
                chart.lookup(d) * self.scale
            }
        }
    }

    /// [`Self::eval`] of a *unit* world direction, without renormalizing it (a rotation keeps
    /// it unit): what a conversion, which builds exact unit directions, looks up.
    #[inline]
    pub(crate) fn eval_unit(&self, dir: Vec3) -> Rgb {
        match &self.source {
            Source::Constant(c) => *c,
            Source::Chart(chart) => {
                let d = if self.unrotated {
                    dir
                } else {
                    self.map_from_world * dir
                };
                chart.lookup(d) * self.scale
            }
        }
    }

    /// [`Self::eval_unit`] of four unit world directions in lanes (lane l = (dx[l], dy[l],
    /// dz[l])), bit for bit: the conversion's supersampling loop, four sub-samples a call.
    #[inline]
    pub(crate) fn eval_unit_x4(&self, dx: Vec4, dy: Vec4, dz: Vec4) -> [Rgb; 4] {
        let chart = match &self.source {
            Source::Constant(c) => return [*c; 4],
            Source::Chart(chart) => chart,
        };
        let v = if self.unrotated {
            chart.lookup_x4(dx, dy, dz)
        } else {
            // Rotated lane by lane with the scalar path's own product, then projected together.
            let d: [Vec3; 4] =
                std::array::from_fn(|l| self.map_from_world * Vec3::new(dx[l], dy[l], dz[l]));
            let lane = |f: fn(&Vec3) -> f32| Vec4::from_array(d.each_ref().map(f));
            chart.lookup_x4(lane(|d| d.x), lane(|d| d.y), lane(|d| d.z))
        };
        v.map(|c| c * self.scale)
    }

    /// Draws a world direction with density ∝ luminance × solid angle; `pdf` is exactly
    /// [`Self::pdf`] of the returned direction (0 marks a failed draw: skip it).
    #[inline]
    pub fn sample(&self, u: Vec2) -> EnvSample {
        match (&self.source, self.sampler()) {
            (Source::Chart(chart), Some(s)) => self.placed(s.sample(chart, u)),
            _ => {
                let c = match &self.source {
                    Source::Constant(c) => *c,
                    _ => Rgb::ZERO,
                };
                EnvSample {
                    dir: warp::square_to_uniform_sphere(u),
                    radiance: c,
                    pdf: INV_4PI,
                }
            }
        }
    }

    /// A chart sampler's draw (map direction, pdf, unscaled radiance) as a world sample.
    #[inline(always)]
    fn placed(&self, draw: Option<(Vec3, f32, Vec3)>) -> EnvSample {
        match draw {
            Some((d, pdf, radiance)) => EnvSample {
                dir: if self.unrotated {
                    d
                } else {
                    (self.world_from_map * d).normalize()
                },
                radiance: radiance * self.scale,
                pdf,
            },
            None => EnvSample::NONE,
        }
    }

    /// [`Self::eval`] and [`Self::pdf`] of one direction together, mapping it into the chart
    /// once (what a BRDF-sampled direction weighted by MIS needs); the same values as the two
    /// calls.
    #[inline]
    pub fn eval_pdf(&self, dir: Vec3) -> (Rgb, f32) {
        match (&self.source, self.sampler()) {
            (Source::Chart(chart), Some(s))
                if matches!(**chart, Chart::LatLong(_) | Chart::Cube(_)) =>
            {
                let d = self.map_dir(dir);
                let (sheet, st, jac) = chart
                    .dir_to_st_jacobian(d)
                    .expect("lat-long and cube cover the sphere");
                (
                    chart.lookup_st(sheet, st) * self.scale,
                    s.pdf_st(chart, sheet, st, jac),
                )
            }
            _ => (self.eval(dir), self.pdf(dir)),
        }
    }

    /// The solid-angle density with which [`Self::sample`] draws world direction `dir`.
    #[inline]
    pub fn pdf(&self, dir: Vec3) -> f32 {
        match (&self.source, self.sampler()) {
            (Source::Chart(chart), Some(s)) => {
                let d = self.map_dir(dir);
                s.pdf(chart, d)
            }
            _ => INV_4PI,
        }
    }

    /// [`Self::sample`] of every `u[i]` into `out[i]`, several at a time on the widest SIMD
    /// path this CPU has that the batch fills ([`Lanes::for_len`]): bit for bit the scalar
    /// draws.
    ///
    /// # Panics
    /// If `u` and `out` differ in length.
    pub fn sample_batch(&self, u: &[Vec2], out: &mut [EnvSample]) {
        self.sample_batch_on(Lanes::for_len(u.len()), u, out);
    }

    /// [`Self::sample_batch`] on a chosen path (the scalar calls where the CPU lacks it).
    pub fn sample_batch_on(&self, lanes: Lanes, u: &[Vec2], out: &mut [EnvSample]) {
        lanes::dispatch(lanes, SampleBatch { env: self, u, out });
    }

    /// [`Self::eval`] of every `dir[i]` into `out[i]`, several at a time ([`Lanes::for_len`]):
    /// bit for bit the scalar lookups.
    ///
    /// # Panics
    /// If `dir` and `out` differ in length.
    pub fn eval_batch(&self, dir: &[Vec3], out: &mut [Rgb]) {
        self.eval_batch_on(Lanes::for_len(dir.len()), dir, out);
    }

    /// [`Self::eval_batch`] on a chosen path (the scalar calls where the CPU lacks it).
    pub fn eval_batch_on(&self, lanes: Lanes, dir: &[Vec3], out: &mut [Rgb]) {
        lanes::dispatch(
            lanes,
            EvalBatch {
                env: self,
                dir,
                out,
            },
        );
    }

    /// [`Self::eval_pdf`] of every `dir[i]` into `out[i]`, several at a time
    /// ([`Lanes::for_len`]): bit for bit the scalar calls.
    ///
    /// # Panics
    /// If `dir` and `out` differ in length.
    pub fn eval_pdf_batch(&self, dir: &[Vec3], out: &mut [(Rgb, f32)]) {
        self.eval_pdf_batch_on(Lanes::for_len(dir.len()), dir, out);
    }

    /// [`Self::eval_pdf_batch`] on a chosen path (the scalar calls where the CPU lacks it).
    pub fn eval_pdf_batch_on(&self, lanes: Lanes, dir: &[Vec3], out: &mut [(Rgb, f32)]) {
        lanes::dispatch(
            lanes,
            EvalPdfBatch {
                env: self,
                dir,
                out,
            },
        );
    }

    /// [`Self::sample`] of `N` lanes.
    #[inline(always)]
    // Lane loops index the draws and the output in step.
    #[allow(clippy::needless_range_loop)]
    fn sample_lanes<const N: usize>(&self, u: [Vec2; N]) -> [EnvSample; N] {
        let mut out = [self.placed(None); N];
        match (&self.source, self.sampler()) {
            (Source::Chart(chart), Some(s)) => {
                let draws = s.sample_lanes(chart, u);
                for l in 0..N {
                    out[l] = self.placed(draws[l]);
                }
            }
            _ => {
                for l in 0..N {
                    out[l] = self.sample(u[l]);
                }
            }
        }
        out
    }

    /// [`Self::eval`] of `N` lanes: map directions, then lat-long coordinates, then texels,
    /// each stage across the lanes.
    #[inline(always)]
    fn eval_lanes<const N: usize>(&self, dir: [Vec3; N]) -> [Rgb; N] {
        let Source::Chart(chart) = &self.source else {
            return lanes::each(&dir, |d| self.eval(d));
        };
        let Chart::LatLong(map) = &**chart else {
            return lanes::each(&dir, |d| self.eval(d));
        };
        let d = lanes::each(&dir, |d| self.map_dir(d));
        let uv = lanes::each(&d, latlong::dir_to_uv);
        lanes::each(&uv, |uv| map.lookup_uv(uv) * self.scale)
    }

    /// Asks the CPU to bring the texels that [`Self::eval_batch`] of `dirs` will read into
    /// cache, and with `pdf` the sampling densities [`Self::eval_pdf_batch`] reads too, so
    /// that a caller with other work to do first (tracing the directions' shadow rays) finds
    /// them there. A hint: it changes no value. Lat-long maps only (the renderer's case);
    /// nothing for the others, nor before the sampler is built.
    pub fn prefetch_lookups(&self, dirs: &[Vec3], pdf: bool) {
        let (Source::Chart(chart), Some(s)) = (&self.source, self.sampler.get()) else {
            return;
        };
        let Chart::LatLong(map) = &**chart else {
            return;
        };
        if std::mem::size_of_val(&map.grid.data[..]) < PREFETCH_MIN_BYTES {
            return;
        }
        // The directions' texel coordinates a lane step at a time (vector instructions, as
        // in the batches), eight at a time: a renderer's group; the last chunk is padded.
        const N: usize = 8;
        for chunk in dirs.chunks(N) {
            let d = lanes::each(&lanes::padded::<N, Vec3>(chunk), |d| self.map_dir(d));
            let uv = lanes::each(&d, latlong::dir_to_uv);
            for &uv in &uv[..chunk.len()] {
                map.prefetch_uv(uv);
                if pdf {
                    s.prefetch_pdf(uv);
                }
            }
        }
    }

    /// [`Self::eval_pdf`] of `N` lanes, stage by stage across the lanes as
    /// [`Self::eval_lanes`].
    #[inline(always)]
    fn eval_pdf_lanes<const N: usize>(&self, dir: [Vec3; N]) -> [(Rgb, f32); N] {
        let (Source::Chart(chart), Some(s)) = (&self.source, self.sampler()) else {
            return lanes::each(&dir, |d| self.eval_pdf(d));
        };
        let Chart::LatLong(map) = &**chart else {
            return lanes::each(&dir, |d| self.eval_pdf(d));
        };
        let d = lanes::each(&dir, |d| self.map_dir(d));
        let uvj = lanes::each(&d, latlong::dir_to_uv_jacobian);
        let radiance = lanes::each(&uvj, |(uv, _)| map.lookup_uv(uv) * self.scale);
        let pdf = lanes::each(&uvj, |(uv, jac)| s.pdf_st(chart, 0, uv, jac));
        std::array::from_fn(|l| (radiance[l], pdf[l]))
    }
}

/// [`EnvMap::sample_batch`]'s work.
struct SampleBatch<'a> {
    env: &'a EnvMap,
    u: &'a [Vec2],
    out: &'a mut [EnvSample],
}

impl Batch for SampleBatch<'_> {
    #[inline(always)]
    fn lanes<const N: usize>(self) {
        lanes::chunked::<N, _, _>(self.u, self.out, |u| self.env.sample_lanes(u));
    }

    fn scalar(self) {
        lanes::chunked::<1, _, _>(self.u, self.out, |[u]| [self.env.sample(u)]);
    }
}

/// [`EnvMap::eval_batch`]'s work.
struct EvalBatch<'a> {
    env: &'a EnvMap,
    dir: &'a [Vec3],
    out: &'a mut [Rgb],
}

impl Batch for EvalBatch<'_> {
    #[inline(always)]
    fn lanes<const N: usize>(self) {
        lanes::chunked::<N, _, _>(self.dir, self.out, |d| self.env.eval_lanes(d));
    }

    fn scalar(self) {
        lanes::chunked::<1, _, _>(self.dir, self.out, |[d]| [self.env.eval(d)]);
    }
}

/// [`EnvMap::eval_pdf_batch`]'s work.
struct EvalPdfBatch<'a> {
    env: &'a EnvMap,
    dir: &'a [Vec3],
    out: &'a mut [(Rgb, f32)],
}

impl Batch for EvalPdfBatch<'_> {
    #[inline(always)]
    fn lanes<const N: usize>(self) {
        lanes::chunked::<N, _, _>(self.dir, self.out, |d| self.env.eval_pdf_lanes(d));
    }

    fn scalar(self) {
        lanes::chunked::<1, _, _>(self.dir, self.out, |[d]| [self.env.eval_pdf(d)]);
    }
}
