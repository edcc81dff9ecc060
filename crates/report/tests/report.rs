//! Integration tests of purkinje-report: every plot writes a decodable PNG of the asked size
//! and a well-formed SVG; empty, NaN and constant data skip or error cleanly; the report
//! renders and escapes Markdown and HTML.

use std::path::Path;

use purkinje_analysis::metrics::MeanStd;
use purkinje_core::{Matrix, Pixel};
use purkinje_report::doc::{Block, Figure, Report, ReportError, Table, Thesis, VsTable};
use purkinje_report::plot::{
    self, BandSeries, BarGroup, BarPlot, Lane, LinePlot, PlotError, PlotFiles, PlotSize,
    SpectrumPlot, SpreadCircles, TraceLayout, TracesPlot, Track, TrajectoryPlot,
};

const SIZE: PlotSize = PlotSize::new(480, 320);

/// An 8-bit RGB PNG's size and pixels, row-major.
fn decode_rgb(png: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(png)).read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("PNG decodes");
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgb, png::BitDepth::Eight));
    let pixels = buf[..info.buffer_size()].chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    (info.width, info.height, pixels)
}

/// The PNG starts with its signature, decodes, and has the asked size; the SVG is one `<svg>`
/// element of the same size with some drawing in it.
fn check_files(files: &PlotFiles, size: PlotSize) {
    let png = std::fs::read(&files.png).expect("png written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    let (w, h, pixels) = decode_rgb(&png);
    assert_eq!((w, h), (size.width, size.height));
    // not a blank canvas: some pixel is not white
    assert!(pixels.iter().any(|p| *p != [255, 255, 255]), "something was drawn");
    let svg = std::fs::read_to_string(&files.svg).expect("svg written");
    assert!(svg.trim_start().starts_with("<svg"), "SVG root element");
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains(&format!("width=\"{}\"", size.width)));
    assert!(svg.contains("<polyline") || svg.contains("<rect") || svg.contains("<path"));
}

fn circle(n: usize, cx: f64, cy: f64, r: f64) -> Vec<Pixel> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            Pixel::new(cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

mod lines {
    use super::*;

    fn mse_plot() -> LinePlot {
        let runs = vec![vec![2500.0, 1800.0, 1500.0, 1600.0], vec![2400.0, 1900.0, 1400.0]];
        let per = MeanStd::per_index(&runs);
        let mut mlp =
            BandSeries::from_mean_std("MLP only", &MeanStd::per_index(&[vec![2500.0; 4]]));
        mlp.dashed = true;
        LinePlot {
            title: "MSE per training step".into(),
            x_label: "training step".into(),
            y_label: "MSE (px²)".into(),
            series: vec![BandSeries::from_mean_std("reBASICS, both", &per), mlp],
            y_from_zero: true,
            markers: true,
        }
    }

    #[test]
    fn writes_png_and_svg() {
        let dir = tempfile::tempdir().expect("tempdir");
        let files = plot::line_bands(&mse_plot(), &dir.path().join("mse"), SIZE).expect("plot");
        assert_eq!(files.png, dir.path().join("mse.png"));
        assert_eq!(files.svg, dir.path().join("mse.svg"));
        check_files(&files, SIZE);
        // the legend text is in the SVG
        let svg = std::fs::read_to_string(&files.svg).expect("svg");
        assert!(svg.contains("reBASICS, both"));
    }

    #[test]
    fn nan_and_constant_are_drawn_or_skipped() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = LinePlot {
            series: vec![BandSeries {
                name: "c".into(),
                mean: vec![5.0, f64::NAN, 5.0, 5.0],
                std: vec![f64::NAN, 1.0, f64::INFINITY, 0.0],
                ..Default::default()
            }],
            ..Default::default()
        };
        check_files(&plot::line_bands(&p, &dir.path().join("c"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn empty_or_all_nan_is_no_data() {
        let dir = tempfile::tempdir().expect("tempdir");
        let empty = LinePlot::default();
        assert!(matches!(
            plot::line_bands(&empty, &dir.path().join("e"), SIZE),
            Err(PlotError::NoData { .. })
        ));
        let nan = LinePlot {
            series: vec![BandSeries { mean: vec![f64::NAN; 3], ..Default::default() }],
            ..Default::default()
        };
        assert!(matches!(
            plot::line_bands(&nan, &dir.path().join("n"), SIZE),
            Err(PlotError::NoData { .. })
        ));
        assert!(!dir.path().join("n.png").exists(), "no file for a failed plot");
    }

    #[test]
    fn mismatched_lengths_are_an_error() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = LinePlot {
            series: vec![BandSeries { mean: vec![1.0, 2.0], std: vec![1.0], ..Default::default() }],
            ..Default::default()
        };
        assert!(matches!(
            plot::line_bands(&p, &dir.path().join("m"), SIZE),
            Err(PlotError::Length { found: 1, expected: 2, .. })
        ));
    }

    #[test]
    fn tiny_size_is_an_error() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert!(matches!(
            plot::line_bands(&mse_plot(), &dir.path().join("t"), PlotSize::new(10, 10)),
            Err(PlotError::Size { .. })
        ));
    }
}

mod bars {
    use super::*;

    #[test]
    fn grouped_bars_with_error_bars() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = BarPlot {
            title: "MAFD per joint".into(),
            y_label: "MAFD (% per tick)".into(),
            categories: ["J1", "J2", "J3", "J4"].map(String::from).to_vec(),
            groups: vec![
                BarGroup {
                    name: "MLP only".into(),
                    values: vec![0.5, 0.7, 0.3, 0.9],
                    errors: vec![0.05, f64::NAN, 0.02, 0.1],
                },
                BarGroup {
                    name: "angle path".into(),
                    values: vec![1.5, f64::NAN, 0.6, 1.9],
                    errors: vec![],
                },
            ],
            value_labels: true,
        };
        check_files(&plot::bars(&p, &dir.path().join("mafd"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn constant_zero_and_negative_bars() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = BarPlot {
            categories: vec!["a".into(), "b".into()],
            groups: vec![BarGroup { values: vec![0.0, -3.0], ..Default::default() }],
            ..Default::default()
        };
        check_files(&plot::bars(&p, &dir.path().join("z"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn bad_bars_error_cleanly() {
        let dir = tempfile::tempdir().expect("tempdir");
        let none = BarPlot { categories: vec!["a".into()], ..Default::default() };
        assert!(matches!(
            plot::bars(&none, &dir.path().join("n"), SIZE),
            Err(PlotError::NoData { .. })
        ));
        let short = BarPlot {
            categories: vec!["a".into(), "b".into()],
            groups: vec![BarGroup { values: vec![1.0], ..Default::default() }],
            ..Default::default()
        };
        assert!(matches!(
            plot::bars(&short, &dir.path().join("s"), SIZE),
            Err(PlotError::Length { .. })
        ));
    }
}

mod trajectory {
    use super::*;

    #[test]
    fn loops_against_target_with_error_lines_and_spread() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = circle(120, 320.0, 240.0, 80.0);
        let tracks: Vec<Track> = (0..5)
            .map(|k| Track {
                name: format!("loop {}", k + 1),
                points: circle(120, 325.0 + k as f64, 245.0, 75.0),
                error_lines: k == 0,
            })
            .collect();
        let spread = SpreadCircles {
            name: "mean ± std".into(),
            mean: circle(120, 327.0, 245.0, 75.0),
            radius_px: vec![3.0; 120],
        };
        let p = TrajectoryPlot {
            title: "Five loops".into(),
            target,
            tracks,
            spread: Some(spread),
            markers: true,
        };
        check_files(&plot::trajectory(&p, &dir.path().join("loops"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn y_axis_points_down() {
        // track 0 (blue) at image y ≈ 10, track 1 (orange) at y ≈ 300, both at x = 100 (the
        // middle of the plot): blue must be drawn above orange, as the camera sees it
        let dir = tempfile::tempdir().expect("tempdir");
        let size = PlotSize::new(400, 400);
        let p = TrajectoryPlot {
            tracks: vec![
                Track {
                    points: vec![Pixel::new(99.0, 10.0), Pixel::new(101.0, 10.0)],
                    ..Default::default()
                },
                Track {
                    points: vec![Pixel::new(99.0, 300.0), Pixel::new(101.0, 300.0)],
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let files = plot::trajectory(&p, &dir.path().join("y"), size).expect("plot");
        let (w, h, pixels) = decode_rgb(&std::fs::read(&files.png).expect("png written"));
        let rows_with = |want: [u8; 3]| -> Vec<u32> {
            (0..h).filter(|&y| (0..w).any(|x| pixels[(y * w + x) as usize] == want)).collect()
        };
        let blue = rows_with([31, 119, 180]);
        let orange = rows_with([255, 127, 14]);
        assert!(!blue.is_empty() && !orange.is_empty(), "both tracks drawn");
        assert!(blue.iter().max() < orange.iter().min(), "y = 10 is drawn above y = 300");
    }

    #[test]
    fn single_point_and_nan_points() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = TrajectoryPlot {
            target: vec![Pixel::new(5.0, 5.0)],
            tracks: vec![Track {
                points: vec![Pixel::new(f64::NAN, 1.0), Pixel::new(5.0, 5.0)],
                error_lines: true,
                ..Default::default()
            }],
            ..Default::default()
        };
        check_files(&plot::trajectory(&p, &dir.path().join("one"), SIZE).expect("plot"), SIZE);
        let none = TrajectoryPlot { target: vec![Pixel::new(f64::NAN, 0.0)], ..Default::default() };
        assert!(matches!(
            plot::trajectory(&none, &dir.path().join("none"), SIZE),
            Err(PlotError::NoData { .. })
        ));
    }
}

mod traces {
    use super::*;

    fn sine(n: usize, f: f64, phase: f64) -> Vec<f64> {
        (0..n).map(|t| (t as f64 * f + phase).sin()).collect()
    }

    #[test]
    fn subplots_of_joint_commands() {
        let dir = tempfile::tempdir().expect("tempdir");
        let lanes = (0..4)
            .map(|j| Lane {
                name: format!("J{}", j + 1),
                series: vec![
                    (
                        "MLP only".into(),
                        sine(600, 0.05, j as f64).iter().map(|v| 50.0 + 20.0 * v).collect(),
                    ),
                    (
                        "angle path".into(),
                        sine(600, 0.05, j as f64 + 0.3).iter().map(|v| 50.0 + 30.0 * v).collect(),
                    ),
                ],
            })
            .collect();
        let p = TracesPlot {
            title: "Commanded angles".into(),
            y_label: "%".into(),
            lanes,
            ..Default::default()
        };
        check_files(&plot::traces(&p, &dir.path().join("angles"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn stacked_many_modules_with_constant_and_nan_lanes() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut lanes: Vec<Lane> = (0..30)
            .map(|m| Lane {
                name: format!("module {m}"),
                series: vec![(String::new(), sine(200, 0.1 + 0.01 * m as f64, 0.0))],
            })
            .collect();
        lanes.push(Lane { name: "constant".into(), series: vec![(String::new(), vec![0.5; 200])] });
        lanes.push(Lane { name: "nan".into(), series: vec![(String::new(), vec![f64::NAN; 200])] });
        let p = TracesPlot {
            title: "Reservoir outputs".into(),
            x_step: 1.0 / 30.0,
            x_label: "s".into(),
            lanes,
            layout: TraceLayout::Stacked,
            ..Default::default()
        };
        check_files(&plot::traces(&p, &dir.path().join("stack"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn no_lanes_is_no_data() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert!(matches!(
            plot::traces(&TracesPlot::default(), &dir.path().join("n"), SIZE),
            Err(PlotError::NoData { .. })
        ));
    }
}

mod spectrum {
    use super::*;

    #[test]
    fn bars_split_by_phase_share() {
        let dir = tempfile::tempdir().expect("tempdir");
        let n = 40;
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|f| vec![1.0 + f as f64 % 3.0, 1.0, 2.0, if f == 3 { f64::NAN } else { 0.5 }])
            .collect();
        let mut share = Matrix::from_rows(&rows).expect("equal rows");
        // one bar with no share at all is drawn grey
        share.row_mut(5).fill(0.0);
        let p = SpectrumPlot {
            title: "FFT".into(),
            y_label: "cumulative magnitude".into(),
            frequencies_hz: (0..n).map(|f| f as f64 * 0.05).collect(),
            magnitude: (0..n).map(|f| 100.0 / (1.0 + f as f64)).collect(),
            phase_share: share,
            phase_bins: ["−π…−π/2", "−π/2…0", "0…π/2", "π/2…π"].map(String::from).to_vec(),
        };
        check_files(&plot::spectrum_bars(&p, &dir.path().join("fft"), SIZE).expect("plot"), SIZE);
    }

    #[test]
    fn malformed_matrix_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = SpectrumPlot {
            frequencies_hz: vec![0.1, 0.2],
            magnitude: vec![1.0, 2.0],
            phase_share: Matrix { rows: 2, cols: 3, data: vec![1.0; 4] },
            ..Default::default()
        };
        assert!(matches!(
            plot::spectrum_bars(&p, &dir.path().join("m"), SIZE),
            Err(PlotError::Length { .. })
        ));
        let nan = SpectrumPlot {
            frequencies_hz: vec![0.1],
            magnitude: vec![f64::NAN],
            phase_share: Matrix::zeros(1, 2),
            ..Default::default()
        };
        assert!(matches!(
            plot::spectrum_bars(&nan, &dir.path().join("n"), SIZE),
            Err(PlotError::NoData { .. })
        ));
    }
}

mod document {
    use super::*;

    fn sample(dir: &Path) -> Report {
        let mut r = Report::new("Run <1> & friends");
        r.intro.push(Block::Paragraph("Summary: reBASICS_both beats *ESN*.".into()));
        let files = PlotFiles { png: dir.join("plots/mse.png"), svg: dir.join("plots/mse.svg") };
        let mut t = Table::new("Best MSE", ["condition", "MSE (px²)"]);
        t.push_row(["a|b", "1810.0"]);
        let vs = VsTable::new("Thesis vs this run")
            .row(
                "best MSE, both paths",
                Thesis::Value("1810 px²".into()),
                "1234.5 ± 3.0 (n = 3)",
                "§5.1",
            )
            .row("MSE per step", Thesis::FigureOnly, "see figure", "");
        r.section("Results")
            .paragraph("Line one\n- not a list")
            .table(t)
            .table(vs.to_table())
            .figure(Figure::from_plot(&files, dir, "MSE per step"))
            .list(["x < y", "z"])
            .code("purkinje run --out results/");
        r
    }

    #[test]
    fn writes_markdown_and_html() {
        let dir = tempfile::tempdir().expect("tempdir");
        let files = sample(dir.path()).write(dir.path()).expect("written");
        let md = std::fs::read_to_string(&files.markdown).expect("md");
        let html = std::fs::read_to_string(&files.html).expect("html");

        assert!(md.starts_with("# Run \\<1\\> &amp; friends\n"));
        assert!(md.contains("| a\\|b | 1810.0 |"), "pipe in a cell is escaped");
        assert!(md.contains("| MSE per step | figure only | see figure |  |"));
        assert!(md.contains("![MSE per step](<plots/mse.png>)"));
        assert!(md.contains("reBASICS\\_both beats \\*ESN\\*."));
        assert!(md.contains("\\- not a list"));
        assert!(md.contains("```\npurkinje run --out results/\n```"));

        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("<title>Run &lt;1&gt; &amp; friends</title>"));
        assert!(html.contains("<style>"), "inline CSS");
        assert!(!html.contains("<link"), "self-contained: no external stylesheet");
        assert!(html.contains("<img src=\"plots/mse.png\""), "relative image path");
        assert!(html.contains("<a href=\"plots/mse.svg\">SVG</a>"));
        assert!(html.contains("<td>a|b</td>"));
        assert!(html.contains("<li>x &lt; y</li>"));
        assert!(html.contains("<td>figure only</td>"));
        // no stray temporary files from the atomic write
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    }

    #[test]
    fn ragged_table_is_an_error() {
        let mut r = Report::new("x");
        let mut t = Table::new("bad", ["a", "b"]);
        t.push_row(["only one"]);
        r.section("s").table(t);
        assert!(matches!(
            r.to_markdown(),
            Err(ReportError::RowWidth { row: 0, found: 1, expected: 2, .. })
        ));
        assert!(r.to_html().is_err());
    }

    #[test]
    fn html_never_contains_unescaped_user_text() {
        let evil = "<script>alert('x')</script>";
        let mut r = Report::new(evil);
        r.section(evil).paragraph(evil).list([evil]).code(evil);
        let html = r.to_html().expect("renders");
        assert!(!html.contains("<script>"));
    }
}

mod figures {
    use super::*;
    use purkinje_core::Joints;
    use purkinje_report::figures;
    use purkinje_report::thesis::ConditionCurves;

    fn conds() -> Vec<ConditionCurves> {
        vec![
            ConditionCurves {
                name: "reBASICS, both".into(),
                mse_per_step: vec![vec![2500.0, 1500.0, 1200.0], vec![2500.0, 1400.0]],
            },
            ConditionCurves { name: "ESN, both".into(), mse_per_step: vec![vec![2500.0, 2400.0]] },
        ]
    }

    /// The figure's files exist under dir/plots and its paths are relative to dir.
    fn check_figure(dir: &Path, f: &Figure) {
        assert!(f.image.starts_with("plots/") && f.image.ends_with(".png"), "{}", f.image);
        assert!(dir.join(&f.image).is_file());
        let svg = f.svg.as_deref().expect("svg twin");
        assert!(dir.join(svg).is_file());
        assert!(!f.caption.is_empty());
    }

    #[test]
    fn every_figure_renders_from_plain_data() {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        let target = circle(12, 300.0, 200.0, 50.0);
        let movement: Vec<Pixel> =
            (0..5).flat_map(|k| circle(12, 300.0 + k as f64, 205.0, 48.0)).collect();
        let angles: Vec<Joints> = (0..60)
            .map(|t| Joints([50.0 + (t as f64 / 5.0).sin() * 20.0, 40.0, 60.0, 50.0]))
            .collect();
        let feats = Matrix::from_vec(60, 3, (0..180).map(|i| (i as f64 / 7.0).sin()).collect())
            .expect("60 × 3");
        let figs = [
            figures::mse_per_step(d, &conds(), Some(&[2500.0, 2450.0, 2440.0])).expect("mse"),
            figures::best_rmse(d, &conds()).expect("rmse"),
            figures::trajectory_vs_target(d, "mlp_only", "MLP alone", &movement[..12], &target)
                .expect("trajectory"),
            figures::loops(d, "best_loops", "Best step", &target, &movement, 12).expect("loops"),
            figures::loop_mean_std(d, "loop_mean", "Mean", &target, &movement, 12, true)
                .expect("mean ± std"),
            figures::commanded_angles(d, "angles", "Angles", &[("MLP".into(), angles.clone())])
                .expect("angles"),
            figures::mafd_per_joint(
                d,
                "mafd",
                "MAFD",
                &[("MLP".into(), vec![[0.1, 0.2, 0.3, 0.4]; 3])],
            )
            .expect("mafd"),
            figures::reservoir_outputs(d, "outputs", "reBASICS", &feats, 80).expect("outputs"),
            figures::spectrum_bands(
                d,
                "fft",
                "reBASICS 1",
                &[0.0, 0.1, 0.2, 1.0],
                &[30.0, 5.0, 2.0],
                &[[0.5, 0.5, 0.0, 0.0], [0.25; 4], [0.0; 4]],
            )
            .expect("spectrum"),
        ];
        for f in &figs {
            check_figure(d, f);
        }
        // a report made of them renders
        let mut r = Report::new("figures");
        for f in figs {
            r.section("f").figure(f);
        }
        r.write(d).expect("report");
    }

    #[test]
    fn figure_errors_are_clean() {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        let target = circle(12, 0.0, 0.0, 5.0);
        // 13 points are not whole loops of 12
        assert!(matches!(
            figures::loops(d, "x", "x", &target, &circle(13, 0.0, 0.0, 5.0), 12),
            Err(PlotError::Length { .. })
        ));
        // one loop without the first leaves nothing
        assert!(matches!(
            figures::loop_mean_std(d, "y", "y", &target, &target, 12, true),
            Err(PlotError::Metrics(_))
        ));
        // a condition with no finite MSE has nothing to show
        let nan = [ConditionCurves { name: "n".into(), mse_per_step: vec![vec![f64::NAN]] }];
        assert!(matches!(figures::best_rmse(d, &nan), Err(PlotError::NoData { .. })));
        assert!(matches!(
            figures::spectrum_bands(d, "s", "s", &[0.0, 1.0], &[1.0, 2.0], &[[1.0], [1.0]]),
            Err(PlotError::Length { .. })
        ));
        let bad = Matrix { rows: 3, cols: 2, data: vec![0.0; 5] };
        assert!(matches!(
            figures::reservoir_outputs(d, "z", "z", &bad, 10),
            Err(PlotError::Length { .. })
        ));
    }
}
