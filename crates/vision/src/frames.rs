//! Frames on disk: PNG/JPEG colour frames, 16-bit depth PNGs beside them, the tracks CSV and
//! annotated frames.
//!
//! A frame `NAME.png` (or `.jpg`/`.jpeg`) has its depth image, when there is one, in
//! `NAME.depth.png` beside it (16-bit grayscale, mm, 0 = no measurement). A folder stands for
//! its frames in file-name order (zero-padded names sort as numbers), depth files excluded.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::depth::{DepthImage, DepthReader};
use crate::error::VisionError;
use crate::image::RgbImage;
use crate::tracker::{Detection, Tracker};

/// Suffix of a depth image beside its frame.
pub const DEPTH_SUFFIX: &str = ".depth.png";

fn read(path: &Path) -> Result<Vec<u8>, VisionError> {
    std::fs::read(path).map_err(|source| VisionError::Read { path: path.to_owned(), source })
}

/// Loads a colour frame (any PNG/JPEG, converted to 8-bit RGB: [`RgbImage::decode`]).
pub fn load_rgb(path: &Path) -> Result<RgbImage, VisionError> {
    RgbImage::decode(&read(path)?)
        .map_err(|source| VisionError::Decode { path: path.to_owned(), source })
}

/// Loads a 16-bit grayscale depth PNG (mm).
pub fn load_depth(path: &Path) -> Result<DepthImage, VisionError> {
    let bytes = read(path)?;
    match DepthImage::decode_png(&bytes) {
        Ok(Some(img)) => Ok(img),
        Ok(None) => Err(VisionError::DepthFormat {
            path: path.to_owned(),
            found: crate::image::describe(&bytes),
        }),
        Err(source) => Err(VisionError::Decode { path: path.to_owned(), source }),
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
            let green = [0, 255, 0];
            let c = (d.centre.x.round() as i32, d.centre.y.round() as i32);
            let r = d.radius_px.round() as i32;
            for dr in -1..=1 {
                draw_circle(&mut img, c, (r + dr).max(0), green);
            }
            let (x, y) = c;
            draw_line(&mut img, (x - 5, y), (x + 5, y), green);
            draw_line(&mut img, (x, y - 5), (x, y + 5), green);
        }
        None => {
            let red = [255, 0, 0];
            draw_line(&mut img, (2, 2), (22, 22), red);
            draw_line(&mut img, (22, 2), (2, 22), red);
        }
    }
    img
}

/// Sets pixel (x, y) when it lies inside the image.
fn put(img: &mut RgbImage, x: i32, y: i32, colour: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, colour);
    }
}

/// A one-pixel circle of radius `r` about `c` (the midpoint algorithm: the pixels nearest
/// the circle, eight octants mirrored), clipped to the image.
fn draw_circle(img: &mut RgbImage, c: (i32, i32), r: i32, colour: [u8; 3]) {
    let (mut x, mut y) = (r, 0);
    let mut err = 1 - r;
    while x >= y {
        for (dx, dy) in [(x, y), (y, x), (-y, x), (-x, y), (-x, -y), (-y, -x), (y, -x), (x, -y)] {
            put(img, c.0 + dx, c.1 + dy, colour);
        }
        y += 1;
        if err < 0 {
            err += 2 * y + 1;
        } else {
            x -= 1;
            err += 2 * (y - x) + 1;
        }
    }
}

/// A one-pixel line from `a` to `b`, both included (Bresenham), clipped to the image.
fn draw_line(img: &mut RgbImage, a: (i32, i32), b: (i32, i32), colour: [u8; 3]) {
    let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
    let (sx, sy) = ((b.0 - a.0).signum(), (b.1 - a.1).signum());
    let (mut x, mut y, mut err) = (a.0, a.1, dx + dy);
    loop {
        put(img, x, y, colour);
        if (x, y) == b {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Saves an RGB image as a PNG, atomically (whatever the extension: PNG is lossless, and
/// a JPEG's artefacts would move the ball's edge).
pub fn save_rgb(path: &Path, img: &RgbImage) -> Result<(), VisionError> {
    save(path, img.encode_png())
}

/// Saves a depth image as a 16-bit grayscale PNG, atomically.
pub fn save_depth(path: &Path, img: &DepthImage) -> Result<(), VisionError> {
    save(path, img.encode_png())
}

fn save(path: &Path, png: Result<Vec<u8>, png::EncodingError>) -> Result<(), VisionError> {
    let png = png.map_err(|source| VisionError::Write { path: path.to_owned(), source })?;
    Ok(purkinje_core::io::write_atomic(path, &png)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set_pixels(img: &RgbImage) -> Vec<(i32, i32)> {
        let w = img.width() as usize;
        (img.pixels().iter().enumerate())
            .filter(|(_, p)| **p != [0, 0, 0])
            .map(|(i, _)| ((i % w) as i32, (i / w) as i32))
            .collect()
    }

    #[test]
    fn circle_pixels_lie_on_the_circle_and_close_it() {
        for r in [0, 1, 2, 5, 12, 30] {
            let mut img = RgbImage::new(80, 80);
            draw_circle(&mut img, (40, 40), r, [0, 255, 0]);
            let px = set_pixels(&img);
            for &(x, y) in &px {
                let d = f64::from((x - 40).pow(2) + (y - 40).pow(2)).sqrt();
                assert!((d - f64::from(r)).abs() <= 0.75, "r={r}: ({x},{y}) at {d}");
            }
            // closed: every column the circle spans has a pixel above and below the centre
            for x in 40 - r..=40 + r {
                assert!(px.iter().any(|&(px, py)| px == x && py <= 40), "r={r} x={x}");
                assert!(px.iter().any(|&(px, py)| px == x && py >= 40), "r={r} x={x}");
            }
        }
    }

    #[test]
    fn lines_join_their_ends_and_clip_at_the_border() {
        let mut img = RgbImage::new(30, 30);
        draw_line(&mut img, (2, 2), (22, 22), [255, 0, 0]);
        let px = set_pixels(&img);
        assert_eq!(px.len(), 21);
        assert!(px.iter().all(|&(x, y)| x == y));
        let mut img = RgbImage::new(30, 30);
        draw_line(&mut img, (-5, 10), (40, 10), [255, 0, 0]);
        draw_circle(&mut img, (0, 0), 12, [255, 0, 0]);
        assert!(set_pixels(&img).iter().any(|&(x, y)| (x, y) == (29, 10)));
        let mut img = RgbImage::new(30, 30);
        draw_line(&mut img, (20, 3), (4, 9), [255, 0, 0]);
        let px = set_pixels(&img);
        assert!(px.contains(&(20, 3)) && px.contains(&(4, 9)) && px.len() == 17);
    }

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
