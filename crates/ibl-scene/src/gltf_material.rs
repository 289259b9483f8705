//! glTF materials as the renderer sees them: base colour (factor × texture) as diffuse
//! albedo. What else a material says that would change the look (metallic-roughness, normal,
//! occlusion and emissive maps, transparency, extensions) is collected and reported as one
//! warning per file, never silently dropped.

use crate::builder::SceneBuilder;
use crate::gltf_import::Source;
use crate::material::{Material, MaterialId};
use crate::texture::{Texture, TextureId};
use crate::uri::UriSource;
use anyhow::{Context, Result};
use gltf::material::AlphaMode;
use gltf::texture::WrappingMode;
use ibl_core::Rgb;
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// The materials and textures of one glTF file, made once each.
pub(crate) struct Materials {
    /// The scene file's material for the whole object, if it overrides the file's.
    over: Option<MaterialId>,
    made: HashMap<Option<usize>, MaterialId>,
    textures: HashMap<usize, TextureId>,
    /// Unsupported content met so far.
    pub ignored: Ignored,
}

impl Materials {
    /// No materials yet; `over` replaces every material of the file.
    pub fn new(over: Option<MaterialId>) -> Self {
        Materials {
            over,
            made: HashMap::new(),
            textures: HashMap::new(),
            ignored: Ignored::default(),
        }
    }

    /// The scene material for a primitive's glTF material (made on first use).
    pub fn of(
        &mut self,
        prim: &gltf::Primitive,
        src: &Source,
        b: &mut SceneBuilder,
    ) -> Result<MaterialId> {
        if let Some(m) = self.over {
            return Ok(m);
        }
        let mat = prim.material();
        if let Some(&id) = self.made.get(&mat.index()) {
            return Ok(id);
        }
        if mat.index().is_some() {
            self.ignored.note_material(&mat);
        }
        let pbr = mat.pbr_metallic_roughness();
        let [r, g, bl, _] = pbr.base_color_factor();
        let texture = match pbr.base_color_texture() {
            Some(info) => {
                if info.tex_coord() != 0 {
                    self.ignored
                        .add("base-colour textures on TEXCOORD_1 or later (TEXCOORD_0 used)");
                }
                let s = info.texture().sampler();
                if s.wrap_s() != WrappingMode::Repeat || s.wrap_t() != WrappingMode::Repeat {
                    self.ignored.add("texture wrap modes other than REPEAT");
                }
                Some(self.texture(&info.texture().source(), src, b)?)
            }
            None => None,
        };
        let id = b.material(Material::Diffuse {
            albedo: Rgb::new(r, g, bl),
            texture,
        });
        self.made.insert(mat.index(), id);
        Ok(id)
    }

    fn texture(
        &mut self,
        image: &gltf::Image,
        src: &Source,
        b: &mut SceneBuilder,
    ) -> Result<TextureId> {
        if let Some(&id) = self.textures.get(&image.index()) {
            return Ok(id);
        }
        let what = || format!("{}: image {}", src.path.display(), image.index());
        let id = match src.image(image).with_context(what)? {
            UriSource::Data(bytes) => {
                let tex = Texture::decode(&bytes).with_context(what)?;
                b.texture(tex)
            }
            UriSource::File(p) => b.texture_file(&p).with_context(what)?,
        };
        self.textures.insert(image.index(), id);
        Ok(id)
    }
}

/// The unsupported features one file uses, in a stable order.
#[derive(Default)]
pub(crate) struct Ignored(BTreeSet<String>);

impl Ignored {
    /// Records one ignored feature.
    pub fn add(&mut self, what: &str) {
        self.0.insert(what.to_owned());
    }

    /// Records what a material says beyond its base colour.
    fn note_material(&mut self, m: &gltf::Material) {
        let pbr = m.pbr_metallic_roughness();
        if pbr.metallic_factor() > 0.0 || pbr.metallic_roughness_texture().is_some() {
            self.add("metallic-roughness (metallicFactor > 0 or a metallicRoughnessTexture)");
        }
        if m.normal_texture().is_some() {
            self.add("normal maps");
        }
        if m.occlusion_texture().is_some() {
            self.add("occlusion maps");
        }
        if m.emissive_texture().is_some() || m.emissive_factor().iter().any(|&e| e > 0.0) {
            self.add("emission (emissiveFactor, emissiveTexture)");
        }
        if m.alpha_mode() != AlphaMode::Opaque || pbr.base_color_factor()[3] < 1.0 {
            self.add("transparency (alphaMode, base-colour alpha)");
        }
    }

    /// The one warning for `path`, listing what was ignored (with the extensions the file
    /// uses, which none of the renderer implements), or `None` when nothing was.
    pub fn warning(&self, path: &Path, doc: &gltf::Document) -> Option<String> {
        let mut parts: Vec<String> = self.0.iter().cloned().collect();
        let used: Vec<&str> = doc.extensions_used().collect();
        if !used.is_empty() {
            parts.push(format!("extensionsUsed {}", used.join(", ")));
        }
        let required: Vec<&str> = doc.extensions_required().collect();
        if !required.is_empty() {
            parts.push(format!("extensionsRequired {}", required.join(", ")));
        }
        (!parts.is_empty()).then(|| {
            format!(
                "{}: ignored what the renderer does not support (the image may look different): {}",
                path.display(),
                parts.join("; ")
            )
        })
    }
}
