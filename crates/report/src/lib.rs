//! # purkinje-report — plots and reports of purkinje runs
//!
//! Two layers, both taking plain data (no simulator or model types):
//!
//! - [`plot`]: figures written as PNG **and** SVG by the same call (`<base>.png`,
//!   `<base>.svg`), with plotters and an embedded DejaVu Sans font (registered as
//!   "sans-serif", so no system fonts are needed; see [`plot::ensure_font`]):
//!   - [`plot::line_bands`] — lines with ±std bands (MSE per training step per condition,
//!     Fig. 5.5a);
//!   - [`plot::bars`] — grouped bars with error bars (best RMSE per condition, Fig. 5.5b;
//!     MAFD per joint, Fig. 5.18);
//!   - [`plot::trajectory`] — 2-D trajectories against the target with error lines
//!     (Fig. 3.3/3.4), several loops (Fig. 5.6), mean ± std circles (Fig. 4.10b/c, 5.7); the
//!     image y axis grows downward, as the camera sees it;
//!   - [`plot::traces`] — many series over time, as subplots or stacked lanes (reservoir
//!     outputs, Fig. 5.11/5.12; commanded angles, Fig. 5.20);
//!   - [`plot::spectrum_bars`] — FFT magnitude per frequency, each bar split by phase-bin
//!     share (Fig. 5.14/5.15).
//!
//!   Non-finite values are skipped; a plot with nothing finite to draw returns
//!   [`plot::PlotError::NoData`]; constant data get a padded range. Nothing panics.
//! - [`doc`]: a small document model, [`doc::Report`] (sections of paragraphs, lists, tables,
//!   figures, and the "thesis vs this run" table of [`doc::VsTable`]), rendered to
//!   `report.md` and a self-contained `report.html` (inline CSS, images referenced
//!   relatively), both written atomically.
//! - [`figures`]: the thesis's figures (Fig. 3.3/3.4, 4.10, 5.5–5.7, 5.11/5.12, 5.14/5.15, 5.18,
//!   5.20) from plain run data, one function each, returning a [`doc::Figure`] for the report.
//! - [`thesis`]: the thesis's reported numbers with their sections ([`thesis::facts`]) and the
//!   MSE curves of a condition ([`thesis::ConditionCurves`]). This crate renders; the verdicts
//!   on the thesis's findings are `purkinje_experiment::findings`.
//!
//! ```
//! use purkinje_report::doc::Figure;
//! use purkinje_report::plot::{self, BarGroup, BarPlot, PlotSize};
//! use purkinje_report::{Report, Thesis, VsTable};
//!
//! let dir = tempfile::tempdir()?;
//! let bars = BarPlot {
//!     title: "Best RMSE".into(),
//!     y_label: "px".into(),
//!     categories: vec!["MLP alone".into(), "reBASICS, both".into()],
//!     groups: vec![BarGroup { values: vec![50.0, 42.5], errors: vec![1.0, 0.5], ..Default::default() }],
//!     ..Default::default()
//! };
//! let files = plot::bars(&bars, &dir.path().join("plots/best_rmse"), PlotSize::default())?;
//! let mut report = Report::new("A run");
//! report
//!     .section("Results")
//!     .figure(Figure::from_plot(&files, dir.path(), "Best RMSE per condition"))
//!     .table(
//!         VsTable::new("Thesis vs this run")
//!             .row("best MSE, both paths", Thesis::Value("1810 px²".into()), "1806 px²", "§5.1")
//!             .to_table(),
//!     );
//! let written = report.write(dir.path())?;
//! assert!(std::fs::read_to_string(written.html)?.contains("plots/best_rmse.png"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod doc;
pub mod figures;
pub mod plot;
pub mod thesis;

pub use doc::{Block, Figure, Report, ReportError, Section, Table, Thesis, VsRow, VsTable};
pub use plot::{PlotError, PlotFiles, PlotSize};
pub use thesis::ConditionCurves;
