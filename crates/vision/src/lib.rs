//! # purkinje-vision — the end-effector tracker and a synthetic camera
//!
//! The thesis tracked an orange table-tennis ball on Affetto's hand with a RealSense camera
//! (Appendix .1 and .3). This crate does the same from frames:
//!
//! - [`TrackerConfig`] → [`Tracker`]: the thesis's tracker (blur 11 × 11 σ 2, HSV in-range,
//!   opening, largest component, minimum enclosing circle) giving a [`Detection`] or "not
//!   seen". Its parts are public modules: [`blur`], [`hsv`], [`morph`], [`components`],
//!   [`mec`].
//! - [`DepthConfig`] → [`DepthReader`]: the depth at the ball (the mean of the non-zero
//!   values of a 5 × 5 window, Appendix .3), or a median with a jump gate.
//! - [`frames`]: PNG/JPEG frames and 16-bit depth PNGs from files or folders, the tracks CSV,
//!   annotated frames; [`image`]: the in-memory images and their codecs.
//! - [`SceneConfig`] → [`Scene`]: a synthetic 640 × 480 camera that renders the ball
//!   (shading, a sun-whitened side, occlusion) over clutter and noise, with a depth image
//!   full of zero holes; [`CameraRobot`] puts it in the loop of a simulated robot, which then
//!   observes the ball by rendering and tracking instead of by projection;
//!   [`CameraRobot::sim`] does it for the simulated arm ([`sim_arm`]).

pub mod blur;
pub mod camera_robot;
pub mod components;
pub mod depth;
pub mod error;
pub mod frames;
pub mod hsv;
pub mod image;
pub mod mec;
pub mod morph;
pub mod sim_arm;
pub mod synth;
pub mod tracker;

pub use camera_robot::{BallSource, CameraRobot};
pub use depth::{DepthConfig, DepthImage, DepthMethod, DepthReader, DepthReading};
pub use error::{ConfigError, VisionError};
pub use hsv::{Hsv, HsvRange, rgb_to_hsv};
pub use image::{DecodeError, Image, RgbImage};
pub use mec::{Circle, min_enclosing_circle};
pub use synth::{BallView, Frame, Scene, SceneConfig};
pub use tracker::{Detection, Tracker, TrackerConfig};
