//! Integration tests of purkinje-vision: the tracker on synthetic frames, the thesis's depth
//! windows, the minimum enclosing circle against brute force, and frames on disk.

use purkinje_core::Pixel;
use purkinje_core::seed::rng;
use purkinje_vision::{
    BallView, DepthConfig, DepthImage, DepthMethod, Scene, SceneConfig, TrackerConfig,
};
use rand::RngExt as _;

/// A random ball inside the frame with some margin.
fn random_view(r: &mut impl rand::Rng, config: &SceneConfig, radius: (f64, f64)) -> BallView {
    let radius_px = r.random_range(radius.0..radius.1);
    let m = radius_px + 6.0;
    BallView {
        pixel: Pixel::new(
            r.random_range(m..f64::from(config.width) - m),
            r.random_range(m..f64::from(config.height) - m),
        ),
        radius_px,
        depth_mm: r.random_range(1200.0..1900.0),
    }
}

mod tracking {
    use super::*;

    const FRAMES: u64 = 50;

    /// One ball per frame at a random position, size (14–35 px: the ball at 1–2.5 m) and
    /// lighting (brightness 0.95–1.25, ambient share 0.75–0.9, key light from any side),
    /// with sensor noise; no sun and no occluder. Returns the worst centre and radius errors.
    fn worst_errors(clutter: usize, seed: u64) -> (f64, f64) {
        let mut tracker = TrackerConfig::default().build().expect("default tracker");
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..FRAMES {
            let mut r = rng(seed + k);
            let config = SceneConfig {
                brightness: r.random_range(0.95..1.25),
                ambient: r.random_range(0.75..0.9),
                light_direction_deg: r.random_range(0.0..360.0),
                sun_share: 0.0,
                clutter,
                ..SceneConfig::default()
            };
            let scene = Scene::new(config, seed + k).expect("valid scene");
            let view = random_view(&mut r, &config, (14.0, 35.0));
            let frame = scene.render(Some(&view), &mut r);
            let d = tracker
                .track(&frame.rgb)
                .unwrap_or_else(|| panic!("frame {k}: not seen, {view:?}"));
            let dc = d.centre.distance(&view.pixel);
            let dr = (d.radius_px - view.radius_px).abs();
            worst = (worst.0.max(dc), worst.1.max(dr));
        }
        worst
    }

    /// Clean frames (a plain wall behind the ball): centre and radius within 1 px.
    #[test]
    fn clean_frames_within_one_pixel() {
        let (dc, dr) = worst_errors(0, 1000);
        assert!(dc <= 1.0 && dr <= 1.0, "worst centre error {dc:.2} px, radius error {dr:.2} px");
    }

    /// Clutter around the ball: a saturated blue or green object touching the ball pulls the
    /// blurred edge's saturation under 190 on that side, so the radius may read up to ~1.3 px
    /// small and the centre move by about 1 px.
    #[test]
    fn cluttered_frames_within_one_and_a_half_pixels() {
        let (dc, dr) = worst_errors(14, 5000);
        assert!(dc <= 1.5 && dr <= 1.5, "worst centre error {dc:.2} px, radius error {dr:.2} px");
    }

    /// The sunlit side whitened (the thesis's failure) or part of the ball occluded: still
    /// found, centre within 3 px.
    #[test]
    fn whitened_or_occluded_ball_found_within_three_pixels() {
        let mut tracker = TrackerConfig::default().build().unwrap();
        for k in 0..FRAMES {
            let mut r = rng(2000 + k);
            let occluded = k % 2 == 1;
            let config = SceneConfig {
                sun_share: if occluded { 0.0 } else { r.random_range(0.15..0.4) },
                sun_strength: r.random_range(0.8..1.0),
                sun_direction_deg: r.random_range(-60.0..60.0),
                occlusion_share: if occluded { r.random_range(0.1..0.35) } else { 0.0 },
                occlusion_direction_deg: r.random_range(0.0..360.0),
                ..SceneConfig::default()
            };
            let scene = Scene::new(config, k).unwrap();
            let view = random_view(&mut r, &config, (15.0, 35.0));
            let frame = scene.render(Some(&view), &mut r);
            let d = tracker.track(&frame.rgb).unwrap_or_else(|| panic!("frame {k}: not seen"));
            let dc = d.centre.distance(&view.pixel);
            assert!(dc <= 3.0, "frame {k} (occluded {occluded}): centre off by {dc:.2} px");
        }
    }

    /// The whitening really removes part of the ball from the mask (the test above would
    /// prove nothing otherwise).
    #[test]
    fn whitening_shrinks_the_detected_area() {
        let mut tracker = TrackerConfig::default().build().unwrap();
        let view = BallView { pixel: Pixel::new(300.0, 200.0), radius_px: 25.0, depth_mm: 1500.0 };
        let area = |sun_share: f64, tracker: &mut purkinje_vision::Tracker| {
            let config = SceneConfig { sun_share, sun_strength: 1.0, ..SceneConfig::clean() };
            let frame = Scene::new(config, 0).unwrap().render(Some(&view), &mut rng(0));
            tracker.track(&frame.rgb).unwrap().area_px
        };
        let full = area(0.0, &mut tracker);
        let sunlit = area(0.35, &mut tracker);
        assert!((sunlit as f64) < 0.8 * full as f64, "{sunlit} vs {full}");
    }

    #[test]
    fn no_ball_is_not_seen() {
        let mut tracker = TrackerConfig::default().build().unwrap();
        for k in 0..FRAMES {
            let scene = Scene::new(SceneConfig { clutter: 25, ..SceneConfig::default() }, 3000 + k)
                .unwrap();
            let frame = scene.render(None, &mut rng(k));
            assert!(tracker.track(&frame.rgb).is_none(), "scene {k}: clutter taken for the ball");
        }
    }

    /// A red blob that passes the colour filter and the opening but is below `min_area_px`.
    #[test]
    fn small_red_distractor_is_ignored() {
        let scene = Scene::new(SceneConfig::default(), 5).unwrap();
        let mut frame = scene.render(None, &mut rng(5)).rgb;
        for y in 98..110 {
            for x in 198..210 {
                frame.put_pixel(x, y, [235, 50, 15]);
            }
        }
        let mut tracker = TrackerConfig::default().build().unwrap();
        assert!(tracker.track(&frame).is_none(), "the blob is below the default 100 px²");
        let mut permissive =
            TrackerConfig { min_area_px: 20, ..TrackerConfig::default() }.build().unwrap();
        let d = permissive.track(&frame).expect("the blob passes the colour filter");
        assert!(d.centre.distance(&Pixel::new(203.5, 103.5)) < 1.5, "{d:?}");
        assert!(d.area_px < 100, "{d:?}");
        // with the ball in the frame, the ball wins
        let view = BallView { pixel: Pixel::new(400.0, 300.0), radius_px: 20.0, depth_mm: 1500.0 };
        let mut frame = scene.render(Some(&view), &mut rng(6)).rgb;
        for y in 98..110 {
            for x in 198..210 {
                frame.put_pixel(x, y, [235, 50, 15]);
            }
        }
        let d = permissive.track(&frame).unwrap();
        assert!(d.centre.distance(&view.pixel) < 3.0);
    }
}

mod depth {
    use super::*;

    /// Thesis Appendix .3, first example (the 3 × 3 shown is the centre of the 5 × 5).
    const FIRST: [[u16; 5]; 5] = [
        [459, 0, 460, 458, 460],
        [459, 457, 456, 456, 0],
        [458, 0, 456, 457, 0],
        [460, 0, 458, 457, 456],
        [460, 458, 0, 459, 459],
    ];
    /// Thesis Appendix .3, second example.
    const SECOND: [[u16; 5]; 5] =
        [[0, 0, 0, 0, 0], [0, 457, 0, 0, 0], [0, 0, 0, 0, 0], [460, 0, 0, 0, 0], [0, 458, 0, 0, 0]];

    fn embed(patch: &[[u16; 5]; 5]) -> DepthImage {
        let mut img = DepthImage::new(640, 480);
        for (dy, row) in patch.iter().enumerate() {
            for (dx, &v) in row.iter().enumerate() {
                img.put_pixel(318 + dx as u32, 238 + dy as u32, v);
            }
        }
        img
    }

    #[test]
    fn thesis_windows_give_the_mean_of_their_non_zero_values() {
        let centre = Pixel::new(320.3, 239.6); // rounds to (320, 240)
        let mut reader = DepthConfig::default().build().unwrap();
        // 19 non-zero values summing to 8703
        let r = reader.read(&embed(&FIRST), centre);
        assert!((r.depth_mm.unwrap() - 8703.0 / 19.0).abs() < 1e-9);
        assert!((r.valid_share - 19.0 / 25.0).abs() < 1e-12);
        // 457, 460, 458
        let r = reader.read(&embed(&SECOND), centre);
        assert!((r.depth_mm.unwrap() - 1375.0 / 3.0).abs() < 1e-9);
        assert!((r.valid_share - 3.0 / 25.0).abs() < 1e-12);
        // the 3 x 3 windows: 7 values summing to 3197; and 457 alone
        let mut small = DepthConfig { window: 3, ..DepthConfig::default() }.build().unwrap();
        assert!((small.read(&embed(&FIRST), centre).depth_mm.unwrap() - 3197.0 / 7.0).abs() < 1e-9);
        assert_eq!(small.read(&embed(&SECOND), centre).depth_mm, Some(457.0));
        // the centre pixel alone failed in both examples
        let mut single = DepthConfig { window: 1, ..DepthConfig::default() }.build().unwrap();
        assert_eq!(single.read(&embed(&FIRST), centre).depth_mm, Some(456.0));
        assert_eq!(single.read(&embed(&SECOND), centre).depth_mm, None);
    }

    #[test]
    fn all_zero_window_gives_no_depth() {
        for method in [DepthMethod::Mean, DepthMethod::Median] {
            let mut reader = DepthConfig { method, ..DepthConfig::default() }.build().unwrap();
            let r = reader.read(&DepthImage::new(64, 48), Pixel::new(30.0, 20.0));
            assert_eq!(r.depth_mm, None);
            assert_eq!(r.valid_share, 0.0);
        }
    }

    /// The synthetic camera's holes are as frequent at the centre as the thesis saw (about
    /// half), and the 5 x 5 mean recovers nearly every frame (the thesis: ~6 % failed).
    #[test]
    fn window_recovers_frames_whose_centre_failed() {
        let scene = Scene::new(SceneConfig::default(), 11).unwrap();
        let view = BallView { pixel: Pixel::new(320.0, 240.0), radius_px: 23.0, depth_mm: 1500.0 };
        let mut single = DepthConfig { window: 1, ..DepthConfig::default() }.build().unwrap();
        let mut window = DepthConfig::default().build().unwrap();
        let (mut single_failed, mut window_failed) = (0, 0);
        let mut r = rng(12);
        for _ in 0..40 {
            let f = scene.render(Some(&view), &mut r);
            single_failed += usize::from(single.read(&f.depth, view.pixel).depth_mm.is_none());
            let w = window.read(&f.depth, view.pixel);
            match w.depth_mm {
                None => window_failed += 1,
                Some(d) => assert!(
                    (d - (1500.0 - 23.0 * 1500.0 / scene.config().focal_px)).abs() < 5.0,
                    "{d}"
                ),
            }
        }
        assert!((10..=30).contains(&single_failed), "centre failed {single_failed}/40");
        assert!(window_failed <= 1, "window failed {window_failed}/40");
    }
}

mod circle {
    use super::*;
    use proptest::prelude::*;
    use purkinje_vision::{Circle, min_enclosing_circle};

    /// The smallest circle over every pair (as diameter) and every triple (circumcircle)
    /// that contains all points.
    fn brute_force(points: &[Pixel]) -> f64 {
        let contains = |c: &Circle| points.iter().all(|p| c.centre.distance(p) <= c.radius + 1e-7);
        let mut best = f64::INFINITY;
        let n = points.len();
        if n == 1 {
            return 0.0;
        }
        for i in 0..n {
            for j in i + 1..n {
                let c = Circle {
                    centre: Pixel::new(
                        (points[i].x + points[j].x) / 2.0,
                        (points[i].y + points[j].y) / 2.0,
                    ),
                    radius: points[i].distance(&points[j]) / 2.0,
                };
                if c.radius < best && contains(&c) {
                    best = c.radius;
                }
                for k in j + 1..n {
                    let (a, b, q) = (points[i], points[j], points[k]);
                    let d = 2.0 * (a.x * (b.y - q.y) + b.x * (q.y - a.y) + q.x * (a.y - b.y));
                    if d.abs() < 1e-9 {
                        continue;
                    }
                    let a2 = a.x * a.x + a.y * a.y;
                    let b2 = b.x * b.x + b.y * b.y;
                    let q2 = q.x * q.x + q.y * q.y;
                    let ux = (a2 * (b.y - q.y) + b2 * (q.y - a.y) + q2 * (a.y - b.y)) / d;
                    let uy = (a2 * (q.x - b.x) + b2 * (a.x - q.x) + q2 * (b.x - a.x)) / d;
                    let c = Circle {
                        centre: Pixel::new(ux, uy),
                        radius: Pixel::new(ux, uy).distance(&a),
                    };
                    if c.radius < best && contains(&c) {
                        best = c.radius;
                    }
                }
            }
        }
        best
    }

    proptest! {
        #[test]
        fn matches_brute_force(raw in prop::collection::vec((-50i32..50, -50i32..50), 1..25), frac in 0.0f64..1.0) {
            // integer lattice points (like pixels), some shifted by a fraction
            let points: Vec<Pixel> = raw.iter().enumerate()
                .map(|(i, &(x, y))| Pixel::new(x as f64 + if i % 3 == 0 { frac } else { 0.0 }, y as f64))
                .collect();
            let c = min_enclosing_circle(&points).unwrap();
            for p in &points {
                prop_assert!(c.centre.distance(p) <= c.radius + 1e-7, "{p:?} outside {c:?}");
            }
            let best = brute_force(&points);
            prop_assert!((c.radius - best).abs() <= 1e-6 * best.max(1.0), "{} vs brute force {}", c.radius, best);
        }
    }
}

mod files {
    use super::*;
    use purkinje_vision::VisionError;
    use purkinje_vision::frames::{
        collect_frames, load_rgb, save_depth, save_rgb, track_file, tracks_csv,
    };

    #[test]
    fn frames_round_trip_through_png_with_depth() {
        let dir = tempfile::tempdir().unwrap();
        let scene = Scene::new(SceneConfig::default(), 21).unwrap();
        let views = [
            Some(BallView { pixel: Pixel::new(150.0, 120.0), radius_px: 22.0, depth_mm: 1500.0 }),
            None,
            Some(BallView { pixel: Pixel::new(480.5, 333.3), radius_px: 26.0, depth_mm: 1300.0 }),
        ];
        let mut r = rng(22);
        for (i, v) in views.iter().enumerate() {
            let f = scene.render(v.as_ref(), &mut r);
            save_rgb(&dir.path().join(format!("f{i:03}.png")), &f.rgb).unwrap();
            if i != 2 {
                save_depth(&dir.path().join(format!("f{i:03}.depth.png")), &f.depth).unwrap();
            }
        }
        let frames = collect_frames(&[dir.path().to_owned()]).unwrap();
        let names: Vec<_> =
            frames.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["f000.png", "f001.png", "f002.png"]);
        let mut tracker = TrackerConfig::default().build().unwrap();
        let mut depth = DepthConfig::default().build().unwrap();
        let rows: Vec<_> =
            frames.iter().map(|p| track_file(p, &mut tracker, &mut depth).unwrap().row).collect();
        let first = &rows[0];
        assert!(
            Pixel::new(first.x.unwrap(), first.y.unwrap()).distance(&Pixel::new(150.0, 120.0))
                < 3.0
        );
        assert!((first.depth.unwrap() - 1480.0).abs() < 10.0, "{:?}", first.depth);
        assert_eq!((rows[1].valid, rows[1].x), (0, None));
        assert_eq!((rows[2].valid, rows[2].depth), (1, None), "no depth file: no depth");
        let csv = tracks_csv(&rows);
        assert!(csv.starts_with("frame,x,y,radius,depth,valid\nf000.png,"));
        assert_eq!(csv.lines().count(), 4);
    }

    /// JPEG frames decode to the pixels the `image` crate decoded them to, stay close to the
    /// frame that was encoded, and track. `tests/data/ball.jpg` and `ball-grey.jpg` (the green
    /// channel) are a 96 × 64 synthetic scene (`SceneConfig` 96 × 64, seed 4; the ball at
    /// (40, 30), radius 14 px; noise seed 3) encoded by `image` 0.25.10's JPEG encoder at
    /// quality 90; each `.jpg.decoded.png` holds what `image` decoded it to.
    #[test]
    fn jpeg_frames_decode_like_the_image_crate() {
        let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
        let scene =
            Scene::new(SceneConfig { width: 96, height: 64, ..SceneConfig::default() }, 4).unwrap();
        let view = BallView { pixel: Pixel::new(40.0, 30.0), radius_px: 14.0, depth_mm: 1500.0 };
        let frame = scene.render(Some(&view), &mut rng(3)).rgb;
        for (name, channels) in [("ball.jpg", 3), ("ball-grey.jpg", 1)] {
            let ours = load_rgb(&data.join(name)).unwrap();
            let theirs = load_rgb(&data.join(format!("{name}.decoded.png"))).unwrap();
            assert_eq!(ours.dimensions(), (96, 64), "{name}");
            assert_eq!(ours, theirs, "{name}: the pixels image's decoder gave");
            let encoded: Vec<u8> = if channels == 1 {
                frame.pixels().iter().map(|p| p[1]).collect()
            } else {
                frame.as_raw().to_vec()
            };
            let err: f64 = (ours.as_raw().iter().step_by(3 / channels))
                .zip(&encoded)
                .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
                .sum::<f64>()
                / encoded.len() as f64;
            assert!(err < 4.0, "{name}: mean abs error {err} against the encoded frame");
        }
        let mut tracker = TrackerConfig::default().build().unwrap();
        let mut depth = DepthConfig::default().build().unwrap();
        let row = track_file(&data.join("ball.jpg"), &mut tracker, &mut depth).unwrap().row;
        let seen = Pixel::new(row.x.unwrap(), row.y.unwrap());
        assert!(seen.distance(&Pixel::new(40.0, 30.0)) < 1.5, "{seen:?}");
    }

    #[test]
    fn corrupt_and_truncated_files_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let scene =
            Scene::new(SceneConfig { width: 64, height: 48, ..SceneConfig::default() }, 1).unwrap();
        let good = dir.path().join("good.png");
        save_rgb(&good, &scene.render(None, &mut rng(1)).rgb).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let truncated = dir.path().join("truncated.png");
        std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
        let garbage = dir.path().join("garbage.png");
        std::fs::write(&garbage, b"this is not an image at all").unwrap();
        for path in [&truncated, &garbage] {
            let err = load_rgb(path).unwrap_err();
            assert!(matches!(err, VisionError::Decode { .. }), "{err:?}");
            assert!(err.to_string().contains(&*path.to_string_lossy()), "{err}");
        }
        let missing = dir.path().join("missing.png");
        let err = load_rgb(&missing).unwrap_err();
        assert!(matches!(err, VisionError::Read { .. }) && err.to_string().contains("missing.png"));
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        assert!(matches!(collect_frames(&[empty]), Err(VisionError::NoFrames { .. })));
        // an 8-bit image where a 16-bit depth image is expected
        std::fs::copy(&good, dir.path().join("good.depth.png")).unwrap();
        let mut tracker =
            TrackerConfig { min_area_px: 1, ..TrackerConfig::default() }.build().unwrap();
        let mut frame = scene.render(None, &mut rng(2)).rgb;
        for y in 10..30 {
            for x in 10..30 {
                frame.put_pixel(x, y, [255, 120, 10]);
            }
        }
        save_rgb(&good, &frame).unwrap();
        let err = track_file(&good, &mut tracker, &mut DepthConfig::default().build().unwrap())
            .unwrap_err();
        assert!(
            matches!(err, VisionError::DepthFormat { .. })
                && err.to_string().contains("good.depth.png"),
            "{err}"
        );
    }
}
