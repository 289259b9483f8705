//! Assembling a [`Scene`] piece by piece: the one way geometry, materials, textures, lights,
//! the environment, the camera and the settings get into a scene, whether they come from a
//! TOML file, a glTF or OBJ model, or code.
//!
//! Every piece is checked as it is added (errors name the piece), and [`SceneBuilder::build`]
//! checks the whole, chooses the camera and builds the acceleration structure once: a built
//! `Scene`'s geometry cannot change behind its accel.

use crate::camera::{Camera, FieldOfView, Lens};
use crate::light::{EnvironmentDesc, EnvironmentSource, LightDesc};
use crate::material::{Material, MaterialId};
use crate::mesh::Mesh;
use crate::role::Role;
use crate::settings::RenderOptions;
use crate::shapes::{Plane, SphereShape};
use crate::texture::{Texture, TextureId};
use crate::{Scene, gltf_import, obj_import};
use anyhow::{Context, Result, bail, ensure};
use ibl_accel::{Accel, Sphere};
use ibl_core::{Mat3, Mat4, Vec3};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What a scene says about its camera; unset fields are chosen by [`SceneBuilder::build`]:
/// without `from`/`to` the first camera of a model file, else one that frames the geometry;
/// the size from `width`/`height`, the background plate's or the model camera's aspect
/// ratio, else 512; the field of view from `fov_y`, the lens keys, the plate's EXIF lens,
/// the model camera, else 40°.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Eye position.
    pub from: Option<[f32; 3]>,
    /// Point looked at.
    pub to: Option<[f32; 3]>,
    /// Up direction (default +Y).
    pub up: Option<[f32; 3]>,
    /// Vertical field of view, degrees (default 40, or the model camera's).
    pub fov_y: Option<f32>,
    /// Focal length, mm (with `sensor_width`: the alternative to `fov_y`).
    pub focal_length: Option<f32>,
    /// Sensor width, mm.
    pub sensor_width: Option<f32>,
    /// Image width in pixels.
    pub width: Option<u32>,
    /// Image height in pixels.
    pub height: Option<u32>,
    /// The background plate (a photograph): its aspect sizes the film and its EXIF lens
    /// gives the field of view when nothing else does. A scene file's is relative to the
    /// file; the builder reads the path as given.
    pub background: Option<PathBuf>,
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

/// Builds a [`Scene`] from geometry, materials, textures, lights, an environment, a camera
/// and settings given in any order; material and texture ids are the indices the `material`
/// and `texture` calls return.
pub struct SceneBuilder {
    meshes: Vec<Mesh>,
    spheres: Vec<SphereShape>,
    materials: Vec<Material>,
    /// Roles set by [`SceneBuilder::role`] (materials not named here are visible).
    roles: HashMap<MaterialId, Role>,
    textures: Vec<Texture>,
    texture_cache: HashMap<PathBuf, TextureId>,
    pub(crate) model_camera: Option<ModelCamera>,
    camera: CameraDesc,
    settings: RenderOptions,
    environment: EnvironmentDesc,
    lights: Vec<LightDesc>,
    dropped_triangles: usize,
    source: PathBuf,
    inputs: Vec<PathBuf>,
    warnings: Vec<String>,
}

impl Default for SceneBuilder {
    fn default() -> Self {
        SceneBuilder::new()
    }
}

impl SceneBuilder {
    /// An empty scene: no geometry, a uniform white sky, default settings and camera.
    pub fn new() -> Self {
        SceneBuilder {
            meshes: Vec::new(),
            spheres: Vec::new(),
            materials: Vec::new(),
            roles: HashMap::new(),
            textures: Vec::new(),
            texture_cache: HashMap::new(),
            model_camera: None,
            camera: CameraDesc::default(),
            settings: RenderOptions::default(),
            environment: EnvironmentDesc::default(),
            lights: Vec::new(),
            dropped_triangles: 0,
            source: PathBuf::from("(scene built in code)"),
            inputs: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Names where the scene comes from ([`Scene::source`], the prefix of messages).
    pub fn source(&mut self, name: impl Into<PathBuf>) -> &mut Self {
        self.source = name.into();
        self
    }

    /// The name [`Self::source`] set.
    pub(crate) fn source_name(&self) -> PathBuf {
        self.source.clone()
    }

    /// Records a file the scene reads, so that no output may overwrite it ([`Scene::inputs`]).
    pub fn input(&mut self, path: &Path) -> &mut Self {
        self.inputs.push(path.to_path_buf());
        self
    }

    /// Adds a warning for [`Scene::warnings`] (something a loader could not honour).
    pub fn warn(&mut self, message: String) -> &mut Self {
        self.warnings.push(message);
        self
    }

    /// Adds a material; returns its id.
    pub fn material(&mut self, m: Material) -> MaterialId {
        self.materials.push(m);
        (self.materials.len() - 1) as MaterialId
    }

    /// Gives every object of material `m` the role `role` (all are [`Role::Visible`] unless
    /// set): give a catcher or holdout a material of its own. Fails for a material that does
    /// not exist.
    pub fn role(&mut self, m: MaterialId, role: Role) -> Result<()> {
        ensure!(
            (m as usize) < self.materials.len(),
            "role {}: material {m} does not exist ({} materials)",
            role.name(),
            self.materials.len()
        );
        self.roles.insert(m, role);
        Ok(())
    }

    /// How many materials have been added (the next material's id).
    pub(crate) fn material_count(&self) -> usize {
        self.materials.len()
    }

    /// Adds a texture; returns its id.
    pub fn texture(&mut self, t: Texture) -> TextureId {
        self.textures.push(t);
        (self.textures.len() - 1) as TextureId
    }

    /// Loads a texture file once, however many materials use it.
    pub fn texture_file(&mut self, path: &Path) -> Result<TextureId> {
        if let Some(&id) = self.texture_cache.get(path) {
            return Ok(id);
        }
        self.inputs.push(path.to_path_buf());
        let id = self.texture(Texture::load(path)?);
        self.texture_cache.insert(path.to_path_buf(), id);
        Ok(id)
    }

    /// Adds a mesh given in object space, placed by `xform` (normals by its inverse
    /// transpose): validated, zero-area triangles dropped (counted in one warning), missing
    /// normals filled in (`smooth`: angle-weighted vertex normals, else flat ones). The one way
    /// every mesh enters a scene.
    pub fn mesh(&mut self, mut mesh: Mesh, xform: Mat4, smooth: bool) -> Result<()> {
        ensure!(xform.is_finite(), "{}: non-finite transform", mesh.name);
        let nmat = Mat3::from_mat4(xform).inverse().transpose();
        for p in &mut mesh.positions {
            *p = xform.transform_point3(*p);
        }
        for n in &mut mesh.normals {
            *n = nmat * *n;
        }
        self.dropped_triangles += mesh.finish(smooth)?;
        if !mesh.indices.is_empty() {
            self.meshes.push(mesh);
        }
        Ok(())
    }

    /// Adds an analytic sphere in world space.
    pub fn sphere(&mut self, center: Vec3, radius: f32, material: MaterialId) -> Result<()> {
        if !(radius.is_finite() && radius > 0.0 && center.is_finite()) {
            bail!("sphere radius {radius} must be positive and its centre {center} finite");
        }
        self.spheres.push(SphereShape {
            center,
            radius,
            material,
        });
        Ok(())
    }

    /// Adds a square plane (two triangles with exact normals), placed by `xform`; `name`
    /// names it in messages.
    pub fn plane(
        &mut self,
        plane: &Plane,
        xform: Mat4,
        material: MaterialId,
        name: &str,
    ) -> Result<()> {
        let mesh = plane.to_mesh(name, material)?;
        self.mesh(mesh, xform, false)
    }

    /// Adds the triangles of a model file (`.gltf`, `.glb`, `.obj`) placed by `xform`, with
    /// `material` instead of the file's own when given; a glTF file's first camera becomes
    /// the scene's camera unless one is set.
    pub fn model(&mut self, path: &Path, xform: Mat4, material: Option<MaterialId>) -> Result<()> {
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

    /// Sets the camera description.
    pub fn camera(&mut self, camera: CameraDesc) -> &mut Self {
        self.camera = camera;
        self
    }

    /// Adds an analytic light, refusing non-finite, negative or zero-length values.
    pub fn light(&mut self, light: LightDesc) -> Result<()> {
        if !light_is_valid(&light) {
            bail!(
                "non-finite, negative or zero-length values (a sun's angular_radius must lie in (0, 90] degrees)"
            );
        }
        self.lights.push(light);
        Ok(())
    }

    /// Sets the environment, refusing a negative or non-finite constant, scale or rotation
    /// and ball keys without a file.
    pub fn environment(&mut self, e: EnvironmentDesc) -> Result<()> {
        if let EnvironmentSource::Constant(c) = e.source {
            if !(c.is_finite() && c.min_element() >= 0.0) {
                bail!("constant {c} must be finite and non-negative");
            }
            if e.ball.any() {
                bail!("crop, detect, ball_fov and ball_reflectance need a `file`");
            }
        }
        if !(e.scale.is_finite()
            && e.scale >= 0.0
            && e.rotate_y.is_finite()
            && e.rotate.iter().all(|x| x.is_finite()))
        {
            bail!("scale must be finite and ≥ 0, rotate_y and rotate finite");
        }
        self.environment = e;
        Ok(())
    }

    /// Sets the render options, refusing invalid ones ([`RenderOptions::validate`]).
    pub fn settings(&mut self, s: RenderOptions) -> Result<()> {
        s.validate()?;
        self.settings = s;
        Ok(())
    }

    /// Checks the whole (geometry present, materials valid and referred to by valid ids),
    /// chooses the camera and builds the acceleration structure.
    pub fn build(mut self) -> Result<Scene> {
        if self.meshes.is_empty() && self.spheres.is_empty() {
            bail!("the scene has no geometry (add an [[object]])");
        }
        for (i, m) in self.materials.iter().enumerate() {
            m.validate().with_context(|| format!("material {i}"))?;
        }
        self.check_ids()?;
        if self.dropped_triangles > 0 {
            self.warnings.push(format!(
                "{}: dropped {} zero-area triangles",
                self.source.display(),
                self.dropped_triangles
            ));
        }
        let roles: Vec<Role> = (0..self.materials.len() as MaterialId)
            .map(|m| self.roles.get(&m).copied().unwrap_or_default())
            .collect();
        let geometry = Geometry::of(&self.meshes, &self.spheres, &roles)?;
        let camera = self.choose_camera(geometry.center, geometry.radius)?;
        Ok(Scene {
            camera,
            background: self.camera.background,
            settings: self.settings,
            meshes: self.meshes,
            spheres: self.spheres,
            materials: self.materials,
            textures: self.textures,
            environment: self.environment,
            lights: self.lights,
            source: self.source,
            inputs: self.inputs,
            warnings: self.warnings,
            accel: geometry.accel,
            roles,
            stand_ins: geometry.stand_ins,
            tri_owner: geometry.tri_owner,
            bounding_sphere: (geometry.center, geometry.radius),
        })
    }

    /// Every mesh, sphere and texture reference names something that exists (shading indexes
    /// by these ids without checking).
    fn check_ids(&self) -> Result<()> {
        let n = self.materials.len();
        let used = self.meshes.iter().map(|m| (m.material, m.name.as_str()));
        let used = used.chain(self.spheres.iter().map(|s| (s.material, "a sphere")));
        for (id, what) in used {
            ensure!(
                (id as usize) < n,
                "{what}: material {id} does not exist ({n} materials)"
            );
        }
        for (i, m) in self.materials.iter().enumerate() {
            if let Some(t) = m.texture()
                && t as usize >= self.textures.len()
            {
                bail!(
                    "material {i}: texture {t} does not exist ({} textures)",
                    self.textures.len()
                );
            }
        }
        Ok(())
    }

    /// The scene's camera if it gives `from` and `to`, else the first model camera, else
    /// the automatic one framing the bounding sphere (`center`, `radius`); the field of view
    /// from `fov_y`, the lens keys, the plate's EXIF, the model camera or the default, in that
    /// order. Warnings (a plate without lens data) go to the scene's warnings.
    fn choose_camera(&mut self, center: Vec3, radius: f32) -> Result<Camera> {
        let plate = match &self.camera.background {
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

    /// The film size: `width` and `height`, a missing one from the aspect of the plate,
    /// else of the model camera when it is the one used (no `from`/`to`), 512 where nothing
    /// says.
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

    /// `focal_length` and `sensor_width`, checked: both or neither, positive, and not with
    /// `fov_y`.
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

/// Whether a light's numbers are usable: finite, non-negative powers, non-zero directions,
/// a sun's angular radius in (0, 90] degrees.
fn light_is_valid(l: &LightDesc) -> bool {
    let ok = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
    let nonneg = |v: &[f32; 3]| ok(v) && v.iter().all(|&x| x >= 0.0);
    let dir = |v: &[f32; 3]| ok(v) && Vec3::from(*v).length() > 0.0;
    match l {
        LightDesc::Point {
            position,
            intensity,
        } => ok(position) && nonneg(intensity),
        LightDesc::Directional {
            direction,
            irradiance,
        } => dir(direction) && nonneg(irradiance),
        LightDesc::Sun {
            direction,
            angular_radius,
            radiance,
        } => dir(direction) && nonneg(radiance) && *angular_radius > 0.0 && *angular_radius <= 90.0,
    }
}

/// The acceleration structure over a scene's geometry, which triangle of which mesh each of
/// its triangles is, and the bounding sphere; and the accel over its catchers and holdouts
/// alone, if it has any.
struct Geometry {
    accel: Accel,
    stand_ins: Option<Accel>,
    tri_owner: Vec<(u32, u32)>,
    center: Vec3,
    radius: f32,
}

impl Geometry {
    fn of(meshes: &[Mesh], shapes: &[SphereShape], roles: &[Role]) -> Result<Geometry> {
        let mut triangles = Vec::new();
        let mut tri_owner = Vec::new();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (mi, m) in meshes.iter().enumerate() {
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
        let spheres: Vec<Sphere> = shapes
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
        let stand_ins = stand_in_accel(meshes, shapes, roles);
        Ok(Geometry {
            accel: Accel::build(&triangles, &spheres),
            stand_ins,
            tri_owner,
            center,
            radius,
        })
    }
}

/// The accel over the triangles and spheres whose material's role is a catcher or a holdout;
/// `None` when there are none (the same primitives as in the scene's accel, so the two
/// answer alike for them).
fn stand_in_accel(meshes: &[Mesh], shapes: &[SphereShape], roles: &[Role]) -> Option<Accel> {
    let stands_in = |m: MaterialId| roles[m as usize].is_stand_in();
    let triangles: Vec<[Vec3; 3]> = meshes
        .iter()
        .filter(|m| stands_in(m.material))
        .flat_map(|m| (0..m.indices.len()).map(|t| m.triangle(t)))
        .collect();
    let spheres: Vec<Sphere> = shapes
        .iter()
        .filter(|s| stands_in(s.material))
        .map(|s| Sphere {
            center: s.center,
            radius: s.radius,
        })
        .collect();
    (!triangles.is_empty() || !spheres.is_empty()).then(|| Accel::build(&triangles, &spheres))
}
