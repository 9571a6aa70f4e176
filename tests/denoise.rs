//! eval-denoise on a synthetic frame with its noise-free depth: the statistical filter raises
//! PSNR for the sensor's own noise and for additive noise.

use treadgauge::eval::denoise::{EvalDenoiseOptions, run};
use treadgauge::synth::{self, SynthOptions};

#[test]
fn the_filter_raises_psnr_against_the_noise_free_depth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("frame");
    let opts = SynthOptions::parse_from("unused --length-mm 150.17 --width-mm 37 --yaw-deg 8 --frames 1 --no-color --true-depth --compression fast".split_whitespace()).expect("options");
    synth::generate(&SynthOptions {
        out: out.clone(),
        ..opts
    })
    .expect("generate");
    let rec = treadgauge::recording::Recording::open(&out).expect("open");
    assert!(
        rec.column(synth::TRUE_DEPTH_COLUMN).is_some(),
        "synth --true-depth names the noise-free depth"
    );
    let rows = run(&EvalDenoiseOptions {
        recording: out,
        frame: 0,
        seed: 1,
    })
    .expect("eval");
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
