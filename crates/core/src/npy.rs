//! numpy's `.npy` format for 2-D arrays (format versions 1.0–3.0), without ndarray.
//!
//! A file is the magic `\x93NUMPY`, the format version (major, minor), the header's length
//! (u16 little-endian in 1.0, u32 in 2.0 and 3.0), the header — a Python dict literal
//! `{'descr': '<f8', 'fortran_order': False, 'shape': (R, C), }` padded with spaces and a
//! final newline so that the data starts at a multiple of 64 bytes — then the R·C values.
//!
//! [`encode`] writes what `numpy.save` writes for a C-ordered `float64` array (version 1.0,
//! `<f8`; the same bytes). [`decode`] reads 2-D arrays of `float64` or `float32` (either byte
//! order) or little-endian `int64`/`int32`, C or Fortran order, into row-major `f64`; anything
//! else is an error that says what was found and what is expected.

/// The magic string every `.npy` file starts with.
const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The bytes of a `.npy` file holding the row-major `rows × cols` matrix `data` as
/// little-endian `float64` (what `numpy.save` writes for it).
///
/// # Panics
/// If `data.len() != rows * cols` (a caller's bug).
pub fn encode(rows: usize, cols: usize, data: &[f64]) -> Vec<u8> {
    assert_eq!(data.len(), rows * cols, "matrix data does not match its shape");
    let mut header =
        format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + length (2) + header + '\n' = a multiple of 64
    let unpadded = MAGIC.len() + 4 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    let len = u16::try_from(header.len()).expect("a 2-D header is far below 64 KiB");
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// The element types [`decode`] reads.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dtype {
    F8 { big: bool },
    F4 { big: bool },
    I8,
    I4,
}

impl Dtype {
    fn parse(descr: &str) -> Result<Self, String> {
        Ok(match descr {
            "<f8" => Self::F8 { big: false },
            ">f8" => Self::F8 { big: true },
            "<f4" => Self::F4 { big: false },
            ">f4" => Self::F4 { big: true },
            "<i8" => Self::I8,
            "<i4" => Self::I4,
            other => {
                return Err(format!(
                    "dtype '{other}' is not supported; expected float64 ('<f8' or '>f8'), \
                     float32 ('<f4' or '>f4'), int64 ('<i8') or int32 ('<i4')"
                ));
            }
        })
    }

    fn size(self) -> usize {
        match self {
            Self::F8 { .. } | Self::I8 => 8,
            Self::F4 { .. } | Self::I4 => 4,
        }
    }

    fn value(self, b: &[u8]) -> f64 {
        match self {
            Self::F8 { big } => {
                let a: [u8; 8] = b.try_into().expect("8 bytes");
                if big { f64::from_be_bytes(a) } else { f64::from_le_bytes(a) }
            }
            Self::F4 { big } => {
                let a: [u8; 4] = b.try_into().expect("4 bytes");
                f64::from(if big { f32::from_be_bytes(a) } else { f32::from_le_bytes(a) })
            }
            Self::I8 => i64::from_le_bytes(b.try_into().expect("8 bytes")) as f64,
            Self::I4 => f64::from(i32::from_le_bytes(b.try_into().expect("4 bytes"))),
        }
    }
}

/// Reads a `.npy` file's bytes as `(rows, cols, row-major data)`; the error says what is wrong
/// and what was expected.
pub fn decode(bytes: &[u8]) -> Result<(usize, usize, Vec<f64>), String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a .npy file (it does not start with \\x93NUMPY)".into());
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (len, start) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        _ => {
            return Err(format!(
                "format version {major}.{minor} is not supported; expected 1.0–3.0"
            ));
        }
    };
    let header = bytes
        .get(start..start + len)
        .ok_or_else(|| format!("the header says {len} bytes but the file ends before them"))?;
    let header = std::str::from_utf8(header).map_err(|_| "the header is not text".to_string())?;
    let dtype = Dtype::parse(&string_value(header, "descr")?)?;
    let fortran =
        match raw_value(header, "fortran_order")?.split(|c: char| !c.is_alphanumeric()).next() {
            Some("True") => true,
            Some("False") => false,
            _ => return Err("'fortran_order' is neither True nor False".into()),
        };
    let shape = tuple_value(header, "shape")?;
    let [rows, cols] = shape[..] else {
        return Err(format!(
            "shape {} has {} dimensions; expected a 2-D array (rows, columns)",
            show_shape(&shape),
            shape.len()
        ));
    };
    let data = &bytes[start + len..];
    let expected = rows.checked_mul(cols).and_then(|n| n.checked_mul(dtype.size()));
    if expected != Some(data.len()) {
        return Err(format!(
            "{} bytes of data, expected {} for shape ({rows}, {cols})",
            data.len(),
            expected.map_or_else(|| "more than fit in memory".to_string(), |e| e.to_string())
        ));
    }
    let values: Vec<f64> = data.chunks_exact(dtype.size()).map(|b| dtype.value(b)).collect();
    if !fortran {
        return Ok((rows, cols, values));
    }
    // column-major on disk: element (i, j) at j·rows + i
    let mut out = vec![0.0; rows * cols];
    for (j, column) in values.chunks_exact(rows.max(1)).enumerate().take(cols) {
        for (i, &v) in column.iter().enumerate() {
            out[i * cols + j] = v;
        }
    }
    Ok((rows, cols, out))
}

fn show_shape(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// The text after `'key':` in the header dict (up to the end of the header).
fn raw_value<'h>(header: &'h str, key: &str) -> Result<&'h str, String> {
    for quote in ['\'', '"'] {
        let pattern = format!("{quote}{key}{quote}");
        if let Some(at) = header.find(&pattern) {
            let rest = header[at + pattern.len()..].trim_start();
            if let Some(rest) = rest.strip_prefix(':') {
                return Ok(rest.trim_start());
            }
        }
    }
    Err(format!("the header has no '{key}' entry"))
}

/// A quoted string value of the header dict.
fn string_value(header: &str, key: &str) -> Result<String, String> {
    let v = raw_value(header, key)?;
    let quote = v.chars().next().filter(|c| *c == '\'' || *c == '"');
    let Some(q) = quote else { return Err(format!("'{key}' is not a string")) };
    let end = v[1..].find(q).ok_or_else(|| format!("'{key}' has no closing quote"))?;
    Ok(v[1..1 + end].to_string())
}

/// A tuple-of-integers value of the header dict: `()`, `(5,)`, `(2, 3)`.
fn tuple_value(header: &str, key: &str) -> Result<Vec<usize>, String> {
    let v = raw_value(header, key)?;
    let inner = v
        .strip_prefix('(')
        .and_then(|r| r.find(')').map(|e| &r[..e]))
        .ok_or_else(|| format!("'{key}' is not a tuple"))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L').parse().map_err(|_| format!("'{key}' has a non-integer '{s}'"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What numpy 2.4's `np.save(f, np.arange(6.).reshape(2, 3))` writes.
    fn numpy_bytes() -> Vec<u8> {
        let mut b = b"\x93NUMPY\x01\x00v\x00".to_vec();
        let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(&vec![b' '; 128 - 10 - header.len() - 1]);
        b.push(b'\n');
        for v in 0..6 {
            b.extend_from_slice(&f64::from(v).to_le_bytes());
        }
        b
    }

    #[test]
    fn encodes_what_numpy_writes_and_reads_it_back() {
        let data: Vec<f64> = (0..6).map(f64::from).collect();
        assert_eq!(encode(2, 3, &data), numpy_bytes());
        assert_eq!(decode(&numpy_bytes()).unwrap(), (2, 3, data));
        for (r, c) in [(0, 0), (0, 4), (1, 1), (17, 3)] {
            let d: Vec<f64> = (0..r * c).map(|i| i as f64 * -0.37 + f64::EPSILON).collect();
            let bytes = encode(r, c, &d);
            assert_eq!((10 + usize::from(u16::from_le_bytes([bytes[8], bytes[9]]))) % 64, 0);
            assert_eq!(decode(&bytes).unwrap(), (r, c, d));
        }
    }

    #[test]
    fn reads_fortran_order_other_dtypes_and_version_2() {
        // np.asfortranarray(np.arange(6, dtype=np.float32).reshape(2, 3)), version 2.0
        let header = "{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }\n";
        let mut b = b"\x93NUMPY\x02\x00".to_vec();
        b.extend_from_slice(&(header.len() as u32).to_le_bytes());
        b.extend_from_slice(header.as_bytes());
        for v in [0.0f32, 3.0, 1.0, 4.0, 2.0, 5.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(decode(&b).unwrap(), (2, 3, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
        let header = "{\"descr\": \">f8\", \"fortran_order\": False, \"shape\": (1, 2)}\n";
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(&1.5f64.to_be_bytes());
        b.extend_from_slice(&(-2.0f64).to_be_bytes());
        assert_eq!(decode(&b).unwrap(), (1, 2, vec![1.5, -2.0]));
    }

    fn with_header(header: &str, data: &[u8]) -> Vec<u8> {
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let err = |b: &[u8]| decode(b).unwrap_err();
        assert!(err(b"PK\x03\x04 not npy").contains("not a .npy file"));
        let e = err(&with_header(
            "{'descr': '<c16', 'fortran_order': False, 'shape': (1, 1), }",
            &[0; 16],
        ));
        assert!(e.contains("'<c16'") && e.contains("expected float64"), "{e}");
        let e = err(&with_header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }",
            &[0; 24],
        ));
        assert!(e.contains("(3,)") && e.contains("expected a 2-D array"), "{e}");
        let e = err(&with_header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 2), }",
            &[0; 24],
        ));
        assert!(e.contains("24 bytes of data, expected 32"), "{e}");
        let e = err(&with_header("{'descr': '<f8', 'shape': (1, 1), }", &[0; 8]));
        assert!(e.contains("no 'fortran_order'"), "{e}");
        let mut b = numpy_bytes();
        b[6] = 9;
        assert!(err(&b).contains("version 9.0"));
        assert!(err(&numpy_bytes()[..40]).contains("ends before"));
    }
}
