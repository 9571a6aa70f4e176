//! What the OPC UA server is started with, `[opcua]` resolved: where it listens, who may open
//! a session, and where its certificates are.

use std::net::SocketAddr;
use std::path::PathBuf;

/// `[opcua]` resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct OpcUaSettings {
    pub bind: SocketAddr,
    /// Also offer the endpoint without signing or encryption.
    pub security_none: bool,
    /// Sessions without a user name are accepted.
    pub allow_anonymous: bool,
    /// Who may open a session with a user name.
    pub users: Vec<OpcUaUser>,
    /// The server's certificate (`own/cert.der`), its key (`private/private.pem`) and the
    /// client certificates (`trusted/`, `rejected/`).
    pub pki_dir: PathBuf,
}

/// A user of the OPC UA server.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpcUaUser {
    pub name: String,
    pub password: Password,
}

/// A password: `***` to `Debug`, so no log or error message carries it.
#[derive(Clone, PartialEq, Eq)]
pub struct Password(String);

impl Password {
    /// A password as read from the users file.
    pub fn new(password: &str) -> Self {
        Self(password.to_owned())
    }

    /// The password itself, for the server's user table only.
    pub fn expose(&self) -> &str {
        &self.0
    }

    /// Whether `candidate` is this password.
    pub fn matches(&self, candidate: &str) -> bool {
        self.0 == candidate
    }
}

impl std::fmt::Debug for Password {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("***")
    }
}
