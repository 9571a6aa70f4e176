//! `treadgauge generate-docs DIR` (hidden): writes the man pages, `treadgauge(1)` and one
//! `treadgauge-SUBCOMMAND(1)` per command, and the bash, zsh and fish completions, all generated
//! from the command line's own definition. Their output is committed under `docs/` and packaged;
//! `tests/generated_docs.rs` fails when the committed files fall behind the CLI.
//!
//! Hidden commands and options (`generate-docs`, `run --inject-fault`) are for packaging and
//! tests: the man pages leave them out (clap_mangen does), and the completions are generated
//! from a copy of the command line without them (clap_complete would offer them). The pages
//! gain what clap cannot know: EXAMPLES, EXIT STATUS, SIGNALS and FILES where they apply, and
//! SEE ALSO, written here per command.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap_complete::Shell;
use roff::{Roff, bold, italic, roman};

/// Options of `treadgauge generate-docs`.
#[derive(Debug, Clone, clap::Args)]
pub struct GenerateDocsArgs {
    /// Where to write: DIR/man/*.1 and DIR/completions/.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
}

/// Writes every page and completion file.
pub fn run(args: &GenerateDocsArgs, command: clap::Command) -> anyhow::Result<()> {
    let man = args.dir.join("man");
    let completions = args.dir.join("completions");
    for dir in [&man, &completions] {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    }
    let mut visible = without_hidden(&command);
    let mut command = command;
    command.build();
    write_page(&man, "treadgauge", None, command.clone())?;
    for sub in command
        .get_subcommands()
        .filter(|sub| !sub.is_hide_set() && sub.get_name() != "help")
    {
        let name = format!("treadgauge-{}", sub.get_name());
        write_page(
            &man,
            &name,
            Some(sub.get_name()),
            sub.clone().name(name.clone()),
        )?;
    }
    for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
        clap_complete::generate_to(shell, &mut visible, "treadgauge", &completions)
            .with_context(|| format!("{}: {shell} completions", completions.display()))?;
    }
    Ok(())
}

/// A copy of `command` (not yet built) without its hidden subcommands and arguments, at every
/// level; groups keep only the arguments that remain.
fn without_hidden(command: &clap::Command) -> clap::Command {
    let mut copy = clap::Command::new(command.get_name().to_owned());
    if let Some(version) = command.get_version() {
        copy = copy.version(version.to_owned());
    }
    if let Some(about) = command.get_about() {
        copy = copy.about(about.clone());
    }
    if let Some(about) = command.get_long_about() {
        copy = copy.long_about(about.clone());
    }
    let visible = |arg: &&clap::Arg| !arg.is_hide_set();
    copy = copy.args(command.get_arguments().filter(visible).cloned());
    for group in command.get_groups() {
        let args: Vec<_> = group
            .get_args()
            .filter(|id| {
                command
                    .get_arguments()
                    .filter(visible)
                    .any(|arg| arg.get_id() == *id)
            })
            .cloned()
            .collect();
        copy = copy.group(
            clap::ArgGroup::new(group.get_id().clone())
                .args(args)
                .multiple(group.clone().is_multiple())
                .required(group.is_required_set()),
        );
    }
    copy.subcommands(
        command
            .get_subcommands()
            .filter(|sub| !sub.is_hide_set())
            .map(without_hidden),
    )
}

fn write_page(
    dir: &Path,
    name: &str,
    sub: Option<&str>,
    command: clap::Command,
) -> anyhow::Result<()> {
    let path = dir.join(format!("{name}.1"));
    let mut page = Vec::new();
    clap_mangen::Man::new(command).render(&mut page)?;
    let page = String::from_utf8(page).context("clap_mangen wrote text that is not UTF-8")?;
    let page = with_sections(&page, &sections(sub));
    std::fs::write(&path, page).with_context(|| format!("{}", path.display()))
}

/// `page` with `extra` inserted before its VERSION section (the last one clap_mangen writes),
/// or at its end.
fn with_sections(page: &str, extra: &str) -> String {
    match page.find("\n.SH VERSION\n") {
        Some(at) => format!("{}\n{extra}{}", &page[..at], &page[at + 1..]),
        None => format!("{page}{extra}"),
    }
}

/// An example: what it does, the command.
type Example = (&'static str, &'static str);

/// The examples of a subcommand (`None`: the main page).
fn examples(sub: Option<&str>) -> &'static [Example] {
    match sub {
        None => &[
            (
                "Run the bundled demo the package installs (no camera, PLC or broker needed; Modbus on 127.0.0.1:5020, the status page on http://127.0.0.1:8080/):",
                "treadgauge run --config /usr/share/treadgauge/demo.toml",
            ),
            (
                "While it runs, read what a PLC would see, in words:",
                "treadgauge plc-status 127.0.0.1:5020 --watch",
            ),
            (
                "Check the installed configuration, then start the service:",
                "treadgauge check-config /etc/treadgauge/treadgauge.toml && systemctl enable --now treadgauge",
            ),
        ],
        Some("run") => &[
            (
                "The bundled demo, until Ctrl-C:",
                "treadgauge run --config /usr/share/treadgauge/demo.toml",
            ),
            (
                "Six pieces of the demo, then stop:",
                "treadgauge run --config /usr/share/treadgauge/demo.toml --max-pieces 6",
            ),
            (
                "Reload the service (a clean stop, exit status 75, an immediate restart):",
                "systemctl reload treadgauge",
            ),
        ],
        Some("check-config") => &[
            (
                "A daemon configuration, with the recipe and recording it names:",
                "treadgauge check-config /etc/treadgauge/treadgauge.toml",
            ),
            (
                "A recipe file on its own:",
                "treadgauge check-config /etc/treadgauge/recipe.toml",
            ),
        ],
        Some("plc-status") => &[
            (
                "The diagnostics and the result block, once:",
                "treadgauge plc-status 127.0.0.1:5020",
            ),
            (
                "Every second, as JSON:",
                "treadgauge plc-status 127.0.0.1:5020 --watch --json",
            ),
        ],
        Some("opcua-cert") => &[
            (
                "The OPC UA server's certificate before the first start (run it as the service user, who reads the key):",
                "treadgauge opcua-cert --config /etc/treadgauge/treadgauge.toml",
            ),
            (
                "A new one in place of the old (clients must trust it again):",
                "treadgauge opcua-cert --force --config /etc/treadgauge/treadgauge.toml",
            ),
        ],
        Some("history") => &[
            (
                "The failed pieces since a time:",
                "treadgauge history --db /var/lib/treadgauge/treadgauge.db --failed --since 2026-12-01T06:00:00Z",
            ),
            (
                "Every result as CSV:",
                "treadgauge history --db /var/lib/treadgauge/treadgauge.db --csv > results.csv",
            ),
        ],
        Some("stats") => &[(
            "Capability of the last 125 pieces of recipe 1, with charts:",
            "treadgauge stats --db /var/lib/treadgauge/treadgauge.db --recipe 1 --last 125 --plot charts/",
        )],
        Some("synth") => &[(
            "A synthetic conveyor recording with ground truth:",
            "treadgauge synth out/conveyor --frames 40",
        )],
        Some("measure") => &[(
            "Measure a recording against a recipe, one JSON line per frame:",
            "treadgauge measure out/conveyor --recipe /etc/treadgauge/recipe.toml --json",
        )],
        Some("gauge-study") => &[(
            "A type-1 study of a 150 x 37 x 26 mm master:",
            "treadgauge gauge-study master-recording --master-mm 150x37x26 --recipe /etc/treadgauge/recipe.toml",
        )],
        Some("check-scale") => &[(
            "The depth scale from a 20 mm gauge block:",
            "treadgauge check-scale block-recording --block-mm 20",
        )],
        Some("teach-belt") => &[(
            "Teach the empty belt from the configured source:",
            "treadgauge teach-belt --config /etc/treadgauge/treadgauge.toml --out /var/lib/treadgauge/belt.toml",
        )],
        Some("teach-master") => &[(
            "Teach the residual error from a master at several poses:",
            "treadgauge teach-master master-recording --master-mm 150x37x26 --config /etc/treadgauge/treadgauge.toml --out /etc/treadgauge/master.toml",
        )],
        Some("eval-denoise") => &[(
            "PSNR of the statistical filter on frame 0 of a synthetic recording:",
            "treadgauge eval-denoise out/conveyor",
        )],
        Some("calibrate") => &[(
            "One camera from checkerboard images (9 x 6 inner corners, 36 mm squares):",
            "treadgauge calibrate --images 'calib/*.png' --board 9x6 --square-mm 36",
        )],
        Some("devices") => &[("The OpenNI2 devices connected:", "treadgauge devices")],
        Some("record") => &[(
            "Ten seconds from the first OpenNI2 device:",
            "treadgauge record --seconds 10 rec/belt",
        )],
        Some("fov") => &[(
            "What the camera covers from 700 mm:",
            "treadgauge fov --distance 700",
        )],
        Some("info") => &[(
            "Summarise and check a recording:",
            "treadgauge info rec/belt",
        )],
        Some(_) => &[],
    }
}

/// EXAMPLES, EXIT STATUS, SIGNALS and FILES where they apply, SEE ALSO, for the page of `sub`
/// (`None`: the main page), in roff.
fn sections(sub: Option<&str>) -> String {
    let service = matches!(sub, None | Some("run"));
    let mut roff = Roff::new();
    let examples = examples(sub);
    if !examples.is_empty() {
        roff.control("SH", ["EXAMPLES"]);
        for (what, command) in examples {
            roff.control("PP", []);
            roff.text([roman(*what)]);
            roff.control("RS", ["4"]);
            roff.control("nf", []);
            roff.text([bold(*command)]);
            roff.control("fi", []);
            roff.control("RE", []);
        }
    }
    roff.control("SH", ["EXIT STATUS"]);
    let mut status = |code: &str, what: &str| {
        roff.control("TP", []);
        roff.text([bold(code)]);
        roff.text([roman(what)]);
    };
    if sub == Some("run") {
        status(
            "0",
            "Stopped as asked: SIGTERM or SIGINT, --max-pieces reached, or the end of a recording that does not loop.",
        );
        status(
            "1",
            "Could not start (the error names the file or field), or a task failed while running.",
        );
        status("2", "The command line could not be parsed.");
        status(
            "75",
            "Stopped cleanly on SIGHUP to be started again (EX_TEMPFAIL); the unit restarts it at once (RestartForceExitStatus=75).",
        );
    } else {
        status("0", "Done.");
        status(
            "1",
            "An error, said in one line on stderr that names the file or field.",
        );
        status("2", "The command line could not be parsed.");
        if sub.is_none() {
            status(
                "75",
                "treadgauge run only: stopped on SIGHUP to be started again.",
            );
        }
    }
    if service {
        roff.control("SH", ["SIGNALS"]);
        let mut signal = |name: &str, what: &str| {
            roff.control("TP", []);
            roff.text([bold(name)]);
            roff.text([roman(what)]);
        };
        signal(
            "SIGTERM, SIGINT",
            "treadgauge run stops acquisition, measures the frames queued, publishes the piece in flight, serves Modbus for up to service.drain_s while results wait for the PLC, then exits with status 0.",
        );
        signal(
            "SIGHUP",
            "The same clean stop, then exit status 75: systemctl reload treadgauge restarts the service, which reads its configuration again; the result store carries the unacknowledged results across.",
        );
        roff.control("SH", ["ENVIRONMENT"]);
        let mut variable = |name: &str, what: &str| {
            roff.control("TP", []);
            roff.text([bold(name)]);
            roff.text([roman(what)]);
        };
        variable(
            "RUST_LOG",
            "A log filter that overrides log.level, e.g. treadgauge=debug.",
        );
        variable(
            "JOURNAL_STREAM",
            "Set by systemd: when it names stderr, log.format = \"auto\" writes native journal entries.",
        );
        variable(
            "NOTIFY_SOCKET, WATCHDOG_USEC",
            "Set by systemd for Type=notify: READY, STATUS (shown by systemctl status), watchdog pings and STOPPING are sent there.",
        );
        variable(
            "NO_COLOR",
            "Text log lines without colour, even on a terminal.",
        );
        roff.control("SH", ["FILES"]);
        let mut file = |path: &str, what: &str| {
            roff.control("TP", []);
            roff.text([italic(path)]);
            roff.text([roman(what)]);
        };
        file(
            "/etc/treadgauge/treadgauge.toml",
            "The configuration the service runs (treadgauge.toml(5)); relative paths in it are taken from its own directory.",
        );
        file(
            "/etc/treadgauge/recipe.toml",
            "The recipe it names: nominal dimensions and tolerances.",
        );
        file(
            "/var/lib/treadgauge/",
            "The service state: the result store (the history and the PLC results not yet acknowledged) and taught references. dpkg --purge deletes it.",
        );
        file(
            "/usr/share/treadgauge/demo.toml",
            "The demo configuration, with its recording in /usr/share/treadgauge/demo/; it keeps results in memory and writes nothing.",
        );
        file(
            "/usr/lib/systemd/system/treadgauge.service",
            "The unit, installed but not enabled.",
        );
    }
    roff.control("SH", ["SEE ALSO"]);
    let mut also: Vec<&str> = Vec::new();
    if sub.is_some() {
        also.push("treadgauge(1)");
    }
    if sub != Some("run") {
        also.push("treadgauge-run(1)");
    }
    also.push("treadgauge.toml(5)");
    if service {
        also.extend(["systemctl(1)", "journalctl(1)", "systemd.exec(5)"]);
    }
    roff.text([roman(format!(
        "{}; /usr/share/doc/treadgauge/guide.md (install, commission), operations.md (the service, the store, logs) and plc-interface.md (the Modbus register map).",
        also.join(", ")
    ))]);
    let text = roff.render();
    // roff's apostrophe preamble is already at the top of clap_mangen's page.
    text.lines()
        .skip_while(|line| line.starts_with(".ie ") || line.starts_with(".el "))
        .fold(String::new(), |mut out, line| {
            out.push_str(line);
            out.push('\n');
            out
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_go_before_the_version_or_at_the_end() {
        let page = ".TH x 1\n.SH NAME\nx\n.SH VERSION\nv1\n";
        assert_eq!(
            with_sections(page, ".SH EXAMPLES\ne\n"),
            ".TH x 1\n.SH NAME\nx\n.SH EXAMPLES\ne\n.SH VERSION\nv1\n"
        );
        assert_eq!(
            with_sections(".TH x 1\n", ".SH FILES\n"),
            ".TH x 1\n.SH FILES\n"
        );
    }

    #[test]
    fn the_run_page_says_75_on_sighup_and_an_apostrophe_is_escaped() {
        let run = sections(Some("run"));
        assert!(run.contains(".SH SIGNALS"), "{run}");
        assert!(run.contains("\\fB75\\fR"), "{run}");
        assert!(!run.starts_with(".ie"), "{run}");
        let calibrate = sections(Some("calibrate"));
        assert!(calibrate.contains("\\*(Aqcalib/*.png\\*(Aq"), "{calibrate}");
        assert!(!calibrate.contains(".SH SIGNALS"), "{calibrate}");
    }

    /// Every example is a command line the CLI accepts (up to a shell's `&&` or `>`).
    #[test]
    fn every_example_parses() {
        use clap::CommandFactory as _;
        let subs = <super::super::Cli>::command()
            .get_subcommands()
            .map(|sub| sub.get_name().to_owned())
            .collect::<Vec<_>>();
        let mut parsed = 0;
        for sub in std::iter::once(None).chain(subs.iter().map(|s| Some(s.as_str()))) {
            for (_, line) in examples(sub) {
                let words: Vec<String> = line
                    .split_whitespace()
                    .take_while(|w| *w != "&&" && *w != ">")
                    .map(|w| w.trim_matches('\'').to_owned())
                    .collect();
                if words.first().map(String::as_str) != Some("treadgauge") {
                    continue;
                }
                if let Err(err) = <super::super::Cli>::command().try_get_matches_from(&words) {
                    panic!("`{line}` does not parse: {err}");
                }
                parsed += 1;
            }
        }
        assert!(parsed >= 20, "{parsed} examples parsed");
    }

    #[test]
    fn hidden_commands_and_options_leave_the_copy() {
        let command = clap::Command::new("t")
            .arg(clap::Arg::new("shown").long("shown"))
            .arg(clap::Arg::new("secret").long("secret").hide(true))
            .group(
                clap::ArgGroup::new("both")
                    .args(["shown", "secret"])
                    .multiple(true),
            )
            .subcommand(clap::Command::new("visible"))
            .subcommand(clap::Command::new("internal").hide(true));
        let mut copy = without_hidden(&command);
        copy.build();
        let args: Vec<&str> = copy.get_arguments().map(|a| a.get_id().as_str()).collect();
        assert!(
            args.contains(&"shown") && !args.contains(&"secret"),
            "{args:?}"
        );
        let subs: Vec<&str> = copy.get_subcommands().map(|s| s.get_name()).collect();
        assert!(
            subs.contains(&"visible") && !subs.contains(&"internal"),
            "{subs:?}"
        );
        let group: Vec<&str> = copy
            .get_groups()
            .flat_map(|g| g.get_args())
            .map(|id| id.as_str())
            .collect();
        assert_eq!(group, ["shown"]);
    }
}
