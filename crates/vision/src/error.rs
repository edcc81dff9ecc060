//! Typed errors of the vision crate.

use std::path::PathBuf;

/// A tracker, depth-reader or scene setting outside its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The Gaussian kernel must have an odd size from 1 to 31 pixels.
    #[error("blur kernel size must be odd and within 1..=31 px, got {size}")]
    BlurSize {
        /// The size given.
        size: usize,
    },
    /// The Gaussian sigma must be finite and non-negative (0 = derived from the size).
    #[error("blur sigma must be finite and >= 0 (0 derives it from the kernel size), got {sigma}")]
    BlurSigma {
        /// The sigma given.
        sigma: f64,
    },
    /// Hue bounds are on OpenCV's 0–180 scale.
    #[error("hue bound must be within 0..=180 (OpenCV scale), got {value}")]
    Hue {
        /// The offending bound.
        value: u8,
    },
    /// A saturation or value range is empty.
    #[error("HSV {channel} range is empty: low {low} > high {high}")]
    EmptyRange {
        /// "saturation" or "value".
        channel: &'static str,
        /// Lower bound.
        low: u8,
        /// Upper bound.
        high: u8,
    },
    /// The depth window must be odd, 1..=31.
    #[error("depth window must be odd and within 1..=31 px, got {size}")]
    DepthWindow {
        /// The size given.
        size: usize,
    },
    /// The jump gate must be positive and finite.
    #[error("depth jump gate must be a positive number of mm, got {value}")]
    JumpGate {
        /// The value given.
        value: f64,
    },
    /// A scene parameter outside its range.
    #[error("scene parameter {name} = {value} is outside {expected}")]
    Scene {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The valid range, in words.
        expected: &'static str,
    },
}

/// Why a frame could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// The file could not be opened or listed.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a decodable PNG/JPEG image (corrupt, truncated, other format).
    #[error("cannot decode image {path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: crate::image::DecodeError,
    },
    /// A depth image that is not single-channel 16-bit.
    #[error("depth image {path} must be a 16-bit grayscale PNG, found {found}")]
    DepthFormat {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        found: String,
    },
    /// The depth image and the colour frame differ in size.
    #[error("depth image {path} is {depth_w}x{depth_h}, its frame is {rgb_w}x{rgb_h}")]
    SizeMismatch {
        /// The depth file.
        path: PathBuf,
        /// Depth width.
        depth_w: u32,
        /// Depth height.
        depth_h: u32,
        /// Frame width.
        rgb_w: u32,
        /// Frame height.
        rgb_h: u32,
    },
    /// A folder without any PNG/JPEG frame.
    #[error("no PNG/JPEG frames in {path}")]
    NoFrames {
        /// The folder.
        path: PathBuf,
    },
    /// The image could not be written.
    #[error("cannot write image {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
    },
    /// A table or other file could not be written.
    #[error(transparent)]
    Io(#[from] purkinje_core::io::IoError),
}
