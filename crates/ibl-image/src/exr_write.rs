//! Writing OpenEXR: linear f32 channels, with the `envmap` attribute and header attributes.
//!
//! The `exr` crate writes the header and the offset table and compresses the blocks on all
//! cores; the blocks' samples are copied here straight from the RGBA buffer, row slice by row
//! slice, rather than through its generic per-pixel channel writer, which was slower than RLE
//! compression itself. Images whose alpha is 1 everywhere can be written without it
//! ([`ExrChannels::Rgb`]).

use crate::attributes::{AttrValue, Attributes};
use crate::buffer::Image;
use crate::{EnvmapAttr, ExrChannels, ExrCompression};
use anyhow::{Context, Result};
use exr::block::writer::ChunksWriter;
use exr::block::{BlockIndex, UncompressedBlock};
use exr::compression::Compression;
use exr::math::RoundingMode;
use exr::meta::attribute::{
    AttributeValue, ChannelDescription, EnvironmentMap, LevelMode, LineOrder, SampleType, Text,
    TileDescription,
};
use exr::meta::header::{Header, LayerAttributes};
use exr::meta::{BlockDescription, Headers, MetaData};
use std::io::{Seek, Write};

/// The channels written, in OpenEXR's order (sorted by name), as indices into an RGBA pixel.
fn channel_lanes(channels: ExrChannels) -> &'static [(usize, &'static str)] {
    match channels {
        ExrChannels::Rgba => &[(3, "A"), (2, "B"), (1, "G"), (0, "R")],
        ExrChannels::Rgb => &[(2, "B"), (1, "G"), (0, "R")],
    }
}

/// The layer attributes: OpenEXR's `envmap` and ours (int, float, text).
pub(crate) fn layer_attributes(
    envmap: Option<EnvmapAttr>,
    attrs: &Attributes,
) -> Result<LayerAttributes> {
    let mut attributes = LayerAttributes {
        environment_map: envmap.map(|e| match e {
            EnvmapAttr::LatLong => EnvironmentMap::LatitudeLongitude,
            EnvmapAttr::Cube => EnvironmentMap::Cube,
        }),
        ..LayerAttributes::default()
    };
    for (name, value) in attrs.iter() {
        let value = match value {
            AttrValue::Int(i) => AttributeValue::I32(*i),
            AttrValue::Float(f) => AttributeValue::F32(*f),
            AttrValue::Text(t) => AttributeValue::Text(
                Text::new_or_none(t).with_context(|| format!("attribute {name}: not ASCII"))?,
            ),
        };
        let name = Text::new_or_none(name).with_context(|| format!("attribute {name}"))?;
        attributes.other.insert(name, value);
    }
    Ok(attributes)
}

/// The `exr` crate's encoding for our compression choice.
pub(crate) fn encoding(compression: crate::ExrCompression) -> exr::prelude::Encoding {
    match compression {
        crate::ExrCompression::Zip => exr::prelude::Encoding::SMALL_LOSSLESS,
        crate::ExrCompression::Rle => exr::prelude::Encoding::FAST_LOSSLESS,
    }
}

/// The samples of the `w × h` block at (x0, y0) in OpenEXR's block layout — line by line,
/// each line channel by channel, native-endian (the `exr` crate's uncompressed block).
fn block_samples(
    img: &Image,
    lanes: &[(usize, &str)],
    (x0, y0): (usize, usize),
    (w, h): (usize, usize),
    bytes: &mut Vec<u8>,
) {
    bytes.reserve(4 * lanes.len() * w * h);
    for y in y0..y0 + h {
        let row = &img.pixels[y * img.width + x0..][..w];
        for &(lane, _) in lanes {
            for p in row {
                bytes.extend_from_slice(&p[lane].to_ne_bytes());
            }
        }
    }
}

/// The native-endian samples of one block, for the `exr` crate's own compressors.
fn native_block(img: &Image, lanes: &[(usize, &str)], index: BlockIndex) -> Vec<u8> {
    let (p, s) = (index.pixel_position, index.pixel_size);
    let mut bytes = Vec::new();
    block_samples(img, lanes, (p.0, p.1), (s.0, s.1), &mut bytes);
    bytes
}

/// Writes linear f32 channels (`channels`), ZIP scanlines or RLE 64×64 tiles, with the
/// `envmap` attribute when given and `attrs` as header attributes.
pub(crate) fn write(
    out: &mut (impl Write + Seek),
    img: &Image,
    envmap: Option<EnvmapAttr>,
    attrs: &Attributes,
    compression: ExrCompression,
    channels: ExrChannels,
) -> Result<()> {
    let lanes = channel_lanes(channels);
    let list = lanes
        .iter()
        .map(|&(_, n)| ChannelDescription::named(n, SampleType::F32))
        .collect();
    let header = Header::new(Text::from(""), (img.width, img.height), list)
        .with_attributes(layer_attributes(envmap, attrs)?);
    let header = match compression {
        ExrCompression::Zip => header.with_encoding(
            Compression::ZIP16,
            BlockDescription::ScanLines,
            LineOrder::Increasing,
        ),
        ExrCompression::Rle => header.with_encoding(
            Compression::RLE,
            BlockDescription::Tiles(TileDescription {
                tile_size: exr::math::Vec2(64, 64),
                level_mode: LevelMode::Singular,
                rounding_mode: RoundingMode::Down,
            }),
            LineOrder::Unspecified,
        ),
    };
    exr::block::write(
        out,
        Headers::from_vec(vec![header]),
        true,
        |meta: MetaData, writer| {
            let blocks = meta.collect_ordered_blocks(|index| UncompressedBlock {
                index,
                data: native_block(img, lanes, index),
            });
            writer
                .on_progress(|_| {})
                .compress_all_blocks_parallel(&meta, blocks)
        },
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
    .context("EXR encoder failed")
}
