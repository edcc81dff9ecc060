//! `purkinje track`: synthetic frames rendered, tracked, written as CSV and annotated; bad
//! files and arguments give clear errors.

use std::path::Path;
use std::process::{Command, Output};

fn purkinje(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_purkinje")).args(args).output().expect("run purkinje")
}

fn render(dir: &Path, n: usize) {
    let out = purkinje(&[
        "track",
        "--quiet",
        "--render",
        &n.to_string(),
        "--render-dir",
        dir.to_str().expect("utf-8 path"),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Parses `frame,x,y,...` CSV text into (frame, fields).
fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect()
}

#[test]
fn tracks_rendered_frames_to_csv_and_annotates() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    render(&frames, 4);
    let csv = dir.path().join("tracks.csv");
    let annotated = dir.path().join("annotated");
    let out = purkinje(&[
        "track",
        frames.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--annotate",
        annotated.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tracked 4 frames: ball seen in 4"));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("frame,x,y,radius,depth,valid\n"));
    let tracks = rows(&text);
    let truth = rows(&std::fs::read_to_string(frames.join("truth.csv")).unwrap());
    assert_eq!(tracks.len(), 4);
    for (t, g) in tracks.iter().zip(&truth) {
        assert_eq!(t[0], g[0]);
        let f = |v: &str| v.parse::<f64>().unwrap();
        let d = (f(&t[1]) - f(&g[1])).hypot(f(&t[2]) - f(&g[2]));
        assert!(d < 3.0, "{t:?} vs {g:?}");
        assert!((f(&t[4]) - f(&g[4])).abs() < 40.0, "depth {t:?} vs {g:?}");
        assert_eq!(t[5], "1");
        assert!(annotated.join(&t[0]).is_file());
    }
}

#[test]
fn json_mode_prints_one_object() {
    let dir = tempfile::tempdir().unwrap();
    render(dir.path(), 2);
    let frame = dir.path().join("frame00001.png");
    let out = purkinje(&["track", "--json", "--quiet", frame.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 1);
    assert_eq!(v["seen"], 1);
    assert_eq!(v["rows"][0]["frame"], "frame00001.png");
}

#[test]
fn corrupt_file_and_bad_arguments_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\n truncated").unwrap();
    let out = purkinje(&["track", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.png") && err.contains("decode"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let out = purkinje(&["track", bad.to_str().unwrap(), "--blur-size", "4"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("blur kernel size must be odd"));

    let out = purkinje(&["track", bad.to_str().unwrap(), "--hsv-low", "1,2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected H,S,V"));

    let out = purkinje(&["track", dir.path().join("nowhere").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere"));

    let out = purkinje(&["track"]);
    assert!(!out.status.success(), "frames are required");
}
