//! The TOML scene file and the builder that turns it (or a bare model file) into a [`Scene`].
//!
//! Paths in a scene file are relative to the file. The schema is strict: unknown keys and
//! unknown material, light or shape types are errors that name the key and the file (serde's
//! `deny_unknown_fields` and TOML's line/column report).

use crate::camera::{Camera, FieldOfView, Lens};
use crate::material::{Material, MaterialId};
use crate::mesh::Mesh;
use crate::settings::{Mode, RenderSettings, Strategy};
use crate::shapes::{Plane, SphereShape};
use crate::texture::{Texture, TextureId};
use crate::{Scene, gltf_import, obj_import};
use anyhow::{Context, Result, bail};
use ibl_accel::{Accel, Sphere};
use ibl_core::{Mat4, Quat, Rgb, Vec3};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Option<CameraSpec>,
    render: Option<RenderSpec>,
    environment: Option<EnvironmentSpec>,
    #[serde(default)]
    object: Vec<ObjectSpec>,
    #[serde(default)]
    light: Vec<LightDesc>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    from: Option<[f32; 3]>,
    to: Option<[f32; 3]>,
    up: Option<[f32; 3]>,
    fov_y: Option<f32>,
    /// Focal length, mm (with `sensor_width`: the alternative to `fov_y`).
    focal_length: Option<f32>,
    /// Sensor width, mm.
    sensor_width: Option<f32>,
    width: Option<u32>,
    height: Option<u32>,
    /// The background plate (a photograph), relative to the scene file.
    background: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderSpec {
    mode: Option<Mode>,
    spp: Option<u32>,
    seed: Option<u64>,
    max_distance: Option<f32>,
    ro_exponent: Option<f32>,
    strategy: Option<Strategy>,
    compensated: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentSpec {
    file: Option<PathBuf>,
    mapping: Option<String>,
    constant: Option<[f32; 3]>,
    #[serde(default)]
    rotate_y: f32,
    #[serde(default)]
    rotate: [f32; 3],
    #[serde(default = "one")]
    scale: f32,
    #[serde(default)]
    mirror: bool,
    #[serde(default)]
    hide: bool,
    crop: Option<[f32; 3]>,
    #[serde(default)]
    detect: bool,
    ball_fov: Option<f32>,
    ball_reflectance: Option<ScaleSpec>,
}

fn one() -> f32 {
    1.0
}

/// The ball keys of `[environment]`, checked (the message names the bad key).
fn ball_desc(e: &EnvironmentSpec) -> std::result::Result<BallDesc, String> {
    if e.crop.is_some() && e.detect {
        return Err("takes either `crop` or `detect`, not both".into());
    }
    if let Some(c) = e.crop
        && !(c.iter().all(|x| x.is_finite()) && c[2] > 0.0)
    {
        return Err(format!("crop {c:?} must be finite [cx, cy, r] with r > 0"));
    }
    if let Some(f) = e.ball_fov
        && !(f > 0.0 && f < 179.0)
    {
        return Err(format!("ball_fov {f} must lie in (0, 179) degrees"));
    }
    let reflectance = match e.ball_reflectance {
        None => None,
        Some(ScaleSpec::Uniform(r)) => Some([r; 3]),
        Some(ScaleSpec::PerAxis(r)) => Some(r),
    };
    if let Some(r) = reflectance
        && !r.iter().all(|&x| x > 0.0 && x <= 1.0)
    {
        return Err(format!(
            "ball_reflectance {r:?} must lie in (0, 1] (per channel)"
        ));
    }
    Ok(BallDesc {
        crop: e.crop,
        detect: e.detect,
        fov: e.ball_fov,
        reflectance,
    })
}

/// Where the environment's radiance comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentSource {
    /// A uniform sky of this radiance.
    Constant(Rgb),
    /// An image file (path resolved against the scene file) in the given or inferred
    /// mapping (`latlong | cube | faces | cross | mirrorball | angular`).
    File {
        /// The image.
        path: PathBuf,
        /// Its parameterization, when the scene states it.
        mapping: Option<String>,
    },
}

/// The `[environment]` table: the captured light around the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentDesc {
    /// Constant or file.
    pub source: EnvironmentSource,
    /// Rotation about +Y, degrees, counter-clockwise seen from above.
    pub rotate_y: f32,
    /// Levelling rotation, degrees about world X, then Y, then Z (R = Rz·Ry·Rx, as an
    /// object's `rotate`), applied before `rotate_y`.
    pub rotate: [f32; 3],
    /// How to read a raw mirror-ball photo (all unset for any other map).
    pub ball: BallDesc,
    /// Radiance scale.
    pub scale: f32,
    /// Flip left-right.
    pub mirror: bool,
    /// Camera rays that miss show black instead of the environment.
    pub hide: bool,
}

impl Default for EnvironmentDesc {
    fn default() -> Self {
        EnvironmentDesc {
            source: EnvironmentSource::Constant(Rgb::ONE),
            rotate_y: 0.0,
            rotate: [0.0; 3],
            ball: BallDesc::default(),
            scale: 1.0,
            mirror: false,
            hide: false,
        }
    }
}

/// `[environment]` keys for a raw mirror-ball photo: where the ball is (`crop` = [cx, cy, r]
/// in pixels, or `detect`), how it was seen (`ball_fov`, degrees) and the chrome's
/// `ball_reflectance` (one number or [r, g, b], radiance divided by it). As envmap-convert's
/// `--crop`, `--detect`, `--ball-fov`, `--ball-reflectance`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BallDesc {
    /// Disc centre and radius in pixels.
    pub crop: Option<[f32; 3]>,
    /// Find the disc in the photo.
    pub detect: bool,
    /// Full angle the ball subtends from the camera.
    pub fov: Option<f32>,
    /// Per-channel reflectance in (0, 1].
    pub reflectance: Option<[f32; 3]>,
}

impl BallDesc {
    /// Whether any key was given (the file is then read as a ball photo).
    pub fn any(&self) -> bool {
        self.crop.is_some() || self.detect || self.fov.is_some() || self.reflectance.is_some()
    }
}

/// An analytic light (`[[light]]`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum LightDesc {
    /// A point light of the given radiant intensity (W/sr, RGB).
    Point {
        /// Position.
        position: [f32; 3],
        /// Radiant intensity.
        intensity: [f32; 3],
    },
    /// A directional light: `direction` points toward the light; `irradiance` on a surface
    /// facing it.
    Directional {
        /// Toward the light.
        direction: [f32; 3],
        /// Irradiance (RGB).
        irradiance: [f32; 3],
    },
    /// A disc of uniform `radiance` at infinity (the sun, a lamp extracted from a probe):
    /// `direction` toward its centre, `angular_radius` its half-angle in degrees.
    Sun {
        /// Toward the disc's centre.
        direction: [f32; 3],
        /// Half-angle of the disc, degrees, in (0, 90].
        angular_radius: f32,
        /// Radiance inside the disc (RGB).
        radiance: [f32; 3],
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectSpec {
    mesh: Option<PathBuf>,
    sphere: Option<SphereSpec>,
    plane: Option<PlaneSpec>,
    translate: Option<[f32; 3]>,
    rotate: Option<[f32; 3]>,
    scale: Option<ScaleSpec>,
    material: Option<MaterialSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereSpec {
    center: [f32; 3],
    radius: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneSpec {
    point: [f32; 3],
    normal: [f32; 3],
    size: f32,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ScaleSpec {
    Uniform(f32),
    PerAxis([f32; 3]),
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum MaterialSpec {
    Diffuse {
        albedo: [f32; 3],
        texture: Option<PathBuf>,
    },
    Phong {
        kd: [f32; 3],
        ks: [f32; 3],
        exponent: f32,
        kd_texture: Option<PathBuf>,
    },
    Measured {
        file: PathBuf,
    },
}

/// A camera found in a model file (glTF), in world space.
#[derive(Clone, Debug)]
pub(crate) struct ModelCamera {
    pub from: Vec3,
    pub forward: Vec3,
    pub up: Vec3,
    pub fov_y_deg: f32,
    /// Orthographic: half the film's height (glTF `ymag`); perspective when `None`.
    pub ortho_ymag: Option<f32>,
    pub aspect: Option<f32>,
}

/// Accumulates geometry, materials and textures from any number of sources.
pub(crate) struct SceneBuilder {
    pub meshes: Vec<Mesh>,
    pub spheres: Vec<SphereShape>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    texture_cache: HashMap<PathBuf, TextureId>,
    pub model_camera: Option<ModelCamera>,
    camera: CameraSpec,
    /// `[camera] background`, resolved against the scene file.
    background: Option<PathBuf>,
    settings: RenderSettings,
    environment: EnvironmentDesc,
    lights: Vec<LightDesc>,
    dropped_triangles: usize,
    /// Every file the scene reads, so that an output can never overwrite one.
    pub inputs: Vec<PathBuf>,
    /// Warnings for [`Scene::warnings`].
    pub warnings: Vec<String>,
}

impl SceneBuilder {
    fn new() -> Self {
        SceneBuilder {
            meshes: Vec::new(),
            spheres: Vec::new(),
            materials: Vec::new(),
            textures: Vec::new(),
            texture_cache: HashMap::new(),
            model_camera: None,
            camera: CameraSpec::default(),
            background: None,
            settings: RenderSettings::default(),
            environment: EnvironmentDesc::default(),
            lights: Vec::new(),
            dropped_triangles: 0,
            inputs: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// A scene of one model file with default settings.
    pub fn from_model(path: &Path) -> Result<SceneBuilder> {
        let mut b = SceneBuilder::new();
        b.add_model(path, Mat4::IDENTITY, None)?;
        Ok(b)
    }

    pub fn add_material(&mut self, m: Material) -> MaterialId {
        self.materials.push(m);
        (self.materials.len() - 1) as MaterialId
    }

    pub fn add_texture(&mut self, t: Texture) -> TextureId {
        self.textures.push(t);
        (self.textures.len() - 1) as TextureId
    }

    /// Loads a texture file once, however many materials use it.
    pub fn texture_file(&mut self, path: &Path) -> Result<TextureId> {
        if let Some(&id) = self.texture_cache.get(path) {
            return Ok(id);
        }
        self.inputs.push(path.to_path_buf());
        let id = self.add_texture(Texture::load(path)?);
        self.texture_cache.insert(path.to_path_buf(), id);
        Ok(id)
    }

    /// Adds a finished mesh (validated, normals filled in).
    pub fn add_mesh(&mut self, mut mesh: Mesh, smooth: bool) -> Result<()> {
        self.dropped_triangles += mesh.finish(smooth)?;
        if !mesh.indices.is_empty() {
            self.meshes.push(mesh);
        }
        Ok(())
    }

    fn add_model(&mut self, path: &Path, xform: Mat4, material: Option<MaterialId>) -> Result<()> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        let before = self.meshes.len();
        self.inputs.push(path.to_path_buf());
        match ext.as_str() {
            "gltf" | "glb" => gltf_import::import(path, xform, material, self)?,
            "obj" => obj_import::import(path, xform, material, self)?,
            _ => bail!(
                "{}: unknown mesh type (expected .obj, .gltf or .glb)",
                path.display()
            ),
        }
        if self.meshes.len() == before {
            bail!("{}: the file holds no triangles", path.display());
        }
        Ok(())
    }

    /// Validates everything, builds the acceleration structure and the camera.
    pub fn finish(mut self, source: &Path) -> Result<Scene> {
        if self.meshes.is_empty() && self.spheres.is_empty() {
            bail!("the scene has no geometry (add an [[object]])");
        }
        if self.materials.is_empty() {
            bail!("internal: no materials");
        }
        for (i, m) in self.materials.iter().enumerate() {
            m.validate().with_context(|| format!("material {i}"))?;
        }
        if self.dropped_triangles > 0 {
            self.warnings.push(format!(
                "{}: dropped {} zero-area triangles",
                source.display(),
                self.dropped_triangles
            ));
        }
        let s = &self.settings;
        if s.spp == 0 {
            bail!("render.spp must be at least 1");
        }
        if s.max_distance.is_nan() || s.max_distance <= 0.0 {
            bail!("render.max_distance = {} must be positive", s.max_distance);
        }
        if !(s.ro_exponent.is_finite() && s.ro_exponent >= 0.0) {
            bail!(
                "render.ro_exponent = {} must be finite and ≥ 0",
                s.ro_exponent
            );
        }

        let mut triangles = Vec::new();
        let mut tri_owner = Vec::new();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (mi, m) in self.meshes.iter().enumerate() {
            for t in 0..m.indices.len() {
                let tri = m.triangle(t);
                for p in tri {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
                triangles.push(tri);
                tri_owner.push((mi as u32, t as u32));
            }
        }
        if triangles.len() > u32::MAX as usize / 2 {
            bail!("too many triangles ({})", triangles.len());
        }
        let spheres: Vec<Sphere> = self
            .spheres
            .iter()
            .map(|s| Sphere {
                center: s.center,
                radius: s.radius,
            })
            .collect();
        for s in &spheres {
            lo = lo.min(s.center - Vec3::splat(s.radius));
            hi = hi.max(s.center + Vec3::splat(s.radius));
        }
        let center = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length();
        let accel = Accel::build(&triangles, &spheres);

        let camera = self.camera_for(center, radius)?;
        Ok(Scene {
            camera,
            background: self.background,
            settings: self.settings,
            meshes: self.meshes,
            spheres: self.spheres,
            materials: self.materials,
            textures: self.textures,
            environment: self.environment,
            lights: self.lights,
            source: source.to_path_buf(),
            inputs: self.inputs,
            warnings: self.warnings,
            accel,
            tri_owner,
            bounding_sphere: (center, radius),
        })
    }

    /// The scene file's camera, else the first model camera, else the automatic one; the
    /// field of view from `fov_y`, the lens keys, the plate's EXIF, the model camera or the
    /// default, in that order. Warnings (a plate without lens data) go to `self.warnings`.
    fn camera_for(&mut self, center: Vec3, radius: f32) -> Result<Camera> {
        let plate = match &self.background {
            Some(p) => Some((p.clone(), ibl_image::read_dimensions(p)?)),
            None => None,
        };
        let (w, h) = self.film_size(plate.as_ref().map(|p| p.1));
        let field = self.field_of_view(plate.as_ref(), w, h)?;
        let c = &self.camera;
        let up = c.up.map_or(Vec3::Y, Vec3::from);
        let (fov, field) = match (field, &self.model_camera) {
            (Some(f), _) => f,
            // The model's own camera is used with its own field unless the scene gives one.
            (None, Some(mc)) if c.from.is_none() && c.to.is_none() => match mc.ortho_ymag {
                Some(ymag) => {
                    let camera = Camera::orthographic(mc.from, mc.forward, mc.up, ymag, w, h);
                    return camera.context("invalid camera");
                }
                None => (mc.fov_y_deg, FieldOfView::Model),
            },
            (None, _) => (40.0, FieldOfView::Default),
        };
        let camera = match (c.from, c.to, &self.model_camera) {
            (Some(from), Some(to), _) => Camera::look_at(from.into(), to.into(), up, fov, w, h),
            (Some(_), None, _) | (None, Some(_), _) => {
                bail!("[camera] needs both `from` and `to`")
            }
            (None, None, Some(mc)) => Camera::with_direction(mc.from, mc.forward, mc.up, fov, w, h),
            (None, None, None) => Camera::auto(center, radius, fov, w, h),
        };
        let mut camera = camera.context("invalid camera")?;
        camera.field = field;
        Ok(camera)
    }

    /// The film size: `[camera] width` and `height`, a missing one from the aspect of the
    /// plate, else of the model camera when it is the one used (no `from`/`to`), 512 where
    /// nothing says.
    fn film_size(&self, plate: Option<(usize, usize)>) -> (u32, u32) {
        let c = &self.camera;
        let model_used = c.from.is_none() && c.to.is_none();
        let model_aspect = self.model_camera.as_ref().and_then(|m| m.aspect);
        let aspect = plate
            .map(|(w, h)| w as f32 / h as f32)
            .or(model_aspect.filter(|_| model_used));
        match (c.width, c.height, aspect) {
            (Some(w), Some(h), _) => (w, h),
            (Some(w), None, Some(a)) => (w, ((w as f32 / a).round() as u32).max(1)),
            (None, Some(h), Some(a)) => (((h as f32 * a).round() as u32).max(1), h),
            (w, h, None) => (w.unwrap_or(512), h.unwrap_or(512)),
            (None, None, Some(a)) => (512, ((512.0 / a).round() as u32).max(1)),
        }
    }

    /// The field of view the scene asks for (`fov_y`, the lens keys, else the plate's EXIF
    /// lens), or `None` (a plate without lens data adds a warning).
    fn field_of_view(
        &mut self,
        plate: Option<&(PathBuf, (usize, usize))>,
        w: u32,
        h: u32,
    ) -> Result<Option<(f32, FieldOfView)>> {
        match (self.camera.fov_y, self.lens_keys()?) {
            (Some(f), _) => return Ok(Some((f, FieldOfView::FovY))),
            (None, Some(l)) => return Ok(Some((l.fov_y_deg(w, h), FieldOfView::Lens(l)))),
            (None, None) => {}
        }
        let Some((path, (pw, ph))) = plate else {
            return Ok(None);
        };
        let exif = ibl_image::read_exif(path)?.unwrap_or_default();
        let Some((lens, tags)) = Lens::from_exif(&exif, *pw, *ph) else {
            self.warnings.push(format!(
                "{}: the background plate records no lens (FocalLength with FocalPlaneXResolution, or FocalLengthIn35mmFilm); give [camera] fov_y, or focal_length and sensor_width, to match it",
                path.display()
            ));
            return Ok(None);
        };
        Ok(Some((
            lens.fov_y_deg(w, h),
            FieldOfView::PlateExif(lens, tags),
        )))
    }

    /// `[camera] focal_length` and `sensor_width`, checked: both or neither, positive, and not
    /// with `fov_y`.
    fn lens_keys(&self) -> Result<Option<Lens>> {
        let c = &self.camera;
        let lens = match (c.focal_length, c.sensor_width) {
            (None, None) => return Ok(None),
            (Some(f), Some(s)) => Lens {
                focal_mm: f64::from(f),
                sensor_width_mm: f64::from(s),
            },
            (Some(_), None) => bail!("[camera] `focal_length` needs `sensor_width` (mm)"),
            (None, Some(_)) => bail!("[camera] `sensor_width` needs `focal_length` (mm)"),
        };
        if c.fov_y.is_some() {
            bail!("[camera] takes either `fov_y` or `focal_length` and `sensor_width`, not both");
        }
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(lens.focal_mm) && ok(lens.sensor_width_mm)) {
            bail!(
                "[camera] focal_length = {} and sensor_width = {} must be positive (mm)",
                lens.focal_mm,
                lens.sensor_width_mm
            );
        }
        Ok(Some(lens))
    }
}

/// Degrees about X, then Y, then Z: R = Rz·Ry·Rx.
fn rotation(deg: [f32; 3]) -> Quat {
    let [x, y, z] = deg.map(f32::to_radians);
    Quat::from_rotation_z(z) * Quat::from_rotation_y(y) * Quat::from_rotation_x(x)
}

fn material_from_spec(spec: MaterialSpec, dir: &Path, b: &mut SceneBuilder) -> Result<Material> {
    Ok(match spec {
        MaterialSpec::Diffuse { albedo, texture } => {
            let texture = texture.map(|t| b.texture_file(&dir.join(t))).transpose()?;
            Material::Diffuse {
                albedo: albedo.into(),
                texture,
            }
        }
        MaterialSpec::Phong {
            kd,
            ks,
            exponent,
            kd_texture,
        } => {
            let kd_texture = kd_texture
                .map(|t| b.texture_file(&dir.join(t)))
                .transpose()?;
            Material::Phong {
                kd: kd.into(),
                ks: ks.into(),
                exponent,
                kd_texture,
            }
        }
        MaterialSpec::Measured { file } => {
            let file = dir.join(file);
            if !file.is_file() {
                bail!("measured material file {} does not exist", file.display());
            }
            b.inputs.push(file.clone());
            Material::Measured { file }
        }
    })
}

/// Parses and loads a `.toml` scene file.
pub(crate) fn load_scene_file(path: &Path) -> Result<SceneBuilder> {
    // Size-checked like every input: a scene path could name a huge or endless file.
    let bytes = crate::input_file::read(path).context("cannot read scene file")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{}: a scene file must be UTF-8 text", path.display()))?;
    let file: SceneFile = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut b = SceneBuilder::new();
    b.inputs.push(path.to_path_buf());
    let ctx = |what: String| format!("{}: {what}", path.display());

    if let Some(r) = file.render {
        let s = &mut b.settings;
        s.mode = r.mode.unwrap_or(s.mode);
        s.spp = r.spp.unwrap_or(s.spp);
        s.seed = r.seed.unwrap_or(s.seed);
        s.max_distance = r.max_distance.unwrap_or(s.max_distance);
        s.ro_exponent = r.ro_exponent.unwrap_or(s.ro_exponent);
        s.strategy = r.strategy.unwrap_or(s.strategy);
        s.compensated = r.compensated.unwrap_or(s.compensated);
    }
    if let Some(e) = file.environment {
        let ball = ball_desc(&e).map_err(|m| anyhow::anyhow!(ctx(format!("[environment] {m}"))))?;
        let source = match (e.file, e.constant) {
            (Some(_), Some(_)) => bail!(ctx(
                "[environment] takes either `file` or `constant`, not both".into()
            )),
            (Some(f), None) => {
                b.inputs.push(dir.join(&f));
                EnvironmentSource::File {
                    path: dir.join(f),
                    mapping: e.mapping,
                }
            }
            (None, c) => {
                if e.mapping.is_some() {
                    bail!(ctx("[environment] `mapping` needs a `file`".into()));
                }
                let c: Rgb = c.map_or(Rgb::ONE, Rgb::from);
                if !(c.is_finite() && c.min_element() >= 0.0) {
                    bail!(ctx(format!(
                        "[environment] constant {c} must be finite and non-negative"
                    )));
                }
                EnvironmentSource::Constant(c)
            }
        };
        if !(e.scale.is_finite()
            && e.scale >= 0.0
            && e.rotate_y.is_finite()
            && e.rotate.iter().all(|x| x.is_finite()))
        {
            bail!(ctx(
                "[environment] scale must be finite and ≥ 0, rotate_y and rotate finite".into()
            ));
        }
        if ball.any() && matches!(source, EnvironmentSource::Constant(_)) {
            bail!(ctx(
                "[environment] crop, detect, ball_fov and ball_reflectance need a `file`".into()
            ));
        }
        b.environment = EnvironmentDesc {
            source,
            rotate_y: e.rotate_y,
            rotate: e.rotate,
            ball,
            scale: e.scale,
            mirror: e.mirror,
            hide: e.hide,
        };
    }
    for (i, l) in file.light.iter().enumerate() {
        let ok = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
        let valid = match l {
            LightDesc::Point {
                position,
                intensity,
            } => ok(position) && ok(intensity) && intensity.iter().all(|&x| x >= 0.0),
            LightDesc::Directional {
                direction,
                irradiance,
            } => {
                ok(direction)
                    && ok(irradiance)
                    && Vec3::from(*direction).length() > 0.0
                    && irradiance.iter().all(|&x| x >= 0.0)
            }
            LightDesc::Sun {
                direction,
                angular_radius,
                radiance,
            } => {
                ok(direction)
                    && ok(radiance)
                    && Vec3::from(*direction).length() > 0.0
                    && radiance.iter().all(|&x| x >= 0.0)
                    && *angular_radius > 0.0
                    && *angular_radius <= 90.0
            }
        };
        if !valid {
            bail!(ctx(format!(
                "light {i} has non-finite, negative or zero-length values (a sun's angular_radius must lie in (0, 90] degrees)"
            )));
        }
    }
    b.lights = file.light;
    b.camera = file.camera.unwrap_or_default();
    if let Some(plate) = &b.camera.background {
        let plate = dir.join(plate);
        b.inputs.push(plate.clone());
        b.background = Some(plate);
    }

    for (i, obj) in file.object.into_iter().enumerate() {
        let what = format!("object {} ", i + 1);
        let scale = match obj.scale {
            None => Vec3::ONE,
            Some(ScaleSpec::Uniform(s)) => Vec3::splat(s),
            Some(ScaleSpec::PerAxis(s)) => Vec3::from(s),
        };
        let rot = rotation(obj.rotate.unwrap_or([0.0; 3]));
        let trans = Vec3::from(obj.translate.unwrap_or([0.0; 3]));
        if !(scale.is_finite() && trans.is_finite() && rot.is_finite())
            || scale.x * scale.y * scale.z == 0.0
        {
            bail!(ctx(format!("{what}has a non-finite or zero transform")));
        }
        let xform = Mat4::from_scale_rotation_translation(scale, rot, trans);
        let material = match obj.material {
            Some(spec) => {
                let m = material_from_spec(spec, dir, &mut b)
                    .with_context(|| ctx(format!("{what}material")))?;
                Some(b.add_material(m))
            }
            None => None,
        };
        let default_material = |b: &mut SceneBuilder| {
            material.unwrap_or_else(|| b.add_material(Material::default_diffuse()))
        };
        match (obj.mesh, obj.sphere, obj.plane) {
            (Some(mesh), None, None) => {
                let mesh_path = dir.join(&mesh);
                b.add_model(&mesh_path, xform, material)
                    .with_context(|| ctx(format!("{what}(mesh {})", mesh.display())))?;
            }
            (None, Some(s), None) => {
                let center = xform.transform_point3(Vec3::from(s.center));
                let uniform = (scale.x - scale.y).abs() <= 1e-6 * scale.x.abs()
                    && (scale.x - scale.z).abs() <= 1e-6 * scale.x.abs();
                if !uniform {
                    bail!(ctx(format!(
                        "{what}: a sphere takes a uniform scale, not {scale}"
                    )));
                }
                let radius = s.radius * scale.x.abs();
                if !(radius.is_finite() && radius > 0.0 && center.is_finite()) {
                    bail!(ctx(format!(
                        "{what}: sphere radius {} must be positive and its centre finite",
                        s.radius
                    )));
                }
                let m = default_material(&mut b);
                b.spheres.push(SphereShape {
                    center,
                    radius,
                    material: m,
                });
            }
            (None, None, Some(p)) => {
                let m = default_material(&mut b);
                let plane = Plane {
                    point: p.point.into(),
                    normal: p.normal.into(),
                    size: p.size,
                };
                let mut mesh = plane.to_mesh(&format!("{} {what}(plane)", path.display()), m)?;
                let nx = xform.inverse().transpose();
                for v in &mut mesh.positions {
                    *v = xform.transform_point3(*v);
                }
                for n in &mut mesh.normals {
                    *n = nx.transform_vector3(*n).normalize();
                }
                b.add_mesh(mesh, false)?;
            }
            _ => bail!(ctx(format!(
                "{what}needs exactly one of `mesh`, `sphere` or `plane`"
            ))),
        }
    }
    Ok(b)
}
