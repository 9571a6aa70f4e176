//! `treadgauge teach-belt`: teaches the empty belt from the configured recording and writes the
//! reference that `belt_reference` names.

use std::path::PathBuf;

/// Options of `treadgauge teach-belt`.
#[derive(Debug, Clone, clap::Args)]
pub struct TeachBeltArgs {
    /// The configuration file (its [replay] recording and [measure] settings are used).
    #[arg(long)]
    pub config: PathBuf,
    /// Empty-belt frames to use.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), default_value_t = 10)]
    pub frames: u32,
    /// Where to write the reference.
    #[arg(long)]
    pub out: PathBuf,
}

/// Teaches the belt, writes the reference and prints its plane.
pub fn run(args: &TeachBeltArgs) -> anyhow::Result<()> {
    let config = crate::config::DaemonConfig::load(&args.config)?;
    let Some(recording) = config.source.recording() else {
        anyhow::bail!(
            "teach-belt reads a [replay] recording; record the empty belt first \
             (treadgauge record --device URI --frames 30 DIR) and point [replay] at it"
        );
    };
    let reference = crate::belt::teach(recording, &config.measure.settings, args.frames)?;
    crate::belt::write_reference(&args.out, &reference)?;
    let [a, b, c, d] = reference.plane;
    println!(
        "taught from {} empty-belt frames: plane {a:.5} x + {b:.5} y + {c:.5} z + {d:.2} = 0 ({} points) -> {}",
        reference.frames,
        reference.cloud.len(),
        args.out.display()
    );
    Ok(())
}
