//! The TOML scene file: its schema, and how each table becomes calls on a [`SceneBuilder`].
//!
//! Paths in a scene file are relative to the file (or to the base folder given with the text). The schema is strict: unknown keys and
//! unknown material, light or shape types are errors that name the key and the file (serde's
//! `deny_unknown_fields` and TOML's line/column report).

use crate::aov::{Aov, AovSet};
use crate::builder::{CameraDesc, SceneBuilder};
use crate::light::{BallDesc, EnvironmentDesc, EnvironmentSource, LightDesc};
use crate::material::{Material, MaterialId};
use crate::role::Role;
use crate::settings::{Mode, RenderOptions, Strategy};
use crate::shapes::Plane;
use anyhow::{Context, Result, anyhow, bail};
use ibl_core::{Mat4, Quat, Rgb, Vec3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Option<CameraDesc>,
    render: Option<RenderSpec>,
    environment: Option<EnvironmentSpec>,
    #[serde(default)]
    object: Vec<ObjectSpec>,
    #[serde(default)]
    light: Vec<LightDesc>,
    animation: Option<crate::animation::AnimationSpec>,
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
    aov: Option<Vec<Aov>>,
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
    /// `visible` (default), `catcher` or `holdout`; any other value is serde's error naming
    /// the key and the expected values.
    role: Option<Role>,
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

/// Degrees about X, then Y, then Z: R = Rz·Ry·Rx.
fn rotation(deg: [f32; 3]) -> Quat {
    let [x, y, z] = deg.map(f32::to_radians);
    Quat::from_rotation_z(z) * Quat::from_rotation_y(y) * Quat::from_rotation_x(x)
}

/// A material table as a [`Material`], loading its texture (once per file) and checking that
/// a measured material's pack exists.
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
            b.input(&file);
            Material::Measured { file }
        }
    })
}

/// Replaces the values `file`'s animation keys at `frame` (frame 0 when `None`); a frame
/// asked of a file without `[animation]` is an error.
fn apply_animation(file: &mut SceneFile, frame: Option<u32>) -> Result<()> {
    use crate::animation::{Animation, KeyValue, Target};
    let Some(spec) = file.animation.take() else {
        if let Some(k) = frame {
            bail!("frame {k} asked, but the scene has no [animation]");
        }
        return Ok(());
    };
    let anim = Animation::from_spec(spec)?;
    let objects = file.object.len();
    for (target, value) in anim.at(frame.unwrap_or(0))? {
        let v = value.as_vector();
        let s = match value {
            KeyValue::Scalar(s) => s,
            KeyValue::Vector(_) => f32::NAN, // a vector target never reads it
        };
        let object = |n: usize| -> Result<usize> {
            if n > objects {
                bail!("[animation] animates object {n}, the file has {objects} objects");
            }
            Ok(n - 1)
        };
        let camera = &mut file.camera;
        match target {
            Target::CameraFrom => camera.get_or_insert_default().from = Some(v),
            Target::CameraTo => camera.get_or_insert_default().to = Some(v),
            Target::CameraFovY => camera.get_or_insert_default().fov_y = Some(s),
            Target::EnvironmentRotateY | Target::EnvironmentRotate | Target::EnvironmentScale => {
                let Some(e) = file.environment.as_mut() else {
                    bail!("[animation] animates the environment, the file has no [environment]");
                };
                match target {
                    Target::EnvironmentRotateY => e.rotate_y = s,
                    Target::EnvironmentRotate => e.rotate = v,
                    _ => e.scale = s,
                }
            }
            Target::ObjectTranslate(n) => {
                let i = object(n)?;
                file.object[i].translate = Some(v);
            }
            Target::ObjectRotate(n) => {
                let i = object(n)?;
                file.object[i].rotate = Some(v);
            }
            Target::ObjectScale(n) => {
                let i = object(n)?;
                file.object[i].scale = Some(match value {
                    KeyValue::Scalar(x) => ScaleSpec::Uniform(x),
                    KeyValue::Vector(x) => ScaleSpec::PerAxis(x),
                });
            }
        }
    }
    Ok(())
}

/// Reads and parses a `.toml` scene file (size-checked like every input: a scene path could
/// name a huge or endless file); an animated file at `frame` (frame 0 when `None`), whose keyed
/// values replace the file's own before anything is built.
pub(crate) fn load(path: &Path, frame: Option<u32>) -> Result<SceneBuilder> {
    let bytes = crate::input_file::read(path).context("cannot read scene file")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow!("{}: a scene file must be UTF-8 text", path.display()))?;
    let mut b = SceneBuilder::new();
    b.source(path).input(path);
    parse(&text, path.parent().unwrap_or(Path::new(".")), b, frame)
}

/// Parses scene-file text into `b`, resolving paths against `dir`; messages start with
/// `b`'s source name.
pub(crate) fn parse(
    text: &str,
    dir: &Path,
    mut b: SceneBuilder,
    frame: Option<u32>,
) -> Result<SceneBuilder> {
    let name = b.source_name();
    let mut file: SceneFile = toml::from_str(text)
        .map_err(|e| anyhow!("{}: {}", name.display(), e.to_string().trim_end()))?;
    apply_animation(&mut file, frame).map_err(|e| anyhow!("{}: {e:#}", name.display()))?;
    let ctx = |what: String| anyhow!("{}: {what}", name.display());
    if let Some(r) = file.render {
        let opts = render_options(r).map_err(|e| ctx(format!("render.aov: {e}")))?;
        b.settings(opts).map_err(|e| ctx(format!("render.{e}")))?;
    }
    if let Some(e) = file.environment {
        let desc = environment(e, dir, &mut b).map_err(|m| ctx(format!("[environment] {m}")))?;
        b.environment(desc)
            .map_err(|e| ctx(format!("[environment] {e}")))?;
    }
    for (i, l) in file.light.into_iter().enumerate() {
        b.light(l).map_err(|e| ctx(format!("light {i} has {e}")))?;
    }
    let mut camera = file.camera.unwrap_or_default();
    if let Some(plate) = &mut camera.background {
        *plate = dir.join(&*plate);
        b.input(plate);
    }
    b.camera(camera);
    for (i, obj) in file.object.into_iter().enumerate() {
        object(obj, &format!("object {} ", i + 1), dir, &name, &mut b)?;
    }
    Ok(b)
}

/// The `[render]` table over the defaults; fails on a pass listed twice.
fn render_options(r: RenderSpec) -> Result<RenderOptions> {
    let d = RenderOptions::default();
    let aovs = match &r.aov {
        Some(list) => AovSet::from_list(list)?,
        None => d.aovs,
    };
    Ok(RenderOptions {
        mode: r.mode.unwrap_or(d.mode),
        spp: r.spp.unwrap_or(d.spp),
        seed: r.seed.unwrap_or(d.seed),
        max_distance: r.max_distance.unwrap_or(d.max_distance),
        ro_exponent: r.ro_exponent.unwrap_or(d.ro_exponent),
        strategy: r.strategy.unwrap_or(d.strategy),
        compensated: r.compensated.unwrap_or(d.compensated),
        aovs,
        ..d
    })
}

/// The `[environment]` table as a description (its file recorded as an input); the checks
/// of its values are the builder's.
fn environment(
    e: EnvironmentSpec,
    dir: &Path,
    b: &mut SceneBuilder,
) -> std::result::Result<EnvironmentDesc, String> {
    let ball = ball_desc(&e)?;
    let source = match (e.file, e.constant) {
        (Some(_), Some(_)) => return Err("takes either `file` or `constant`, not both".into()),
        (Some(f), None) => {
            b.input(&dir.join(&f));
            EnvironmentSource::File {
                path: dir.join(f),
                mapping: e.mapping,
            }
        }
        (None, c) => {
            if e.mapping.is_some() {
                return Err("`mapping` needs a `file`".into());
            }
            EnvironmentSource::Constant(c.map_or(Rgb::ONE, Rgb::from))
        }
    };
    Ok(EnvironmentDesc {
        source,
        rotate_y: e.rotate_y,
        rotate: e.rotate,
        ball,
        scale: e.scale,
        mirror: e.mirror,
        hide: e.hide,
    })
}

/// One `[[object]]`: its shape (`shape`), and its role given to every material the object
/// made (each object's materials are its own: a material table, the default, or the ones a
/// model file's import adds). `what` names it in messages, after the file `name`.
fn object(
    obj: ObjectSpec,
    what: &str,
    dir: &Path,
    name: &Path,
    b: &mut SceneBuilder,
) -> Result<()> {
    let role = obj.role.unwrap_or_default();
    let first = b.material_count();
    shape(obj, what, dir, name, b)?;
    if role.is_stand_in() {
        for m in first..b.material_count() {
            b.role(m as MaterialId, role)?;
        }
    }
    Ok(())
}

/// One `[[object]]`'s geometry: its transform, its material (or a default diffuse one of its
/// own), and its mesh file, sphere or plane.
fn shape(obj: ObjectSpec, what: &str, dir: &Path, name: &Path, b: &mut SceneBuilder) -> Result<()> {
    let ctx = |m: String| anyhow!("{}: {what}{m}", name.display());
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
        return Err(ctx("has a non-finite or zero transform".into()));
    }
    let xform = Mat4::from_scale_rotation_translation(scale, rot, trans);
    let material = match obj.material {
        Some(spec) => {
            let m = material_from_spec(spec, dir, b)
                .with_context(|| format!("{}: {what}material", name.display()))?;
            Some(b.material(m))
        }
        None => None,
    };
    let own_material =
        |b: &mut SceneBuilder| material.unwrap_or_else(|| b.material(Material::default_diffuse()));
    match (obj.mesh, obj.sphere, obj.plane) {
        (Some(mesh), None, None) => b
            .model(&dir.join(&mesh), xform, material)
            .with_context(|| format!("{}: {what}(mesh {})", name.display(), mesh.display())),
        (None, Some(s), None) => {
            let uniform = (scale.x - scale.y).abs() <= 1e-6 * scale.x.abs()
                && (scale.x - scale.z).abs() <= 1e-6 * scale.x.abs();
            if !uniform {
                return Err(ctx(format!(
                    ": a sphere takes a uniform scale, not {scale}"
                )));
            }
            let center = xform.transform_point3(Vec3::from(s.center));
            let m = own_material(b);
            b.sphere(center, s.radius * scale.x.abs(), m)
                .map_err(|e| ctx(format!(": {e} (radius {} in the file)", s.radius)))
        }
        (None, None, Some(p)) => {
            let m = own_material(b);
            let plane = Plane {
                point: p.point.into(),
                normal: p.normal.into(),
                size: p.size,
            };
            b.plane(
                &plane,
                xform,
                m,
                &format!("{} {what}(plane)", name.display()),
            )
        }
        _ => Err(ctx(
            "needs exactly one of `mesh`, `sphere` or `plane`".into()
        )),
    }
}
