//! The accept loop: HTTP/1.1 connections served by hyper with a connection limit, a header read
//! timeout and graceful shutdown.
//!
//! `axum::serve` offers neither a connection limit nor a timer (so hyper's header read timeout
//! is off), which let 20,000 idle connections exhaust the process's file descriptors. Here:
//!
//! - **Connection limit** ([`Limits::max_connections`]): a semaphore permit per connection. A
//!   connection accepted while every permit is taken is answered at once with a minimal `503`
//!   (`Retry-After: 1`, `Connection: close`) and closed, so the excess costs one file descriptor
//!   for microseconds and never waits in the kernel's backlog in front of later clients.
//! - **Header read timeout** ([`Limits::header_read_timeout`]): hyper closes a connection whose
//!   request head (request line and headers) is not complete within it. The timer runs from the
//!   moment hyper waits for a head, which includes a fresh connection that sends nothing and a
//!   keep-alive connection idle between requests, so it is also the idle timeout.
//! - Request bodies have their own idle timeout (between chunks), applied by the router's
//!   middleware (module `http`).
//! - `TCP_NODELAY` on every connection: small responses (manifests, 304s, small blobs) would
//!   otherwise wait for the client's delayed ACK (about 40 ms each; see services/kiln/BENCH.md).
//! - Graceful shutdown: once `stop` is true the loop stops accepting, asks every connection to
//!   finish its request in flight and close, and returns when all have (it takes back every
//!   permit).
//!
//! Only HTTP/1.1 is served (as `axum::serve` did with axum's default features).

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Semaphore, watch};
use tracing::{debug, warn};

/// The connection-level limits (copied from `Config`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    /// Connections served at once; more are answered `503` and closed.
    pub max_connections: usize,
    /// Longest wait for a complete request head, idle keep-alive time included.
    pub header_read_timeout: Duration,
}

/// The answer to a connection over the limit. It does not depend on the request, so it is
/// written before reading anything.
const OVER_LIMIT: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\n\
content-type: application/json\r\n\
retry-after: 1\r\n\
connection: close\r\n\
content-length: 111\r\n\
\r\n\
{\"error\":{\"code\":\"too_many_connections\",\"message\":\"the daemon serves its maximum of connections; retry later\"}}";

/// Serves `router` on `listener` until `stop` is true and every connection has finished.
/// `hold` is kept alive exactly as long (the project's lock file).
pub(crate) async fn serve<T: Send + 'static>(
    listener: TcpListener,
    router: Router,
    limits: Limits,
    mut stop: watch::Receiver<bool>,
    hold: T,
) -> std::io::Result<()> {
    let max = limits.max_connections.clamp(1, Semaphore::MAX_PERMITS);
    let permits = Arc::new(Semaphore::new(max));
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout);
    loop {
        let tcp = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((tcp, _)) => tcp,
                Err(e) => {
                    if !is_connection_error(&e) {
                        // Out of file descriptors (or similar): back off instead of spinning.
                        warn!(error = %e, "accept failed");
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    continue;
                }
            },
            () = stopped(&mut stop) => break,
        };
        if let Err(e) = tcp.set_nodelay(true) {
            debug!(error = %e, "TCP_NODELAY not set");
        }
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            refuse(tcp);
            continue;
        };
        let conn =
            http.serve_connection(TokioIo::new(tcp), TowerToHyperService::new(router.clone()));
        let mut stop = stop.clone();
        tokio::spawn(async move {
            let _permit = permit;
            let mut conn = std::pin::pin!(conn);
            tokio::select! {
                result = conn.as_mut() => {
                    if let Err(e) = result {
                        debug!(error = %e, "connection ended with an error");
                    }
                    return;
                }
                () = stopped(&mut stop) => conn.as_mut().graceful_shutdown(),
            }
            if let Err(e) = conn.await {
                debug!(error = %e, "connection ended with an error during shutdown");
            }
        });
    }
    drop(listener);
    // Every permit back: every connection has closed.
    let _all = permits.acquire_many(max as u32).await;
    drop(hold);
    Ok(())
}

/// Answers a connection over the limit and closes it. What the client already sent is read
/// first (without waiting), so that closing does not turn into a reset that loses the answer.
fn refuse(tcp: TcpStream) {
    let mut sink = [0u8; 8192];
    while let Ok(n) = tcp.try_read(&mut sink) {
        if n == 0 {
            break;
        }
    }
    let _ = tcp.try_write(OVER_LIMIT);
    debug!("connection refused: at the connection limit");
}

/// Completes once `stop` is true (or its sender is gone).
async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// Errors of one connection, not of the listener (as in `axum::serve`).
fn is_connection_error(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::ConnectionRefused
            | std::io::ErrorKind::ConnectionAborted
            | std::io::ErrorKind::ConnectionReset
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The canned answer is a well-formed response whose `content-length` is its body's length.
    #[test]
    fn over_limit_answer_is_well_formed() {
        let text = std::str::from_utf8(OVER_LIMIT).unwrap();
        let (head, body) = text.split_once("\r\n\r\n").unwrap();
        assert!(head.starts_with("HTTP/1.1 503 "));
        let len: usize = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length: "))
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(len, body.len());
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(v["error"]["code"], "too_many_connections");
    }
}
