//! `treadgauge eval-denoise`: runs the denoising experiment of [`crate::eval::denoise`] on one
//! frame of a recording and prints its PSNR table.

use std::path::PathBuf;

use crate::eval::denoise::{EvalDenoiseOptions, evaluate};
use crate::eval::psnr::quality_band;

/// Options of `treadgauge eval-denoise`.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalDenoiseArgs {
    /// The recording.
    pub recording: PathBuf,
    /// The frame to use.
    #[arg(long, default_value_t = 0)]
    pub frame: u64,
    /// Seed of the added noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Scores the filter and prints the table.
pub fn run(args: EvalDenoiseArgs) -> anyhow::Result<()> {
    let options = EvalDenoiseOptions {
        recording: args.recording,
        frame: args.frame,
        seed: args.seed,
    };
    let report = evaluate(&options)?;
    println!(
        "eval-denoise {} frame {} (reference: {}; MAX = 65535)",
        options.recording.display(),
        options.frame,
        if report.against_truth {
            "the noise-free depth"
        } else {
            "the recorded depth"
        }
    );
    println!(
        "{:<24} {:>20} {:>22}",
        "noise", "PSNR noisy", "PSNR filtered"
    );
    for r in &report.rows {
        let line = format!(
            "{:<24} {:>8.2} dB {:<10} {:>8.2} dB {:<10}",
            r.label,
            r.before_db,
            quality_band(r.before_db),
            r.after_db,
            quality_band(r.after_db)
        );
        println!("{}", line.trim_end());
    }
    Ok(())
}
