//! The claydem HTTP service (`claydem serve`): a job queue over the solver with a durable
//! SQLite store, server-sent progress events, a result cache keyed by the canonical spec, and
//! the status page. [`serve`] starts it on the configured address and returns a [`Server`]
//! handle; [`run`] does that and waits for SIGINT/SIGTERM.

pub mod assets;
pub mod config;
pub mod error;
pub mod events;
pub mod job;
pub mod load;
pub mod metrics;
pub mod predict;
pub mod queue;
pub mod routes;
pub mod stats;
pub mod store;
pub mod sweeps;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::DefaultBodyLimit;
use axum::http::{HeaderName, Request};
use axum::response::IntoResponse;
use tokio::sync::watch;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

pub use config::{Config, Limits, Runner, ServeArgs};

use crate::dem::JobSpec;
use error::ApiError;
use metrics::Metrics;
use queue::Queue;
use store::Store;

/// A job running when the server stopped uncleanly this many times fails as `interrupted`
/// instead of being queued again (it may be what brings the server down).
pub const MAX_INTERRUPTIONS: u32 = 3;

/// How long shutdown waits for running solvers to stop.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(10);

/// What every handler shares.
pub struct AppState {
    pub store: Store,
    pub queue: Queue,
    pub metrics: Arc<Metrics>,
    pub limits: Limits,
    pub token: Option<String>,
    /// Becomes `true` when the server shuts down (ends the event streams).
    pub shutdown: watch::Receiver<bool>,
}

/// Error starting the server.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("configuration: {0}")]
    Config(String),
    #[error(transparent)]
    Store(#[from] store::StoreError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// A running server.
pub struct Server {
    addr: SocketAddr,
    shutdown: watch::Sender<bool>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
    queue: Queue,
}

impl Server {
    /// The bound address (useful with port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Graceful shutdown: stop accepting requests, end the event streams, let in-flight
    /// requests finish, stop the running solvers and return their jobs to the queue in the
    /// store (they run again at the next start).
    pub async fn shutdown(self) -> std::io::Result<()> {
        let _ = self.shutdown.send(true);
        let served = self.task.await.map_err(std::io::Error::other)?;
        self.queue.shutdown(SHUTDOWN_WAIT).await;
        tracing::info!("server stopped");
        served
    }
}

/// The `x-request-id` header: set on each request when the client sent none, echoed in the
/// response and recorded in the request's log span.
fn request_id() -> HeaderName {
    HeaderName::from_static("x-request-id")
}

fn panic_response(panic: Box<dyn std::any::Any + Send + 'static>) -> axum::response::Response {
    let msg = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    tracing::error!(panic = %msg, "handler panicked");
    ApiError::internal("internal error").into_response()
}

/// Open the store, re-queue interrupted jobs, bind the address and start serving.
pub async fn serve(config: Config) -> Result<Server, ServeError> {
    config.check().map_err(ServeError::Config)?;
    let db = config.db.clone();
    let store = tokio::task::spawn_blocking(move || Store::open(&db))
        .await
        .map_err(std::io::Error::other)??;
    let (pending, failed) = store
        .call(|s| {
            s.recover(MAX_INTERRUPTIONS, job::now_ms(), |spec| {
                JobSpec::parse(spec).map(|_| ()).map_err(|e| e.to_string())
            })
        })
        .await?;
    let metrics = Arc::new(Metrics::default());
    let queue = Queue::new(
        config.workers,
        config.job_threads(),
        config.queue_capacity,
        store.clone(),
        Arc::clone(&config.runner),
        Arc::clone(&metrics),
    )?;
    queue.restore(&pending);
    tracing::info!(
        requeued = pending.len(),
        failed_interrupted = failed,
        db = %config.db.display(),
        "store opened"
    );
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    let state = Arc::new(AppState {
        store,
        queue: queue.clone(),
        metrics,
        limits: config.limits,
        token: config.token.clone(),
        shutdown: shutdown_rx.clone(),
    });
    let app = routes::router(state)
        .layer(DefaultBodyLimit::max(routes::BODY_LIMIT))
        .layer(CatchPanicLayer::custom(panic_response))
        .layer(PropagateRequestIdLayer::new(request_id()))
        .layer(
            TraceLayer::new_for_http().make_span_with(|req: &Request<_>| {
                let id = req
                    .headers()
                    .get("x-request-id")
                    .and_then(|v| v.to_str().ok())
                    .unwrap_or("-");
                tracing::info_span!("request", id, method = %req.method(), uri = %req.uri())
            }),
        )
        .layer(SetRequestIdLayer::new(request_id(), MakeRequestUuid));
    let listener = tokio::net::TcpListener::bind(config.addr).await?;
    let addr = listener.local_addr()?;
    tracing::info!(%addr, workers = config.workers, queue_capacity = config.queue_capacity, "listening");
    let mut stop = shutdown_rx;
    let task = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = stop.wait_for(|s| *s).await;
            })
            .await
    });
    Ok(Server {
        addr,
        shutdown: shutdown_tx,
        task,
        queue,
    })
}

/// Resolves on SIGINT or SIGTERM.
async fn signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(e) => {
                    tracing::warn!(error = %e, "cannot listen for SIGTERM");
                    let _ = ctrl_c.await;
                    return;
                }
            };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

/// Serve until SIGINT/SIGTERM, then shut down gracefully.
pub async fn run(config: Config) -> Result<(), ServeError> {
    let server = serve(config).await?;
    eprintln!("claydem listening on http://{}", server.addr());
    signal().await;
    tracing::info!("shutdown requested");
    server.shutdown().await?;
    Ok(())
}
