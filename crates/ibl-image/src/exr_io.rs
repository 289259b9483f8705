//! OpenEXR through the `exr` crate: any compression it supports (including Blender's DWAB),
//! scanline or tiled, the largest level of mip/rip-mapped files, half/float/uint channels in
//! any order, and the `envmap` attribute.

use crate::attributes::{AttrValue, Attributes};
use crate::buffer::{Image, check_size};
use crate::{EnvmapAttr, Loaded};
use anyhow::{Context, Result, bail};
use exr::meta::attribute::{AttributeValue, EnvironmentMap};
use exr::prelude::{AnyChannels, FlatSamples, ReadChannels, ReadLayers};
use glam::Vec4;
use std::path::Path;

/// Writes `s` (as f32) into lane `lane` of `pixels`, which is as long.
fn fill_lane(s: &FlatSamples, pixels: &mut [Vec4], lane: usize) {
    match s {
        FlatSamples::F16(v) => pixels
            .iter_mut()
            .zip(v)
            .for_each(|(p, h)| p[lane] = h.to_f32()),
        FlatSamples::F32(v) => pixels.iter_mut().zip(v).for_each(|(p, &f)| p[lane] = f),
        FlatSamples::U32(v) => pixels
            .iter_mut()
            .zip(v)
            .for_each(|(p, &u)| p[lane] = u as f32),
    }
}

/// The samples as f32.
pub(crate) fn to_f32(s: &FlatSamples) -> Vec<f32> {
    match s {
        FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
        FlatSamples::F32(v) => v.clone(),
        FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
    }
}

/// Reads the headers and refuses what we cannot decode or should not allocate: called before
/// any pixel memory is allocated. Returns the first layer's header.
pub(crate) fn check_header(path: &Path) -> Result<exr::meta::header::Header> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .context("cannot parse the EXR header")?;
    let header = meta
        .headers
        .into_iter()
        .next()
        .context("the EXR file has no layers")?;
    let size = header.layer_size;
    check_size(size.0, size.1).context("bad EXR data window")?;
    if header.deep {
        bail!("deep EXR images are not supported");
    }
    Ok(header)
}

/// The decoded first valid layer of an EXR file: every channel as flat samples, its largest
/// resolution level, with the file's and the layer's attributes. Call [`check_header`] first,
/// so that no size from the file is allocated unchecked.
pub(crate) fn decode(
    path: &Path,
) -> Result<exr::prelude::Image<exr::prelude::Layer<AnyChannels<FlatSamples>>>> {
    exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Reads the first layer of an EXR file (its largest resolution level).
pub(crate) fn read(path: &Path) -> Result<Loaded> {
    // Headers first: check the sizes before any pixel memory is allocated.
    let header = check_header(path)?;
    let size = header.layer_size;
    let compression = header.compression;
    let exr_image = decode(path).with_context(|| {
        format!(
            "cannot decode the EXR pixels ({compression:?} compression, {}×{}{})",
            size.0,
            size.1,
            if header.blocks.has_tiles() {
                ", tiled"
            } else {
                ""
            }
        )
    })?;
    let mut attributes = Attributes::new();
    let others = exr_image.attributes.other.iter();
    for (name, value) in others.chain(exr_image.layer_data.attributes.other.iter()) {
        let value = match value {
            AttributeValue::I32(i) => AttrValue::Int(*i),
            AttributeValue::F32(f) => AttrValue::Float(*f),
            AttributeValue::Text(t) => AttrValue::Text(t.to_string()),
            _ => continue,
        };
        // A name or value our formats could not carry is skipped, not an error: it is
        // somebody else's metadata.
        let _ = attributes.set(&name.to_string(), value);
    }
    let layer = exr_image.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    check_size(w, h)?;
    let envmap = layer.attributes.environment_map.map(|e| match e {
        EnvironmentMap::LatitudeLongitude => EnvmapAttr::LatLong,
        EnvironmentMap::Cube => EnvmapAttr::Cube,
    });
    let channels: &AnyChannels<FlatSamples> = &layer.channel_data;
    // Channel names may carry a layer prefix ("diffuse.R"); match on the last component,
    // preferring an unprefixed channel (the beauty of a multi-layer file, whose passes are
    // `albedo.R`, `diffuse.R`, …) over a prefixed one.
    let find = |names: &[&str]| {
        let base_matches = |c: &&exr::prelude::AnyChannel<FlatSamples>| {
            let n = c.name.to_string();
            let base = n.rsplit('.').next().unwrap_or("").to_string();
            names.contains(&base.as_str())
        };
        let bare = channels
            .list
            .iter()
            .find(|c| names.contains(&c.name.to_string().as_str()));
        bare.or_else(|| channels.list.iter().find(base_matches))
    };
    // Each channel goes straight into its lane of the pixels: a 4096×2048 map's channels
    // are 32 MiB each, and converting them to f32 vectors first held a second copy of all
    // of them at once, the load's memory peak.
    let lanes: Vec<(&exr::prelude::AnyChannel<FlatSamples>, usize)> =
        match (find(&["R", "r"]), find(&["G", "g"]), find(&["B", "b"])) {
            (Some(r), Some(g), Some(b)) => vec![(r, 0), (g, 1), (b, 2)],
            _ => match find(&["Y", "y"]).or(if channels.list.len() == 1 {
                channels.list.first()
            } else {
                None
            }) {
                Some(y) => vec![(y, 0), (y, 1), (y, 2)],
                None => {
                    let names: Vec<String> =
                        channels.list.iter().map(|c| c.name.to_string()).collect();
                    bail!("the EXR layer has no R, G, B (or Y) channels; it has {names:?}")
                }
            },
        };
    let alpha = find(&["A", "a"]).map(|c| (c, 3));
    let n = w * h;
    if lanes
        .iter()
        .chain(&alpha)
        .any(|(c, _)| c.sample_data.len() != n)
    {
        bail!("EXR channel sizes do not match the {w}×{h} data window");
    }
    let mut pixels = vec![Vec4::new(0.0, 0.0, 0.0, 1.0); n];
    for (c, lane) in lanes.iter().chain(&alpha) {
        fill_lane(&c.sample_data, &mut pixels, *lane);
    }
    Ok(Loaded {
        image: Image::from_pixels(w, h, pixels)?,
        envmap,
        attributes,
    })
}
