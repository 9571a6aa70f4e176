//! The `treadgauge` command line: the subcommands, logging set-up and the commands' I/O. The
//! only home of clap and anyhow; everything below it returns typed errors.

pub mod calibrate;
pub mod camera;
pub mod check_scale;
pub mod info;
pub mod measure;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// On-line RGB-D inspection of cut rubber tread pieces.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// What to do.
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a synthetic recording of an Astra Pro–like camera over a belt, with ground truth.
    Synth(Box<crate::synth::SynthOptions>),
    /// Measure every frame of a recording: a table (or JSON lines), a summary with the errors
    /// against ground truth where the recording has it, optional PLY dumps and a PNG report.
    Measure(Box<crate::cli::measure::MeasureOptions>),
    /// Run the service: acquisition, measurement, piece tracking, Modbus TCP for the PLC.
    Run {
        /// The configuration file (see config/treadgauge.toml).
        #[arg(long)]
        config: PathBuf,
        /// Stop after publishing this many pieces.
        #[arg(long)]
        max_pieces: Option<u64>,
        /// Do not start the replay again at its end; stop when it is measured.
        #[arg(long)]
        no_loop: bool,
    },
    /// Measure gauge blocks of known thickness and derive the depth scale correction.
    CheckScale(Box<crate::cli::check_scale::CheckScaleOptions>),
    /// Teach the empty belt from the configured recording: its plane and a downsampled cloud,
    /// for measurement and the drift watch (`belt_reference` in the configuration).
    TeachBelt {
        /// The configuration file (its [replay] recording and [measure] settings are used).
        #[arg(long)]
        config: PathBuf,
        /// Empty-belt frames to use.
        #[arg(long, default_value_t = 10)]
        frames: u32,
        /// Where to write the reference.
        #[arg(long)]
        out: PathBuf,
    },
    /// Add the paper's noise types to a depth frame, run the statistical filter, and print PSNR
    /// before and after (against the noise-free depth when synth wrote it).
    EvalDenoise(Box<crate::eval::denoise::EvalDenoiseOptions>),
    /// Calibrate one camera or a depth/colour pair from checkerboard images, with the paper's
    /// corner retention; writes the calibration file `measure --calibration` and `run` read.
    Calibrate(Box<crate::cli::calibrate::CalibrateOptions>),
    /// List the OpenNI2 devices (URI, vendor, name, USB ids, depth modes).
    Devices(crate::cli::camera::DevicesOptions),
    /// Record frames from an OpenNI2 device, `Dummy` or an `.oni` file into a recording.
    Record(Box<crate::cli::camera::RecordOptions>),
    /// What the camera covers at a mounting distance (paper Eq. 11), one pixel's size on the
    /// belt and the depth step there.
    Fov(crate::calib::fov::FovOptions),
    /// Check a configuration file (and the recipe and recording it names) without running.
    CheckConfig {
        /// The configuration file.
        config: PathBuf,
    },
    /// Summarise a recording (device, camera model, frames, depth statistics, truth) and check
    /// every frame of it.
    Info {
        /// The recording directory.
        recording: PathBuf,
    },
}

/// Parses the command line and runs the subcommand; the binary's whole `main`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("treadgauge: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn filter_for(log: &crate::config::LogConfig) -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&log.level))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"))
}

fn init_logging(log: &crate::config::LogConfig) {
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter_for(log))
        .with_writer(std::io::stderr);
    match log.format {
        crate::config::LogFormat::Json => builder.json().init(),
        crate::config::LogFormat::Text => builder.init(),
        crate::config::LogFormat::Journald => {
            use tracing_subscriber::layer::SubscriberExt as _;
            use tracing_subscriber::util::SubscriberInitExt as _;
            match tracing_journald::layer() {
                Ok(journald) => tracing_subscriber::registry()
                    .with(filter_for(log))
                    .with(journald)
                    .init(),
                Err(err) => {
                    builder.init();
                    tracing::warn!(error = %err, "journald is not reachable; logging to stderr");
                }
            }
        }
    }
}

/// Starts the daemon, tells systemd it is ready once every task runs, and stops it on SIGTERM,
/// SIGINT or after `--max-pieces`.
async fn serve(
    loaded: crate::config::LoadedConfig,
    options: crate::daemon::RunOptions,
) -> anyhow::Result<()> {
    let daemon = crate::daemon::Daemon::start(&loaded, options).await?;
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
    let mut stop = daemon.stop_requested();
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    tokio::select! {
        _ = term.recv() => tracing::info!("SIGTERM: finishing the piece in flight"),
        _ = tokio::signal::ctrl_c() => tracing::info!("interrupted: finishing the piece in flight"),
        _ = stop.wait_for(|s| *s) => {}
    }
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
    daemon.shutdown().await;
    Ok(())
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Synth(options) => {
            let summary = crate::synth::generate(&options)?;
            println!("{summary}");
        }
        Command::Measure(options) => {
            let stdout = std::io::stdout();
            crate::cli::measure::run(&options, &mut stdout.lock())?;
        }
        Command::Run {
            config,
            max_pieces,
            no_loop,
        } => {
            let loaded = crate::config::load_daemon_config(&config)?;
            init_logging(&loaded.config.log);
            let options = crate::daemon::RunOptions {
                max_pieces,
                no_loop,
            };
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()?;
            runtime.block_on(serve(loaded, options))?;
        }
        Command::TeachBelt {
            config,
            frames,
            out,
        } => {
            let loaded = crate::config::load_daemon_config(&config)?;
            let Some(recording) = loaded.recording() else {
                anyhow::bail!(
                    "teach-belt reads a [replay] recording; record the empty belt first \
                     (treadgauge record --device URI --frames 30 DIR) and point [replay] at it"
                );
            };
            let reference = crate::belt::teach(recording, &loaded.config.measure, frames)?;
            crate::belt::write_reference(&out, &reference)?;
            let [a, b, c, d] = reference.plane;
            println!(
                "taught from {} empty-belt frames: plane {a:.5} x + {b:.5} y + {c:.5} z + {d:.2} = 0 ({} points) -> {}",
                reference.frames,
                reference.cloud.len(),
                out.display()
            );
        }
        Command::EvalDenoise(options) => {
            crate::eval::denoise::run(&options)?;
        }
        Command::Calibrate(options) => {
            let stdout = std::io::stdout();
            crate::cli::calibrate::run(&options, &mut stdout.lock())?;
        }
        Command::Devices(options) => {
            let (reports, text) = crate::cli::camera::devices(&options)?;
            if options.json {
                for report in &reports {
                    println!("{}", serde_json::to_string(report)?);
                }
            } else {
                print!("{text}");
            }
        }
        Command::Record(options) => {
            let (_, summary) = crate::cli::camera::record(&options)?;
            println!("{summary}");
        }
        Command::Fov(options) => {
            println!("{}", crate::calib::fov::coverage(&options));
        }
        Command::CheckScale(options) => {
            crate::cli::check_scale::run(&options)?;
        }
        Command::CheckConfig { config } => {
            let loaded = crate::config::load_daemon_config(&config)?;
            crate::measure::Measurer::new(&loaded.intrinsics, loaded.config.measure.clone())?;
            let source = match &loaded.source {
                crate::config::Source::Replay(replay) => {
                    format!("replay {}", replay.recording.display())
                }
                crate::config::Source::Camera(camera) => {
                    let openni = crate::camera::openni::OpenNi::load(&camera.library, camera.abi)?;
                    format!(
                        "camera `{}` via {} ({} devices connected)",
                        camera.uri,
                        openni.library(),
                        openni.devices()?.len()
                    )
                }
            };
            println!(
                "{}: ok ({source}, recipe {} \"{}\", Modbus on {})",
                config.display(),
                loaded.recipe.id,
                loaded.recipe.name,
                loaded.config.plc.bind
            );
        }
        Command::Info { recording } => {
            print!("{}", crate::cli::info::inspect(&recording)?);
        }
    }
    Ok(())
}
