//! Multi-layer OpenEXR: the beauty (`R`, `G`, `B`, `A`) and named passes (`albedo.R`,
//! `normal.X`, `Z`, …) as channels of one part, the layer being the name before the last dot —
//! OpenEXR's own layer convention (ImfChannelList's `layers()`), which its tools, Nuke, Natron
//! and Blender read. All channels are linear f32. [`crate::read`] of such a file gives the
//! beauty (unprefixed channels win); [`read_channels`] gives every channel by name.

use crate::buffer::Image;
use crate::exr_io::{check_header, decode, to_f32};
use crate::exr_write::{encoding, layer_attributes};
use crate::{WriteOptions, atomic};
use anyhow::{Context, Result, bail};
use exr::prelude::{AnyChannel, AnyChannels, FlatSamples, Layer, WritableImage};
use std::collections::BTreeSet;
use std::path::Path;

/// One pass: a layer name and one plane of values per channel.
#[derive(Clone, Debug, PartialEq)]
pub struct Pass {
    /// The layer (`albedo`), or empty for channels without a prefix (depth's `Z`).
    pub layer: String,
    /// Channel names within the layer (`R`, `G`, `B`; `X`, `Y`, `Z`; `Y`).
    pub channels: Vec<String>,
    /// Per channel, `width × height` values, row-major, top row first.
    pub planes: Vec<Vec<f32>>,
}

impl Pass {
    /// A pass of `channels.len()` planes; the planes' sizes are checked by [`write_layers`].
    pub fn new(layer: &str, channels: &[&str], planes: Vec<Vec<f32>>) -> Pass {
        Pass {
            layer: layer.to_string(),
            channels: channels.iter().map(|c| c.to_string()).collect(),
            planes,
        }
    }

    /// The full name of channel `i` in the file: `layer.channel`, or `channel` alone.
    pub fn channel_name(&self, i: usize) -> String {
        if self.layer.is_empty() {
            self.channels[i].clone()
        } else {
            format!("{}.{}", self.layer, self.channels[i])
        }
    }
}

/// Every channel of an EXR file's first part, as f32 planes.
#[derive(Clone, Debug, PartialEq)]
pub struct Channels {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// (full channel name, `width × height` values), sorted by name as the file stores them.
    pub list: Vec<(String, Vec<f32>)>,
}

impl Channels {
    /// The plane of the channel with this full name (`albedo.R`, `Z`).
    pub fn get(&self, name: &str) -> Option<&[f32]> {
        self.list
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// The beauty's channels and the passes' checked against each other: sizes, names, clashes.
fn channel_list(beauty: &Image, passes: &[Pass]) -> Result<Vec<AnyChannel<FlatSamples>>> {
    let n = beauty.width * beauty.height;
    let beauty_plane = |k: usize| beauty.pixels.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let mut list: Vec<AnyChannel<FlatSamples>> = ["R", "G", "B", "A"]
        .iter()
        .enumerate()
        .map(|(k, name)| AnyChannel::new(*name, FlatSamples::F32(beauty_plane(k))))
        .collect();
    let mut names: BTreeSet<String> = ["R", "G", "B", "A"].map(String::from).into();
    for pass in passes {
        if pass.channels.len() != pass.planes.len() || pass.channels.is_empty() {
            bail!(
                "pass `{}`: {} channel names for {} planes",
                pass.layer,
                pass.channels.len(),
                pass.planes.len()
            );
        }
        for (i, plane) in pass.planes.iter().enumerate() {
            let name = pass.channel_name(i);
            let valid = |s: &str| !s.is_empty() && s.is_ascii() && !s.contains('.');
            if !valid(&pass.channels[i]) || !(pass.layer.is_empty() || pass.layer.is_ascii()) {
                bail!("channel `{name}`: names must be non-empty ASCII, channels without dots");
            }
            if plane.len() != n {
                bail!(
                    "channel `{name}` has {} values for a {}×{} image",
                    plane.len(),
                    beauty.width,
                    beauty.height
                );
            }
            if !names.insert(name.clone()) {
                bail!("channel `{name}` is given twice");
            }
            let text = exr::meta::attribute::Text::new_or_none(&name)
                .with_context(|| format!("channel `{name}`: not a valid EXR name"))?;
            list.push(AnyChannel::new(text, FlatSamples::F32(plane.clone())));
        }
    }
    Ok(list)
}

/// Writes `beauty` as `R, G, B, A` and every pass as `layer.channel` (f32) into one EXR part,
/// with `opts`' header attributes, `envmap` and compression; atomically, as [`crate::write`].
pub fn write_layers(
    path: &Path,
    beauty: &Image,
    passes: &[Pass],
    opts: &WriteOptions,
) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if ext != "exr" {
        bail!(
            "{}: passes (layers) can only be written to OpenEXR (.exr)",
            path.display()
        );
    }
    let list = channel_list(beauty, passes).with_context(|| format!("{}", path.display()))?;
    let attributes = layer_attributes(opts.envmap, &opts.attributes)?;
    let layer = Layer::new(
        (beauty.width, beauty.height),
        attributes,
        encoding(opts.exr_compression),
        AnyChannels::sort(list.into()),
    );
    let result = atomic::write_atomically(path, |file| {
        exr::prelude::Image::from_layer(layer)
            .write()
            .to_buffered(file)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .context("EXR encoder failed")
    });
    result.with_context(|| format!("cannot write OpenEXR image {}", path.display()))
}

/// Reads every channel of an EXR file's first part (largest level), as f32 planes; the size
/// is checked before pixel memory is allocated.
pub fn read_channels(path: &Path) -> Result<Channels> {
    let read = || -> Result<Channels> {
        check_header(path)?;
        let image = decode(path).context("cannot decode the EXR pixels")?;
        let layer = image.layer_data;
        let list = layer
            .channel_data
            .list
            .iter()
            .map(|c| (c.name.to_string(), to_f32(&c.sample_data)))
            .collect::<Vec<_>>();
        let n = layer.size.0 * layer.size.1;
        if let Some((name, _)) = list.iter().find(|(_, v)| v.len() != n) {
            bail!("channel {name} is subsampled or does not match the data window");
        }
        Ok(Channels {
            width: layer.size.0,
            height: layer.size.1,
            list,
        })
    };
    read().with_context(|| format!("cannot read OpenEXR channels of {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    fn noise(k: usize, salt: u32) -> f32 {
        let h = ibl_core::hash::hash_u32(k as u32 ^ salt.wrapping_mul(0x9e37_79b9));
        // Values across many binades, negative ones and exact zeros: every bit must survive.
        f32::from_bits(h & 0xbfff_ffff) * (h % 3) as f32
    }

    fn test_image(w: usize, h: usize) -> (Image, Vec<Pass>) {
        let pixels = (0..w * h)
            .map(|k| Vec4::new(noise(k, 1), noise(k, 2), noise(k, 3), (k % 5) as f32 / 4.0))
            .collect();
        let plane = |salt| (0..w * h).map(|k| noise(k, salt)).collect::<Vec<_>>();
        let passes = vec![
            Pass::new(
                "albedo",
                &["R", "G", "B"],
                vec![plane(4), plane(5), plane(6)],
            ),
            Pass::new(
                "normal",
                &["X", "Y", "Z"],
                vec![plane(7), plane(8), plane(9)],
            ),
            Pass::new("", &["Z"], vec![plane(10)]),
            Pass::new(
                "position",
                &["X", "Y", "Z"],
                vec![plane(11), plane(12), plane(13)],
            ),
            Pass::new("shadow", &["Y"], vec![plane(14)]),
            Pass::new(
                "diffuse",
                &["R", "G", "B"],
                vec![plane(15), plane(16), plane(17)],
            ),
            Pass::new(
                "specular",
                &["R", "G", "B"],
                vec![plane(18), plane(19), plane(20)],
            ),
        ];
        (Image::from_pixels(w, h, pixels).unwrap(), passes)
    }

    #[test]
    fn layers_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let (beauty, passes) = test_image(37, 21);
        let mut opts = WriteOptions::default();
        opts.attributes
            .set("ibl:spp", crate::AttrValue::Int(16))
            .unwrap();
        for compression in [crate::ExrCompression::Zip, crate::ExrCompression::Rle] {
            opts.exr_compression = compression;
            let path = dir.path().join(format!("{compression:?}.exr"));
            write_layers(&path, &beauty, &passes, &opts).unwrap();
            // Our image reader sees the beauty, bit for bit, and the header attributes.
            let loaded = crate::read(&path).unwrap();
            let bits = |img: &Image| -> Vec<u32> {
                img.pixels
                    .iter()
                    .flat_map(|p| p.to_array().map(f32::to_bits))
                    .collect()
            };
            assert_eq!(bits(&loaded.image), bits(&beauty));
            assert_eq!(loaded.attributes, opts.attributes);
            // Every pass channel comes back under its full name, bit for bit.
            let channels = read_channels(&path).unwrap();
            assert_eq!((channels.width, channels.height), (37, 21));
            assert_eq!(channels.list.len(), 4 + 17);
            for pass in &passes {
                for (i, plane) in pass.planes.iter().enumerate() {
                    let got = channels.get(&pass.channel_name(i)).unwrap();
                    let same = got
                        .iter()
                        .zip(plane)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{}", pass.channel_name(i));
                }
            }
        }
    }

    #[test]
    fn bad_passes_are_refused_with_their_names() {
        let dir = tempfile::tempdir().unwrap();
        let (beauty, mut passes) = test_image(4, 3);
        let path = dir.path().join("x.exr");
        let err = |passes: &[Pass]| {
            format!(
                "{:#}",
                write_layers(&path, &beauty, passes, &Default::default()).unwrap_err()
            )
        };
        passes[0].planes[1].pop();
        assert!(
            err(&passes[..1]).contains("albedo.G"),
            "{}",
            err(&passes[..1])
        );
        let twice = [passes[1].clone(), passes[1].clone()];
        assert!(err(&twice).contains("normal.X` is given twice"));
        let clash = [Pass::new("", &["R"], vec![vec![0.0; 12]])];
        assert!(err(&clash).contains("`R` is given twice"));
        let png = dir.path().join("x.png");
        let e = write_layers(&png, &beauty, &[], &Default::default()).unwrap_err();
        assert!(format!("{e:#}").contains("x.png"));
        assert!(!path.exists() && !png.exists());
    }
}
