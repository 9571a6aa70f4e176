//! How long the speckle sensor takes to render one frame (IR image, block matching, depth) of
//! the default scene, at 640×480 and 1280×1024; the pattern and reference are made once.

use criterion::{Criterion, criterion_group, criterion_main};
use treadgauge::camera::Mode;
use treadgauge::synth::{FrameRenderer, SensorKind, SynthOptions};

fn speckle_frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("synth_speckle_frame");
    group.sample_size(10);
    for (name, mode) in [("640x480", Mode::Vga), ("1280x1024", Mode::Sxga)] {
        let options = SynthOptions {
            mode,
            sensor_kind: SensorKind::Speckle,
            no_color: true,
            ..SynthOptions::default()
        };
        let (layout, debris) = options.layout().expect("the default scene lays out");
        let renderer = FrameRenderer::new(&options);
        group.bench_function(name, |b| {
            b.iter(|| renderer.render(&layout, &debris, 0).expect("renders"));
        });
    }
    group.finish();
}

criterion_group!(benches, speckle_frame);
criterion_main!(benches);
