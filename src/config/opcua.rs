//! `[opcua]`: the OPC UA server beside Modbus; as written, and resolved into the server's
//! [`OpcUaSettings`]: the bind parsed, the users file read (never echoed), the folder of the
//! server's certificate placed.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use super::origin::Origin;
use crate::opcua::{OpcUaSettings, OpcUaUser, Password};
use crate::toml_file::{ConfigError, InputKind, QUOTE_CHARS, quote_prefix, read_bounded_text};

/// `[opcua]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpcUaConfig {
    /// Where the server listens; its endpoint is `opc.tcp://HOST:PORT/`.
    #[serde(default = "default_opcua_bind")]
    pub bind: String,
    /// Also offer an endpoint without signing or encryption (logged as a warning).
    #[serde(default)]
    pub security_none: bool,
    /// Accept sessions without a user name.
    #[serde(default)]
    pub allow_anonymous: bool,
    /// `user:password` lines, relative to this file (never logged).
    #[serde(default)]
    pub users_file: Option<PathBuf>,
    /// The server's certificate and key (made at the first start when missing) and the
    /// trusted and rejected client certificates; relative to this file. Default: `opcua-pki`
    /// beside the store, or beside this file without a `[store]`.
    #[serde(default)]
    pub pki_dir: Option<PathBuf>,
}

/// Default of `opcua.bind`: OPC UA's registered port on every address.
pub fn default_opcua_bind() -> String {
    "0.0.0.0:4840".into()
}

/// The longest user name or password taken from the users file, bytes.
const MAX_CREDENTIAL_BYTES: usize = 256;

/// The binds `[opcua]` must not collide with (`run` would fail on the second bind).
pub struct OtherBinds<'a> {
    pub plc: &'a str,
    pub http: Option<&'a str>,
}

/// `[opcua]` resolved; `store`: the store's path, beside which the certificates go by default.
pub fn resolve_opcua(
    opcua: &OpcUaConfig,
    others: OtherBinds<'_>,
    store: Option<&Path>,
    origin: &Origin,
) -> Result<OpcUaSettings, ConfigError> {
    let bind: SocketAddr = opcua.bind.parse().map_err(|_| {
        origin.invalid(format!(
            "opcua.bind: `{}` is not an address:port",
            quote_prefix(&opcua.bind, QUOTE_CHARS)
        ))
    })?;
    for (field, other) in [("plc.bind", Some(others.plc)), ("http.bind", others.http)] {
        if let Some(Ok(other)) = other.map(str::parse::<SocketAddr>)
            && super::http::binds_overlap(bind, other)
        {
            return Err(origin.invalid(format!(
                "opcua.bind: {bind} takes the port of {field} {other}; give OPC UA a port of its own"
            )));
        }
    }
    let users = match &opcua.users_file {
        Some(file) => {
            let path = origin.path("opcua.users_file", file)?;
            read_users(&path).map_err(|message| origin.invalid(message))?
        }
        None => Vec::new(),
    };
    if users.is_empty() && !opcua.allow_anonymous {
        return Err(origin.invalid(
            "opcua: no users (opcua.users_file) and allow_anonymous = false: nobody could \
             open a session",
        ));
    }
    let pki_dir = match &opcua.pki_dir {
        Some(dir) => origin.path("opcua.pki_dir", dir)?,
        None => store
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .unwrap_or_else(|| origin.file().parent().unwrap_or(Path::new(".")).to_owned())
            .join("opcua-pki"),
    };
    Ok(OpcUaSettings {
        bind,
        security_none: opcua.security_none,
        allow_anonymous: opcua.allow_anonymous,
        users,
        pki_dir,
    })
}

/// The users of a users file: one `user:password` per line; blank lines and lines starting
/// with `#` are skipped. An error names the file and the line, never the password.
pub fn read_users(path: &Path) -> Result<Vec<OpcUaUser>, String> {
    let shown = crate::toml_file::shown(path);
    let text = read_bounded_text(path, InputKind::Password)
        .map_err(|err| format!("opcua.users_file {shown}: {err}"))?;
    let mut users: Vec<OpcUaUser> = Vec::new();
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let Some((name, password)) = line.split_once(':') else {
            return Err(format!(
                "opcua.users_file {shown}: line {line_no}: expected `user:password`"
            ));
        };
        if name.is_empty()
            || name.len() > MAX_CREDENTIAL_BYTES
            || name.contains(char::is_whitespace)
        {
            return Err(format!(
                "opcua.users_file {shown}: line {line_no}: the user name must be 1–{MAX_CREDENTIAL_BYTES} bytes without spaces"
            ));
        }
        if password.is_empty() || password.len() > MAX_CREDENTIAL_BYTES {
            return Err(format!(
                "opcua.users_file {shown}: line {line_no}: the password must be 1–{MAX_CREDENTIAL_BYTES} bytes"
            ));
        }
        if users.iter().any(|user| user.name == name) {
            return Err(format!(
                "opcua.users_file {shown}: line {line_no}: user `{name}` is given twice"
            ));
        }
        users.push(OpcUaUser {
            name: name.to_owned(),
            password: Password::new(password),
        });
    }
    Ok(users)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn users_from(text: &str) -> Result<Vec<OpcUaUser>, String> {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("users");
        std::fs::write(&path, text).expect("write");
        read_users(&path)
    }

    fn config(bind: &str, users_file: Option<&str>, allow_anonymous: bool) -> OpcUaConfig {
        OpcUaConfig {
            bind: bind.into(),
            security_none: false,
            allow_anonymous,
            users_file: users_file.map(PathBuf::from),
            pki_dir: None,
        }
    }

    #[test]
    fn a_bind_on_another_servers_port_or_nobody_to_log_in_is_refused() {
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("treadgauge.toml");
        std::fs::write(dir.path().join("users"), "mes:pw\n").expect("write");
        let origin = Origin::of(&file);
        let others = || OtherBinds {
            plc: "0.0.0.0:502",
            http: Some("127.0.0.1:8080"),
        };
        let resolve =
            |c: &OpcUaConfig| resolve_opcua(c, others(), None, &origin).map_err(|e| e.to_string());
        let err = resolve(&config("127.0.0.1:502", Some("users"), false)).expect_err("refused");
        assert!(
            err.contains("opcua.bind") && err.contains("plc.bind"),
            "{err}"
        );
        let err = resolve(&config("0.0.0.0:8080", Some("users"), false)).expect_err("refused");
        assert!(err.contains("http.bind"), "{err}");
        let err = resolve(&config("localhost", Some("users"), false)).expect_err("refused");
        assert!(err.contains("not an address:port"), "{err}");
        let err = resolve(&config("0.0.0.0:4840", None, false)).expect_err("refused");
        assert!(err.contains("nobody could"), "{err}");
        let err = resolve(&config("0.0.0.0:4840", Some("missing"), false)).expect_err("refused");
        assert!(err.contains("opcua.users_file"), "{err}");
        let settings = resolve(&config("0.0.0.0:4840", Some("users"), false)).expect("resolved");
        assert_eq!(settings.users.len(), 1);
        assert_eq!(
            settings.pki_dir,
            dir.path().join("opcua-pki"),
            "beside the file without a store"
        );
        let store = dir.path().join("state/results.db");
        let beside_store = resolve_opcua(
            &config("0.0.0.0:4840", None, true),
            others(),
            Some(&store),
            &origin,
        )
        .expect("anonymous only");
        assert_eq!(beside_store.pki_dir, dir.path().join("state/opcua-pki"));
    }

    #[test]
    fn users_are_read_line_by_line_skipping_comments() {
        let users = users_from("# operators\nmes:s3cret:with:colons\n\nplc2:pw\n").expect("users");
        let names: Vec<_> = users.iter().map(|u| u.name.as_str()).collect();
        assert_eq!(names, ["mes", "plc2"]);
        assert!(users[0].password.matches("s3cret:with:colons"));
        assert!(!users[0].password.matches("s3cret"));
    }

    #[test]
    fn a_bad_line_is_named_and_the_password_never_shown() {
        let err = users_from("mes:topsecret\nbroken line\n").expect_err("refused");
        assert!(
            err.contains("line 2") && err.contains("user:password"),
            "{err}"
        );
        let err = users_from("mes:topsecret\nmes:other\n").expect_err("refused");
        assert!(
            err.contains("given twice") && !err.contains("topsecret"),
            "{err}"
        );
        let err = users_from("mes:\n").expect_err("refused");
        assert!(err.contains("line 1") && err.contains("password"), "{err}");
        let debug = format!("{:?}", users_from("mes:topsecret\n").expect("users"));
        assert!(!debug.contains("topsecret"), "{debug}");
    }
}
