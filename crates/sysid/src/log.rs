//! The Affetto lab's motion-log format (what its data-collection tool writes).
//!
//! One CSV row per 30 Hz tick. After `t` (seconds since the start) come families of columns,
//! one column per joint `0..n` (Affetto has 13), in this order:
//!
//! | family | meaning | unit |
//! |---|---|---|
//! | `rq`, `rdq`, `rpa`, `rpb` | raw joint angle, its velocity, chamber pressures a and b | %, %/s, kPa |
//! | `q`, `dq`, `pa`, `pb` | the same after the host's filter: what the PID used | %, %/s, kPa |
//! | `ca`, `cb` | valve commands sent, on the 0–255 code scale (255 = 600 kPa) | code |
//! | `qdes`, `dqdes` | desired trajectory and its velocity | %, %/s |
//!
//! [`MotionLog`] reads any joint count and any subset of families (every family present must
//! have every joint); what a use needs and the file lacks is an error naming the column
//! ([`MotionLog::require`]). Cells must be numbers (`nan` allowed); a wrong type or a
//! truncated row is an error that names the line.

use std::path::{Path, PathBuf};

use purkinje_core::io::{IoError, Table};

/// Valve code of the highest pressure (600 kPa).
pub const VALVE_CODE_MAX: f64 = 255.0;
/// Pressure of the highest valve code, kPa.
pub const VALVE_CODE_MAX_KPA: f64 = 600.0;

/// A valve code (0–255) in kPa.
pub fn code_to_kpa(code: f64) -> f64 {
    code * VALVE_CODE_MAX_KPA / VALVE_CODE_MAX
}

/// A pressure in kPa as a valve code (0–255, not rounded: the lab's logs keep fractions).
pub fn kpa_to_code(kpa: f64) -> f64 {
    kpa * VALVE_CODE_MAX / VALVE_CODE_MAX_KPA
}

/// A family of per-joint columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    /// Raw joint angle, %.
    RawQ,
    /// Raw angular velocity, %/s.
    RawDq,
    /// Raw pressure of chamber a, kPa.
    RawPa,
    /// Raw pressure of chamber b, kPa.
    RawPb,
    /// Filtered joint angle, %.
    Q,
    /// Filtered angular velocity, %/s.
    Dq,
    /// Filtered pressure of chamber a, kPa.
    Pa,
    /// Filtered pressure of chamber b, kPa.
    Pb,
    /// Valve command of chamber a, code 0–255.
    Ca,
    /// Valve command of chamber b, code 0–255.
    Cb,
    /// Desired angle, %.
    QDes,
    /// Desired velocity, %/s.
    DqDes,
}

impl Family {
    /// Every family, in the lab's column order.
    pub const ALL: [Family; 12] = [
        Family::RawQ,
        Family::RawDq,
        Family::RawPa,
        Family::RawPb,
        Family::Q,
        Family::Dq,
        Family::Pa,
        Family::Pb,
        Family::Ca,
        Family::Cb,
        Family::QDes,
        Family::DqDes,
    ];

    /// The column-name prefix (`rq`, `qdes`, …).
    pub const fn prefix(self) -> &'static str {
        match self {
            Family::RawQ => "rq",
            Family::RawDq => "rdq",
            Family::RawPa => "rpa",
            Family::RawPb => "rpb",
            Family::Q => "q",
            Family::Dq => "dq",
            Family::Pa => "pa",
            Family::Pb => "pb",
            Family::Ca => "ca",
            Family::Cb => "cb",
            Family::QDes => "qdes",
            Family::DqDes => "dqdes",
        }
    }

    fn from_prefix(prefix: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.prefix() == prefix)
    }

    /// The column name of joint `joint` (`q5`).
    pub fn column(self, joint: usize) -> String {
        format!("{}{joint}", self.prefix())
    }
}

/// Why a motion log could not be read, written or used.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read or parsed as a numeric CSV (names the line).
    #[error(transparent)]
    Io(#[from] IoError),
    /// The header has no `t` column.
    #[error("{path}: no `t` column (seconds since the start), expected it first")]
    NoTime {
        /// The file.
        path: PathBuf,
    },
    /// A header name that is not `t` or a family prefix followed by a joint index.
    #[error(
        "{path}: unknown column `{column}`, expected `t` or one of rq rdq rpa rpb q dq pa pb ca \
         cb qdes dqdes followed by a joint index (e.g. `q5`)"
    )]
    UnknownColumn {
        /// The file.
        path: PathBuf,
        /// The column name.
        column: String,
    },
    /// The same column twice.
    #[error("{path}: column `{column}` appears twice")]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The column name.
        column: String,
    },
    /// A family present for some joints but not all of them.
    #[error(
        "{path}: column `{column}` is missing (the file has `{family}` columns for {joints} joints)"
    )]
    IncompleteFamily {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The family's prefix.
        family: &'static str,
        /// The joint count of the file.
        joints: usize,
    },
    /// A column a use needs is absent.
    #[error("{path}: needs column `{column}` ({needed_for}), which the file does not have")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// What it is needed for.
        needed_for: &'static str,
    },
    /// Too few rows to use.
    #[error("{path}: {rows} data rows, expected at least {min}")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Rows found.
        rows: usize,
        /// Rows needed.
        min: usize,
    },
    /// Times that do not increase.
    #[error("{path}, line {line}: t = {t} s does not increase (previous row {previous} s)")]
    TimeNotIncreasing {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// The time on that line.
        t: f64,
        /// The time on the previous line.
        previous: f64,
    },
}

/// One recording: times and per-joint columns.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionLog {
    /// Where it was read from (or will be written to); used in errors.
    pub path: PathBuf,
    /// Seconds since the start, one per row.
    pub t_s: Vec<f64>,
    /// Joint count (13 on Affetto).
    pub n_joints: usize,
    /// The families present, each with `n_joints` columns of `t_s.len()` values.
    columns: Vec<(Family, Vec<Vec<f64>>)>,
}

impl MotionLog {
    /// An empty log of `n_joints` joints with no families (add them with [`MotionLog::set`]).
    pub fn new(path: impl Into<PathBuf>, t_s: Vec<f64>, n_joints: usize) -> MotionLog {
        MotionLog { path: path.into(), t_s, n_joints, columns: Vec::new() }
    }

    /// Rows (ticks).
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the log has no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The families present, in the lab's order.
    pub fn families(&self) -> Vec<Family> {
        self.columns.iter().map(|(f, _)| *f).collect()
    }

    /// The column of `family` for `joint`, if the log has it.
    pub fn get(&self, family: Family, joint: usize) -> Option<&[f64]> {
        let (_, cols) = self.columns.iter().find(|(f, _)| *f == family)?;
        cols.get(joint).map(Vec::as_slice)
    }

    /// The column of `family` for `joint`, or an error naming it and what it is needed for.
    pub fn require(
        &self,
        family: Family,
        joint: usize,
        needed_for: &'static str,
    ) -> Result<&[f64], LogError> {
        self.get(family, joint).ok_or_else(|| LogError::MissingColumn {
            path: self.path.clone(),
            column: family.column(joint),
            needed_for,
        })
    }

    /// Sets (or replaces) the columns of `family`: one vector of `len()` values per joint.
    ///
    /// # Panics
    /// When the shape is wrong (a programming error, not input).
    pub fn set(&mut self, family: Family, columns: Vec<Vec<f64>>) {
        assert!(
            columns.len() == self.n_joints && columns.iter().all(|c| c.len() == self.t_s.len()),
            "family {} must have {} columns of {} values",
            family.prefix(),
            self.n_joints,
            self.t_s.len()
        );
        self.columns.retain(|(f, _)| *f != family);
        self.columns.push((family, columns));
        self.columns.sort_by_key(|(f, _)| *f);
    }

    /// The joint whose desired trajectory moves most (largest range of `qdes`), if the log has
    /// `qdes` columns.
    pub fn moving_joint(&self) -> Option<usize> {
        let range = |j: usize| {
            let c = self.get(Family::QDes, j)?;
            let (lo, hi) = c
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            Some(hi - lo)
        };
        (0..self.n_joints)
            .filter_map(|j| range(j).map(|r| (j, r)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _)| j)
    }

    /// Reads a log from a CSV file.
    pub fn read(path: &Path) -> Result<MotionLog, LogError> {
        let table = Table::read_csv(path, None)?;
        Self::from_table(path, table)
    }

    /// Parses CSV text (`path` is used in errors only).
    pub fn parse(path: &Path, text: &str) -> Result<MotionLog, LogError> {
        let table = Table::parse_csv(path, text, None)?;
        Self::from_table(path, table)
    }

    fn from_table(path: &Path, table: Table) -> Result<MotionLog, LogError> {
        let err_path = || path.to_path_buf();
        let t_col = table
            .columns
            .iter()
            .position(|c| c == "t")
            .ok_or_else(|| LogError::NoTime { path: err_path() })?;
        let mut found: Vec<(Family, usize, usize)> = Vec::new(); // family, joint, table column
        for (c, name) in table.columns.iter().enumerate() {
            if c == t_col {
                continue;
            }
            let split = name.find(|ch: char| ch.is_ascii_digit()).unwrap_or(name.len());
            let (prefix, digits) = name.split_at(split);
            let family = Family::from_prefix(prefix);
            let joint = digits.parse::<usize>().ok().filter(|j| *j < 1000);
            let (Some(family), Some(joint)) = (family, joint) else {
                return Err(LogError::UnknownColumn { path: err_path(), column: name.clone() });
            };
            if found.iter().any(|(f, j, _)| *f == family && *j == joint) {
                return Err(LogError::DuplicateColumn { path: err_path(), column: name.clone() });
            }
            found.push((family, joint, c));
        }
        let n_joints = found.iter().map(|(_, j, _)| j + 1).max().unwrap_or(0);
        let t_s: Vec<f64> = table.rows.iter().map(|r| r[t_col]).collect();
        for (i, w) in t_s.windows(2).enumerate() {
            if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
                return Err(LogError::TimeNotIncreasing {
                    path: err_path(),
                    line: i + 3,
                    t: w[1],
                    previous: w[0],
                });
            }
        }
        let mut log = MotionLog::new(path, t_s, n_joints);
        for family in Family::ALL {
            if !found.iter().any(|(f, _, _)| *f == family) {
                continue;
            }
            let mut cols = Vec::with_capacity(n_joints);
            for joint in 0..n_joints {
                let Some(&(_, _, c)) = found.iter().find(|(f, j, _)| *f == family && *j == joint)
                else {
                    return Err(LogError::IncompleteFamily {
                        path: err_path(),
                        column: family.column(joint),
                        family: family.prefix(),
                        joints: n_joints,
                    });
                };
                cols.push(table.rows.iter().map(|r| r[c]).collect());
            }
            log.columns.push((family, cols));
        }
        Ok(log)
    }

    /// The log as CSV text in the lab's column order.
    pub fn to_csv(&self) -> String {
        let mut header = vec!["t".to_string()];
        for (family, _) in &self.columns {
            header.extend((0..self.n_joints).map(|j| family.column(j)));
        }
        let mut table = Table::new(header);
        for (row, &t) in self.t_s.iter().enumerate() {
            let mut values = Vec::with_capacity(1 + self.columns.len() * self.n_joints);
            values.push(t);
            for (_, cols) in &self.columns {
                values.extend(cols.iter().map(|c| c[row]));
            }
            table.rows.push(values);
        }
        table.to_csv()
    }

    /// Writes the log as CSV, atomically.
    pub fn write(&self, path: &Path) -> Result<(), LogError> {
        Ok(purkinje_core::io::write_atomic(path, self.to_csv().as_bytes())?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<MotionLog, LogError> {
        MotionLog::parse(Path::new("m.csv"), text)
    }

    #[test]
    fn reads_any_joint_count_and_optional_families() {
        let log = parse("t,q0,q1,qdes0,qdes1\n0,1,2,3,4\n0.5,5,6,7,9\n").unwrap();
        assert_eq!((log.len(), log.n_joints), (2, 2));
        assert_eq!(log.get(Family::Q, 1), Some(&[2.0, 6.0][..]));
        assert_eq!(log.get(Family::Ca, 0), None);
        assert_eq!(log.families(), vec![Family::Q, Family::QDes]);
        assert_eq!(log.moving_joint(), Some(1));
        let err = log.require(Family::Ca, 1, "open-loop replay").unwrap_err().to_string();
        assert!(err.contains("`ca1`") && err.contains("open-loop replay"), "{err}");
    }

    #[test]
    fn round_trips_through_csv() {
        let log = parse("t,rq0,q0,ca0,qdes0\n0,1,2,170,3\n0.1,1.5,2.5,171.25,nan\n").unwrap();
        let back = parse(&log.to_csv()).unwrap();
        assert_eq!(back.t_s, log.t_s);
        assert_eq!(back.get(Family::Ca, 0), Some(&[170.0, 171.25][..]));
        assert!(back.get(Family::QDes, 0).unwrap()[1].is_nan());
    }

    #[test]
    fn bad_files_name_what_is_wrong() {
        let e = |text: &str| parse(text).unwrap_err().to_string();
        assert!(e("q0,q1\n1,2\n").contains("no `t` column"));
        assert!(e("t,q0,zz1\n0,1,2\n").contains("unknown column `zz1`"));
        assert!(e("t,q0,q0\n0,1,2\n").contains("appears twice"));
        assert!(e("t,q0,q2\n0,1,2\n").contains("column `q1` is missing"));
        let truncated = e("t,q0\n0,1\n0.1\n");
        assert!(truncated.contains("line 3") && truncated.contains("expected 2"), "{truncated}");
        let wrong_type = e("t,q0\n0,1\n0.1,abc\n");
        assert!(wrong_type.contains("line 3") && wrong_type.contains("'abc'"), "{wrong_type}");
        assert!(e("t,q0\n0,1\n0,2\n").contains("does not increase"));
    }

    #[test]
    fn valve_codes_scale_to_600_kpa() {
        assert_eq!(code_to_kpa(255.0), 600.0);
        assert!((kpa_to_code(400.0) - 170.0).abs() < 1e-12);
    }
}
