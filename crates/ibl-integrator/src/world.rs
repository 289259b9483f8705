//! The resolve stage: a [`Scene`] (what a file or a program describes) becomes a [`World`]
//! (what a render reads), loading once what the description names — the environment map and
//! the measured BRDF tables — or taking them as values made in memory.
//!
//! Rendering a world does no file I/O: everything slow or fallible about the inputs happens
//! here, once, however many frames, strategies or spp ladders are rendered from it.

use crate::lighting::{Lighting, analytic_lights};
use crate::materials::Materials;
use anyhow::Result;
use ibl_brdf::Brdf;
use ibl_envmap::EnvMap;
use ibl_image::Image;
use ibl_scene::{Camera, EnvironmentSource, MaterialId, Scene};

/// A scene resolved for rendering: its geometry (with the accel), its light (the
/// environment map and analytic lights, the environment's samplers built on first use), and
/// its materials' BRDFs. Read-only during a render; `Send + Sync`.
pub struct World {
    scene: Scene,
    lighting: Lighting,
    materials: Materials,
    /// The background plate at the film's size (linear RGBA), if the scene has one.
    plate: Option<Image>,
}

/// What resolving a world could not honour but did not refuse, one message each, naming the
/// file: the scene loaders' warnings first, then the resolve stage's own (an environment
/// map's NaN or negative texels). Libraries do not print: tools show these.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadReport {
    /// The warnings, in the order they arose.
    pub warnings: Vec<String>,
}

impl World {
    /// Resolves `scene`, loading the environment and the measured BRDFs it names (errors
    /// name the scene and the file).
    pub fn from_scene(scene: Scene) -> Result<(World, LoadReport)> {
        World::builder(scene).build()
    }

    /// Resolves `scene` with some parts given as values instead of loaded.
    pub fn builder(scene: Scene) -> WorldBuilder {
        WorldBuilder {
            scene,
            env: None,
            brdfs: Vec::new(),
            plate: None,
        }
    }

    /// The scene: geometry, camera, materials, descriptions.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Replaces the camera (a new view or resolution of the same world, e.g. an animation's
    /// frames): the camera is not part of what the resolve stage built.
    pub fn set_camera(&mut self, camera: Camera) {
        self.scene.camera = camera;
    }

    /// The environment and analytic lights.
    pub fn lighting(&self) -> &Lighting {
        &self.lighting
    }

    /// The untextured BRDF of material `id` (a textured material's BRDF varies over the
    /// surface and is rebuilt at every hit).
    pub fn brdf(&self, id: MaterialId) -> &Brdf {
        self.materials.get(id)
    }

    /// The background plate, at the film's size: renders are laid over it
    /// ([`crate::Accumulators::to_film_over`]).
    pub fn plate(&self) -> Option<&Image> {
        self.plate.as_ref()
    }

    pub(crate) fn materials(&self) -> &Materials {
        &self.materials
    }
}

/// A [`World`] with parts given in memory: [`World::builder`], then the parts, then
/// [`WorldBuilder::build`], which loads what was not given.
pub struct WorldBuilder {
    scene: Scene,
    env: Option<EnvMap>,
    brdfs: Vec<(MaterialId, Brdf)>,
    plate: Option<Image>,
}

impl WorldBuilder {
    /// The environment's radiance, instead of what the scene's `environment` describes (its
    /// `hide` flag still applies; its file, transform and scale do not). Its sampling choices
    /// are the renderer's ([`Lighting::sampled_env`]).
    pub fn environment(mut self, env: EnvMap) -> Self {
        self.env = Some(env);
        self
    }

    /// The BRDF of material `id`, instead of the one the material describes (e.g. a measured
    /// table made in memory); refused at [`Self::build`] for a textured material.
    pub fn brdf(mut self, id: MaterialId, brdf: Brdf) -> Self {
        self.brdfs.push((id, brdf));
        self
    }

    /// The background plate (linear RGBA of the film's size), instead of loading the scene's
    /// `[camera] background`; also gives a scene without one a plate.
    pub fn plate(mut self, plate: Image) -> Self {
        self.plate = Some(plate);
        self
    }

    /// Loads what was not given and resolves the world.
    pub fn build(self) -> Result<(World, LoadReport)> {
        let scene = self.scene;
        // Where the environment came from, for the report.
        let env_name = match (&self.env, &scene.environment.source) {
            (None, EnvironmentSource::File { path, .. }) => path.display().to_string(),
            _ => format!("{}: the environment", scene.source.display()),
        };
        let lighting = match self.env {
            Some(env) => Lighting::new(env, scene.environment.hide, analytic_lights(&scene)),
            None => Lighting::from_scene(&scene)?,
        };
        let materials = Materials::new(&scene, self.brdfs)?;
        let mut report = LoadReport {
            warnings: scene.warnings.clone(),
        };
        let (w, h) = (scene.camera.width, scene.camera.height);
        let plate = match (self.plate, &scene.background) {
            (Some(p), _) => {
                if (p.width, p.height) != (w as usize, h as usize) {
                    anyhow::bail!(
                        "{}: the plate given is {}x{}, the film {w}x{h}",
                        scene.source.display(),
                        p.width,
                        p.height
                    );
                }
                Some(p)
            }
            (None, Some(path)) => {
                let loaded = ibl_scene::plate::load_plate(path, w, h)?;
                report.warnings.extend(loaded.warnings);
                Some(loaded.image)
            }
            (None, None) => None,
        };
        let bad = lighting.env.bad_texels();
        if bad > 0 {
            report.warnings.push(format!(
                "{env_name}: {bad} texel(s) with NaN, infinite or negative values; treated as 0"
            ));
        }
        let world = World {
            scene,
            lighting,
            materials,
            plate,
        };
        Ok((world, report))
    }
}
