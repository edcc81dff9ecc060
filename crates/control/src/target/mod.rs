//! The target movement y_d(t): 600 × 2 pixels (§4.6: five loops of 120 points), recorded on
//! a robot from the joint sines (`record`), saved and reloaded as CSV (`x_px,y_px`) or
//! `.npy` (600 × 2).

use std::path::Path;

use purkinje_core::io::{IoError, Table};
use purkinje_core::{Matrix, Pixel};
use serde::{Deserialize, Serialize};

/// Ticks per loop of the thesis's target (4 s at 30 Hz).
pub const LOOP_TICKS: usize = 120;
/// Loops in the thesis's target movement.
pub const LOOPS: usize = 5;
/// Ticks of the thesis's target movement (5 loops × 120).
pub const MOVEMENT_TICKS: usize = LOOP_TICKS * LOOPS;

/// Why a target could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// The file could not be read.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The file does not hold a T × 2 array.
    #[error("{path}: target has shape {rows} × {cols}, expected T × 2 (x_px, y_px)")]
    Shape {
        /// The file.
        path: String,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// A point is not finite.
    #[error("{path}: point {index} is not finite ({x}, {y})")]
    NotFinite {
        /// The file.
        path: String,
        /// 0-based point index.
        index: usize,
        /// x in px.
        x: f64,
        /// y in px.
        y: f64,
    },
    /// The target is empty.
    #[error("target is empty")]
    Empty,
}

/// A desired end-effector trajectory, one pixel per 30 Hz tick.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Target {
    /// y_d(t) in camera pixels, t = 0..T.
    pub pos_px: Vec<Pixel>,
}

impl Target {
    /// A target from its points; errors on an empty or non-finite target.
    pub fn new(pos_px: Vec<Pixel>) -> Result<Self, TargetError> {
        let t = Self { pos_px };
        t.check("<memory>")?;
        Ok(t)
    }

    fn check(&self, path: &str) -> Result<(), TargetError> {
        if self.pos_px.is_empty() {
            return Err(TargetError::Empty);
        }
        if let Some((index, p)) =
            self.pos_px.iter().enumerate().find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(TargetError::NotFinite { path: path.into(), index, x: p.x, y: p.y });
        }
        Ok(())
    }

    /// Number of ticks T.
    pub fn len(&self) -> usize {
        self.pos_px.len()
    }

    /// True when the target has no points.
    pub fn is_empty(&self) -> bool {
        self.pos_px.is_empty()
    }

    /// The target as a T × 2 matrix (x, y).
    pub fn to_matrix(&self) -> Matrix {
        Matrix {
            rows: self.pos_px.len(),
            cols: 2,
            data: self.pos_px.iter().flat_map(|p| [p.x, p.y]).collect(),
        }
    }

    /// The target from a T × 2 matrix.
    pub fn from_matrix(m: &Matrix, path: &str) -> Result<Self, TargetError> {
        if m.cols != 2 || m.rows == 0 {
            return Err(TargetError::Shape { path: path.into(), rows: m.rows, cols: m.cols });
        }
        let t =
            Self { pos_px: (0..m.rows).map(|r| Pixel::new(m.get(r, 0), m.get(r, 1))).collect() };
        t.check(path)?;
        Ok(t)
    }

    /// Writes `x_px,y_px` CSV, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), IoError> {
        let mut t = Table::new(["x_px", "y_px"]);
        t.rows = self.pos_px.iter().map(|p| vec![p.x, p.y]).collect();
        t.write_csv(path)
    }

    /// Reads a `x_px,y_px` CSV (errors name the line).
    pub fn read_csv(path: &Path) -> Result<Self, TargetError> {
        let t = Table::read_csv(path, Some(&["x_px", "y_px"]))?;
        let m = Matrix::from_rows(&t.rows).unwrap_or_default();
        Self::from_matrix(
            &Matrix { rows: t.rows.len(), cols: 2, data: m.data },
            &path.display().to_string(),
        )
    }

    /// Writes a T × 2 `.npy`, atomically.
    pub fn write_npy(&self, path: &Path) -> Result<(), IoError> {
        self.to_matrix().write_npy(path)
    }

    /// Reads a T × 2 `.npy`.
    pub fn read_npy(path: &Path) -> Result<Self, TargetError> {
        Self::from_matrix(&Matrix::read_npy(path)?, &path.display().to_string())
    }

    /// Reads CSV or `.npy`, chosen by the extension.
    pub fn read(path: &Path) -> Result<Self, TargetError> {
        if path.extension().is_some_and(|e| e == "npy") {
            Self::read_npy(path)
        } else {
            Self::read_csv(path)
        }
    }
}

mod record;
mod shapes;

pub use purkinje_core::metrics::{mean_distance_px, mse_px2};
pub use record::{
    COMMANDS_PER_LOOP, Closing, RecordError, SINE_AMPLITUDE_PCT, SINE_CENTRE_PCT, TargetConfig,
    TargetRecording, close_loop, play_and_record, record_target, replay_mse, sine_commands,
};
pub use shapes::{NewTarget, NewTargetError, sine_commands_at};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_npy_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let t =
            Target::new((0..7).map(|i| Pixel::new(i as f64 * 0.1, 1.0 / (i + 1) as f64)).collect())
                .unwrap();
        t.write_csv(&dir.path().join("t.csv")).unwrap();
        t.write_npy(&dir.path().join("t.npy")).unwrap();
        assert_eq!(Target::read(&dir.path().join("t.csv")).unwrap(), t);
        assert_eq!(Target::read(&dir.path().join("t.npy")).unwrap(), t);
    }

    #[test]
    fn bad_files_name_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.npy");
        Matrix::zeros(3, 3).write_npy(&p).unwrap();
        let err = Target::read(&p).unwrap_err().to_string();
        assert!(err.contains("3 × 3") && err.contains("expected T × 2"), "{err}");
        let p = dir.path().join("bad.csv");
        std::fs::write(&p, "x_px,y_px\n1,2\n3,oops\n").unwrap();
        let err = Target::read(&p).unwrap_err().to_string();
        assert!(err.contains("line 3"), "{err}");
        assert!(matches!(Target::new(vec![]), Err(TargetError::Empty)));
    }

    #[test]
    fn mse_is_numpy_mean_over_both_coordinates() {
        let a = [Pixel::new(1.0, 0.0), Pixel::new(0.0, 0.0)];
        let d = [Pixel::new(0.0, 0.0), Pixel::new(0.0, 2.0)];
        assert!((mse_px2(&a, &d) - 5.0 / 4.0).abs() < 1e-12);
        assert!((mean_distance_px(&a, &d) - 1.5).abs() < 1e-12);
    }
}
