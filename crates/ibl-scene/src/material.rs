//! Materials as scenes describe them; the integrator turns them into BRDFs.

use crate::texture::{Texture, TextureId};
use ibl_core::{Rgb, Vec2};
use std::path::PathBuf;

/// Index of a material in [`crate::Scene::materials`].
pub type MaterialId = u32;

/// A surface material.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// Lambertian: fr = albedo/π, albedo optionally modulated by a texture.
    Diffuse {
        /// Diffuse reflectance.
        albedo: Rgb,
        /// Texture multiplying `albedo`.
        texture: Option<TextureId>,
    },
    /// Modified, energy-conserving Phong: fr = kd/π + ks·(n+2)/(2π)·cosⁿα.
    Phong {
        /// Diffuse reflectance.
        kd: Rgb,
        /// Specular reflectance.
        ks: Rgb,
        /// Phong exponent n.
        exponent: f32,
        /// Texture multiplying `kd`.
        kd_texture: Option<TextureId>,
    },
    /// A tabulated measured BRDF from a pack file (resolved relative to the scene file).
    Measured {
        /// The pack file.
        file: PathBuf,
    },
}

impl Material {
    /// The default material: diffuse grey 0.8.
    pub fn default_diffuse() -> Material {
        Material::Diffuse {
            albedo: Rgb::splat(0.8),
            texture: None,
        }
    }

    /// The Phong exponent, for reflection occlusion (`None` for non-Phong materials).
    pub fn phong_exponent(&self) -> Option<f32> {
        match self {
            Material::Phong { exponent, .. } => Some(*exponent),
            _ => None,
        }
    }

    /// Whether a texture modulates the diffuse colour (then, and only then, shading reads
    /// the hit's texture coordinates).
    pub fn is_textured(&self) -> bool {
        matches!(
            self,
            Material::Diffuse {
                texture: Some(_),
                ..
            } | Material::Phong {
                kd_texture: Some(_),
                ..
            }
        )
    }

    /// The texture modulating the diffuse colour, if any.
    pub fn texture(&self) -> Option<TextureId> {
        match self {
            Material::Diffuse { texture, .. } => *texture,
            Material::Phong { kd_texture, .. } => *kd_texture,
            Material::Measured { .. } => None,
        }
    }

    /// The diffuse colour at texture coordinates `uv` (the texture times the factor).
    pub fn diffuse_at(&self, textures: &[Texture], uv: Vec2) -> Rgb {
        let (base, tex) = match self {
            Material::Diffuse { albedo, texture } => (*albedo, *texture),
            Material::Phong { kd, kd_texture, .. } => (*kd, *kd_texture),
            Material::Measured { .. } => return Rgb::ZERO,
        };
        match tex {
            Some(t) => base * textures[t as usize].sample(uv),
            None => base,
        }
    }

    /// Checks the parameters' ranges (finite, non-negative, exponent ≥ 0).
    pub fn validate(&self) -> anyhow::Result<()> {
        let ok = |c: Rgb| c.is_finite() && c.min_element() >= 0.0;
        match self {
            Material::Diffuse { albedo, .. } => anyhow::ensure!(
                ok(*albedo),
                "diffuse albedo {albedo} must be finite and non-negative"
            ),
            Material::Phong {
                kd, ks, exponent, ..
            } => {
                anyhow::ensure!(
                    ok(*kd) && ok(*ks),
                    "phong kd {kd} and ks {ks} must be finite and non-negative"
                );
                anyhow::ensure!(
                    exponent.is_finite() && *exponent >= 0.0,
                    "phong exponent {exponent} must be finite and ≥ 0"
                );
            }
            Material::Measured { .. } => {}
        }
        Ok(())
    }
}
