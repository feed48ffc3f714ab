//! Starting the service: the database, the admin token, the listener, and a clean stop.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::api::{router, AppState};
use crate::auth::{self, TokenKind};
use crate::error::ServiceError;
use crate::service::{Service, ServiceSettings};
use crate::store::{DbLocation, Store, StoreLimits};

/// Everything `ddt-train serve` is told.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Where to listen (127.0.0.1:8080 by default).
    pub addr: SocketAddr,
    /// The database.
    pub db: DbLocation,
    /// The admin token's file: read when it exists, written (mode 0600) when not. None: a new
    /// token at every start, printed once.
    pub admin_token_file: Option<PathBuf>,
    /// The explorer's release build to serve (`www/dist`).
    pub www: Option<PathBuf>,
    /// Origins other than the service's own that may call the API.
    pub allow_origins: Vec<String>,
    /// Pool defaults and link address.
    pub settings: ServiceSettings,
    /// The most a pool upload may hold, bytes.
    pub max_pool_bytes: usize,
    /// SQLite's size cap.
    pub limits: StoreLimits,
}

/// A running service.
#[derive(Debug)]
pub struct Running {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The admin token, when it was made now (None when read from its file).
    pub new_admin_token: Option<String>,
    /// The service.
    pub service: Arc<Service>,
    stop: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

fn io(file: &Path) -> impl Fn(std::io::Error) -> ServiceError + '_ {
    move |source| ServiceError::Io {
        file: file.to_path_buf(),
        source,
    }
}

/// The admin token's secret and, when made now, the token to print.
pub fn admin_secret(file: Option<&Path>) -> Result<(String, Option<String>), ServiceError> {
    if let Some(f) = file.filter(|f| f.exists()) {
        let text = std::fs::read_to_string(f).map_err(io(f))?;
        let token = text.trim();
        return match auth::parse_token(TokenKind::Admin, token) {
            Some((None, secret)) if secret.len() >= 32 => Ok((secret.to_string(), None)),
            _ => Err(ServiceError::Config {
                what: format!("{} (the admin token file)", f.display()),
                expected: "one token ddt_admin_<64 hex digits> (delete the file for a new one)"
                    .into(),
                found: format!("{} characters of something else", token.len()),
            }),
        };
    }
    let secret = auth::new_secret()?;
    let token = auth::token(TokenKind::Admin, None, &secret);
    if let Some(f) = file {
        let tmp = f.with_extension("tmp");
        std::fs::write(&tmp, format!("{token}\n")).map_err(io(&tmp))?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o600))
                .map_err(io(&tmp))?;
        }
        std::fs::rename(&tmp, f).map_err(io(f))?;
    }
    Ok((secret, Some(token)))
}

/// Opens the database, loads the service and listens; returns once it accepts connections.
pub async fn start(config: ServeConfig) -> Result<Running, ServiceError> {
    let store = Store::open(&config.db, config.limits).await?;
    let (secret, new_admin_token) = admin_secret(config.admin_token_file.as_deref())?;
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|e| ServiceError::Config {
            what: "--addr".into(),
            expected: "an address this machine can listen on".into(),
            found: format!("{} ({e})", config.addr),
        })?;
    let addr = listener.local_addr().map_err(|e| ServiceError::Config {
        what: "--addr".into(),
        expected: "a bound address".into(),
        found: e.to_string(),
    })?;
    let mut settings = config.settings.clone();
    if settings.public_url.is_empty() {
        settings.public_url = format!("http://{addr}");
    }
    let service = Service::start(store, Some(&secret), settings).await?;
    let app = router(
        AppState {
            service: service.clone(),
            max_pool_bytes: config.max_pool_bytes,
        },
        config.www.as_deref(),
        &config.allow_origins,
    );
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async {
                let _ = stopped.await;
            })
            .await
    });
    Ok(Running {
        addr,
        new_admin_token,
        service,
        stop,
        task,
    })
}

impl Running {
    /// Stops accepting, finishes the requests in flight and closes the database.
    pub async fn stop(self) -> Result<(), ServiceError> {
        let _ = self.stop.send(());
        let _ = self.task.await;
        self.service.store.close().await;
        Ok(())
    }

    /// Waits for Ctrl-C (or SIGTERM), then stops.
    pub async fn until_signal(self) -> Result<(), ServiceError> {
        let ctrl_c = tokio::signal::ctrl_c();
        #[cfg(unix)]
        {
            let mut term =
                tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                    .map_err(|e| ServiceError::Stopped(e.to_string()))?;
            tokio::select! {
                _ = ctrl_c => {}
                _ = term.recv() => {}
            }
        }
        #[cfg(not(unix))]
        let _ = ctrl_c.await;
        self.stop().await
    }
}
