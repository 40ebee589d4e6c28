//! The gateway's HTTP side: peeking at a request head (to tell WebSocket upgrades from page
//! requests without consuming them) and serving the page's static files and the robot's URDF.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest request head accepted, bytes.
pub const MAX_HEAD: usize = 8192;

/// A request head, read without consuming it from the socket.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Head {
    /// `GET`, `HEAD`, …
    pub method: String,
    /// The path without the query.
    pub path: String,
    /// The query string (after `?`), possibly empty.
    pub query: String,
    /// Whether it asks for a WebSocket upgrade.
    pub websocket: bool,
    /// Length of the head in bytes (including the blank line).
    pub len: usize,
}

/// Peeks at the request head (waiting up to `timeout` for all of it).
pub fn peek_head(stream: &TcpStream, timeout: Duration) -> Option<Head> {
    let start = Instant::now();
    let mut buf = vec![0u8; MAX_HEAD];
    stream
        .set_read_timeout(Some(Duration::from_millis(50)))
        .ok()?;
    loop {
        let n = match stream.peek(&mut buf) {
            Ok(0) => return None,
            Ok(n) => n,
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                0
            }
            Err(_) => return None,
        };
        if let Some(end) = buf[..n].windows(4).position(|w| w == b"\r\n\r\n") {
            return parse_head(&buf[..end + 4]);
        }
        if n == MAX_HEAD || start.elapsed() > timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn parse_head(bytes: &[u8]) -> Option<Head> {
    let text = std::str::from_utf8(bytes).ok()?;
    let mut lines = text.split("\r\n");
    let mut first = lines.next()?.split(' ');
    let method = first.next()?.to_owned();
    let target = first.next()?;
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let websocket = lines.any(|l| {
        let l = l.to_ascii_lowercase();
        l.starts_with("upgrade:") && l.contains("websocket")
    });
    Some(Head {
        method,
        path: path.to_owned(),
        query: query.to_owned(),
        websocket,
        len: bytes.len(),
    })
}

/// The value of `key` in a query string (no percent-decoding beyond what tokens need: none).
pub fn query_value<'a>(query: &'a str, key: &str) -> Option<&'a str> {
    query
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v)
}

fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") | Some("map") => "application/json",
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("urdf") | Some("xml") => "application/xml",
        _ => "application/octet-stream",
    }
}

/// Maps a request path to a file under `root`, refusing anything that could leave it.
pub fn resolve(root: &Path, path: &str) -> Option<PathBuf> {
    let rel = path.trim_start_matches('/');
    let rel = if rel.is_empty() { "index.html" } else { rel };
    let safe = rel.split('/').all(|seg| {
        !seg.is_empty()
            && seg != "."
            && seg != ".."
            && seg
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
    });
    safe.then(|| root.join(rel))
}

/// Writes a whole response and closes the connection.
pub fn respond(mut stream: TcpStream, status: &str, kind: &str, body: &[u8], head_only: bool) {
    let header = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream.write_all(header.as_bytes());
    if !head_only {
        let _ = stream.write_all(body);
    }
    let _ = stream.flush();
}

/// Serves one page request: `/robot.urdf` from memory, everything else from `root`.
pub fn serve_request(mut stream: TcpStream, head: &Head, root: &Path, urdf: &str) {
    // Consume the head we peeked at.
    let mut sink = vec![0u8; head.len];
    if stream.read_exact(&mut sink).is_err() {
        return;
    }
    let head_only = head.method == "HEAD";
    if head.method != "GET" && !head_only {
        respond(
            stream,
            "405 Method Not Allowed",
            "text/plain",
            b"only GET",
            false,
        );
        return;
    }
    if head.path == "/robot.urdf" {
        respond(
            stream,
            "200 OK",
            "application/xml",
            urdf.as_bytes(),
            head_only,
        );
        return;
    }
    match resolve(root, &head.path).and_then(|p| std::fs::read(&p).ok().map(|b| (p, b))) {
        Some((p, body)) => respond(stream, "200 OK", content_type(&p), &body, head_only),
        None => respond(
            stream,
            "404 Not Found",
            "text/plain",
            b"not found",
            head_only,
        ),
    }
}
