//! eval-denoise on a synthetic frame with its noise-free depth: the statistical filter raises
//! PSNR for the sensor's own noise and for additive noise.

mod support;

use treadgauge::eval::denoise::{EvalDenoiseOptions, evaluate};
use treadgauge::synth::{self, SynthOptions};

#[test]
fn the_filter_raises_psnr_against_the_noise_free_depth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = support::depth_only(SynthOptions {
        yaw_deg: 8.0,
        frames: Some(1),
        true_depth: true,
        ..support::aliquot()
    });
    let (out, _) = support::write_recording(dir.path(), "frame", scene);
    let rec = treadgauge::recording::Recording::open(&out).expect("open");
    assert!(
        rec.column(synth::TRUE_DEPTH_COLUMN).is_some(),
        "synth --true-depth names the noise-free depth"
    );
    let rows = evaluate(&EvalDenoiseOptions {
        recording: out,
        frame: 0,
        seed: 1,
    })
    .expect("eval")
    .rows;
    let row = |label: &str| {
        rows.iter()
            .find(|r| r.label.starts_with(label))
            .unwrap_or_else(|| panic!("{label}"))
    };
    for label in ["the sensor's own noise", "Gaussian", "binomial", "line"] {
        let r = row(label);
        assert!(
            r.after_db > r.before_db,
            "{label}: {} → {} dB",
            r.before_db,
            r.after_db
        );
    }
    // Half the pixels replaced by salt and pepper form a cloud of their own: the filter cannot
    // tell them from the surface, as the table says.
    assert!(row("impulse").after_db < 20.0);
}
