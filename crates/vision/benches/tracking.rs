//! Tracking one 640 × 480 frame, by stage, against an imageproc-based pipeline.
//!
//! `cargo bench -p purkinje-vision --bench tracking --features imageproc-baseline`. The
//! baseline (`imageproc_pipeline`) runs the same steps with imageproc's float separable filter (the same 11-tap kernel), its
//! `erode`/`dilate` (L∞ norm, k = 2 = two 3 × 3 passes) and `connected_components`; the HSV
//! filter and the enclosing circle are shared.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use image::{GrayImage, Luma, RgbImage};
use imageproc::distance_transform::Norm;
use imageproc::region_labelling::{Connectivity, connected_components};
use purkinje_core::Pixel;
use purkinje_core::seed::rng;
use purkinje_vision::RgbImage as Frame;
use purkinje_vision::blur::{BlurScratch, GaussianKernel, blur_rgb};
use purkinje_vision::hsv::HsvRange;
use purkinje_vision::{BallView, Scene, SceneConfig, TrackerConfig, min_enclosing_circle};

/// The frame, and the same pixels as an `image` buffer for the baseline.
fn frame() -> (Frame, RgbImage) {
    let scene = Scene::new(SceneConfig::default(), 1).expect("default scene");
    let view = BallView { pixel: Pixel::new(350.2, 210.7), radius_px: 23.0, depth_mm: 1500.0 };
    let ours = scene.render(Some(&view), &mut rng(2)).rgb;
    let theirs =
        RgbImage::from_raw(ours.width(), ours.height(), ours.as_raw().to_vec()).expect("same size");
    (ours, theirs)
}

/// The same tracker built from imageproc's parts.
fn imageproc_pipeline(img: &RgbImage, kernel: &[f32], range: &HsvRange) -> Option<(Pixel, f64)> {
    let blurred: RgbImage = imageproc::filter::separable_filter_equal(img, kernel);
    let (w, h) = blurred.dimensions();
    let mut mask = GrayImage::new(w, h);
    for (m, p) in mask.pixels_mut().zip(blurred.pixels()) {
        *m = Luma([if range.contains_rgb(p.0) { 255 } else { 0 }]);
    }
    let opened = imageproc::morphology::dilate(
        &imageproc::morphology::erode(&mask, Norm::LInf, 2),
        Norm::LInf,
        2,
    );
    let labels = connected_components(&opened, Connectivity::Eight, Luma([0u8]));
    let mut counts = std::collections::HashMap::<u32, usize>::new();
    for l in labels.pixels() {
        if l.0[0] != 0 {
            *counts.entry(l.0[0]).or_default() += 1;
        }
    }
    let (&best, _) = counts.iter().max_by_key(|(_, c)| **c)?;
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < i64::from(w)
            && y < i64::from(h)
            && labels.get_pixel(x as u32, y as u32).0[0] == best
    };
    let mut points = Vec::new();
    for (x, y, l) in labels.enumerate_pixels() {
        let (xi, yi) = (i64::from(x), i64::from(y));
        if l.0[0] == best
            && !(inside(xi - 1, yi)
                && inside(xi + 1, yi)
                && inside(xi, yi - 1)
                && inside(xi, yi + 1))
        {
            points.push(Pixel::new(f64::from(x), f64::from(y)));
        }
    }
    min_enclosing_circle(&points).map(|c| (c.centre, c.radius + 0.5))
}

fn benches(c: &mut Criterion) {
    let (img, theirs_img) = frame();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut tracker = TrackerConfig::default().build().expect("default tracker");
    let ours = tracker.track(&img).expect("ball seen");
    let kernel = GaussianKernel::new(11, 2.0).expect("kernel");
    let kernel_f32 = kernel.to_f32();
    let range = HsvRange::default();
    let theirs =
        imageproc_pipeline(&theirs_img, &kernel_f32, &range).expect("ball seen by the baseline");
    assert!(ours.centre.distance(&theirs.0) < 1.0, "pipelines disagree: {ours:?} vs {theirs:?}");

    let mut g = c.benchmark_group("track_640x480");
    g.bench_function("purkinje", |b| b.iter(|| tracker.track(black_box(&img))));
    g.bench_function("imageproc_pipeline", |b| {
        b.iter(|| imageproc_pipeline(black_box(&theirs_img), &kernel_f32, &range))
    });
    g.finish();

    let mut g = c.benchmark_group("blur_11x11_sigma2");
    let mut dst = vec![0u8; w * h * 3];
    let mut scratch = BlurScratch::default();
    g.bench_function("purkinje_fixed_point", |b| {
        b.iter(|| blur_rgb(black_box(img.as_raw()), &mut dst, w, h, &kernel, &mut scratch))
    });
    g.bench_function("imageproc_separable_f32", |b| {
        b.iter(|| {
            imageproc::filter::separable_filter_equal::<_, f32>(black_box(&theirs_img), &kernel_f32)
        })
    });
    g.bench_function("imageproc_gaussian_blur_f32", |b| {
        b.iter(|| imageproc::filter::gaussian_blur_f32(black_box(&theirs_img), 2.0))
    });
    g.finish();

    let mut g = c.benchmark_group("stages_640x480");
    blur_rgb(img.as_raw(), &mut dst, w, h, &kernel, &mut scratch);
    let mut mask = vec![0u8; w * h];
    g.bench_function("hsv_in_range", |b| b.iter(|| range.mask_rgb(black_box(&dst), &mut mask)));
    range.mask_rgb(&dst, &mut mask);
    let mut tmp = Vec::new();
    g.bench_function("opening_2x2", |b| {
        b.iter(|| {
            let mut m = mask.clone();
            purkinje_vision::morph::erode3x3(&mut m, &mut tmp, w, h, 2);
            purkinje_vision::morph::dilate3x3(&mut m, &mut tmp, w, h, 2);
            m
        })
    });
    let mut cs = purkinje_vision::components::ComponentScratch::default();
    g.bench_function("largest_component", |b| {
        b.iter(|| purkinje_vision::components::largest_component(black_box(&mask), w, h, &mut cs))
    });
    let scene = Scene::new(SceneConfig::default(), 1).expect("default scene");
    let view = BallView { pixel: Pixel::new(350.2, 210.7), radius_px: 23.0, depth_mm: 1500.0 };
    let mut r = rng(3);
    g.bench_function("render_synthetic_frame", |b| b.iter(|| scene.render(Some(&view), &mut r)));
    g.finish();
}

criterion_group! {
    name = tracking;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).sample_size(30).warm_up_time(Duration::from_secs(1));
    targets = benches
}
criterion_main!(tracking);
