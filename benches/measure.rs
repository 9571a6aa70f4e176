//! Time per frame of the measuring pipeline at 640×480 and 1280×1024, single-threaded: the
//! whole pipeline with criterion (throughput in pixels), a per-stage breakdown from the
//! pipeline's own stopwatch, and the heaviest algorithms alone.
//!
//! Two environment variables compare it with Open3D on the same frames (docs/performance.md,
//! "Against Open3D"): `TREADGAUGE_BENCH_FRAMES=DIR` writes each case's frame as a recording under `DIR`
//! for `benches/open3d_paper_pipeline.py` to read, and `TREADGAUGE_OPEN3D_US` (what that script
//! prints) adds Open3D's time and the ratio to the per-stage table. Without them the bench does
//! exactly what it does otherwise.

// Not `benches/open3d.rs`: cargo would take that for a bench of its own.
#[path = "measure/open3d.rs"]
mod open3d;

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Vector2, Vector3};
use treadgauge::camera::Mode;
use treadgauge::frame::DepthFrame;
use treadgauge::measure::deproject::DisparityModel;
use treadgauge::measure::{MeasureConfig, Measurer, StageTimes, ransac, rect, sor};
use treadgauge::recording::Recording;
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

/// The variable naming the directory the cases' frames are written to.
const FRAMES_VAR: &str = "TREADGAUGE_BENCH_FRAMES";

/// Writes each case's frame as a one-frame recording `DIR/<case, spaces as dashes>` with the
/// synthesiser's truth, through the same renderer the case came from, and checks by reading
/// it back that the recording holds exactly the bench's depth counts and camera model: what
/// Open3D is timed on is what this bench measures.
fn write_frames(cases: &[Case], dir: &Path) {
    for c in cases {
        let out = dir.join(c.name.replace(' ', "-"));
        let opts = SynthOptions {
            out: out.clone(),
            frames: Some(1),
            no_color: true,
            force: true,
            ..c.opts.clone()
        };
        let fail = |e: &dyn std::fmt::Display| -> ! {
            panic!("{FRAMES_VAR}: recording {}: {e}", out.display())
        };
        synth::generate(&opts).unwrap_or_else(|e| fail(&e));
        let recording = Recording::open(&out).unwrap_or_else(|e| fail(&e));
        let frame = match recording.frames().unwrap_or_else(|e| fail(&e)).next() {
            Some(Ok(frame)) => frame,
            Some(Err(e)) => fail(&e),
            None => fail(&"no frame written"),
        };
        assert_eq!(
            (frame.depth.data(), frame.depth.unit_mm()),
            (c.depth.data(), c.depth.unit_mm()),
            "{FRAMES_VAR}: the recorded depth of {} differs from the bench's",
            c.name
        );
        assert_eq!(
            recording.intrinsics(),
            c.opts.mode.intrinsics(c.opts.hfov_deg),
            "{FRAMES_VAR}: the recorded camera of {} differs from the bench's",
            c.name
        );
    }
    println!(
        "{FRAMES_VAR}: wrote {} recordings under {}",
        cases.len(),
        dir.display()
    );
}

/// The Open3D figures from [`open3d::OPEN3D_VAR`], if set; unreadable entries and entries
/// naming no case are reported on stderr and left out.
fn open3d_figures(cases: &[Case]) -> Vec<open3d::Open3dFigure> {
    let Ok(value) = std::env::var(open3d::OPEN3D_VAR) else {
        return Vec::new();
    };
    let (figures, problems) = open3d::parse(&value);
    for problem in problems {
        eprintln!("{problem}");
    }
    let known: Vec<String> = cases.iter().map(|c| open3d::case_key(c.name)).collect();
    for f in figures.iter().filter(|f| !known.contains(&f.case)) {
        eprintln!(
            "{}: ignoring {:?}: no such case (cases: {})",
            open3d::OPEN3D_VAR,
            f.case,
            known.join(", ")
        );
    }
    figures
}

/// Median stage times over many runs, printed as a table: the median, unlike the mean, stays
/// put while other work shares the cores. With Open3D figures, two more columns: Open3D's time
/// per frame and how many times treadgauge's total fits in it.
fn stage_breakdown(cases: &[Case], open3d: &[open3d::Open3dFigure]) {
    println!("\nper-stage time per frame (µs, median of {STAGE_RUNS} runs, single thread)");
    let extra = if open3d.is_empty() {
        String::new()
    } else {
        format!(" {:>8} {:>6}", "open3d", "ratio")
    };
    println!(
        "{:<18} {:>9} {:>6} {:>8} {:>6} {:>6} {:>6} {:>7}{extra}",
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
        let total = median(|t| t.total_us);
        let extra = match open3d::figure_for(open3d, c.name) {
            _ if open3d.is_empty() => String::new(),
            Some(us) => format!(" {us:>8.0} {:>5.1}×", us / total.max(1) as f64),
            None => format!(" {:>8} {:>6}", "-", "-"),
        };
        println!(
            "{:<18} {:>9} {:>6} {:>8} {:>6} {:>6} {:>6} {:>7}{extra}",
            c.name,
            median(|t| t.deproject_us),
            median(|t| t.belt_us),
            median(|t| t.segment_us),
            median(|t| t.top_us),
            median(|t| t.sor_us),
            median(|t| t.edges_us),
            total
        );
    }
    if !open3d.is_empty() {
        println!(
            "open3d: the paper's pipeline in Open3D on the same frames, as given in {} \
             (benches/open3d_paper_pipeline.py); ratio = open3d / total",
            open3d::OPEN3D_VAR
        );
    }
    println!();
}

fn pipeline(crit: &mut Criterion) {
    let cases = cases();
    if let Some(dir) = std::env::var_os(FRAMES_VAR) {
        write_frames(&cases, Path::new(&dir));
    }
    stage_breakdown(&cases, &open3d_figures(&cases));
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
        group.bench_function(BenchmarkId::new("decision", c.name), |b| {
            b.iter(|| {
                black_box(
                    search
                        .keep(black_box(&detail.top), &pixels, &slopes, &params)
                        .len(),
                )
            })
        });
        group.bench_function(BenchmarkId::new("exact means", c.name), |b| {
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

/// The profiled-piece stage alone (issue #28) on a passenger tread at 640×480, 700 mm, after
/// the pipeline found its belt, and the pipeline plus the stage: a profiled piece's frame.
fn profile_stage(crit: &mut Criterion) {
    use treadgauge::eval::profile_accuracy::nominal_of;
    use treadgauge::measure::profile::{ProfileParams, measure_profile};
    use treadgauge::synth::profiled::TreadProfile;
    let tread = TreadProfile::passenger();
    let c = case(
        "640x480 passenger tread",
        SynthOptions {
            length_mm: 380.0,
            yaw_deg: 2.0,
            ..SynthOptions::default()
        }
        .with_tread(tread.clone()),
    );
    let nominal = nominal_of(&tread);
    let params = ProfileParams::default();
    let mut m = measurer(&c);
    let found = m.measure(&c.depth);
    let mut group = crit.benchmark_group("profile");
    group
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    group.bench_function("stage, 640x480 passenger tread", |b| {
        let input = m.profile_input(&c.depth, &found).expect("a belt");
        b.iter(|| black_box(measure_profile(black_box(&input), &nominal, &params)))
    });
    group.bench_function("pipeline + stage, 640x480 passenger tread", |b| {
        b.iter(|| {
            let found = m.measure(black_box(&c.depth));
            let input = m.profile_input(&c.depth, &found).expect("a belt");
            black_box(measure_profile(&input, &nominal, &params)).is_ok()
        })
    });
    group.finish();
}

criterion_group!(benches, pipeline, algorithms, sor_grid, profile_stage);
criterion_main!(benches);
