//! Frames on disk: PNG/JPEG colour frames, 16-bit depth PNGs beside them, the tracks CSV and
//! annotated frames.
//!
//! A frame `NAME.png` (or `.jpg`/`.jpeg`) has its depth image, when there is one, in
//! `NAME.depth.png` beside it (16-bit grayscale, mm, 0 = no measurement). A folder stands for
//! its frames in file-name order (zero-padded names sort as numbers), depth files excluded.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageReader, Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut};
use serde::Serialize;

use crate::depth::{DepthImage, DepthReader};
use crate::error::VisionError;
use crate::tracker::{Detection, Tracker};

/// Suffix of a depth image beside its frame.
pub const DEPTH_SUFFIX: &str = ".depth.png";

fn decode(path: &Path) -> Result<DynamicImage, VisionError> {
    let bytes = std::fs::read(path)
        .map_err(|source| VisionError::Read { path: path.to_owned(), source })?;
    ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| VisionError::Read { path: path.to_owned(), source })?
        .decode()
        .map_err(|source| VisionError::Decode { path: path.to_owned(), source })
}

/// Loads a colour frame (any PNG/JPEG, converted to 8-bit RGB).
pub fn load_rgb(path: &Path) -> Result<RgbImage, VisionError> {
    Ok(decode(path)?.to_rgb8())
}

/// Loads a 16-bit grayscale depth PNG (mm).
pub fn load_depth(path: &Path) -> Result<DepthImage, VisionError> {
    match decode(path)? {
        DynamicImage::ImageLuma16(img) => Ok(img),
        other => Err(VisionError::DepthFormat {
            path: path.to_owned(),
            found: format!("{:?}", other.color()),
        }),
    }
}

/// The depth file that belongs to `frame` (`NAME.depth.png` beside `NAME.png`).
pub fn depth_path_for(frame: &Path) -> PathBuf {
    let stem = frame.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    frame.with_file_name(format!("{stem}{DEPTH_SUFFIX}"))
}

fn is_depth_file(path: &Path) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().to_ascii_lowercase().ends_with(DEPTH_SUFFIX))
}

fn is_frame_file(path: &Path) -> bool {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg")) && !is_depth_file(path)
}

/// Expands files and folders into the list of frames, in order: a file stands for itself, a
/// folder for its PNG/JPEG frames sorted by name (depth images excluded).
pub fn collect_frames(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, VisionError> {
    let mut frames = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input)
            .map_err(|source| VisionError::Read { path: input.clone(), source })?;
        if meta.is_dir() {
            let entries = std::fs::read_dir(input)
                .map_err(|source| VisionError::Read { path: input.clone(), source })?;
            let mut found = Vec::new();
            for entry in entries {
                let entry =
                    entry.map_err(|source| VisionError::Read { path: input.clone(), source })?;
                let path = entry.path();
                if path.is_file() && is_frame_file(&path) {
                    found.push(path);
                }
            }
            if found.is_empty() {
                return Err(VisionError::NoFrames { path: input.clone() });
            }
            found.sort();
            frames.extend(found);
        } else {
            frames.push(input.clone());
        }
    }
    Ok(frames)
}

/// One row of the tracks CSV.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackRow {
    /// The frame's file name.
    pub frame: String,
    /// Ball centre x, px (empty when not seen).
    pub x: Option<f64>,
    /// Ball centre y, px (empty when not seen).
    pub y: Option<f64>,
    /// Ball radius, px (empty when not seen).
    pub radius: Option<f64>,
    /// Depth at the ball, mm (empty when there is no depth image, no valid depth pixel, or the
    /// jump gate rejected it).
    pub depth: Option<f64>,
    /// 1 when the ball was seen, 0 when not.
    pub valid: u8,
}

/// What tracking one file gave.
#[derive(Debug, Clone)]
pub struct TrackedFrame {
    /// The frame as loaded.
    pub rgb: RgbImage,
    /// The detection (`None`: not seen).
    pub detection: Option<Detection>,
    /// Its CSV row.
    pub row: TrackRow,
}

/// Loads `path` (and its depth image when present), tracks the ball and reads its depth.
pub fn track_file(
    path: &Path,
    tracker: &mut Tracker,
    depth: &mut DepthReader,
) -> Result<TrackedFrame, VisionError> {
    let rgb = load_rgb(path)?;
    let detection = tracker.track(&rgb);
    let depth_path = depth_path_for(path);
    let depth_mm = match detection {
        Some(d) if depth_path.is_file() => {
            let img = load_depth(&depth_path)?;
            if img.dimensions() != rgb.dimensions() {
                return Err(VisionError::SizeMismatch {
                    path: depth_path,
                    depth_w: img.width(),
                    depth_h: img.height(),
                    rgb_w: rgb.width(),
                    rgb_h: rgb.height(),
                });
            }
            depth.read(&img, d.centre).depth_mm
        }
        _ => None,
    };
    let row = TrackRow {
        frame: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        x: detection.map(|d| d.centre.x),
        y: detection.map(|d| d.centre.y),
        radius: detection.map(|d| d.radius_px),
        depth: depth_mm,
        valid: u8::from(detection.is_some()),
    };
    Ok(TrackedFrame { rgb, detection, row })
}

/// The tracks as CSV text (header `frame,x,y,radius,depth,valid`; empty cells for missing
/// values; positions with 3 decimals).
pub fn tracks_csv(rows: &[TrackRow]) -> String {
    let fmt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_default();
    let mut out = String::from("frame,x,y,radius,depth,valid\n");
    for r in rows {
        let name = if r.frame.contains([',', '"', '\n']) {
            format!("\"{}\"", r.frame.replace('"', "\"\""))
        } else {
            r.frame.clone()
        };
        out.push_str(&format!(
            "{name},{},{},{},{},{}\n",
            fmt(r.x),
            fmt(r.y),
            fmt(r.radius),
            fmt(r.depth),
            r.valid
        ));
    }
    out
}

/// Writes the tracks CSV atomically.
pub fn write_tracks_csv(path: &Path, rows: &[TrackRow]) -> Result<(), VisionError> {
    Ok(purkinje_core::io::write_atomic(path, tracks_csv(rows).as_bytes())?)
}

/// The frame with the detection drawn: the circle in green (3 px wide) and a cross at the
/// centre; an unseen ball gets a red cross over the whole frame's top-left corner.
pub fn annotate(frame: &RgbImage, detection: Option<&Detection>) -> RgbImage {
    let mut img = frame.clone();
    match detection {
        Some(d) => {
            let green = Rgb([0, 255, 0]);
            let c = (d.centre.x.round() as i32, d.centre.y.round() as i32);
            let r = d.radius_px.round() as i32;
            for dr in -1..=1 {
                draw_hollow_circle_mut(&mut img, c, (r + dr).max(0), green);
            }
            let (x, y) = (d.centre.x as f32, d.centre.y as f32);
            draw_line_segment_mut(&mut img, (x - 5.0, y), (x + 5.0, y), green);
            draw_line_segment_mut(&mut img, (x, y - 5.0), (x, y + 5.0), green);
        }
        None => {
            let red = Rgb([255, 0, 0]);
            draw_line_segment_mut(&mut img, (2.0, 2.0), (22.0, 22.0), red);
            draw_line_segment_mut(&mut img, (22.0, 2.0), (2.0, 22.0), red);
        }
    }
    img
}

/// Saves an RGB image (format from the extension: .png or .jpg).
pub fn save_rgb(path: &Path, img: &RgbImage) -> Result<(), VisionError> {
    img.save(path).map_err(|source| VisionError::Write { path: path.to_owned(), source })
}

/// Saves a depth image as a 16-bit grayscale PNG.
pub fn save_depth(path: &Path, img: &DepthImage) -> Result<(), VisionError> {
    img.save(path).map_err(|source| VisionError::Write { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_path_and_file_kinds() {
        assert_eq!(depth_path_for(Path::new("a/f001.png")), PathBuf::from("a/f001.depth.png"));
        assert!(is_depth_file(Path::new("x/f.depth.png")));
        assert!(is_frame_file(Path::new("x/f.JPG")));
        assert!(!is_frame_file(Path::new("x/f.depth.png")));
        assert!(!is_frame_file(Path::new("x/f.txt")));
    }

    #[test]
    fn csv_leaves_missing_values_empty() {
        let rows = [
            TrackRow {
                frame: "a.png".into(),
                x: Some(1.0),
                y: Some(2.5),
                radius: Some(20.0),
                depth: None,
                valid: 1,
            },
            TrackRow {
                frame: "b,c.png".into(),
                x: None,
                y: None,
                radius: None,
                depth: None,
                valid: 0,
            },
        ];
        assert_eq!(
            tracks_csv(&rows),
            "frame,x,y,radius,depth,valid\na.png,1.000,2.500,20.000,,1\n\"b,c.png\",,,,,0\n"
        );
    }
}
