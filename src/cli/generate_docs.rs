//! `treadgauge generate-docs DIR` (hidden): writes the man pages, `treadgauge(1)` and one
//! `treadgauge-SUBCOMMAND(1)` per command, and the bash, zsh and fish completions, all generated
//! from the command line's own definition. Their output is committed under `docs/` and packaged;
//! `tests/generated_docs.rs` fails when the committed files fall behind the CLI.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap_complete::Shell;

/// Options of `treadgauge generate-docs`.
#[derive(Debug, Clone, clap::Args)]
pub struct GenerateDocsArgs {
    /// Where to write: DIR/man/*.1 and DIR/completions/.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
}

/// Writes every page and completion file.
pub fn run(args: &GenerateDocsArgs, mut command: clap::Command) -> anyhow::Result<()> {
    let man = args.dir.join("man");
    let completions = args.dir.join("completions");
    for dir in [&man, &completions] {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    }
    command.build();
    write_page(&man, "treadgauge", command.clone())?;
    for sub in command
        .get_subcommands()
        .filter(|sub| !sub.is_hide_set() && sub.get_name() != "help")
    {
        let name = format!("treadgauge-{}", sub.get_name());
        write_page(&man, &name, sub.clone().name(name.clone()))?;
    }
    for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
        clap_complete::generate_to(shell, &mut command, "treadgauge", &completions)
            .with_context(|| format!("{}: {shell} completions", completions.display()))?;
    }
    Ok(())
}

fn write_page(dir: &Path, name: &str, command: clap::Command) -> anyhow::Result<()> {
    let path = dir.join(format!("{name}.1"));
    let mut page = Vec::new();
    clap_mangen::Man::new(command).render(&mut page)?;
    std::fs::write(&path, page).with_context(|| format!("{}", path.display()))
}
