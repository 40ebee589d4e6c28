//! The gateway's HTTP side, on axum: the page's static files (tower-http's `ServeDir`, which
//! refuses paths that leave the directory), the robot's URDF, the WebSocket at `/ws`, and in
//! front of all of them the token guard. Connections are served by hyper (HTTP/1.1 with
//! upgrades) over plain TCP or rustls.

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Query, Request, State};
use axum::http::header::{CACHE_CONTROL, CONTENT_TYPE, COOKIE, SET_COOKIE, X_CONTENT_TYPE_OPTIONS};
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use serde::Deserialize;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio_rustls::TlsAcceptor;
use tower_http::services::ServeDir;
use tower_http::set_header::SetResponseHeaderLayer;

use super::hub::Hub;
use super::page;

/// Longest request head accepted, bytes (hyper's smallest read buffer limit).
pub const MAX_HEAD: usize = 8192;

/// Largest WebSocket message or frame accepted, bytes (the page's own messages are far
/// smaller: [`super::MAX_MESSAGE_BYTES`]).
pub const MAX_WEBSOCKET_MESSAGE: usize = 64 * 1024;

/// The cookie that carries the token to the page's own requests (scripts, URDF, source map)
/// once the page was opened with `?token=`.
pub const TOKEN_COOKIE: &str = "selfmotion_token";

/// A request head, or a TLS handshake, must arrive within this.
pub const HEAD_TIMEOUT: Duration = Duration::from_secs(5);

/// What every request handler shares.
#[derive(Clone)]
pub(super) struct Gateway {
    pub hub: Arc<Hub>,
    pub welcome: Arc<serde_json::Value>,
    pub urdf: Arc<str>,
    pub groups: usize,
    /// Required on every request when set (off localhost, or given).
    pub token: Option<Arc<str>>,
    /// Served over TLS (the token cookie is then `Secure`).
    pub secure: bool,
}

/// The routes: `/ws`, `/robot.urdf`, the page's files; every one behind the token guard.
pub(super) fn router(gateway: Gateway, web: &std::path::Path) -> Router {
    Router::new()
        .route("/ws", get(websocket))
        .route("/robot.urdf", get(urdf))
        .fallback_service(ServeDir::new(web))
        .layer(middleware::from_fn_with_state(gateway.clone(), guard))
        .layer(SetResponseHeaderLayer::overriding(
            CACHE_CONTROL,
            HeaderValue::from_static("no-cache"),
        ))
        .layer(SetResponseHeaderLayer::overriding(
            X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ))
        .with_state(gateway)
}

#[derive(Deserialize)]
struct TokenQuery {
    token: Option<String>,
}

/// Refuses every request without the token (as `?token=`, percent-decoded, or the cookie the
/// page gets with its first authorised response).
async fn guard(State(gateway): State<Gateway>, request: Request, next: Next) -> Response {
    let Some(token) = gateway.token.as_deref() else {
        return next.run(request).await;
    };
    let by_query = Query::<TokenQuery>::try_from_uri(request.uri())
        .ok()
        .and_then(|q| q.0.token)
        .is_some_and(|given| constant_time_eq(&given, token));
    let by_cookie =
        cookie(request.headers(), TOKEN_COOKIE).is_some_and(|c| constant_time_eq(c, token));
    if !(by_query || by_cookie) {
        return (StatusCode::UNAUTHORIZED, "a valid ?token= is required").into_response();
    }
    let mut response = next.run(request).await;
    if by_query && !by_cookie {
        let secure = if gateway.secure { "; Secure" } else { "" };
        if let Ok(value) = HeaderValue::from_str(&format!(
            "{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict{secure}"
        )) {
            response.headers_mut().append(SET_COOKIE, value);
        }
    }
    response
}

/// The value of cookie `name` in the request's `Cookie` headers.
pub fn cookie<'a>(headers: &'a HeaderMap, name: &str) -> Option<&'a str> {
    headers
        .get_all(COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v)
}

/// Compares without an early exit (the time does not tell how much of a guess was right).
pub fn constant_time_eq(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

async fn urdf(State(gateway): State<Gateway>) -> Response {
    (
        [(CONTENT_TYPE, "application/xml")],
        gateway.urdf.to_string(),
    )
        .into_response()
}

async fn websocket(State(gateway): State<Gateway>, upgrade: WebSocketUpgrade) -> Response {
    upgrade
        .max_message_size(MAX_WEBSOCKET_MESSAGE)
        .max_frame_size(MAX_WEBSOCKET_MESSAGE)
        .on_upgrade(move |ws| page::session(ws, gateway.hub, gateway.welcome, gateway.groups))
}

/// Accepts connections for ever: each on a task of its own, through TLS when `tls` is set.
pub(super) async fn serve(
    listener: tokio::net::TcpListener,
    app: Router,
    tls: Option<TlsAcceptor>,
) {
    loop {
        let tcp = match listener.accept().await {
            Ok((tcp, _)) => tcp,
            Err(_) => {
                // Out of file descriptors or similar: do not spin.
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let _ = tcp.set_nodelay(true);
        let app = app.clone();
        let tls = tls.clone();
        tokio::spawn(async move {
            match tls {
                None => connection(tcp, app).await,
                Some(acceptor) => {
                    if let Ok(Ok(stream)) =
                        tokio::time::timeout(HEAD_TIMEOUT, acceptor.accept(tcp)).await
                    {
                        connection(stream, app).await;
                    }
                }
            }
        });
    }
}

/// Serves one connection: HTTP/1.1, a bounded head read within [`HEAD_TIMEOUT`], upgrades.
async fn connection<S>(stream: S, app: Router)
where
    S: AsyncRead + AsyncWrite + Unpin + Send + 'static,
{
    let _ = hyper::server::conn::http1::Builder::new()
        .max_buf_size(MAX_HEAD)
        .timer(TokioTimer::new())
        .header_read_timeout(HEAD_TIMEOUT)
        .serve_connection(TokioIo::new(stream), TowerToHyperService::new(app))
        .with_upgrades()
        .await;
}
