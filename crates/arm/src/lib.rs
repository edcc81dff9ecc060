//! # purkinje-arm — the simulated Affetto arm
//!
//! [`SimArm`] is the default [`purkinje_core::Robot`]: Affetto's left arm (the real robot's
//! joint indices 2–5, the thesis's J1–J4) driven by Affetto's own PID ([`pid::AffettoPid`])
//! at 30 Hz, producing antagonistic valve pressures (0–600 kPa around a 400 kPa stiffness)
//! that reach the chambers after a dead time and a first-order lag; the joints stick and slide
//! against the pressure difference (static/sliding friction), carry a posture-dependent
//! gravity load, are speed-limited and slightly coupled; a slowly wandering sliding gain makes
//! repeated movements differ; joints grow cold at rest (the warm-up effect). The ball at the
//! end of a child-sized 4-DoF arm ([`kinematics`]) is seen by a pinhole camera 1.5 m in front
//! (1 px ≈ 0.087 cm), with pixel noise, lost detections and a failing depth channel. The PID
//! reads the sensors through the host's moving-average filter ([`sensor`]), as on the robot.
//! J4's plant is fitted to recordings of a real Affetto's elbow (`purkinje sim fit`, the
//! `purkinje-sysid` crate); J1–J3 are calibrated to the summary numbers of the thesis and
//! Affetto's public code.
//!
//! - [`mod@file`]: arm description files (`ARM.toml`), complete and checked, with provenance.
//! - [`params`]: every parameter, with units and defaults ([`SimArmParams`]).
//! - [`sim`]: the plant and the [`Robot`](purkinje_core::Robot) implementation.
//! - [`perturb`]: changes to the arm in the middle of a run ([`Change`], applied by
//!   [`SimArm::set_changes`]): a load, a tool, a moved camera, a stickier or slower joint, a
//!   slow drift, another arm description.
//! - [`sensor`]: the 100 Hz sensory stream and the host's moving-average filter.
//! - [`step`]: step responses (`purkinje sim step`).
//!
//! The thesis's procedures that work on any robot (the target movement from the joint sines,
//! the workspace survey) live in `purkinje-control`.

pub mod file;
pub mod kinematics;
pub mod params;
pub mod perturb;
pub mod pid;
pub mod sensor;
pub mod sim;
pub mod step;

pub use file::{ArmFile, ArmFileError, Provenance};
pub use kinematics::BallView;
pub use params::{
    ArmGeometry, CameraParams, DepthParams, JointParams, ParamError, SensorParams, SimArmParams,
    WanderParams, WarmupParams,
};
pub use perturb::{Change, PerturbError};
pub use pid::{AffettoPid, PidGains};
pub use sim::SimArm;
