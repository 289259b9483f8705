//! Reading glTF accessors with every offset, stride and count checked against the data.
//!
//! The `gltf` crate's reader trusts them (it indexes, subtracts and asserts), so a hostile file
//! could make it panic or silently read the wrong bytes. Here an accessor's element type is
//! checked against what its use requires, its extent (`byteOffset + stride·(count−1) +
//! element size`) against its buffer view, the view against its buffer, and sparse indices
//! against the count; every failure names the accessor.

use anyhow::{Context, Result, bail, ensure};
use gltf::accessor::{DataType, Dimensions};

/// Which component types a use accepts.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Want {
    /// 32-bit floats only (positions, normals).
    Float,
    /// Floats, or normalized unsigned 8/16-bit integers (texture coordinates).
    FloatOrUnorm,
    /// Unsigned 8/16/32-bit integers, not normalized (indices).
    Index,
}

/// The bytes of buffer view `view`, checked against its buffer's data.
pub(crate) fn view_bytes<'a>(
    view: &gltf::buffer::View,
    buffers: &'a [Vec<u8>],
) -> Result<&'a [u8]> {
    let data = &buffers[view.buffer().index()];
    let len = view.buffer().length().min(data.len());
    let end = view.offset().checked_add(view.length());
    match end {
        Some(end) if end <= len => Ok(&data[view.offset()..end]),
        _ => bail!(
            "bufferView {} (bytes {}..+{}) runs past the end of buffer {} ({len} bytes)",
            view.index(),
            view.offset(),
            view.length(),
            view.buffer().index()
        ),
    }
}

/// One strided array: `count` elements of `comps` components of `ty`.
struct Layout<'a> {
    data: &'a [u8],
    stride: usize,
    ty: DataType,
    normalized: bool,
}

impl Layout<'_> {
    /// Checks that `count` elements starting at `offset` with `stride` fit in `data`.
    fn new<'a>(
        data: &'a [u8],
        offset: usize,
        stride: Option<usize>,
        count: usize,
        comps: usize,
        ty: DataType,
        normalized: bool,
    ) -> Result<Layout<'a>> {
        let elem = comps * ty.size();
        let stride = stride.unwrap_or(elem);
        ensure!(
            stride >= elem,
            "byteStride {stride} is smaller than an element ({elem} bytes)"
        );
        let extent = match count {
            0 => Some(0),
            n => (n - 1)
                .checked_mul(stride)
                .and_then(|s| s.checked_add(elem))
                .and_then(|s| s.checked_add(offset)),
        };
        match extent {
            Some(e) if e <= data.len() => {}
            _ => bail!(
                "{count} elements of {elem} bytes (stride {stride}) from byte {offset} do not fit in the {} bytes of its bufferView",
                data.len()
            ),
        }
        Ok(Layout {
            data: &data[offset.min(data.len())..],
            stride,

            ty,
            normalized,
        })
    }

    /// Component `c` of element `i` as a float (normalized integers mapped as glTF says).
    fn float(&self, i: usize, c: usize) -> f32 {
        let at = i * self.stride + c * self.ty.size();
        let b = &self.data[at..at + self.ty.size()];
        let norm = self.normalized;
        match self.ty {
            DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            DataType::U8 if norm => b[0] as f32 / 255.0,
            DataType::U16 if norm => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
            DataType::I8 if norm => (b[0] as i8 as f32 / 127.0).max(-1.0),
            DataType::I16 if norm => (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0),
            _ => self.uint(i, c) as f32,
        }
    }

    /// Component `c` of element `i` as an unsigned integer.
    fn uint(&self, i: usize, c: usize) -> u32 {
        let at = i * self.stride + c * self.ty.size();
        let b = &self.data[at..at + self.ty.size()];
        match self.ty {
            DataType::U8 | DataType::I8 => b[0] as u32,
            DataType::U16 | DataType::I16 => u16::from_le_bytes([b[0], b[1]]) as u32,
            DataType::U32 | DataType::F32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    }
}

fn check_type(acc: &gltf::Accessor, dims: Dimensions, want: Want) -> Result<()> {
    let ty = acc.data_type();
    let ok = match want {
        Want::Float => ty == DataType::F32,
        Want::FloatOrUnorm => {
            ty == DataType::F32 || acc.normalized() && matches!(ty, DataType::U8 | DataType::U16)
        }
        Want::Index => {
            !acc.normalized() && matches!(ty, DataType::U8 | DataType::U16 | DataType::U32)
        }
    };
    ensure!(
        ok && acc.dimensions() == dims,
        "is {:?} of {:?}{}, which this use does not accept",
        acc.dimensions(),
        ty,
        if acc.normalized() {
            " (normalized)"
        } else {
            ""
        }
    );
    Ok(())
}

/// The accessor's elements as `N` floats each (`dims` must have N components).
pub(crate) fn read_floats<const N: usize>(
    acc: &gltf::Accessor,
    dims: Dimensions,
    want: Want,
    buffers: &[Vec<u8>],
) -> Result<Vec<[f32; N]>> {
    read(acc, dims, want, buffers, [0.0; N], |l, i| {
        std::array::from_fn(|c| l.float(i, c))
    })
    .with_context(|| format!("accessor {}", acc.index()))
}

/// The accessor's elements as indices.
pub(crate) fn read_indices(acc: &gltf::Accessor, buffers: &[Vec<u8>]) -> Result<Vec<u32>> {
    read(acc, Dimensions::Scalar, Want::Index, buffers, 0, |l, i| {
        l.uint(i, 0)
    })
    .with_context(|| format!("accessor {}", acc.index()))
}

/// The largest element count of an accessor without a bufferView (all zeros, perhaps with
/// sparse values): nothing in the file bounds it, so this does (2^24 elements).
pub(crate) const MAX_VIEWLESS_COUNT: usize = 1 << 24;

fn read<T: Copy>(
    acc: &gltf::Accessor,
    dims: Dimensions,
    want: Want,
    buffers: &[Vec<u8>],
    zero: T,
    get: impl Fn(&Layout, usize) -> T,
) -> Result<Vec<T>> {
    check_type(acc, dims, want)?;
    let (count, comps, ty) = (acc.count(), dims.multiplicity(), acc.data_type());
    let mut out = match acc.view() {
        Some(view) => {
            let data = view_bytes(&view, buffers)?;
            let l = Layout::new(
                data,
                acc.offset(),
                view.stride(),
                count,
                comps,
                ty,
                acc.normalized(),
            )?;
            (0..count).map(|i| get(&l, i)).collect()
        }
        None => {
            ensure!(
                count <= MAX_VIEWLESS_COUNT,
                "has no bufferView and a count of {count} (more than {MAX_VIEWLESS_COUNT})"
            );
            vec![zero; count]
        }
    };
    if let Some(sparse) = acc.sparse() {
        apply_sparse(
            &sparse,
            &mut out,
            comps,
            ty,
            acc.normalized(),
            buffers,
            &get,
        )
        .context("sparse")?;
    }
    Ok(out)
}

fn apply_sparse<T>(
    sparse: &gltf::accessor::sparse::Sparse,
    out: &mut [T],
    comps: usize,
    ty: DataType,
    normalized: bool,
    buffers: &[Vec<u8>],
    get: &impl Fn(&Layout, usize) -> T,
) -> Result<()> {
    use gltf::accessor::sparse::IndexType;
    let n = sparse.count();
    let ind = sparse.indices();
    let ity = match ind.index_type() {
        IndexType::U8 => DataType::U8,
        IndexType::U16 => DataType::U16,
        IndexType::U32 => DataType::U32,
    };
    let idata = view_bytes(&ind.view(), buffers)?;
    let il = Layout::new(idata, ind.offset(), None, n, 1, ity, false).context("indices")?;
    let vals = sparse.values();
    let vdata = view_bytes(&vals.view(), buffers)?;
    let vl = Layout::new(vdata, vals.offset(), None, n, comps, ty, normalized).context("values")?;
    for k in 0..n {
        let i = il.uint(k, 0) as usize;
        ensure!(
            i < out.len(),
            "index {k} is {i}, but the accessor has {} elements",
            out.len()
        );
        out[i] = get(&vl, k);
    }
    Ok(())
}
