//! numpy's file formats, written: `.npy` arrays (format 1.0), `.npz` archives of them (a zip
//! of `KEY.npy` entries, with fixed timestamps so that the same data gives the same bytes),
//! and `.npy` files holding one pickled Python object (what `np.save(path, dict)` writes and
//! `np.load(path, allow_pickle=True).item()` reads back), for CALVIN's annotation and scene
//! files.
//!
//! Only what CALVIN's files need: little-endian `u8`, `f32`, `i64` arrays; Python `str`,
//! `int`, `float`, `list`, `tuple`, `dict`, `None` and `f32` arrays inside a pickle.

use std::io::{Seek, Write};

/// An array's element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// `|u1`.
    U8,
    /// `<f4`.
    F32,
    /// `<i8`.
    I64,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::U8 => "|u1",
            Dtype::F32 => "<f4",
            Dtype::I64 => "<i8",
        }
    }
}

/// The little-endian bytes of `f32` values.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The little-endian bytes of `i64` values.
pub fn i64_bytes(values: &[i64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The `.npy` header (format 1.0) of an array, padded so the data starts at a multiple of 64
/// bytes as numpy writes it.
fn header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}",
        shape_text(shape)
    );
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((total - 10) as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// Writes one `.npy` array: `data` holds the elements' little-endian bytes in C order.
pub fn write_npy(
    out: &mut impl Write,
    dtype: Dtype,
    shape: &[usize],
    data: &[u8],
) -> std::io::Result<()> {
    out.write_all(&header(dtype.descr(), shape))?;
    out.write_all(data)
}

/// An `.npz` archive being written: one `KEY.npy` entry per array.
pub struct Npz<W: Write + Seek> {
    zip: zip::ZipWriter<W>,
    options: zip::write::SimpleFileOptions,
}

impl<W: Write + Seek> Npz<W> {
    /// An archive whose entries are stored (`compress` false, as `np.savez`) or deflated
    /// (as `np.savez_compressed`), all dated 1980-01-01 so the bytes depend on the data
    /// alone.
    pub fn new(out: W, compress: bool) -> Npz<W> {
        let method = if compress {
            zip::CompressionMethod::Deflated
        } else {
            zip::CompressionMethod::Stored
        };
        Npz {
            zip: zip::ZipWriter::new(out),
            options: zip::write::SimpleFileOptions::default()
                .compression_method(method)
                .compression_level(compress.then_some(1))
                .last_modified_time(zip::DateTime::default())
                .unix_permissions(0o644),
        }
    }

    /// Adds array `key`.
    pub fn array(
        &mut self,
        key: &str,
        dtype: Dtype,
        shape: &[usize],
        data: &[u8],
    ) -> std::io::Result<()> {
        self.zip
            .start_file(format!("{key}.npy"), self.options)
            .map_err(std::io::Error::other)?;
        write_npy(&mut self.zip, dtype, shape, data)
    }

    /// Writes the archive's directory.
    pub fn finish(self) -> std::io::Result<W> {
        self.zip.finish().map_err(std::io::Error::other)
    }
}

/// A Python value, as pickled into an object `.npy` file.
#[derive(Debug, Clone, PartialEq)]
pub enum Py {
    /// `None`.
    None,
    /// `int`.
    Int(i64),
    /// `float`.
    Float(f64),
    /// `str`.
    Str(String),
    /// `list`.
    List(Vec<Py>),
    /// `tuple`.
    Tuple(Vec<Py>),
    /// `dict`, in this key order.
    Dict(Vec<(String, Py)>),
    /// A numpy `float32` array (C order).
    F32Array {
        /// Its shape.
        shape: Vec<usize>,
        /// Its elements.
        data: Vec<f32>,
    },
}

/// A pickle (protocol 3, as `np.save` writes) of Python values and numpy arrays.
struct Pickler {
    out: Vec<u8>,
}

impl Pickler {
    fn op(&mut self, code: u8) {
        self.out.push(code);
    }

    fn global(&mut self, module: &str, name: &str) {
        self.op(b'c');
        self.out.extend_from_slice(module.as_bytes());
        self.out.push(b'\n');
        self.out.extend_from_slice(name.as_bytes());
        self.out.push(b'\n');
    }

    fn str(&mut self, s: &str) {
        self.op(b'X'); // BINUNICODE
        self.out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        self.out.extend_from_slice(s.as_bytes());
    }

    fn bytes(&mut self, b: &[u8]) {
        self.op(b'B'); // BINBYTES
        self.out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        self.out.extend_from_slice(b);
    }

    fn int(&mut self, v: i64) {
        if let Ok(small) = i32::try_from(v) {
            self.op(b'J'); // BININT
            self.out.extend_from_slice(&small.to_le_bytes());
        } else {
            self.op(0x8a); // LONG1
            self.out.push(8);
            self.out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn tuple(&mut self, items: &[Py]) {
        self.op(b'('); // MARK
        for item in items {
            self.value(item);
        }
        self.op(b't'); // TUPLE
    }

    /// `numpy.dtype(name, False, True)` with numpy's pickled dtype state.
    fn dtype(&mut self, name: &str, byte_order: &str, flags: i64) {
        self.global("numpy", "dtype");
        self.op(b'(');
        self.str(name);
        self.op(0x89); // NEWFALSE
        self.op(0x88); // NEWTRUE
        self.op(b't');
        self.op(b'R'); // REDUCE
        self.op(b'(');
        self.int(3);
        self.str(byte_order);
        self.op(b'N');
        self.op(b'N');
        self.op(b'N');
        self.int(-1);
        self.int(-1);
        self.int(flags);
        self.op(b't');
        self.op(b'b'); // BUILD
    }

    /// An ndarray as numpy pickles it: `_reconstruct(ndarray, (0,), b'b')`, then its state
    /// `(1, shape, dtype, fortran, data)`; `data` is the raw bytes, or a list of the objects
    /// of an object array.
    fn ndarray(
        &mut self,
        shape: &[usize],
        dtype: impl FnOnce(&mut Self),
        data: impl FnOnce(&mut Self),
    ) {
        self.global("numpy.core.multiarray", "_reconstruct");
        self.global("numpy", "ndarray");
        self.tuple(&[Py::Int(0)]);
        self.bytes(b"b");
        self.op(0x87); // TUPLE3
        self.op(b'R');
        self.op(b'(');
        self.int(1);
        self.tuple(&shape.iter().map(|n| Py::Int(*n as i64)).collect::<Vec<_>>());
        dtype(self);
        self.op(0x89);
        data(self);
        self.op(b't');
        self.op(b'b');
    }

    fn value(&mut self, v: &Py) {
        match v {
            Py::None => self.op(b'N'),
            Py::Int(i) => self.int(*i),
            Py::Float(f) => {
                self.op(b'G'); // BINFLOAT, big-endian
                self.out.extend_from_slice(&f.to_be_bytes());
            }
            Py::Str(s) => self.str(s),
            Py::List(items) => {
                self.op(b']'); // EMPTY_LIST
                if !items.is_empty() {
                    self.op(b'(');
                    for item in items {
                        self.value(item);
                    }
                    self.op(b'e'); // APPENDS
                }
            }
            Py::Tuple(items) => self.tuple(items),
            Py::Dict(entries) => {
                self.op(b'}'); // EMPTY_DICT
                if !entries.is_empty() {
                    self.op(b'(');
                    for (k, item) in entries {
                        self.str(k);
                        self.value(item);
                    }
                    self.op(b'u'); // SETITEMS
                }
            }
            Py::F32Array { shape, data } => self.ndarray(
                shape,
                |p| p.dtype("f4", "<", 0),
                |p| p.bytes(&f32_bytes(data)),
            ),
        }
    }
}

/// The bytes of an `.npy` file holding `value` as a 0-d object array, as
/// `np.save(path, value)` writes a dict.
pub fn object_npy(value: &Py) -> Vec<u8> {
    let mut p = Pickler { out: Vec::new() };
    p.op(0x80); // PROTO
    p.out.push(3);
    p.ndarray(
        &[],
        |p| p.dtype("O8", "|", 63),
        |p| p.value(&Py::List(vec![value.clone()])),
    );
    p.op(b'.'); // STOP
    let mut out = header("|O", &[]);
    out.extend_from_slice(&p.out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_headers_are_aligned_and_name_the_shape() {
        for shape in [&[7][..], &[200, 200, 3], &[], &[3, 2]] {
            let h = header("<f4", shape);
            assert_eq!(h.len() % 64, 0);
            assert_eq!(*h.last().unwrap(), b'\n');
            let text = String::from_utf8_lossy(&h[10..]);
            assert!(text.contains(&shape_text(shape)), "{text}");
        }
        assert_eq!(shape_text(&[7]), "(7,)");
        assert_eq!(shape_text(&[]), "()");
        assert_eq!(shape_text(&[84, 84]), "(84, 84)");
    }

    #[test]
    fn npz_bytes_depend_on_the_data_alone() {
        let write = || {
            let mut npz = Npz::new(std::io::Cursor::new(Vec::new()), false);
            npz.array("a", Dtype::F32, &[2], &f32_bytes(&[1.0, 2.0]))
                .unwrap();
            npz.finish().unwrap().into_inner()
        };
        assert_eq!(write(), write());
    }
}
