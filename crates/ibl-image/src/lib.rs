//! Float RGBA image buffers and their file formats.
//!
//! Everything the renderer reads or writes as a picture goes through this crate: environment
//! maps, textures, mirror-ball photos and rendered images. In memory an [`Image`] is always
//! linear RGBA `f32`, row-major with the top row first, whatever the file held; the
//! conversions (sRGB decoding of 8/16-bit files, PFM's bottom-up rows, half floats, EXR channel
//! order) happen once, here.
//!
//! - [`read`] picks the decoder from the file's content (magic bytes), falling back to the
//!   extension: `.exr` (largest level of tiled/mip-mapped files, any channel order, half or
//!   float; OpenEXR's `envmap` attribute is returned in [`Loaded::envmap`]), `.hdr` (Radiance
//!   RGBE), `.pfm` (1 or 3 channels, either endianness), `.png`/`.jpg`/`.jpeg` (8-bit and
//!   16-bit, sRGB-decoded to linear; alpha kept, else 1).
//! - [`read_codes`] returns a photograph's raw 8/16-bit RGB code values (PNG, JPEG, TIFF),
//!   undecoded, for camera-response recovery (`ibl-capture`).
//! - [`write`] picks the encoder from the extension and writes atomically (a temporary file in
//!   the same directory, renamed over the target), so a failed write never leaves a partial
//!   file.
//!
//! - [`layers`]: multi-layer EXR (the beauty and named passes); [`resize`]: area-averaging
//!   resampling; [`tonemap`]: the PNG tone curves; [`exif`]: a photo's exposure and lens tags.
//!
//! Untrusted header dimensions are checked against [`MAX_SIDE`] and [`MAX_PIXELS`] before any
//! pixel memory is allocated. See `docs/images.md`.
//!
//! ```
//! use ibl_image::{Image, read, write};
//! let dir = tempfile::tempdir()?;
//! let mut img = Image::new(4, 2)?;
//! img.set(3, 1, glam::Vec4::new(0.5, 2.0, 1.0e4, 0.25));
//! // EXR keeps linear float RGBA exactly; the file appears whole or not at all.
//! let path = dir.path().join("x.exr");
//! write(&path, &img, &Default::default())?;
//! let back = read(&path)?;
//! assert_eq!(back.image, img);
//! # Ok::<(), anyhow::Error>(())
//! ```

mod attributes;
mod buffer;
mod codes;
pub mod exif;
mod exr_io;
mod exr_write;
mod format;
pub mod layers;
mod ldr;
mod pfm;
mod radiance;
pub mod resize;
pub mod tonemap;

pub use attributes::{AttrValue, Attributes};
pub use buffer::{Image, MAX_PIXELS, MAX_SIDE, check_size};
pub use codes::{CodeData, Codes, read_codes};
pub use exif::{PhotoExif, read_exif};
pub use format::Format;
/// The atomic writer, which now lives in its own crate so that crates writing no images need
/// not pull in the codecs; re-exported so that `ibl_image::atomic::…` keeps working.
pub use ibl_atomic as atomic;
pub use layers::{Channels, Pass, read_channels, write_layers};
pub use resize::resize_area;
pub use tonemap::Tonemap;

use anyhow::{Context, Result};
use std::path::Path;

/// OpenEXR's standard `envmap` header attribute: how an environment map is laid out in the
/// image (see OpenEXR's ImfEnvmap.h).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EnvmapAttr {
    /// Latitude-longitude (equirectangular) map.
    LatLong,
    /// Six cube faces stacked vertically in one image of width w and height 6w.
    Cube,
}

/// A decoded file: the pixels, the EXR `envmap` attribute if the file carried one, and the
/// other header attributes it carried (EXR int/float/string attributes, our `.hdr` variables).
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The pixels, linear RGBA.
    pub image: Image,
    /// OpenEXR's `envmap` attribute (always `None` for non-EXR files).
    pub envmap: Option<EnvmapAttr>,
    /// Header attributes (empty for PFM, PNG and JPEG, which carry none).
    pub attributes: Attributes,
}

/// How EXR output is compressed (both lossless).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ExrCompression {
    /// ZIP over blocks of 16 scanlines: the smallest files, but deflate is slow on float
    /// noise (the default).
    #[default]
    Zip,
    /// Run-length over 64×64 tiles: close to the speed of writing raw data; shrinks only
    /// runs of equal values (a constant alpha, masks). For large outputs written in a hurry
    /// (`envmap-convert merge`).
    Rle,
}

/// Which channels EXR output carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ExrChannels {
    /// R, G, B and A (the default; a render's A is its coverage).
    #[default]
    Rgba,
    /// R, G and B only, a quarter less to write, for images whose A is 1 everywhere (a reader,
    /// ours included, takes a missing A as 1, so they read back identically).
    Rgb,
}

/// Options for [`write`].
#[derive(Clone, Debug, PartialEq)]
pub struct WriteOptions {
    /// Exposure in stops (the pixels are multiplied by 2^exposure), applied to PNG output only:
    /// PNG is a preview, the float formats keep the radiometric values.
    pub exposure: f32,
    /// Written as OpenEXR's `envmap` attribute (EXR output only).
    pub envmap: Option<EnvmapAttr>,
    /// Header attributes, written to EXR and `.hdr` output (PFM and PNG cannot hold them and
    /// are written without).
    pub attributes: Attributes,
    /// EXR compression (EXR output only).
    pub exr_compression: ExrCompression,
    /// EXR channels (EXR output only).
    pub exr_channels: ExrChannels,
    /// Tone curve between the exposure and the sRGB encoding (PNG output only; the default,
    /// [`Tonemap::Clamp`], is the identity).
    pub tonemap: Tonemap,
    /// PNG output as RGBA with straight alpha instead of RGB (see [`write`]).
    pub png_alpha: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            exposure: 0.0,
            envmap: None,
            attributes: Attributes::new(),
            exr_compression: ExrCompression::Zip,
            exr_channels: ExrChannels::Rgba,
            tonemap: Tonemap::Clamp,
            png_alpha: false,
        }
    }
}

/// Reads an image file, choosing the decoder from its content (or, failing that, its
/// extension). Errors name the file and say what is wrong with it.
pub fn read(path: &Path) -> Result<Loaded> {
    let fmt =
        format::detect(path).with_context(|| format!("cannot read image {}", path.display()))?;
    let loaded = match fmt {
        Format::Exr => exr_io::read(path),
        Format::Hdr => radiance::read(path).and_then(|image| {
            Ok(Loaded {
                image,
                envmap: None,
                attributes: radiance::read_attributes(path)?,
            })
        }),
        Format::Pfm => pfm::read(path).map(|image| Loaded {
            image,
            envmap: None,
            attributes: Attributes::new(),
        }),
        Format::Png | Format::Jpeg => ldr::read(path, fmt).map(|image| Loaded {
            image,
            envmap: None,
            attributes: Attributes::new(),
        }),
    };
    loaded.with_context(|| format!("cannot read {} image {}", fmt.name(), path.display()))
}

/// An image file's width and height, from its header where the format allows (EXR, PNG,
/// JPEG), else by decoding it; errors name the file.
pub fn read_dimensions(path: &Path) -> Result<(usize, usize)> {
    let fmt =
        format::detect(path).with_context(|| format!("cannot read image {}", path.display()))?;
    let size = match fmt {
        Format::Exr => exr_io::check_header(path).map(|h| (h.layer_size.0, h.layer_size.1)),
        Format::Png | Format::Jpeg => ldr::dimensions(path, fmt),
        Format::Hdr | Format::Pfm => return read(path).map(|l| (l.image.width, l.image.height)),
    };
    size.with_context(|| format!("cannot read {} image {}", fmt.name(), path.display()))
}

/// Writes an image, choosing the encoder from the extension: `.exr` = linear f32 R, G, B, A
/// (with the `envmap` attribute if given, and the header attributes), `.png` = 8-bit sRGB RGB
/// after `opts.exposure` and `opts.tonemap` (RGBA with straight alpha when `opts.png_alpha`:
/// the colour is divided by the image's premultiplied alpha first, and is 0 where alpha is 0),
/// `.hdr` = Radiance RGBE, `.pfm` = 3-channel little-endian f32. The file appears atomically
/// or not at all.
pub fn write(path: &Path, img: &Image, opts: &WriteOptions) -> Result<()> {
    let fmt = Format::from_extension(path)
        .with_context(|| format!("cannot write image {}", path.display()))?;
    let result = atomic::write_atomically(path, |file| match fmt {
        Format::Exr => exr_write::write(
            file,
            img,
            opts.envmap,
            &opts.attributes,
            opts.exr_compression,
            opts.exr_channels,
        ),
        Format::Hdr => radiance::write(file, img, &opts.attributes),
        Format::Pfm => pfm::write(file, img),
        Format::Png => ldr::write_png(file, img, opts.exposure, opts.tonemap, opts.png_alpha),
        Format::Jpeg => anyhow::bail!("JPEG output is not supported (lossy); use .png"),
    });
    result.with_context(|| format!("cannot write {} image {}", fmt.name(), path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    #[test]
    fn both_exr_compressions_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let mut img = Image::new(70, 33).unwrap();
        for (k, p) in img.pixels.iter_mut().enumerate() {
            let v = ibl_core::hash::hash_u32(k as u32) as f32 / 1e6;
            *p = Vec4::new(v, 1.0 / (1.0 + v), -v, 1.0);
        }
        let mut attributes = Attributes::new();
        attributes
            .set("ibl:kind", AttrValue::Text("x".into()))
            .unwrap();
        for c in [ExrCompression::Zip, ExrCompression::Rle] {
            let p = dir.path().join(format!("{c:?}.exr"));
            let opts = WriteOptions {
                attributes: attributes.clone(),
                exr_compression: c,
                ..Default::default()
            };
            write(&p, &img, &opts).unwrap();
            let back = read(&p).unwrap();
            assert_eq!(back.image, img, "{c:?}");
            assert_eq!(back.attributes, attributes, "{c:?}");
        }
        // Without alpha: R, G, B exact, A read back as 1; a third smaller on noise.
        for c in [ExrCompression::Zip, ExrCompression::Rle] {
            let (rgba, rgb) = (dir.path().join("rgba.exr"), dir.path().join("rgb.exr"));
            let opts = WriteOptions {
                exr_compression: c,
                ..Default::default()
            };
            write(&rgba, &img, &opts).unwrap();
            let rgb_opts = WriteOptions {
                exr_channels: ExrChannels::Rgb,
                ..opts
            };
            write(&rgb, &img, &rgb_opts).unwrap();
            let back = read(&rgb).unwrap().image;
            for (b, p) in back.pixels.iter().zip(&img.pixels) {
                assert_eq!(*b, p.truncate().extend(1.0), "{c:?}");
            }
            let size = |p: &Path| std::fs::metadata(p).unwrap().len();
            assert!(size(&rgb) < size(&rgba), "{c:?}");
        }
    }
}
