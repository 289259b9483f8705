//! Valid starting inputs for each fuzz target, the files they refer to (written beside the
//! input), and each format's dictionary of tokens worth inserting.

use anyhow::{Result, bail};
use glam::Vec4;
use ibl_assets::glb::{base64, glb_container as glb};
use ibl_atomic::write_bytes_atomically;
use std::path::Path;

/// A target's seeds (valid files) and dictionary.
pub struct Seeds {
    /// Valid inputs the mutator starts from.
    pub inputs: Vec<Vec<u8>>,
    /// Tokens the mutator inserts at line starts.
    pub dict: &'static [&'static str],
    /// Whether the format is text (numbers are mutated in place).
    pub text: bool,
}

/// Repairs the checksums of a mutant most of the time, so that mutated headers and payloads
/// get past the checksum test to the checks behind it (`.ibrdf` header and payload CRCs, PNG
/// chunk CRCs).
pub fn fix_checksums(target: &str, data: &mut [u8], coin: u64) {
    if coin.is_multiple_of(4) {
        return;
    }
    match target {
        "ibrdf" if data.len() >= 64 => {
            let payload = crc32fast::hash(&data[64..]);
            data[48..52].copy_from_slice(&payload.to_le_bytes());
            let header = crc32fast::hash(&data[..60]);
            data[60..64].copy_from_slice(&header.to_le_bytes());
        }
        "png" => {
            let mut at = 8;
            while let Some(len) = data
                .get(at..at + 4)
                .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize)
            {
                let end = at + 8 + len;
                if end + 4 > data.len() {
                    break;
                }
                let crc = crc32fast::hash(&data[at + 4..end]);
                data[end..end + 4].copy_from_slice(&crc.to_be_bytes());
                at = end + 4;
            }
        }
        _ => {}
    }
}

const GLTF_DICT: &[&str] = &[
    "\"children\": [0], ",
    "\"children\": [1, 0], ",
    "\"nodes\": [0, 0], ",
    "\"POSITION\": 99, ",
    "\"indices\": 1, ",
    "\"mode\": 5, ",
    "\"mode\": 6, ",
    "\"byteStride\": 4, ",
    "\"byteOffset\": 4294967295, ",
    "\"count\": 0, ",
    "\"uri\": \"/etc/passwd\", ",
    "\"uri\": \"../../../etc/passwd\", ",
    "\"uri\": \"data:,\", ",
    "\"uri\": \"missing.bin\", ",
    "\"uri\": \"file:///etc/passwd\", ",
    "\"sparse\": {\"count\": 1, \"indices\": {\"bufferView\": 1, \"componentType\": 5123}, \"values\": {\"bufferView\": 0}}, ",
    "\"extensionsRequired\": [\"KHR_draco_mesh_compression\"], ",
    "\"normalTexture\": {\"index\": 0}, ",
    "\"material\": 0, ",
    "\"camera\": 0, ",
    "{",
    "}",
    "[",
    "]",
    ",",
];

const OBJ_DICT: &[&str] = &[
    "f 1 2 3\n",
    "f -1 -2 -3\n",
    "f 1/1/1 2/2/2 3/3/3\n",
    "f 1 2 3 4 5 6\n",
    "f 0 0 0\n",
    "l 1 2\n",
    "v 1e39 0 0\n",
    "v 0 0 0 0\n",
    "vt 0.5 0.5\n",
    "vn 0 0 1\n",
    "usemtl matte\n",
    "usemtl nope\n",
    "mtllib m.mtl\n",
    "mtllib gone.mtl\n",
    "mtllib /etc/passwd\n",
    "o thing\n",
    "g\n",
];

const MTL_DICT: &[&str] = &[
    "newmtl x\n",
    "Kd 1 1 1\n",
    "Ks 1 1 1\n",
    "Ns 1e39\n",
    "Ke 1 1 1\n",
    "d 0.5\n",
    "Tr 0.5\n",
    "illum 2\n",
    "map_Kd tex.png\n",
    "map_Kd -bm 1 missing.png\n",
    "map_Kd /etc/passwd\n",
    "map_Bump tex.png\n",
    "bump tex.png\n",
    "map_d tex.png\n",
];

const TOML_DICT: &[&str] = &[
    "[[object]]\n",
    "mesh = \"tri.obj\"\n",
    "mesh = \"missing.obj\"\n",
    "sphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n",
    "plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 2.0 }\n",
    "scale = [1.0, 0.0, 1.0]\n",
    "material = { type = \"measured\", file = \"pack.ibrdf\" }\n",
    "material = { type = \"diffuse\", albedo = [1.0, 1.0, 1.0], texture = \"tex.png\" }\n",
    "[camera]\nwidth = 4294967295\n",
    "[render]\nspp = 0\n",
    "[environment]\nfile = \"sky.hdr\"\n",
    "[[light]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = [1.0, 1.0, 1.0]\n",
];

const BIN_DICT: &[&str] = &[
    "\0\0\0\0",
    "\u{7f}\u{7f}\u{7f}\u{7f}",
    "#?RADIANCE\n",
    "PF\n",
    "Pf\n",
];

const HDR_DICT: &[&str] = &[
    "FORMAT=32-bit_rle_rgbe\n",
    "FORMAT=32-bit_rle_xyze\n",
    "EXPOSURE=0\n",
    "-Y 4294967295 +X 1\n",
    "-Y 1 +X 65537\n",
    "+Y 4 -X 8\n",
    "\n",
];

/// Writes the files the seeds refer to into `dir` and returns the seeds for `target`.
pub fn setup(target: &str, dir: &Path) -> Result<Seeds> {
    write_siblings(dir)?;
    let (inputs, dict) = match target {
        "gltf" => (gltf_seeds(), GLTF_DICT),
        "glb" => (vec![glb(&tri_gltf(None, false), &tri_bin()), glb(&tri_gltf(None, true), &tri_bin())], GLTF_DICT),
        "obj" => (vec![OBJ.into(), "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nusemtl shiny\nf 1//1 2//1 3//1\n".into()], OBJ_DICT),
        "mtl" => (vec![MTL.into(), MTL_ODD.into()], MTL_DICT),
        "scene-toml" => (vec![SCENE.into(), SCENE_MEASURED.into()], TOML_DICT),
        "merl" => (merl_seeds(dir)?, BIN_DICT),
        "ibrdf" => (pack_seeds()?, BIN_DICT),
        "hdr" | "pfm" | "exr" | "png" => {
            let dict = if target == "hdr" { HDR_DICT } else { BIN_DICT };
            (image_seeds(dir, target)?, dict)
        }
        _ => bail!("unknown fuzz target `{target}`"),
    };
    let text = matches!(target, "gltf" | "obj" | "mtl" | "scene-toml");
    Ok(Seeds { inputs, dict, text })
}

const OBJ: &str = "mtllib m.mtl\r\nv 0 0 0\r\nv 1 0 0\r\nv 1 0 -1\r\nv 0 0 -1\r\nvt 0 0\r\nvt 1 0\r\nvt 1 1\r\nvt 0 1\r\nusemtl matte\r\nf 1/1 2/2 3/3 4/4\r\nusemtl shiny\r\nf -4/-4 -2/-2 -1/-1\r\n";
const MTL: &str = "newmtl matte\nKd 0.5 0.6 0.7\nmap_Kd tex.png\n\nnewmtl shiny\nKd 0.1 0.1 0.1\nKs 0.5 0.5 0.5\nNs 30\n";
const MTL_ODD: &str = "# exporter\nnewmtl a\nKa 0 0 0\nKd 0.8 0.8 0.8\nKs 0 0 0\nKe 1 1 1\nNi 1.5\nd 1\nTr 0\nTf 1 1 1\nillum 2\nmap_Kd -s 1 1 1 tex.png\nmap_Bump tex.png\n";
const SCENE: &str = "[camera]\nfrom = [0.0, 1.0, 4.0]\nto = [0.0, 0.0, 0.0]\nwidth = 8\nheight = 8\n\n[render]\nmode = \"direct\"\nspp = 4\n\n[environment]\nconstant = [1.0, 1.0, 1.0]\n\n[[light]]\ntype = \"directional\"\ndirection = [0.0, 1.0, 0.0]\nirradiance = [1.0, 1.0, 1.0]\n\n[[object]]\nmesh = \"tri.obj\"\ntranslate = [0.0, 0.5, 0.0]\nrotate = [0.0, 90.0, 0.0]\nscale = 2.0\nmaterial = { type = \"phong\", kd = [0.5, 0.5, 0.5], ks = [0.1, 0.1, 0.1], exponent = 20.0, kd_texture = \"tex.png\" }\n\n[[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\n\n[[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 4.0 }\n";
const SCENE_MEASURED: &str = "[environment]\nfile = \"sky.hdr\"\nmapping = \"latlong\"\nrotate_y = 30.0\n\n[[object]]\nmesh = \"tri.gltf\"\nmaterial = { type = \"measured\", file = \"pack.ibrdf\" }\n";

/// Positions of one triangle and its indices (u16, padded to 4 bytes).
fn tri_bin() -> Vec<u8> {
    let mut bin = Vec::new();
    for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin
}

/// A one-triangle glTF under a two-level hierarchy with a camera and a textured material;
/// `uri` names the buffer (None: the GLB BIN chunk).
fn tri_gltf(uri: Option<&str>, texture: bool) -> String {
    let uri = uri
        .map(|u| format!("\"uri\": \"{u}\", "))
        .unwrap_or_default();
    let tex = if texture {
        format!(
            ", \"materials\": [{{\"pbrMetallicRoughness\": {{\"baseColorTexture\": {{\"index\": 0}}, \"metallicFactor\": 0}}}}], \"textures\": [{{\"source\": 0, \"sampler\": 0}}], \"samplers\": [{{}}], \"images\": [{{\"uri\": \"data:image/png;base64,{}\"}}]",
            base64(&png_bytes())
        )
    } else {
        String::new()
    };
    let material = if texture { ", \"material\": 0" } else { "" };
    format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
"nodes": [{{"translation": [1, 2, 3], "children": [1, 2]}}, {{"matrix": [1,0,0,0, 0,3,0,0, 0,0,1,0, 0,0,-1,1], "mesh": 0}}, {{"translation": [0, 0, 5], "camera": 0}}],
"cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.8, "aspectRatio": 1.5, "znear": 0.01}}}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1{material}}}]}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}}, {{"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}}],
"bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 36}}, {{"buffer": 0, "byteOffset": 36, "byteLength": 6}}],
"buffers": [{{{uri}"byteLength": 44}}]{tex}}}"#
    )
}

fn gltf_seeds() -> Vec<Vec<u8>> {
    let data = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tri_bin())
    );
    vec![
        tri_gltf(Some("tri.bin"), false).into_bytes(),
        tri_gltf(Some(&data), true).into_bytes(),
    ]
}

/// A 2×2 RGB PNG.
fn png_bytes() -> Vec<u8> {
    let mut out = Vec::new();
    let enc = image::codecs::png::PngEncoder::new(&mut out);
    image::ImageEncoder::write_image(
        enc,
        &[255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 9, 9],
        2,
        2,
        image::ExtendedColorType::Rgb8,
    )
    .expect("encoding a 2x2 PNG in memory cannot fail");
    out
}

/// An image with distinct texels (a gradient), `w`×`h`.
fn gradient(w: usize, h: usize) -> Result<ibl_image::Image> {
    let mut img = ibl_image::Image::new(w, h)?;
    for (i, p) in img.pixels.iter_mut().enumerate() {
        *p = Vec4::new(i as f32 / 8.0, 0.5, 1.0 - i as f32 / 64.0, 1.0);
    }
    Ok(img)
}

/// The files seeds refer to: a textured OBJ with its MTL, a glTF with its buffer, a texture,
/// a sky and a measured-material pack.
fn write_siblings(dir: &Path) -> Result<()> {
    write_bytes_atomically(&dir.join("m.mtl"), MTL.as_bytes())?;
    write_bytes_atomically(
        &dir.join("tri.obj"),
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )?;
    write_bytes_atomically(&dir.join("tri.bin"), &tri_bin())?;
    write_bytes_atomically(
        &dir.join("tri.gltf"),
        tri_gltf(Some("tri.bin"), false).as_bytes(),
    )?;
    write_bytes_atomically(&dir.join("tex.png"), &png_bytes())?;
    ibl_image::write(&dir.join("sky.hdr"), &gradient(8, 4)?, &Default::default())?;
    write_bytes_atomically(&dir.join("pack.ibrdf"), &pack_seeds()?[0])?;
    Ok(())
}

fn image_seeds(dir: &Path, ext: &str) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for (w, h) in [(8, 4), (4, 4)] {
        let p = dir.join(format!("seed-{w}x{h}.{ext}"));
        ibl_image::write(&p, &gradient(w, h)?, &Default::default())?;
        out.push(std::fs::read(&p)?);
    }
    Ok(out)
}

fn pack_seeds() -> Result<Vec<Vec<u8>>> {
    use ibl_brdf::pack::{Precision, Source, encode};
    let values = (0..16)
        .map(|i| glam::Vec3::splat(0.1 + i as f32 / 32.0))
        .collect();
    let table = ibl_brdf::Table::InOut(ibl_brdf::InOutTable::new([2, 2, 2, 2], values)?);
    Ok(vec![
        encode(&table, Precision::F32, Source::Unknown, 0)?,
        encode(&table, Precision::F16, Source::Merl, 1)?,
    ])
}

/// A whole valid MERL file (35 MB: mutants of it are slow to write, but they reach the
/// data checks) and its header alone.
fn merl_seeds(dir: &Path) -> Result<Vec<Vec<u8>>> {
    let p = dir.join("seed.binary");
    ibl_brdf::merl::write_fn(&p, |_, _| glam::Vec3::splat(0.3))?;
    let full = std::fs::read(&p)?;
    Ok(vec![full[..12].to_vec(), full])
}
