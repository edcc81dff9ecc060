//! A babbling [`Dataset`]: per sample the commanded and achieved joint angles, the
//! end-effector pixel (and depth when the robot has a depth channel), whether the ball was
//! seen, and when.
//!
//! On disk a dataset is a folder: `dataset.csv` (the canonical copy, read back by
//! [`Dataset::load`]), `dataset.npy` (the same columns as an `n × 14` `f64` array for numpy)
//! and, when the data came from [`crate::babble::babble`], `babble.json` (robot, config, seed).
//! Missing values (pixel or depth not measured) are `NaN`. Load errors name the file and line.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use purkinje_core::io::{IoError, Table, write_json};
use purkinje_core::units::TICK_S;
use purkinje_core::{Joints, Matrix, N_JOINTS, Pixel};
use purkinje_ik::{IkContext, Mapping};

use crate::babble::config::BabbleConfig;

/// Columns of `dataset.csv` and `dataset.npy`, in order.
pub const COLUMNS: [&str; 14] = [
    "tick", "time_s", "cmd_j1", "cmd_j2", "cmd_j3", "cmd_j4", "ach_j1", "ach_j2", "ach_j3",
    "ach_j4", "px_x", "px_y", "depth_mm", "valid",
];

/// The CSV file in a dataset folder.
pub const CSV_FILE: &str = "dataset.csv";
/// The `.npy` file in a dataset folder.
pub const NPY_FILE: &str = "dataset.npy";
/// The provenance file in a dataset folder.
pub const META_FILE: &str = "babble.json";

/// One babbling sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Robot tick at which the sample was read.
    pub tick: u64,
    /// The same instant in seconds (tick / 30 Hz).
    pub time_s: f64,
    /// Joint command held (after clamping to 5–95 %), in %.
    pub commanded: Joints,
    /// Measured joint angles at the reading, in %.
    pub achieved: Joints,
    /// End-effector pixel, `None` when the ball was not seen.
    pub pixel: Option<Pixel>,
    /// Depth in mm when measured.
    pub depth_mm: Option<f64>,
}

impl Sample {
    /// A sample is valid (usable for training) when its pixel was seen.
    pub fn is_valid(&self) -> bool {
        self.pixel.is_some()
    }
}

/// Where a dataset came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Robot name ("sim", "affetto").
    pub robot: String,
    /// The babbling config.
    pub config: BabbleConfig,
    /// The babbling seed.
    pub seed: u64,
}

/// Babbling samples in the order they were taken.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Dataset {
    /// The samples.
    pub samples: Vec<Sample>,
    /// How they were produced, when known.
    pub provenance: Option<Provenance>,
}

/// Why a dataset could not be saved or loaded.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file error (including a non-number or a wrong value count on a line).
    #[error(transparent)]
    Io(#[from] IoError),
    /// The CSV header lacks a column.
    #[error("{path}, line 1: missing column '{column}' (expected columns: {expected})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: &'static str,
        /// All expected columns.
        expected: String,
    },
    /// The CSV header has a column a dataset does not have.
    #[error(
        "{path}, line 1: unexpected column '{column}' (a dataset has {N_JOINTS} joints; expected columns: {expected})"
    )]
    UnexpectedColumn {
        /// The file.
        path: PathBuf,
        /// The unknown column.
        column: String,
        /// All expected columns.
        expected: String,
    },
    /// A value is a number but not an allowed one.
    #[error("{path}, line {line}: column '{column}' is {value}, expected {expected}")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// 1-based line (the header is line 1).
        line: usize,
        /// The column.
        column: &'static str,
        /// The value found.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// `babble.json` does not parse.
    #[error("{path}: {source}")]
    Meta {
        /// The file.
        path: PathBuf,
        /// The parser's complaint.
        #[source]
        source: serde_json::Error,
    },
}

fn opt(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl Dataset {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Number of valid samples (pixel seen).
    pub fn valid_count(&self) -> usize {
        self.samples.iter().filter(|s| s.is_valid()).count()
    }

    /// The samples as a table with [`COLUMNS`].
    pub fn to_table(&self) -> Table {
        let mut t = Table::new(COLUMNS);
        for s in &self.samples {
            let mut row = vec![s.tick as f64, s.time_s];
            row.extend_from_slice(&s.commanded.0);
            row.extend_from_slice(&s.achieved.0);
            let p = s.pixel.unwrap_or(Pixel::new(f64::NAN, f64::NAN));
            row.extend([
                p.x,
                p.y,
                s.depth_mm.unwrap_or(f64::NAN),
                f64::from(u8::from(s.is_valid())),
            ]);
            t.rows.push(row);
        }
        t
    }

    /// Writes `dataset.csv`, `dataset.npy` and (with provenance) `babble.json` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), DatasetError> {
        let table = self.to_table();
        table.write_csv(&dir.join(CSV_FILE))?;
        let data: Vec<f64> = table.rows.iter().flatten().copied().collect();
        purkinje_core::io::write_npy(&dir.join(NPY_FILE), table.rows.len(), COLUMNS.len(), &data)?;
        if let Some(p) = &self.provenance {
            write_json(&dir.join(META_FILE), p)?;
        }
        Ok(())
    }

    /// Loads a dataset folder written by [`Dataset::save`] (reads `dataset.csv`, and
    /// `babble.json` when present).
    pub fn load(dir: &Path) -> Result<Self, DatasetError> {
        let csv = dir.join(CSV_FILE);
        let text = std::fs::read_to_string(&csv)
            .map_err(|source| IoError::Os { path: csv.clone(), source })?;
        let mut ds = Self::parse_csv(&csv, &text)?;
        let meta = dir.join(META_FILE);
        if meta.exists() {
            let text = std::fs::read_to_string(&meta)
                .map_err(|source| IoError::Os { path: meta.clone(), source })?;
            ds.provenance = Some(
                serde_json::from_str(&text)
                    .map_err(|source| DatasetError::Meta { path: meta, source })?,
            );
        }
        Ok(ds)
    }

    /// Parses dataset CSV text; `path` is only used in errors. The columns may come in any
    /// order but must be exactly [`COLUMNS`].
    pub fn parse_csv(path: &Path, text: &str) -> Result<Self, DatasetError> {
        // the header first, so that a missing or extra column is named as such
        let header: Vec<String> = text
            .lines()
            .find(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|c| c.trim().to_string()).collect())
            .unwrap_or_default();
        let expected = || COLUMNS.join(",");
        if let Some(extra) = header.iter().find(|c| !COLUMNS.contains(&c.as_str())) {
            return Err(DatasetError::UnexpectedColumn {
                path: path.into(),
                column: extra.clone(),
                expected: expected(),
            });
        }
        if let Some(missing) = COLUMNS.iter().find(|c| !header.iter().any(|h| h == *c)) {
            return Err(DatasetError::MissingColumn {
                path: path.into(),
                column: missing,
                expected: expected(),
            });
        }
        let table = Table::parse_csv(path, text, None)?;
        let mut idx = [0usize; COLUMNS.len()];
        for (k, name) in COLUMNS.iter().enumerate() {
            idx[k] = table.columns.iter().position(|c| c == name).ok_or_else(|| {
                DatasetError::MissingColumn {
                    path: path.into(),
                    column: name,
                    expected: expected(),
                }
            })?;
        }
        // line numbers: Table skips blank lines, so recover them from the text
        let lines: Vec<usize> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, _)| i + 1)
            .skip(1)
            .collect();
        let mut samples = Vec::with_capacity(table.rows.len());
        for (r, row) in table.rows.iter().enumerate() {
            let line = lines.get(r).copied().unwrap_or(r + 2);
            let get = |k: usize| row[idx[k]];
            let bad = |k: usize, expected: &'static str| DatasetError::BadValue {
                path: path.into(),
                line,
                column: COLUMNS[k],
                value: get(k),
                expected,
            };
            let tick = get(0);
            if !(tick.is_finite() && tick >= 0.0 && tick.fract() == 0.0) {
                return Err(bad(0, "a whole number of ticks >= 0"));
            }
            let mut commanded = [0.0; N_JOINTS];
            let mut achieved = [0.0; N_JOINTS];
            for j in 0..N_JOINTS {
                commanded[j] = get(2 + j);
                if !commanded[j].is_finite() {
                    return Err(bad(2 + j, "a finite joint command in %"));
                }
                achieved[j] = get(6 + j);
            }
            let valid = get(13);
            let pixel = match valid {
                1.0 => {
                    if !(get(10).is_finite() && get(11).is_finite()) {
                        let k = if get(10).is_finite() { 11 } else { 10 };
                        return Err(bad(k, "a finite pixel on a valid sample"));
                    }
                    Some(Pixel::new(get(10), get(11)))
                }
                0.0 => None,
                _ => return Err(bad(13, "0 or 1")),
            };
            let time_s = if get(1).is_finite() { get(1) } else { tick * TICK_S };
            samples.push(Sample {
                tick: tick as u64,
                time_s,
                commanded: Joints(commanded),
                achieved: Joints(achieved),
                pixel,
                depth_mm: opt(get(12)),
            });
        }
        Ok(Self { samples, provenance: None })
    }

    /// Training data of the thesis's mapping `y → θ` (eq. 3.1) from the valid samples only:
    /// `x` is `n × 2` (pixel x, y), `y` is `n × 4` (commanded J1–J4 in %).
    pub fn valid_xy(&self) -> (Matrix, Matrix) {
        self.mapping_xy(Mapping::Static)
    }

    /// Training data for `mapping`, built with [`Mapping::write_input`] so that the column
    /// order is the one [`purkinje_ik::IkModel`] uses. Only valid samples are targets; the
    /// sequence mappings take θ(t−1) from the previous sample's command (so the first sample
    /// has none and is skipped) and the closed loop also needs the previous sample's pixel
    /// (samples after an invalid one are skipped).
    pub fn mapping_xy(&self, mapping: Mapping) -> (Matrix, Matrix) {
        let d = mapping.input_dim();
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        let mut row = vec![0.0; d];
        for (i, s) in self.samples.iter().enumerate() {
            let Some(y_d) = s.pixel else { continue };
            let ctx = match mapping {
                Mapping::Static => IkContext { prev_joints: Joints::home(), prev_pixel: y_d },
                Mapping::OpenLoop | Mapping::ClosedLoop => {
                    let Some(prev) = i.checked_sub(1).map(|p| &self.samples[p]) else { continue };
                    let prev_pixel = match (mapping, prev.pixel) {
                        (Mapping::ClosedLoop, None) => continue,
                        (_, p) => p.unwrap_or(y_d),
                    };
                    IkContext { prev_joints: prev.commanded, prev_pixel }
                }
            };
            mapping.write_input(y_d, &ctx, &mut row);
            xs.extend_from_slice(&row);
            ys.extend_from_slice(&s.commanded.0);
        }
        let n = ys.len() / N_JOINTS;
        (
            Matrix::from_vec(n, d, xs).unwrap_or_else(|| Matrix::zeros(0, d)),
            Matrix::from_vec(n, N_JOINTS, ys).unwrap_or_else(|| Matrix::zeros(0, N_JOINTS)),
        )
    }

    /// The pixels of the valid samples.
    pub fn valid_pixels(&self) -> Vec<Pixel> {
        self.samples.iter().filter_map(|s| s.pixel).collect()
    }

    /// Up to `n` pixels of valid samples drawn without replacement, seeded (the thesis's
    /// Figure 4.6 evaluated the model on 50 points of its training data).
    pub fn sample_valid_pixels(&self, n: usize, seed: u64) -> Vec<Pixel> {
        use rand::seq::SliceRandom as _;
        let mut pixels = self.valid_pixels();
        pixels.shuffle(&mut purkinje_core::seed::rng(seed));
        pixels.truncate(n);
        pixels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(i: u64, seen: bool) -> Sample {
        Sample {
            tick: 60 * i,
            time_s: 2.0 * i as f64,
            commanded: Joints([10.0 + i as f64, 20.0, 30.0, 40.0]),
            achieved: Joints([11.0 + i as f64, 21.0, 29.0, 41.0]),
            pixel: seen.then_some(Pixel::new(100.0 + i as f64, 200.0)),
            depth_mm: None,
        }
    }

    fn small() -> Dataset {
        Dataset {
            samples: vec![sample(1, true), sample(2, false), sample(3, true), sample(4, true)],
            provenance: None,
        }
    }

    #[test]
    fn save_load_round_trip_with_npy() {
        let dir = tempfile::tempdir().unwrap();
        let ds = small();
        ds.save(dir.path()).unwrap();
        assert_eq!(Dataset::load(dir.path()).unwrap(), ds);
        let m = Matrix::read_npy(&dir.path().join(NPY_FILE)).unwrap();
        assert_eq!((m.rows, m.cols), (4, COLUMNS.len()));
        assert_eq!(m.get(2, 10), 103.0);
        assert!(m.get(1, 10).is_nan() && m.get(1, 13) == 0.0);
    }

    #[test]
    fn invalid_samples_never_enter_training() {
        let (x, y) = small().valid_xy();
        assert_eq!((x.rows, x.cols, y.rows, y.cols), (3, 2, 3, 4));
        assert!(x.is_finite());
        assert_eq!(x.col(0), vec![101.0, 103.0, 104.0]);
        assert_eq!(y.col(0), vec![11.0, 13.0, 14.0]);
    }

    #[test]
    fn sequence_mappings_use_the_previous_sample() {
        let ds = small();
        let (x, y) = ds.mapping_xy(Mapping::OpenLoop);
        // sample 1 has no predecessor; 2 is invalid; 3 and 4 remain
        assert_eq!((x.rows, x.cols), (2, 6));
        assert_eq!(x.row(0), &[103.0, 200.0, 12.0, 20.0, 30.0, 40.0]);
        assert_eq!(y.get(0, 0), 13.0);
        let (x, _) = ds.mapping_xy(Mapping::ClosedLoop);
        // 3 follows an invalid sample: only 4 remains
        assert_eq!((x.rows, x.cols), (1, 8));
        assert_eq!(x.row(0), &[103.0, 200.0, 104.0, 200.0, 13.0, 20.0, 30.0, 40.0]);
    }

    #[test]
    fn load_errors_name_the_line() {
        let p = Path::new("d.csv");
        let good = small().to_table().to_csv();
        let mut lines: Vec<String> = good.lines().map(str::to_string).collect();

        // missing column
        let missing = good.replacen(",depth_mm", "", 1);
        let err = Dataset::parse_csv(p, &missing).unwrap_err().to_string();
        assert!(err.contains("line") && err.contains("depth_mm"), "{err}");

        // a non-number on line 3
        lines[2] = lines[2].replacen("20", "abc", 1);
        let err = Dataset::parse_csv(p, &lines.join("\n")).unwrap_err().to_string();
        assert!(err.contains("line 3") && err.contains("abc"), "{err}");

        // a row with a joint missing (13 values)
        let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
        lines[4] = lines[4].replacen(",20,", ",", 1);
        let err = Dataset::parse_csv(p, &lines.join("\n")).unwrap_err().to_string();
        assert!(err.contains("line 5") && err.contains("expected 14"), "{err}");

        // five joints in the header
        let five = good.replacen("cmd_j4,", "cmd_j4,cmd_j5,", 1);
        let err = Dataset::parse_csv(p, &five).unwrap_err().to_string();
        assert!(err.contains("cmd_j5") && err.contains("4 joints"), "{err}");

        // validity must be 0 or 1
        let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
        let last = lines[1].rfind(',').unwrap();
        lines[1] = format!("{},2", &lines[1][..last]);
        let err = Dataset::parse_csv(p, &lines.join("\n")).unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("valid"), "{err}");
    }
}
