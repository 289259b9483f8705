//! Scene materials turned into BRDFs: measured tables are loaded once per render, textured
//! parameters are looked up per hit.

use anyhow::{Context, Result};
use ibl_brdf::{Brdf, Tabulated};
use ibl_core::Vec2;
use ibl_scene::{Material, Scene};
use std::borrow::Cow;
use std::sync::Arc;

/// The BRDF of every scene material, built once per render.
pub struct Materials {
    /// One BRDF per material, with untextured parameters (a textured one is rebuilt per hit).
    brdfs: Vec<Brdf>,
}

impl Materials {
    /// Loads the measured tables the scene's materials name.
    pub fn load(scene: &Scene) -> Result<Materials> {
        let mut brdfs = Vec::with_capacity(scene.materials().len());
        for m in scene.materials() {
            let brdf = match m {
                Material::Diffuse { albedo, .. } => Brdf::diffuse(*albedo),
                Material::Phong {
                    kd, ks, exponent, ..
                } => Brdf::phong(*kd, *ks, *exponent),
                Material::Measured { file } => {
                    let t: Tabulated = ibl_brdf::load_pack(file).with_context(|| {
                        format!("{}: measured material", scene.source.display())
                    })?;
                    Brdf::measured(Arc::new(t))
                }
            };
            brdfs.push(brdf);
        }
        Ok(Materials { brdfs })
    }

    /// The BRDF of material `id` at texture coordinates `uv`: borrowed when the material is
    /// untextured (no per-hit work, no reference counting on shared tables), rebuilt with the
    /// texture's colour otherwise.
    #[inline]
    pub fn brdf<'a>(&'a self, scene: &Scene, id: u32, uv: Vec2) -> Cow<'a, Brdf> {
        let i = id as usize;
        let m = &scene.materials()[i];
        if !m.is_textured() {
            return Cow::Borrowed(&self.brdfs[i]);
        }
        Cow::Owned(match m {
            Material::Phong { ks, exponent, .. } => {
                Brdf::phong(m.diffuse_at(scene.textures(), uv), *ks, *exponent)
            }
            _ => Brdf::diffuse(m.diffuse_at(scene.textures(), uv)),
        })
    }
}
