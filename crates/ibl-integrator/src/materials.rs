//! Scene materials turned into BRDFs: built (measured tables loaded, or given in memory) once
//! per world, textured parameters looked up per hit.

use anyhow::{Context, Result, bail};
use ibl_brdf::{Brdf, Tabulated};
use ibl_core::Vec2;
use ibl_scene::{Material, MaterialId, Scene};
use std::borrow::Cow;
use std::sync::Arc;

/// The BRDF of every scene material, built once.
pub struct Materials {
    /// One BRDF per material, with untextured parameters (a textured one is rebuilt per hit).
    brdfs: Vec<Brdf>,
}

impl Materials {
    /// The BRDF of each of the scene's materials: `given` where it names the material (a
    /// BRDF made in memory, which must not be a textured material's), else the material's
    /// own, loading the measured tables it names.
    pub fn new(scene: &Scene, mut given: Vec<(MaterialId, Brdf)>) -> Result<Materials> {
        let n = scene.materials().len();
        for (id, _) in &given {
            let Some(m) = scene.materials().get(*id as usize) else {
                bail!("a BRDF was given for material {id}, but the scene has {n} materials");
            };
            if m.is_textured() {
                bail!(
                    "a BRDF was given for material {id}, which is textured (its BRDF is rebuilt from the texture at every hit)"
                );
            }
        }
        let mut brdfs = Vec::with_capacity(n);
        for (i, m) in scene.materials().iter().enumerate() {
            // The last BRDF given for a material wins.
            let brdf = match given.iter().rposition(|(id, _)| *id as usize == i) {
                Some(k) => given.swap_remove(k).1,
                None => Self::own(m, scene)?,
            };
            brdfs.push(brdf);
        }
        Ok(Materials { brdfs })
    }

    /// The BRDF a material describes (its untextured parameters; measured tables loaded).
    fn own(m: &Material, scene: &Scene) -> Result<Brdf> {
        Ok(match m {
            Material::Diffuse { albedo, .. } => Brdf::diffuse(*albedo),
            Material::Phong {
                kd, ks, exponent, ..
            } => Brdf::phong(*kd, *ks, *exponent),
            Material::Measured { file } => {
                let t: Tabulated = ibl_brdf::load_pack(file)
                    .with_context(|| format!("{}: measured material", scene.source.display()))?;
                Brdf::measured(Arc::new(t))
            }
        })
    }

    /// The untextured BRDF of material `id`.
    #[inline]
    pub fn get(&self, id: MaterialId) -> &Brdf {
        &self.brdfs[id as usize]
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
