//! `treadgauge run`: the service. Loads the configuration, sets up logging, starts the daemon
//! on a tokio runtime and stops it, with the drain, on SIGTERM, SIGINT, SIGHUP, at the end of a
//! recording that does not loop, after `--max-pieces`, or when a task fails (then non-zero).
//!
//! SIGHUP is a clean stop, like SIGTERM: the daemon holds no state that a reload could change
//! safely while a piece is in flight, so the configuration is re-read by starting again
//! (`systemctl restart treadgauge`).

use std::path::PathBuf;

use crate::config::LoadedConfig;
use crate::daemon::{Daemon, InjectedFault, RunOptions, StopReason};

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
    /// For tests only: inject a fault into the worker (worker-panic-after=N,
    /// worker-stall-after=N).
    #[arg(long, hide = true)]
    pub inject_fault: Option<InjectedFault>,
}

/// Runs the service until it is told to stop or stops by itself; a failed task is an error.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let loaded = crate::config::load_daemon_config(&args.config)?;
    crate::cli::logging::init(&loaded.config.log);
    let options = RunOptions {
        max_pieces: args.max_pieces,
        no_loop: args.no_loop,
        inject_fault: args.inject_fault,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let outcome = runtime.block_on(serve(loaded, options));
    // A worker stuck for good must not keep the process alive.
    runtime.shutdown_background();
    outcome
}

/// Starts the daemon, tells systemd it is ready once every task runs, waits for a reason to
/// stop, and stops with the drain.
async fn serve(loaded: LoadedConfig, options: RunOptions) -> anyhow::Result<()> {
    let daemon = Daemon::start(&loaded, options).await?;
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
    let why = wait_for_stop(&daemon).await?;
    tracing::info!("{why}");
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
    let outcome = daemon.stop().await;
    match outcome.failure() {
        Some(failure) => Err(anyhow::anyhow!(failure)),
        None => Ok(()),
    }
}

/// The first of: a signal, or the daemon's own reason to stop; said in words for the log.
async fn wait_for_stop(daemon: &Daemon) -> anyhow::Result<String> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate())?;
    let mut hup = signal(SignalKind::hangup())?;
    let mut reason = daemon.stop_reason();
    let why = tokio::select! {
        _ = term.recv() => "SIGTERM: finishing the piece in flight".to_owned(),
        _ = tokio::signal::ctrl_c() => "interrupted: finishing the piece in flight".to_owned(),
        _ = hup.recv() => "SIGHUP: stopping cleanly (restart the service to reload the configuration)".to_owned(),
        reason = reason.wait_for(|r| r.is_some()) => match reason.ok().and_then(|r| r.clone()) {
            Some(StopReason::MaxPieces) => "--max-pieces reached: stopping".to_owned(),
            Some(StopReason::SourceEnded) => "the frame source ended: stopping".to_owned(),
            Some(StopReason::Failed { task, message }) => format!("the {task} task failed ({message}): stopping"),
            None => "stopping".to_owned(),
        },
    };
    Ok(why)
}
