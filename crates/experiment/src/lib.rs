//! # purkinje-experiment — configs, the conditions × runs runner, results directories
//!
//! - [`config`]: [`config::ExperimentConfig`] (TOML, unknown keys rejected, validation that
//!   names the key) and the presets: `thesis` (the thesis's grid in its Keras readout regime),
//!   `thesis-sensitivity` (that grid at seven Adam rates), `thesis-bounds` (the thesis's
//!   conditions with e_θ against the clamped angles and bounded corrections), `full`,
//!   `variants`, `run` (the main job's default), `transfer` and `adaptation`.
//! - [`runner`]: [`runner::run_experiment`] — shared stages once (babbling → MLP → target →
//!   noise floor → MLP-only repeats), then every condition × run in parallel, each resumable
//!   from its last completed training step.
//! - [`summary`]: per-condition aggregates, `summary.json` (with `"sensitivity"`, the thesis's
//!   findings per Adam rate, when the thesis's conditions ran at several rates).
//! - [`findings`]: the verdicts on the thesis's four findings, by fixed rules
//!   ([`findings::check_findings`]).
//! - [`adaptation`]: after each run, the simulated arm changed (a load, a tool, the camera, a
//!   joint, a drift, another arm) and the loop continued from its weights, beside the MLP alone
//!   and the MLP re-trained on the changed arm; recovery measures and their findings.
//! - [`transfer`]: after each run, its correction on new movements (zero-shot, then trained);
//!   what transfers, by fixed rules.
//! - [`files`]: one run's files (the step folders, `steps.csv`), written and read in one place.
//! - [`report`]: `report.md` / `report.html` with the thesis's numbers beside this run's
//!   (rendered with `purkinje-report`).
//!
//! Results directory (`docs/ARCHITECTURE.md`, "Files on disk"):
//!
//! ```text
//! DIR/config.toml                       resolved config (seeds, version)
//! DIR/shared/{dataset/, ik.json, target.csv, target.npy, target.json, shared.json}
//! DIR/runs/<condition>/run-<r>/{state.json, steps.csv, result.json, step-<k>/*.npy}
//! DIR/runs/<condition>/run-<r>/{after-<perturbation>, transfer-<target>}/   (the same files)
//! DIR/summary.json, DIR/report.md, DIR/report.html, DIR/plots/*.{png,svg}
//! ```

pub mod adaptation;
pub mod config;
pub mod files;
pub mod findings;
pub mod report;
pub mod runner;
pub mod summary;
pub mod transfer;
