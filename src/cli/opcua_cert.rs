//! `treadgauge opcua-cert`: makes the OPC UA server's certificate and key in the configured
//! `opcua.pki_dir` now (at install time), instead of the server making them at its first
//! start; prints the paths and the thumbprint a client's administrator compares.

use std::path::PathBuf;

use crate::config::DaemonConfig;

/// Options of `treadgauge opcua-cert`.
#[derive(Debug, Clone, clap::Args)]
pub struct OpcUaCertArgs {
    /// The daemon's configuration file; its `[opcua]` section places the certificate.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Replace an existing certificate and key (clients must then trust the new one).
    #[arg(long)]
    pub force: bool,
}

/// Makes the certificate and prints where it is and its thumbprint.
pub fn run(args: &OpcUaCertArgs) -> anyhow::Result<()> {
    let config = DaemonConfig::load(&args.config)?;
    let Some(settings) = config.opcua else {
        anyhow::bail!(
            "{}: no [opcua] section: the OPC UA server is off and needs no certificate",
            args.config.display()
        );
    };
    let made = crate::opcua::make_certificate(&settings.pki_dir, args.force)?;
    println!("certificate: {}", made.certificate.display());
    println!("private key: {}", made.private_key.display());
    println!("thumbprint:  {}", made.thumbprint);
    Ok(())
}
