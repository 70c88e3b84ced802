//! numpy `.npy` and `.npz` files: read any float or integer array as f64, write f64 arrays. Sizes
//! are checked against the bytes available before anything is allocated, so a corrupt header
//! cannot ask for terabytes.

use std::io::{Read, Seek};
use std::path::Path;

use npyz::{NpyFile, WriterBuilder};

use crate::error::TrainError;
use crate::memory;

/// The largest dimension an empty array may have. An empty array holds no values to bound its
/// shape, and a (0, 2^62) matrix costs time in every loop over its columns.
pub const MAX_EMPTY_DIM: u64 = 1 << 20;

/// The entries of the `'shape': (...)` tuple of an .npy header's text, if it has one.
fn shape_in_header(header: &[u8]) -> Option<Vec<String>> {
    let text = std::str::from_utf8(header).ok()?;
    let at = text.find("'shape'").or_else(|| text.find("\"shape\""))?;
    let open = at + text[at..].find('(')?;
    let close = open + text[open..].find(')')?;
    Some(
        text[open + 1..close]
            .split(',')
            .map(str::to_owned)
            .filter(|d| !d.trim().is_empty())
            .collect(),
    )
}

/// A numeric array: its shape and its values in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    /// Shape as stored.
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<f64>,
}

impl Array {
    /// As a matrix: a 2-D array, or a 1-D array as one column; `what` names it in errors.
    ///
    /// # Errors
    ///
    /// [`TrainError::Data`] when the array is not two-dimensional with the expected columns, or
    /// holds a non-finite value.
    pub fn into_matrix(
        self,
        path: &Path,
        what: &str,
    ) -> Result<(usize, usize, Vec<f64>), TrainError> {
        match self.shape.as_slice() {
            [n, m] => Ok((*n, *m, self.data)),
            [n] => Ok((*n, 1, self.data)),
            s => Err(TrainError::data(
                path,
                format!("array '{what}' has shape {s:?}, expected 2-D (rows x columns)"),
            )),
        }
    }
}

fn read_npy<R: Read>(
    reader: R,
    available: u64,
    path: &Path,
    name: &str,
) -> Result<Array, TrainError> {
    let bad = |m: String| TrainError::data(path, format!("array '{name}': {m}"));
    // The header length is checked against the input before npyz allocates a buffer for it
    // (a 4-byte length could ask for 4 GiB; found by fuzzing).
    let mut reader = reader;
    let mut head = [0u8; 12];
    let mut got = 0;
    while got < head.len() {
        match reader.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(bad(format!("unreadable ({e})"))),
        }
    }
    let mut header = Vec::new();
    let mut header_bytes = 0u64;
    if got >= 10 && head[..6] == *b"\x93NUMPY" {
        let (len, preamble) = match head[6] {
            1 => (u64::from(u16::from_le_bytes([head[8], head[9]])), 10),
            _ if got == 12 => {
                (u64::from(u32::from_le_bytes([head[8], head[9], head[10], head[11]])), 12)
            }
            _ => (0, 10),
        };
        if preamble + len > available {
            return Err(bad(format!(
                "the header claims {len} bytes but the file holds {available} (truncated or not an .npy array)"
            )));
        }
        // The header text, checked before npyz parses it: its Python-literal parser takes
        // exponential time on deeply nested brackets (found by fuzzing). A plain numpy array's
        // header is a flat dict with one tuple; nested values only come with structured dtypes,
        // which are not read anyway.
        header = head[preamble as usize..got].to_vec();
        let rest = (len as usize).saturating_sub(header.len());
        (&mut reader)
            .take(rest as u64)
            .read_to_end(&mut header)
            .map_err(|e| bad(format!("unreadable ({e})")))?;
        let mut depth = 0i32;
        let mut deepest = 0;
        for &b in &header {
            match b {
                b'(' | b'[' | b'{' => depth += 1,
                b')' | b']' | b'}' => depth -= 1,
                _ => {}
            }
            deepest = deepest.max(depth);
        }
        if deepest > 2 || header.contains(&b'[') {
            return Err(bad(
                "the header holds nested values (structured dtypes are not supported: save a plain float or integer array)".into(),
            ));
        }
        // npyz multiplies the shape's entries unchecked, in its element count and its strides
        // (an overflow panics in debug builds and wraps in release: found by fuzzing), so the
        // product of the nonzero entries, which bounds every partial product, is checked first.
        if let Some(dims) = shape_in_header(&header) {
            let product = dims.iter().try_fold(1u64, |acc, d| {
                d.trim().parse::<u64>().ok().and_then(|d| acc.checked_mul(d.max(1)))
            });
            if product.is_none() {
                return Err(bad("the shape's entries overflow (or are not counts)".into()));
            }
        }
        got = preamble as usize;
        header_bytes = preamble + len;
    }
    let file =
        NpyFile::new(std::io::Read::chain(&head[..got], std::io::Read::chain(&header[..], reader)))
            .map_err(|e| bad(format!("not a valid .npy array ({e})")))?;
    let shape: Vec<usize> = file.shape().iter().map(|&s| s as usize).collect();
    let count = file.shape().iter().try_fold(1u64, |acc, &s| acc.checked_mul(s));
    let order = file.order();
    let count = count.ok_or_else(|| bad("shape overflows".into()))?;
    // No dtype is smaller than one byte: more elements than bytes means a lying header.
    if count > available {
        return Err(bad(format!(
            "header claims {count} values but the file holds {available} bytes"
        )));
    }
    if count == 0
        && let Some(d) = shape.iter().find(|&&d| d as u64 > MAX_EMPTY_DIM)
    {
        return Err(bad(format!(
            "empty array of shape {shape:?}: a dimension of {d} holds nothing (at most \
                 {MAX_EMPTY_DIM} in an empty array)"
        )));
    }
    // The data's size is known before a byte of it is read or inflated: a zip entry whose
    // declared size is short of it is truncated, and one that is long enough is bounded by the
    // memory limit (the values and one copy of them).
    if let Some(item) = file.dtype().num_bytes() {
        let needed = count.checked_mul(item as u64).and_then(|b| b.checked_add(header_bytes));
        if needed.is_none_or(|b| b > available) {
            return Err(bad(format!(
                "shape {shape:?} needs {} bytes of data but the file holds {available} \
                 (truncated, or a lying header)",
                count.saturating_mul(item as u64)
            )));
        }
    }
    memory::check(
        || format!("array '{name}' of shape {shape:?}"),
        memory::f64s(count).and_then(|b| b.checked_mul(2)),
    )?;
    // Each supported dtype in turn; `try_data` hands the file back when the dtype differs.
    macro_rules! read_as {
        ($done:lifetime, $file:expr, $($t:ty),*) => {{
            let file = $file;
            $(
                let file = match file.try_data::<$t>() {
                    Ok(r) => break $done r.map(|v| v.map(|x| x as f64)).collect::<std::io::Result<Vec<f64>>>(),
                    Err(file) => file,
                };
            )*
            file
        }};
    }
    let data = 'read: {
        let file = read_as!('read, file, f64, f32, i64, i32, i16, i8, u64, u32, u16, u8);
        return Err(bad(format!(
            "dtype {} is not read: save a float (float64, float32) or integer (8 to 64 bits) \
             array (numpy: a.astype(np.float64))",
            file.dtype().descr()
        )));
    }
    .map_err(|e| bad(format!("truncated or unreadable data ({e})")))?;
    if data.len() as u64 != count {
        return Err(bad(format!("holds {} values, shape {shape:?} needs {count}", data.len())));
    }
    let data = if order == npyz::Order::Fortran && shape.len() == 2 {
        // Column-major on disk: transpose into row-major.
        let (n, m) = (shape[0], shape[1]);
        (0..n * m).map(|k| data[(k % m) * n + k / m]).collect()
    } else {
        data
    };
    Ok(Array { shape, data })
}

/// Reads a `.npy` file.
///
/// # Errors
///
/// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] for a malformed header, an
/// unsupported dtype or order, or a length that does not match the shape.
pub fn read_npy_file(path: &Path) -> Result<Array, TrainError> {
    memory::check_file(path)?;
    let bytes =
        std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
    read_npy_bytes(&bytes, path, "")
}

/// Reads `.npy` bytes (`path` and `name` only name them in errors).
///
/// # Errors
///
/// [`TrainError::Data`] for a malformed header, an unsupported dtype or order, or a length that
/// does not match the shape.
pub fn read_npy_bytes(bytes: &[u8], path: &Path, name: &str) -> Result<Array, TrainError> {
    read_npy(bytes, bytes.len() as u64, path, name)
}

/// The arrays of an `.npz` archive, read on demand.
#[derive(Debug)]
pub struct Npz<R: Read + Seek> {
    zip: zip::ZipArchive<R>,
    path: std::path::PathBuf,
}

impl Npz<std::io::Cursor<Vec<u8>>> {
    /// Opens an `.npz` file.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] when it is not a zip
    /// archive.
    pub fn open(path: &Path) -> Result<Self, TrainError> {
        memory::check_file(path)?;
        let bytes =
            std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
        Self::from_bytes(bytes, path)
    }

    /// Opens `.npz` bytes (`path` names them in errors).
    ///
    /// # Errors
    ///
    /// [`TrainError::Data`] when the bytes are not a zip archive.
    pub fn from_bytes(bytes: Vec<u8>, path: &Path) -> Result<Self, TrainError> {
        let zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| {
            TrainError::data(path, format!("not an .npz archive ({e}); save it with numpy.savez"))
        })?;
        Ok(Npz { zip, path: path.into() })
    }
}

impl<R: Read + Seek> Npz<R> {
    /// Names of the arrays in the archive.
    pub fn names(&self) -> Vec<String> {
        self.zip.file_names().filter_map(|f| f.strip_suffix(".npy")).map(str::to_owned).collect()
    }

    /// Reads array `name`; an error names the arrays that exist when it is missing.
    ///
    /// # Errors
    ///
    /// [`TrainError::Data`] when the archive has no array `name`, or it is not a valid `.npy`;
    /// [`TrainError::Memory`] when it would pass the memory limit.
    pub fn array(&mut self, name: &str) -> Result<Array, TrainError> {
        let mut names = self.names();
        names.sort();
        let path = self.path.clone();
        let file = match self.zip.by_name(&format!("{name}.npy")) {
            Ok(f) => f,
            Err(zip::result::ZipError::FileNotFound) => {
                return Err(TrainError::data(
                    &path,
                    format!("no array '{name}' (the archive has: {})", names.join(", ")),
                ));
            }
            Err(e) => return Err(TrainError::data(&path, format!("array '{name}': {e}"))),
        };
        let size = file.size();
        // Read at most the declared size: a lying zip entry cannot inflate without bound.
        read_npy(file.take(size), size, &path, name)
    }

    /// Whether the archive has array `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.zip.file_names().any(|f| f == format!("{name}.npy"))
    }
}

/// The values of one array to write.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    /// float64.
    F64(&'a [f64]),
    /// int64 (labels, counts).
    I64(&'a [i64]),
}

/// One named array of any shape (row-major values) for [`npz_arrays_bytes`].
#[derive(Debug, Clone, Copy)]
pub struct Named<'a> {
    /// The name (the archive member is `name.npy`).
    pub name: &'a str,
    /// The shape.
    pub shape: &'a [usize],
    /// The values, row-major.
    pub values: Values<'a>,
}

/// An array of any shape as `.npy` bytes.
pub fn npy_nd_bytes(shape: &[usize], values: Values<'_>) -> Vec<u8> {
    let mut out = Vec::with_capacity(NPY_HEADER_ROOM + values.byte_len());
    write_npy_values(shape, values, &mut out);
    out
}

/// Room for an `.npy` header (numpy pads it to a multiple of 64 bytes).
const NPY_HEADER_ROOM: usize = 256;

impl Values<'_> {
    fn byte_len(&self) -> usize {
        match self {
            Values::F64(v) => 8 * v.len(),
            Values::I64(v) => 8 * v.len(),
        }
    }
}

fn write_npy_values<W: std::io::Write>(shape: &[usize], values: Values<'_>, out: W) {
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    match values {
        Values::F64(v) => write_npy(&shape, v, out),
        Values::I64(v) => write_npy(&shape, v, out),
    }
}

fn write_npy<T: npyz::AutoSerialize + Copy, W: std::io::Write>(
    shape: &[u64],
    values: &[T],
    out: W,
) {
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(out)
        .begin_nd()
        .expect("writing to memory");
    w.extend(values.iter().copied()).expect("writing to memory");
    w.finish().expect("writing to memory");
}

/// Named arrays of any shape as `.npz` bytes (stored, uncompressed, as numpy.savez does). Each
/// array is written straight into the archive's buffer, sized once for all of them.
pub fn npz_arrays_bytes(arrays: &[Named<'_>]) -> Vec<u8> {
    let room: usize = arrays.iter().map(|a| 2 * NPY_HEADER_ROOM + a.values.byte_len()).sum();
    let buffer = std::io::Cursor::new(Vec::with_capacity(room + 1024));
    let mut zip = zip::ZipWriter::new(buffer);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(arrays.iter().any(|a| a.values.byte_len() >= u32::MAX as usize));
    for a in arrays {
        zip.start_file(format!("{}.npy", a.name), options).expect("writing to memory");
        write_npy_values(a.shape, a.values, &mut zip);
    }
    zip.finish().expect("writing to memory").into_inner()
}

/// Writes a 2-D f64 array (`rows` x `cols`, row-major `data`) as `.npy` bytes.
pub fn npy_bytes(rows: usize, cols: usize, data: &[f64]) -> Vec<u8> {
    npy_nd_bytes(&[rows, cols], Values::F64(data))
}

/// Writes named 2-D arrays as `.npz` bytes (stored, uncompressed, as numpy.savez does).
pub fn npz_bytes(arrays: &[(&str, usize, usize, &[f64])]) -> Vec<u8> {
    let shapes: Vec<[usize; 2]> = arrays.iter().map(|a| [a.1, a.2]).collect();
    let named: Vec<Named<'_>> = arrays
        .iter()
        .zip(&shapes)
        .map(|(a, shape)| Named { name: a.0, shape, values: Values::F64(a.3) })
        .collect();
    npz_arrays_bytes(&named)
}
