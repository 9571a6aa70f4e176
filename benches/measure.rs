//! Time per frame of the measuring pipeline at 640×480 and 1280×1024, single-threaded: the
//! whole pipeline with criterion (throughput in pixels), a per-stage breakdown from the
//! pipeline's own stopwatch, and the heaviest algorithms alone.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Vector2, Vector3};
use treadgauge::camera::Mode;
use treadgauge::frame::DepthFrame;
use treadgauge::measure::deproject::DisparityModel;
use treadgauge::measure::{MeasureConfig, Measurer, StageTimes, ransac, rect, sor};
use treadgauge::synth::{self, SensorKind, SynthOptions};

struct Case {
    name: &'static str,
    opts: SynthOptions,
    depth: DepthFrame,
}

fn case(name: &'static str, opts: SynthOptions) -> Case {
    let (layout, debris) = opts.layout().expect("layout");
    let (_, _, depth) = synth::render_frame(&opts, &layout, &debris, 0).expect("render");
    Case { name, opts, depth }
}

fn cases() -> Vec<Case> {
    let big = SynthOptions {
        yaw_deg: 7.0,
        ..SynthOptions::default()
    };
    let aliquot = SynthOptions {
        length_mm: 150.17,
        width_mm: 37.0,
        ..big.clone()
    };
    let sxga = |opts: &SynthOptions| SynthOptions {
        mode: Mode::Sxga,
        ..opts.clone()
    };
    // The physics-based sensor (block matching a dot pattern), nearer an independent
    // simulator's frames than the rule-based one.
    let speckle = SynthOptions {
        sensor_kind: SensorKind::Speckle,
        ..big.clone()
    };
    vec![
        case("640x480 aliquot", aliquot.clone()),
        case("640x480 big", big.clone()),
        case("640x480 speckle", speckle.clone()),
        case("1280x1024 aliquot", sxga(&aliquot)),
        case("1280x1024 big", sxga(&big)),
        case("1280x1024 speckle", sxga(&speckle)),
    ]
}

fn measurer(c: &Case) -> Measurer {
    let config = MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: 75.0,
            subpixel_steps: 8,
            projector: Default::default(),
        }),
        ..MeasureConfig::default()
    };
    Measurer::new(&c.opts.mode.intrinsics(c.opts.hfov_deg), config).expect("config")
}

/// Runs behind each stage-table row: the median of this many frames.
const STAGE_RUNS: usize = 51;

/// Median stage times over many runs, printed as a table: the median, unlike the mean, stays
/// put while other work shares the cores.
fn stage_breakdown(cases: &[Case]) {
    println!("\nper-stage time per frame (µs, median of {STAGE_RUNS} runs, single thread)");
    println!(
        "{:<18} {:>9} {:>6} {:>8} {:>6} {:>6} {:>6} {:>7}",
        "case", "deproject", "belt", "segment", "top", "sor", "edges", "total"
    );
    for c in cases {
        let mut m = measurer(c);
        let runs: Vec<StageTimes> = (0..STAGE_RUNS).map(|_| m.measure(&c.depth).times).collect();
        let median = |stage: fn(&StageTimes) -> u64| {
            let mut us: Vec<u64> = runs.iter().map(stage).collect();
            us.sort_unstable();
            us[us.len() / 2]
        };
        println!(
            "{:<18} {:>9} {:>6} {:>8} {:>6} {:>6} {:>6} {:>7}",
            c.name,
            median(|t| t.deproject_us),
            median(|t| t.belt_us),
            median(|t| t.segment_us),
            median(|t| t.top_us),
            median(|t| t.sor_us),
            median(|t| t.edges_us),
            median(|t| t.total_us)
        );
    }
    println!();
}

fn pipeline(crit: &mut Criterion) {
    let cases = cases();
    stage_breakdown(&cases);
    let mut group = crit.benchmark_group("pipeline");
    group
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for c in &cases {
        let mut m = measurer(c);
        group.throughput(Throughput::Elements(c.depth.data().len() as u64));
        group.bench_function(BenchmarkId::from_parameter(c.name), |b| {
            b.iter(|| black_box(m.measure(black_box(&c.depth))))
        });
    }
    group.finish();
}

fn algorithms(crit: &mut Criterion) {
    let c = case(
        "640x480 big",
        SynthOptions {
            yaw_deg: 7.0,
            ..SynthOptions::default()
        },
    );
    let (_, detail) = measurer(&c).measure_detailed(&c.depth);
    let top = detail.top.clone();
    let mut group = crit.benchmark_group("algorithms");
    group
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    group.throughput(Throughput::Elements(top.len() as u64));
    group.bench_function("sor k-d tree, top of 640x480 big piece", |b| {
        b.iter(|| black_box(sor::remove_outliers_kdtree(black_box(&top), 15, 1.5)))
    });
    let belt: Vec<Vector3<f64>> = detail.belt.iter().step_by(14).copied().collect();
    group.throughput(Throughput::Elements(belt.len() as u64));
    group.bench_function("ransac belt, 20k points", |b| {
        b.iter(|| {
            black_box(ransac::fit_plane(
                black_box(&belt),
                &ransac::RansacParams {
                    threshold: 2.8,
                    ..Default::default()
                },
            ))
        })
    });
    let flat: Vec<Vector2<f64>> = top.iter().map(|p| Vector2::new(p.x, p.y)).collect();
    group.throughput(Throughput::Elements(flat.len() as u64));
    group.bench_function("min-area rectangle, top points", |b| {
        b.iter(|| black_box(rect::min_area_rect(black_box(&flat))))
    });
    group.finish();
}

/// The grid outlier search alone on each case's top points, its buffers reused as in the
/// pipeline (steady state: no allocation).
fn sor_grid(crit: &mut Criterion) {
    let mut group = crit.benchmark_group("sor grid");
    group
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for c in &cases() {
        let intrinsics = c.opts.mode.intrinsics(c.opts.hfov_deg);
        let (_, detail) = measurer(c).measure_detailed(&c.depth);
        let rays = treadgauge::measure::deproject::RayTable::new(&intrinsics);
        let (pixels, slopes): (Vec<(u32, u32)>, Vec<f64>) = detail
            .top
            .iter()
            .map(|p| {
                let (u, v) = rays.project(p).expect("in front");
                (
                    (u.round() as u32, v.round() as u32),
                    (p.x / p.z).hypot(p.y / p.z),
                )
            })
            .unzip();
        let params = sor::GridParams {
            ray_spacing: sor::min_ray_spacing(&rays, treadgauge::measure::SOR_GRID_RADIUS),
            radius: treadgauge::measure::SOR_GRID_RADIUS,
            neighbours: 15,
            ratio: 1.5,
        };
        let mut search = sor::GridSearch::default();
        group.throughput(Throughput::Elements(detail.top.len() as u64));
        group.bench_function(BenchmarkId::from_parameter(c.name), |b| {
            b.iter(|| {
                black_box(
                    search
                        .run(black_box(&detail.top), &pixels, &slopes, &params)
                        .threshold,
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, pipeline, algorithms, sor_grid);
criterion_main!(benches);
