//! File I/O shared by every stage: atomic writes, numeric CSV tables, `.npy` matrices.
//!
//! Writes are atomic: the bytes go to a temporary file beside the target, which is flushed,
//! synced and renamed over it, so a killed run never leaves a half-written file. Reads give
//! errors that name the file, the line and what was expected.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The operating system refused.
    #[error("{path}: {source}")]
    Os {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file's header does not have the expected columns.
    #[error("{path}: header has columns {found:?}, expected {expected:?}")]
    Header {
        /// The file.
        path: PathBuf,
        /// Columns found.
        found: Vec<String>,
        /// Columns expected.
        expected: Vec<String>,
    },
    /// A row does not parse.
    #[error("{path}, line {line}: {problem}")]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong, and what was expected.
        problem: String,
    },
    /// A `.npy` file could not be read or written.
    #[error("{path}: {problem}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
}

fn os(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |source| IoError::Os { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, fsync, rename).
/// Creates the parent folder when missing. The temporary file's name is unique to the process
/// and the call, so concurrent writers of one path — threads or processes, e.g. two tuning
/// workers building the same cached reservoir — never write into each other's file: a reader
/// sees the old content or one writer's whole content, never a mix.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(os(dir))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp{}-{n}", std::process::id()));
    {
        let mut f = fs::File::create(&tmp).map_err(os(&tmp))?;
        f.write_all(bytes).map_err(os(&tmp))?;
        f.sync_all().map_err(os(&tmp))?;
    }
    fs::rename(&tmp, path).map_err(os(path))
}

/// A numeric table: named columns, rows of `f64`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, each with `columns.len()` values.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// A table with the given column names and no rows.
    pub fn new<S: Into<String>>(columns: impl IntoIterator<Item = S>) -> Self {
        Self { columns: columns.into_iter().map(Into::into).collect(), rows: Vec::new() }
    }

    /// The values of column `name`, if it exists.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    /// Renders the table as CSV text (header line, then rows; `NaN` for missing values).
    pub fn to_csv(&self) -> String {
        let mut out = self.columns.join(",");
        out.push('\n');
        for row in &self.rows {
            let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }

    /// Writes the table as CSV, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), IoError> {
        write_atomic(path, self.to_csv().as_bytes())
    }

    /// Reads a CSV table. When `expected` is given, the header must hold exactly those
    /// columns in that order. Every cell must parse as a number (`NaN` allowed for missing
    /// values); errors name the line.
    pub fn read_csv(path: &Path, expected: Option<&[&str]>) -> Result<Table, IoError> {
        let text = fs::read_to_string(path).map_err(os(path))?;
        Self::parse_csv(path, &text, expected)
    }

    /// Parses CSV text (see [`Table::read_csv`]); `path` is only used in errors.
    pub fn parse_csv(path: &Path, text: &str, expected: Option<&[&str]>) -> Result<Table, IoError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(IoError::Row {
                path: path.into(),
                line: 1,
                problem: "file is empty, expected a header row".into(),
            });
        };
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        if let Some(exp) = expected
            && columns.iter().map(String::as_str).ne(exp.iter().copied())
        {
            return Err(IoError::Header {
                path: path.into(),
                found: columns,
                expected: exp.iter().map(|s| s.to_string()).collect(),
            });
        }
        let mut rows = Vec::new();
        for (i, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != columns.len() {
                return Err(IoError::Row {
                    path: path.into(),
                    line: i + 1,
                    problem: format!("{} values, expected {}", cells.len(), columns.len()),
                });
            }
            let mut row = Vec::with_capacity(cells.len());
            for (c, cell) in cells.iter().enumerate() {
                let v: f64 = cell.parse().map_err(|_| IoError::Row {
                    path: path.into(),
                    line: i + 1,
                    problem: format!("column '{}': '{cell}' is not a number", columns[c]),
                })?;
                row.push(v);
            }
            rows.push(row);
        }
        Ok(Table { columns, rows })
    }
}

/// Writes a row-major `rows × cols` matrix as a little-endian `f64` `.npy` file, atomically.
pub fn write_npy(path: &Path, rows: usize, cols: usize, data: &[f64]) -> Result<(), IoError> {
    if data.len() != rows * cols {
        return Err(IoError::Npy {
            path: path.into(),
            problem: format!("{} values for a {rows} x {cols} matrix", data.len()),
        });
    }
    write_atomic(path, &crate::npy::encode(rows, cols, data))
}

/// Reads a 2-D `.npy` file (float64, float32, int64 or int32; C or Fortran order; see
/// [`crate::npy`]) as `(rows, cols, row-major f64 data)`.
pub fn read_npy(path: &Path) -> Result<(usize, usize, Vec<f64>), IoError> {
    let bytes = fs::read(path).map_err(os(path))?;
    crate::npy::decode(&bytes).map_err(|problem| IoError::Npy { path: path.into(), problem })
}

/// Serialises `value` as pretty JSON and writes it atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), IoError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| IoError::Npy { path: path.into(), problem: e.to_string() })?;
    write_atomic(path, text.as_bytes())
}

/// Serde `deserialize_with` for an `f64` that may be NaN or infinite: serde_json writes those
/// as `null`, which reads back as NaN (without it a saved state holding a NaN cannot be read).
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        let mut t = Table::new(["a", "b"]);
        t.rows.push(vec![1.0, 2.5]);
        t.rows.push(vec![f64::NAN, -3.0]);
        t.write_csv(&p).unwrap();
        let back = Table::read_csv(&p, Some(&["a", "b"])).unwrap();
        assert_eq!(back.rows[0], vec![1.0, 2.5]);
        assert!(back.rows[1][0].is_nan());
        let err = Table::parse_csv(&p, "a,b\n1,2\n3,x\n", None).unwrap_err().to_string();
        assert!(err.contains("line 3") && err.contains("'x'"), "{err}");
        let err = Table::parse_csv(&p, "a,b\n1\n", None).unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("expected 2"), "{err}");
        let err = Table::parse_csv(&p, "a,c\n1,2\n", Some(&["a", "b"])).unwrap_err().to_string();
        assert!(err.contains("expected"), "{err}");
    }

    #[test]
    fn npy_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.npy");
        write_npy(&p, 2, 3, &[1., 2., 3., 4., 5., 6.]).unwrap();
        assert_eq!(read_npy(&p).unwrap(), (2, 3, vec![1., 2., 3., 4., 5., 6.]));
    }

    /// Threads writing one path at once, with readers in between: every read is one writer's
    /// whole content (the temporary files are per call, not per process).
    #[test]
    fn concurrent_writers_of_one_path_never_mix() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("entry.bin");
        write_atomic(&p, &[0u8; 4096]).unwrap();
        std::thread::scope(|s| {
            for k in 1..=4u8 {
                let p = &p;
                s.spawn(move || {
                    for _ in 0..50 {
                        write_atomic(p, &vec![k; 4096 * usize::from(k)]).unwrap();
                    }
                });
            }
            for _ in 0..200 {
                let bytes = fs::read(&p).unwrap();
                let first = bytes[0];
                assert_eq!(bytes.len(), 4096 * usize::from(first.max(1)));
                assert!(bytes.iter().all(|&b| b == first));
            }
        });
        let left: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "temporary files left behind");
    }
}
