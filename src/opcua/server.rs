//! The OPC UA server itself: async-opcua configured from [`OpcUaSettings`] (endpoints,
//! users, certificates), the address space built from [`super::model`] and
//! [`super::commands`], the task that keeps its values in step with the line and raises a
//! [`ResultEvent`] per published piece, and the method calls turned into line commands.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use opcua::crypto::{CertificateStore, SecurityPolicy, X509Data};
use opcua::nodes::{
    EventNotifier, MethodBuilder, ObjectBuilder, ObjectTypeBuilder, VariableBuilder,
};
use opcua::server::diagnostics::NamespaceMetadata;
use opcua::server::node_manager::memory::{SimpleNodeManager, simple_node_manager};
use opcua::server::{ANONYMOUS_USER_TOKEN_ID, ServerBuilder, ServerHandle, ServerUserToken};
use opcua::types::{
    ApplicationDescription, ApplicationType, Argument, DataValue, LocalizedText,
    MessageSecurityMode, NodeId, ObjectId, ObjectTypeId, QualifiedName, StatusCode, UAString,
    VariableTypeId, Variant,
};
use tokio::net::TcpListener;
use tokio::sync::{Notify, broadcast};
use tokio_util::sync::CancellationToken;

use super::commands::{MethodCall, decode, methods};
use super::event::{RESULT_EVENT_TYPE, ResultEvent};
use super::model::{LineView, OBJECTS, last_result_values, values, variables};
use super::settings::OpcUaSettings;
use crate::line::{Control, LineCommands, Published, SharedLine};

/// The project's namespace.
pub const NAMESPACE: &str = "urn:treadgauge";

/// How often the variables are compared with the line between pieces: a change made over
/// Modbus (an acknowledge, a recipe) reaches OPC UA clients within this.
const REFRESH_EVERY: Duration = Duration::from_millis(50);

/// How often the crate looks for notifications to publish, and the shortest publishing
/// interval it grants: its defaults (100 ms each) put a piece up to 126 ms behind Modbus
/// (benches/opcua_latency.py), and 10 ms still up to 38 ms under load, as a subscription
/// publishes on the first tick after its interval ran out; the target is 20 ms p99.
const SUBSCRIPTION_TICK_MS: u64 = 5;

/// The shortest publishing interval granted: the 20 ms with room for the tick.
const MIN_PUBLISHING_INTERVAL_MS: f64 = 10.0;

/// The server's names, in its certificate and its ApplicationDescription alike.
const APPLICATION_NAME: &str = "treadgauge";
const APPLICATION_URI: &str = "urn:treadgauge:server";
const PRODUCT_URI: &str = "urn:treadgauge";

/// The server's certificate and key, relative to `pki_dir`.
const CERTIFICATE_FILE: &str = "own/cert.der";
const PRIVATE_KEY_FILE: &str = "private/private.pem";

/// How long a certificate made by `opcua-cert` is valid: one made at install time outlives
/// the crate's 365 days of a first-start certificate, so that a gauge does not lock its
/// clients out after a year of service.
const CERTIFICATE_DAYS: u32 = 3650;

/// Most sessions at once: the plant's MES and a few controllers, not a crowd.
const MAX_SESSIONS: usize = 20;

/// Why the OPC UA server does not start: one line naming the key or the cause.
#[derive(Debug, thiserror::Error)]
pub enum OpcUaError {
    #[error("opcua.bind {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("opcua: the server could not be set up: {0}")]
    Setup(String),
    #[error("opcua.pki_dir: {} exists; give --force to replace it (clients that trust the old certificate must then trust the new one)", .0.display())]
    CertificateExists(PathBuf),
    #[error("opcua.pki_dir: the certificate could not be made: {0}")]
    Certificate(String),
}

/// The server's certificate and key in `pki_dir`, where the server reads them at its start.
pub fn certificate_paths(pki_dir: &Path) -> (PathBuf, PathBuf) {
    (
        pki_dir.join(CERTIFICATE_FILE),
        pki_dir.join(PRIVATE_KEY_FILE),
    )
}

/// A certificate made, and where.
#[derive(Debug, Clone)]
pub struct MadeCertificate {
    pub certificate: PathBuf,
    pub private_key: PathBuf,
    /// SHA-1 of the DER certificate, hex: what a client shows to be trusted.
    pub thumbprint: String,
}

/// Makes the server's self-signed certificate and key in `pki_dir` with the crate's own
/// generation, the names the server gives itself, and a key readable by its owner only;
/// refuses to replace an existing certificate or key unless `force`.
pub fn make_certificate(pki_dir: &Path, force: bool) -> Result<MadeCertificate, OpcUaError> {
    let (certificate, private_key) = certificate_paths(pki_dir);
    if !force
        && let Some(existing) = [&certificate, &private_key]
            .into_iter()
            .find(|p| p.exists())
    {
        return Err(OpcUaError::CertificateExists(existing.clone()));
    }
    let description = ApplicationDescription {
        application_uri: APPLICATION_URI.into(),
        application_name: LocalizedText::new("", APPLICATION_NAME),
        application_type: ApplicationType::Server,
        product_uri: PRODUCT_URI.into(),
        gateway_server_uri: UAString::null(),
        discovery_profile_uri: UAString::null(),
        discovery_urls: None,
    };
    let mut data = X509Data::from(description);
    data.certificate_duration_days = CERTIFICATE_DAYS;
    let (cert, _) =
        CertificateStore::create_certificate_and_key(&data, force, &certificate, &private_key)
            .map_err(OpcUaError::Certificate)?;
    restrict_to_owner(&private_key)?;
    Ok(MadeCertificate {
        certificate,
        private_key,
        thumbprint: cert.thumbprint().as_hex_string(),
    })
}

/// The crate writes the key with the process's umask; a private key is for its owner only.
fn restrict_to_owner(path: &Path) -> Result<(), OpcUaError> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|err| OpcUaError::Certificate(format!("{}: {err}", path.display())))
}

/// The server, bound and not yet serving.
pub struct OpcUaServer {
    listener: TcpListener,
    addr: SocketAddr,
    settings: OpcUaSettings,
}

impl OpcUaServer {
    /// Binds `settings.bind`: a taken port fails the start with the address named.
    pub async fn bind(settings: OpcUaSettings) -> Result<Self, OpcUaError> {
        let listener =
            TcpListener::bind(settings.bind)
                .await
                .map_err(|source| OpcUaError::Bind {
                    addr: settings.bind,
                    source,
                })?;
        let addr = listener.local_addr().map_err(|source| OpcUaError::Bind {
            addr: settings.bind,
            source,
        })?;
        Ok(Self {
            listener,
            addr,
            settings,
        })
    }

    /// Where it listens (the port picked, when `bind` asked for 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves until `shutdown`: the server's task and the task that follows the line.
    /// `pieces` brings every published piece, `published` its result.
    pub fn spawn<P: Clone + Send + 'static>(
        self,
        shared: SharedLine,
        pieces: broadcast::Receiver<P>,
        published: fn(&P) -> Published,
        shutdown: CancellationToken,
    ) -> Result<Vec<tokio::task::JoinHandle<()>>, OpcUaError> {
        let (_, key) = certificate_paths(&self.settings.pki_dir);
        let key_was_there = key.exists();
        let (server, handle) = builder(&self.settings, self.addr, shutdown.clone())
            .build()
            .map_err(OpcUaError::Setup)?;
        if !key_was_there && key.exists() {
            // The crate made it at this first start (no `opcua-cert` ran).
            restrict_to_owner(&key)?;
        }
        let manager = handle
            .node_managers()
            .get_of_type::<SimpleNodeManager>()
            .ok_or_else(|| OpcUaError::Setup("no node manager for the namespace".into()))?;
        let ns = handle
            .get_namespace_index(NAMESPACE)
            .ok_or_else(|| OpcUaError::Setup(format!("namespace {NAMESPACE} not registered")))?;
        build_address_space(&manager, ns);
        let changed = Arc::new(Notify::new());
        for method in methods() {
            let key = method.key();
            let shared = shared.clone();
            let changed = changed.clone();
            manager
                .inner()
                .add_method_callback(NodeId::new(ns, key.clone()), move |args| {
                    let call = decode(&key, args)?;
                    let outputs = call_blocking(|| run_call(&shared, call))?;
                    changed.notify_one();
                    Ok(outputs)
                });
        }
        if self.settings.security_none {
            tracing::warn!(endpoint = %self.addr, "OPC UA: an endpoint without signing or encryption is offered (opcua.security_none = true)");
        }
        if self.settings.allow_anonymous {
            tracing::warn!(endpoint = %self.addr, "OPC UA: anonymous sessions are accepted (opcua.allow_anonymous = true)");
        }
        tracing::info!(endpoint = %format!("opc.tcp://{}/", self.addr), users = self.settings.users.len(), pki = %self.settings.pki_dir.display(), "OPC UA server listening");
        // The crate accepts on a loopback port of its own; the public port is the gate's.
        let loopback = SocketAddr::from(([127, 0, 0, 1], 0));
        let bind_error = |source| OpcUaError::Bind {
            addr: loopback,
            source,
        };
        let inner = std::net::TcpListener::bind(loopback).map_err(bind_error)?;
        inner.set_nonblocking(true).map_err(bind_error)?;
        let inner_addr = inner.local_addr().map_err(bind_error)?;
        let inner = TcpListener::from_std(inner).map_err(bind_error)?;
        let serving = tokio::spawn(async move {
            if let Err(err) = server.run_with(inner).await {
                tracing::error!(error = %err, "OPC UA server stopped");
            }
        });
        let gate = tokio::spawn(super::gate::serve(
            self.listener,
            inner_addr,
            shutdown.clone(),
        ));
        let follower = Follower {
            shared,
            handle,
            manager,
            ns,
            shown: HashMap::new(),
        };
        let following = tokio::spawn(follower.run(pieces, published, changed, shutdown));
        Ok(vec![serving, gate, following])
    }
}

fn builder(
    settings: &OpcUaSettings,
    addr: SocketAddr,
    shutdown: CancellationToken,
) -> ServerBuilder {
    let mut token_ids: Vec<String> = settings
        .users
        .iter()
        .map(|user| format!("user-{}", user.name))
        .collect();
    if settings.allow_anonymous {
        token_ids.push(ANONYMOUS_USER_TOKEN_ID.to_owned());
    }
    let ids: Vec<&str> = token_ids.iter().map(String::as_str).collect();
    let mut builder = ServerBuilder::new()
        .application_name(APPLICATION_NAME)
        .application_uri(APPLICATION_URI)
        .product_uri(PRODUCT_URI)
        .create_sample_keypair(true)
        .pki_dir(&settings.pki_dir)
        .certificate_path(CERTIFICATE_FILE)
        .private_key_path(PRIVATE_KEY_FILE)
        .trust_client_certs(false)
        .host(addr.ip().to_string())
        .port(addr.port())
        .discovery_urls(vec!["/".to_owned()])
        .max_sessions(MAX_SESSIONS)
        .subscription_poll_interval_ms(SUBSCRIPTION_TICK_MS)
        .with_node_manager(simple_node_manager(
            NamespaceMetadata {
                namespace_uri: NAMESPACE.to_owned(),
                ..Default::default()
            },
            "treadgauge",
        ))
        .token(shutdown);
    builder
        .limits_mut()
        .subscriptions
        .min_publishing_interval_ms = MIN_PUBLISHING_INTERVAL_MS;
    for user in &settings.users {
        builder = builder.add_user_token(
            format!("user-{}", user.name),
            ServerUserToken::user_pass(user.name.as_str(), user.password.expose()),
        );
    }
    builder = builder
        .add_endpoint(
            "basic256sha256_sign",
            (
                "/",
                SecurityPolicy::Basic256Sha256,
                MessageSecurityMode::Sign,
                &ids[..],
            ),
        )
        .add_endpoint(
            "basic256sha256_sign_encrypt",
            (
                "/",
                SecurityPolicy::Basic256Sha256,
                MessageSecurityMode::SignAndEncrypt,
                &ids[..],
            ),
        );
    if settings.security_none {
        builder = builder.add_endpoint(
            "none",
            (
                "/",
                SecurityPolicy::None,
                MessageSecurityMode::None,
                &ids[..],
            ),
        );
    }
    builder
}

fn qualified(ns: u16, name: &str) -> QualifiedName {
    QualifiedName::new(ns, name)
}

/// `Treadgauge` under Objects with its objects, variables and methods, and the event type.
fn build_address_space(manager: &SimpleNodeManager, ns: u16) {
    let mut space = manager.address_space().write();
    let root = NodeId::new(ns, "Treadgauge");
    ObjectBuilder::new(&root, qualified(ns, "Treadgauge"), "Treadgauge")
        .organized_by(ObjectId::ObjectsFolder)
        .has_type_definition(ObjectTypeId::BaseObjectType)
        .event_notifier(EventNotifier::SUBSCRIBE_TO_EVENTS)
        .insert(&mut *space);
    for object in OBJECTS {
        ObjectBuilder::new(&NodeId::new(ns, object), qualified(ns, object), object)
            .component_of(root.clone())
            .has_type_definition(ObjectTypeId::BaseObjectType)
            .insert(&mut *space);
    }
    for variable in variables() {
        let key = variable.key();
        VariableBuilder::new(
            &NodeId::new(ns, key.as_str()),
            qualified(ns, &variable.name),
            variable.name.as_str(),
        )
        .data_type(variable.kind.data_type())
        .value(Variant::Empty)
        .component_of(NodeId::new(ns, variable.object))
        .has_type_definition(VariableTypeId::BaseDataVariableType)
        .insert(&mut *space);
    }
    for method in methods() {
        let key = method.key();
        let id = NodeId::new(ns, key.as_str());
        let arguments = |list: &[(String, opcua::types::DataTypeId)]| -> Vec<Argument> {
            list.iter()
                .map(|(name, data_type)| Argument {
                    name: name.as_str().into(),
                    data_type: (*data_type).into(),
                    value_rank: -1,
                    array_dimensions: None,
                    description: LocalizedText::null(),
                })
                .collect()
        };
        let mut builder = MethodBuilder::new(&id, qualified(ns, method.name), method.name)
            .component_of(NodeId::new(ns, method.object))
            .executable(true)
            .user_executable(true);
        if !method.inputs.is_empty() {
            builder = builder.input_args(
                &mut *space,
                &NodeId::new(ns, format!("{key}.InputArguments")),
                &arguments(&method.inputs),
            );
        }
        if !method.outputs.is_empty() {
            builder = builder.output_args(
                &mut *space,
                &NodeId::new(ns, format!("{key}.OutputArguments")),
                &arguments(&method.outputs),
            );
        }
        builder.insert(&mut *space);
    }
    let event_type = NodeId::new(ns, RESULT_EVENT_TYPE);
    ObjectTypeBuilder::new(
        &event_type,
        qualified(ns, RESULT_EVENT_TYPE),
        RESULT_EVENT_TYPE,
    )
    .subtype_of(ObjectTypeId::BaseEventType)
    .insert(&mut *space);
    for variable in variables().into_iter().filter(|v| v.object == "LastResult") {
        VariableBuilder::new(
            &NodeId::new(ns, format!("{RESULT_EVENT_TYPE}.{}", variable.name)),
            qualified(ns, &variable.name),
            variable.name.as_str(),
        )
        .data_type(variable.kind.data_type())
        .property_of(event_type.clone())
        .has_type_definition(VariableTypeId::PropertyType)
        .has_modelling_rule(ObjectId::ModellingRule_Mandatory)
        .insert(&mut *space);
    }
}

/// Runs `f`, which may wait for the store's fsync, where blocking is allowed: tokio's
/// multi-threaded runtime lets this worker block while the others go on serving.
fn call_blocking<T>(f: impl FnOnce() -> T) -> T {
    match tokio::runtime::Handle::try_current().map(|h| h.runtime_flavor()) {
        Ok(tokio::runtime::RuntimeFlavor::MultiThread) => tokio::task::block_in_place(f),
        _ => f(),
    }
}

/// Applies a decoded call to the line, as the Modbus server applies a write; read-only
/// lines refuse every call, as they refuse every holding write.
fn run_call(shared: &SharedLine, call: MethodCall) -> Result<Vec<Variant>, StatusCode> {
    let now = shared.now_ms();
    shared.with(|line| {
        if line.settings().read_only {
            return Err(StatusCode::BadUserAccessDenied);
        }
        Ok(match call {
            MethodCall::Acknowledge(seq) => {
                let waiting = line.buffered_count();
                line.apply(
                    LineCommands {
                        acknowledge: Some(seq),
                        ..LineCommands::default()
                    },
                    now,
                );
                vec![Variant::Boolean(line.buffered_count() < waiting)]
            }
            MethodCall::SetMeasuring(on) => {
                let control = Control {
                    measure_enabled: on,
                    buffered: line.buffered(),
                };
                line.apply(
                    LineCommands {
                        control: Some(control),
                        ..LineCommands::default()
                    },
                    now,
                );
                vec![]
            }
            MethodCall::SelectRecipe(recipe) => {
                line.submit_recipe(recipe);
                vec![Variant::from(line.status(now).recipe_status.name())]
            }
        })
    })
}

/// Keeps the variables in step with the line and raises the pieces' events.
struct Follower {
    shared: SharedLine,
    handle: ServerHandle,
    manager: Arc<SimpleNodeManager>,
    ns: u16,
    /// The values the clients have, by key: only changes are written.
    shown: HashMap<String, Variant>,
}

impl Follower {
    async fn run<P: Clone + Send + 'static>(
        mut self,
        mut pieces: broadcast::Receiver<P>,
        published: fn(&P) -> Published,
        changed: Arc<Notify>,
        shutdown: CancellationToken,
    ) {
        let mut tick = tokio::time::interval(REFRESH_EVERY);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut open = true;
        loop {
            tokio::select! {
                () = shutdown.cancelled() => break,
                _ = tick.tick() => self.refresh(),
                () = changed.notified() => self.refresh(),
                received = pieces.recv(), if open => match received {
                    Ok(piece) => {
                        self.refresh();
                        self.raise(&published(&piece));
                    }
                    Err(broadcast::error::RecvError::Lagged(missed)) => tracing::warn!(
                        missed,
                        "OPC UA: fell behind the results broadcast; these pieces raise no event"
                    ),
                    Err(broadcast::error::RecvError::Closed) => open = false,
                },
            }
        }
    }

    /// Writes the variables whose value changed since the last look.
    fn refresh(&mut self) {
        let view = self.shared.with(|line| LineView {
            status: line.status(self.shared.now_ms()),
            shown: line.shown().copied(),
            recipe: line.active_recipe().cloned(),
        });
        let mut changed: Vec<(NodeId, Variant)> = Vec::new();
        for (key, value) in values(&view) {
            if self.shown.get(&key) != Some(&value) {
                self.shown.insert(key.clone(), value.clone());
                changed.push((NodeId::new(self.ns, key), value));
            }
        }
        if changed.is_empty() {
            return;
        }
        let updates = changed
            .iter()
            .map(|(id, value)| (id, None, DataValue::new_now(value.clone())));
        if let Err(status) = self
            .manager
            .set_values(self.handle.subscriptions(), updates)
        {
            tracing::warn!(%status, "OPC UA: variables not updated");
        }
    }

    fn raise(&self, published: &Published) {
        let time = super::model::time_of_us(published.report.timestamp_us);
        let verdict = match (published.report.valid, published.report.pass) {
            (false, _) => "invalid",
            (true, true) => "pass",
            (true, false) => "fail",
        };
        let source = NodeId::new(self.ns, "Treadgauge");
        let event = ResultEvent::new(
            self.ns,
            time,
            format!(
                "piece {} (seq {}): {verdict}",
                published.piece_no, published.seq
            ),
            source.clone(),
            last_result_values(Some(published)),
        );
        let server: NodeId = ObjectId::Server.into();
        self.handle.subscriptions().notify_events(
            [
                (&event as &dyn opcua::nodes::Event, &server),
                (&event as &dyn opcua::nodes::Event, &source),
            ]
            .into_iter(),
        );
    }
}
