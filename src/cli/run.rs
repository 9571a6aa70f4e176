//! `treadgauge run`: the service. Loads the configuration, sets up logging, starts the daemon
//! on a tokio runtime and stops it on a signal or after `--max-pieces`.

use std::path::PathBuf;

use crate::config::LoadedConfig;
use crate::daemon::{Daemon, RunOptions};

/// Options of `treadgauge run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The configuration file (see config/treadgauge.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// Stop after publishing this many pieces.
    #[arg(long)]
    pub max_pieces: Option<u64>,
    /// Do not start the replay again at its end; stop when it is measured.
    #[arg(long)]
    pub no_loop: bool,
}

/// Runs the service until it is told to stop.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let loaded = crate::config::load_daemon_config(&args.config)?;
    crate::cli::logging::init(&loaded.config.log);
    let options = RunOptions {
        max_pieces: args.max_pieces,
        no_loop: args.no_loop,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(serve(loaded, options))
}

/// Starts the daemon, tells systemd it is ready once every task runs, and stops it on SIGTERM,
/// SIGINT or after `--max-pieces`.
async fn serve(loaded: LoadedConfig, options: RunOptions) -> anyhow::Result<()> {
    let daemon = Daemon::start(&loaded, options).await?;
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
