//! Bounds-checked reading of glTF accessors, including sparse accessors and normalized integers.
//!
//! Everything is checked against the loaded buffer before it is read or allocated: an accessor
//! that reaches past its buffer view, a view past its buffer, or a sparse index past the
//! accessor's count is an [`ErrorKind::OutOfBounds`] error naming the accessor.

use gltf::accessor::{DataType, Dimensions};

use crate::context::Context;
use crate::error::{Error, ErrorKind};

/// The most elements Kiln reads from one accessor (64 Mi vertices).
pub const MAX_ACCESSOR_COUNT: usize = 1 << 26;

pub(crate) fn component_size(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn dims_len(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

fn read_component(t: DataType, normalized: bool, b: &[u8]) -> f32 {
    match (t, normalized) {
        (DataType::F32, _) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        (DataType::U8, false) => b[0] as f32,
        (DataType::U8, true) => b[0] as f32 / 255.0,
        (DataType::I8, false) => b[0] as i8 as f32,
        (DataType::I8, true) => (b[0] as i8 as f32 / 127.0).max(-1.0),
        (DataType::U16, false) => u16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::U16, true) => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
        (DataType::I16, false) => i16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::I16, true) => (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0),
        (DataType::U32, _) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
    }
}

fn read_index(t: DataType, b: &[u8]) -> Option<u32> {
    match t {
        DataType::U8 => Some(b[0] as u32),
        DataType::U16 => Some(u16::from_le_bytes([b[0], b[1]]) as u32),
        DataType::U32 => Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        _ => None,
    }
}

/// A checked strided view of `count` elements of `elem_size` bytes.
struct Strided<'a> {
    bytes: &'a [u8],
    stride: usize,
    elem_size: usize,
}

impl Strided<'_> {
    fn element(&self, i: usize) -> &[u8] {
        &self.bytes[i * self.stride..i * self.stride + self.elem_size]
    }
}

impl<'g> Context<'g> {
    /// The bytes of buffer view `view`, checked against its buffer.
    pub(crate) fn view_bytes(&mut self, view: &gltf::buffer::View<'_>) -> Result<&[u8], Error> {
        let pointer = format!("/bufferViews/{}", view.index());
        let (offset, length) = (view.offset(), view.length());
        let path = self.path.clone();
        let buffer = self.buffer(view.buffer().index())?;
        let end = offset.checked_add(length).filter(|&e| e <= buffer.len()).ok_or_else(|| {
            Error::new(
                ErrorKind::OutOfBounds,
                &path,
                format!("buffer view of {length} bytes at offset {offset} reaches past the end of its buffer ({} bytes)", buffer.len()),
            )
            .at(pointer.clone())
        })?;
        Ok(&buffer[offset..end])
    }

    fn strided<'s>(
        &'s mut self,
        view: &gltf::buffer::View<'_>,
        offset: usize,
        count: usize,
        elem_size: usize,
        pointer: &str,
    ) -> Result<Strided<'s>, Error> {
        self.strided_padded(view, offset, count, elem_size, elem_size, pointer)
    }

    /// [`Self::strided`] for elements that occupy `padded` bytes when packed but whose data ends
    /// after `elem_size` bytes (matrices with padded columns: the last element needs no padding).
    fn strided_padded<'s>(
        &'s mut self,
        view: &gltf::buffer::View<'_>,
        offset: usize,
        count: usize,
        elem_size: usize,
        padded: usize,
        pointer: &str,
    ) -> Result<Strided<'s>, Error> {
        let stride = view.stride().unwrap_or(padded);
        let path = self.path.clone();
        let bytes = self.view_bytes(view)?;
        if stride < padded {
            return Err(Error::new(
                ErrorKind::Malformed,
                &path,
                format!("byte stride {stride} is smaller than the element size {elem_size}"),
            )
            .at(pointer));
        }
        if count > 0 {
            let need = (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem_size));
            if need.is_none_or(|n| n > bytes.len()) {
                return Err(Error::new(
                    ErrorKind::OutOfBounds,
                    &path,
                    format!("{count} elements of {elem_size} bytes (stride {stride}) at offset {offset} do not fit in the buffer view's {} bytes", bytes.len()),
                )
                .at(pointer));
            }
        }
        Ok(Strided {
            bytes: &bytes[offset.min(bytes.len())..],
            stride,
            elem_size,
        })
    }

    /// `acc.count()`, refused when it is over [`MAX_ACCESSOR_COUNT`] (before anything is
    /// allocated from it).
    fn checked_count(&self, acc: &gltf::Accessor<'_>, pointer: &str) -> Result<usize, Error> {
        let count = acc.count();
        if count > MAX_ACCESSOR_COUNT {
            return Err(Error::new(
                ErrorKind::TooLarge,
                &self.path,
                format!("accessor count {count} is over Kiln's limit of {MAX_ACCESSOR_COUNT}"),
            )
            .at(pointer));
        }
        Ok(count)
    }

    /// Reads a float (or normalized/quantized integer) accessor of `N` components per element.
    pub(crate) fn read_floats<const N: usize>(
        &mut self,
        acc: &gltf::Accessor<'_>,
    ) -> Result<Vec<[f32; N]>, Error> {
        let pointer = format!("/accessors/{}", acc.index());
        self.check_known(acc, &pointer)?;
        let n = dims_len(acc.dimensions());
        if n != N || matches!(acc.dimensions(), Dimensions::Mat2) {
            return Err(Error::new(
                ErrorKind::Malformed,
                &self.path,
                format!(
                    "accessor has {:?} elements, expected {N} components",
                    acc.dimensions()
                ),
            )
            .at(pointer));
        }
        let count = self.checked_count(acc, &pointer)?;
        let t = acc.data_type();
        let cs = component_size(t);
        let normalized = acc.normalized();
        let decode = |b: &[u8]| -> [f32; N] {
            std::array::from_fn(|c| read_component(t, normalized, &b[c * cs..]))
        };
        let mut out = vec![[0.0f32; N]; count];
        if let Some(view) = acc.view() {
            let s = self.strided(&view, acc.offset(), count, cs * N, &pointer)?;
            for (i, o) in out.iter_mut().enumerate() {
                *o = decode(s.element(i));
            }
        }
        if let Some(sparse) = acc.sparse() {
            let sp = format!("{pointer}/sparse");
            let indices = self.sparse_indices(&sparse, count, &sp)?;
            let values_view = sparse.values().view();
            let s = self.strided(
                &values_view,
                sparse.values().offset(),
                indices.len(),
                cs * N,
                &format!("{sp}/values"),
            )?;
            for (k, &i) in indices.iter().enumerate() {
                out[i as usize] = decode(s.element(k));
            }
        }
        Ok(out)
    }

    fn sparse_indices(
        &mut self,
        sparse: &gltf::accessor::sparse::Sparse<'_>,
        count: usize,
        pointer: &str,
    ) -> Result<Vec<u32>, Error> {
        let n = sparse.count();
        if n > count {
            return Err(Error::new(
                ErrorKind::OutOfBounds,
                &self.path,
                format!("sparse count {n} is larger than the accessor's count {count}"),
            )
            .at(pointer));
        }
        let idx = sparse.indices();
        let t = match idx.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let path = self.path.clone();
        let s = self.strided(
            &idx.view(),
            idx.offset(),
            n,
            component_size(t),
            &format!("{pointer}/indices"),
        )?;
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let i = read_index(t, s.element(k)).unwrap_or(u32::MAX);
            if i as usize >= count {
                return Err(Error::new(
                    ErrorKind::OutOfBounds,
                    &path,
                    format!("sparse index {i} is past the accessor's count {count}"),
                )
                .at(format!("{pointer}/indices")));
            }
            out.push(i);
        }
        Ok(out)
    }

    /// Reads an index accessor (unsigned byte, short or int scalars).
    pub(crate) fn read_indices(&mut self, acc: &gltf::Accessor<'_>) -> Result<Vec<u32>, Error> {
        let pointer = format!("/accessors/{}", acc.index());
        self.check_known(acc, &pointer)?;
        let t = acc.data_type();
        if acc.dimensions() != Dimensions::Scalar
            || !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
        {
            return Err(Error::new(
                ErrorKind::Malformed,
                &self.path,
                format!(
                    "index accessor must be unsigned byte, short or int scalars, not {:?} {:?}",
                    acc.dimensions(),
                    t
                ),
            )
            .at(pointer));
        }
        let count = self.checked_count(acc, &pointer)?;
        let cs = component_size(t);
        let mut out = vec![0u32; count];
        if let Some(view) = acc.view() {
            let s = self.strided(&view, acc.offset(), count, cs, &pointer)?;
            for (i, o) in out.iter_mut().enumerate() {
                *o = read_index(t, s.element(i)).unwrap_or(0);
            }
        }
        if let Some(sparse) = acc.sparse() {
            let sp = format!("{pointer}/sparse");
            let indices = self.sparse_indices(&sparse, count, &sp)?;
            let s = self.strided(
                &sparse.values().view(),
                sparse.values().offset(),
                indices.len(),
                cs,
                &format!("{sp}/values"),
            )?;
            for (k, &i) in indices.iter().enumerate() {
                out[i as usize] = read_index(t, s.element(k)).unwrap_or(0);
            }
        }
        Ok(out)
    }

    /// Refuses an accessor whose `type` or `componentType` is unknown (the `gltf` wrapper would
    /// panic on it).
    fn check_known(&self, acc: &gltf::Accessor<'_>, pointer: &str) -> Result<(), Error> {
        if accessor_known(self.doc, acc.index()) {
            return Ok(());
        }
        Err(Error::new(
            ErrorKind::Malformed,
            &self.path,
            "accessor has an unknown type or componentType and cannot be read",
        )
        .at(pointer))
    }

    /// Every component of accessor `acc` as stored (not normalized), element by element, with
    /// sparse substitution: `count * components` values. Used to check `min`/`max` and floats.
    pub(crate) fn read_raw(&mut self, acc: &gltf::Accessor<'_>) -> Result<Vec<f64>, Error> {
        let pointer = format!("/accessors/{}", acc.index());
        self.check_known(acc, &pointer)?;
        let count = self.checked_count(acc, &pointer)?;
        let t = acc.data_type();
        let cs = component_size(t);
        let (layout, elem) = element_layout(acc.dimensions(), cs);
        let extent = layout.last().map_or(0, |l| l + cs);
        let n = layout.len();
        let decode = |b: &[u8], out: &mut [f64]| {
            for (o, &at) in out.iter_mut().zip(&layout) {
                *o = f64::from(read_component(t, false, &b[at..]));
            }
        };
        let mut out = vec![0.0f64; count * n];
        if let Some(view) = acc.view() {
            let s = self.strided_padded(&view, acc.offset(), count, extent, elem, &pointer)?;
            for (i, o) in out.chunks_exact_mut(n).enumerate() {
                decode(s.element(i), o);
            }
        }
        if let Some(sparse) = acc.sparse() {
            let sp = format!("{pointer}/sparse");
            let indices = self.sparse_indices(&sparse, count, &sp)?;
            let s = self.strided_padded(
                &sparse.values().view(),
                sparse.values().offset(),
                indices.len(),
                extent,
                elem,
                &format!("{sp}/values"),
            )?;
            for (k, &i) in indices.iter().enumerate() {
                let i = i as usize;
                decode(s.element(k), &mut out[i * n..(i + 1) * n]);
            }
        }
        Ok(out)
    }
}

/// Whether accessor `index` of `doc` has a known `type` and `componentType`.
pub(crate) fn accessor_known(doc: &gltf::Document, index: usize) -> bool {
    use gltf::json::validation::Checked::Valid;
    doc.as_json()
        .accessors
        .get(index)
        .is_some_and(|a| matches!(a.type_, Valid(_)) && matches!(a.component_type, Valid(_)))
}

/// The byte offset of each component in one element, and the element's size in bytes.
///
/// Matrix columns start on 4-byte boundaries (glTF 2.0, 3.6.2.4 "Data Alignment"): a `MAT2` of
/// bytes is 8 bytes, a `MAT3` of bytes 12 and a `MAT3` of shorts 24; everything else is packed.
pub(crate) fn element_layout(d: Dimensions, cs: usize) -> (Vec<usize>, usize) {
    let (cols, rows) = match d {
        Dimensions::Mat2 => (2, 2),
        Dimensions::Mat3 => (3, 3),
        Dimensions::Mat4 => (4, 4),
        other => (1, dims_len(other)),
    };
    let col_bytes = if cols > 1 {
        (rows * cs).next_multiple_of(4)
    } else {
        rows * cs
    };
    let offsets = (0..cols)
        .flat_map(|c| (0..rows).map(move |r| c * col_bytes + r * cs))
        .collect();
    (offsets, cols * col_bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_columns_are_padded_to_four_bytes() {
        // MAT2 of u8: columns of 2 bytes padded to 4, so 8 bytes; component (col 1, row 0) at 4.
        assert_eq!(element_layout(Dimensions::Mat2, 1), (vec![0, 1, 4, 5], 8));
        // MAT3 of u16: columns of 6 bytes padded to 8, so 24 bytes.
        assert_eq!(element_layout(Dimensions::Mat3, 2).1, 24);
        // MAT4 of f32 and VEC3 of f32 are packed: 64 and 12 bytes.
        assert_eq!(element_layout(Dimensions::Mat4, 4).1, 64);
        assert_eq!(element_layout(Dimensions::Vec3, 4), (vec![0, 4, 8], 12));
    }
}
