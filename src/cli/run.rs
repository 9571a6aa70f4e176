//! `treadgauge run`: the service. Loads the configuration, sets up logging, starts the daemon
//! on a tokio runtime and stops it, with the drain, on SIGTERM, SIGINT, SIGHUP, at the end of a
//! recording that does not loop, after `--max-pieces`, or when a task fails (then non-zero).
//!
//! SIGHUP reloads by restarting: the same clean stop as SIGTERM (drain included), then the exit
//! status [`RELOAD_EXIT_STATUS`], which the unit turns into an immediate restart
//! (`RestartForceExitStatus=`) that reads the configuration again; the result store carries the
//! unacknowledged results and the sequence across it. Swapping the configuration inside a
//! running daemon, with a piece in flight, would be the riskier way to the same end.

use std::path::PathBuf;
use std::process::ExitCode;

/// The exit status after SIGHUP: "stopped to be started again" (EX_TEMPFAIL). The unit lists it
/// in `RestartForceExitStatus=` and `SuccessExitStatus=`, so systemd restarts the service and
/// does not count a failure.
pub const RELOAD_EXIT_STATUS: u8 = 75;

/// Why `serve` ended without a failure.
enum Ended {
    /// Asked to stop, or done.
    Stopped,
    /// SIGHUP: stopped in order to be started again.
    Reload,
}

use crate::config::DaemonConfig;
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
    /// For tests only: inject a fault (worker-panic-after=N, worker-stall-after=N,
    /// source-gap-after=N: the worker panics or blocks at, or the source goes silent for 3 s
    /// after, the Nth frame).
    #[arg(long, hide = true)]
    pub inject_fault: Option<InjectedFault>,
}

/// Runs the service until it is told to stop or stops by itself; a failed task is an error,
/// and SIGHUP ends with [`RELOAD_EXIT_STATUS`].
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let config = DaemonConfig::load(&args.config)?;
    crate::cli::logging::init(&config.log);
    let options = RunOptions {
        max_pieces: args.max_pieces,
        no_loop: args.no_loop,
        inject_fault: args.inject_fault,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let outcome = runtime.block_on(serve(config, options));
    // A worker stuck for good must not keep the process alive.
    runtime.shutdown_background();
    Ok(match outcome? {
        Ended::Stopped => ExitCode::SUCCESS,
        Ended::Reload => ExitCode::from(RELOAD_EXIT_STATUS),
    })
}

/// Starts the daemon, tells systemd it is ready once every task runs, waits for a reason to
/// stop, and stops with the drain.
async fn serve(config: DaemonConfig, options: RunOptions) -> anyhow::Result<Ended> {
    let daemon = Daemon::start(&config, options).await?;
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
    let (why, ended) = wait_for_stop(&daemon).await?;
    tracing::info!("{why}");
    // STOPPING in both cases: a reload is a stop that systemd follows with a start.
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
    let outcome = daemon.stop().await;
    match outcome.failure() {
        Some(failure) => Err(anyhow::anyhow!(failure)),
        None => Ok(ended),
    }
}

/// The first of: a signal, or the daemon's own reason to stop; said in words for the log.
async fn wait_for_stop(daemon: &Daemon) -> anyhow::Result<(String, Ended)> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate())?;
    let mut hup = signal(SignalKind::hangup())?;
    let mut reason = daemon.stop_reason();
    let why = tokio::select! {
        _ = term.recv() => "SIGTERM: finishing the piece in flight".to_owned(),
        _ = tokio::signal::ctrl_c() => "interrupted: finishing the piece in flight".to_owned(),
        _ = hup.recv() => return Ok((
            "SIGHUP: stopping cleanly to be started again with the configuration re-read".to_owned(),
            Ended::Reload,
        )),
        reason = reason.wait_for(|r| r.is_some()) => match reason.ok().and_then(|r| r.clone()) {
            Some(StopReason::MaxPieces) => "--max-pieces reached: stopping".to_owned(),
            Some(StopReason::SourceEnded) => "the frame source ended: stopping".to_owned(),
            Some(StopReason::Failed { task, message }) => format!("the {task} task failed ({message}): stopping"),
            None => "stopping".to_owned(),
        },
    };
    Ok((why, Ended::Stopped))
}
