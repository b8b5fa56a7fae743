//! Who may ask what: the guards every request passes before its handler.
//!
//! # Authentication
//!
//! With a token configured, `POST`, `PUT` and `DELETE` need `Authorization: Bearer <token>`
//! (the scheme in any case, RFC 9110 section 11.1), compared in constant time; a missing or
//! wrong token gives `401` with `WWW-Authenticate: Bearer`. Reads are open (the daemon listens
//! on loopback by default).
//!
//! # Web pages (the browser threat model)
//!
//! A page the user visits can make the browser send requests to `127.0.0.1:7777`. Two guards,
//! checked before anything else, each failing with `403` and an `ApiError`:
//!
//! - **Host** (every request; against DNS rebinding, where a page's own domain is re-pointed at
//!   127.0.0.1 so the browser treats the daemon as same-origin and lets the page read it):
//!   `Host` (or an absolute request target's authority) must be `localhost`, `127.0.0.1` or
//!   `[::1]` with the bound port, the bound address itself (any IP literal when bound to
//!   `0.0.0.0`/`::`; a rebinding page always names a domain), or a name of
//!   `Config::allowed_hosts` (`kiln serve --allow-host NAME`). A missing `Host` (HTTP/1.0
//!   clients; browsers always send one) passes. Code `host_not_allowed`.
//! - **Cross-site state changes** (only without a token: with one, a page cannot add the
//!   `Authorization` header without a CORS preflight, which the daemon never approves):
//!   `POST`, `PUT` and `DELETE` are refused when `Origin` is present and does not name an
//!   allowed host (`Origin: null` included), when `Content-Type` is one an HTML form can send
//!   (`text/plain`, `multipart/form-data`, `application/x-www-form-urlencoded`), and for
//!   `POST .../bake` unless `Content-Type` is `application/json`, even with an empty body:
//!   JSON is not a CORS-safelisted type, so a page cannot send it cross-site at all, which holds
//!   even where a browser omits `Origin`. Code `cross_site`. (`PUT` and `DELETE` always need a
//!   preflight from a page, so for them the checks are defence in depth.)

use std::net::{IpAddr, SocketAddr};

use axum::extract::{Request, State};
use axum::http::{HeaderMap, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::App;
use super::error::{HttpError, HttpResult, shown};

/// Which `Host` (and `Origin`) values the daemon answers (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct HostPolicy {
    bound: SocketAddr,
    any: bool,
    /// Configured names, lowercase, with their port if one was given.
    names: Vec<(String, Option<u16>)>,
}

impl HostPolicy {
    pub(crate) fn new(bound: SocketAddr, allowed: &[String]) -> Self {
        let any = allowed.iter().any(|a| a.trim() == "*");
        let names = allowed
            .iter()
            .filter(|a| a.trim() != "*")
            .filter_map(|a| split_authority(a.trim()))
            .collect();
        Self { bound, any, names }
    }

    /// Whether `host` (lowercase, IPv6 in brackets) on `port` is this daemon.
    fn allows(&self, host: &str, port: u16) -> bool {
        if self.any {
            return true;
        }
        if self
            .names
            .iter()
            .any(|(name, p)| name == host && p.is_none_or(|p| p == port))
        {
            return true;
        }
        if port != self.bound.port() {
            return false;
        }
        if matches!(host, "localhost" | "127.0.0.1" | "[::1]") {
            return true;
        }
        let literal = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host)
            .parse::<IpAddr>();
        match literal {
            // A bracketed name must be IPv6 and a bare one IPv4, as a URL writes them.
            Ok(ip) if ip.is_ipv6() == host.starts_with('[') => {
                self.bound.ip().is_unspecified() || ip == self.bound.ip()
            }
            _ => false,
        }
    }

    /// Checks a `Host` value (`name`, `name:port`, `[v6]:port`; no port means 80).
    pub(crate) fn allows_host(&self, value: &str) -> bool {
        split_authority(value).is_some_and(|(host, port)| self.allows(&host, port.unwrap_or(80)))
    }

    /// Checks an `Origin` value (`http://name:port`; `null` and other schemes fail).
    pub(crate) fn allows_origin(&self, value: &str) -> bool {
        let value = value.trim();
        let (rest, default_port) = if let Some(rest) = value.strip_prefix("http://") {
            (rest, 80)
        } else if let Some(rest) = value.strip_prefix("https://") {
            (rest, 443)
        } else {
            return false;
        };
        split_authority(rest)
            .is_some_and(|(host, port)| self.allows(&host, port.unwrap_or(default_port)))
    }
}

/// Splits `host[:port]` (IPv6 as `[addr]`), lowercasing the host. `None` if it does not parse
/// (empty, a path or user info in it, a bad port).
fn split_authority(value: &str) -> Option<(String, Option<u16>)> {
    let value = value.trim();
    if value.is_empty() || value.contains(['/', '@', '?', '#', ' ']) {
        return None;
    }
    let (host, port) = if value.starts_with('[') {
        let end = value.find(']')?;
        match &value[end + 1..] {
            "" => (&value[..=end], None),
            rest => (&value[..=end], Some(rest.strip_prefix(':')?)),
        }
    } else {
        match value.split_once(':') {
            Some((h, p)) => (h, Some(p)),
            None => (value, None),
        }
    };
    if host.is_empty() || host == "[]" {
        return None;
    }
    let port = match port {
        Some(p) => Some(p.parse::<u16>().ok()?),
        None => None,
    };
    Some((host.to_ascii_lowercase(), port))
}

/// The `Host` check every request passes first (see the module docs).
pub(super) async fn host_guard(State(app): State<App>, request: Request, next: Next) -> Response {
    match check_host(&app, &request) {
        Ok(()) => next.run(request).await,
        Err(e) => e.into_response(),
    }
}

/// For `POST`, `PUT` and `DELETE` of a route that has them: the bearer token, or without one
/// the cross-site rules (see the module docs).
pub(super) async fn state_change_guard(
    State(app): State<App>,
    request: Request,
    next: Next,
) -> Response {
    let changes_state = matches!(
        *request.method(),
        Method::POST | Method::PUT | Method::DELETE | Method::PATCH
    );
    let checked = match (changes_state, app.shared.token.as_deref()) {
        (false, _) => Ok(()),
        (true, Some(token)) => check_bearer(request.headers(), token),
        (true, None) => check_same_site(&request, &app.edge.hosts),
    };
    match checked {
        Ok(()) => next.run(request).await,
        Err(e) => e.into_response(),
    }
}

fn check_host(app: &App, request: &Request) -> HttpResult<()> {
    let headers = request.headers();
    let policy = &app.edge.hosts;
    let host = match request.uri().authority() {
        Some(authority) => Some(authority.as_str()),
        None => headers
            .get(header::HOST)
            .map(|v| v.to_str().unwrap_or("\u{fffd}")),
    };
    if let Some(host) = host
        && !policy.allows_host(host)
    {
        return Err(HttpError::new(
            StatusCode::FORBIDDEN,
            "host_not_allowed",
            format!(
                "Host `{}` is not this daemon's address; pass `kiln serve --allow-host NAME` \
                 to serve it under another name",
                shown(host)
            ),
        ));
    }
    Ok(())
}

fn check_bearer(headers: &HeaderMap, token: &str) -> HttpResult<()> {
    // RFC 9110 section 11.1: the scheme is case-insensitive; one or more spaces follow it.
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            let (scheme, rest) = v.trim_start().split_once(' ')?;
            scheme.eq_ignore_ascii_case("bearer").then_some(rest)
        })
        .map(str::trim);
    let ok =
        given.is_some_and(|g| constant_time_eq::constant_time_eq(g.as_bytes(), token.as_bytes()));
    if ok {
        return Ok(());
    }
    let message = if given.is_none() {
        "this request changes state and needs `Authorization: Bearer <token>` (the token given \
         to `kiln serve --token-file`)"
    } else {
        "the bearer token does not match the daemon's token"
    };
    Err(
        HttpError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
            .with_header(header::WWW_AUTHENTICATE, "Bearer".into()),
    )
}

/// Without a token: a state change must be one a web page on another site cannot send.
fn check_same_site(request: &Request, policy: &HostPolicy) -> HttpResult<()> {
    let headers = request.headers();
    let refuse = |why: String| {
        Err(HttpError::new(
            StatusCode::FORBIDDEN,
            "cross_site",
            format!(
                "{why}; without a token the daemon refuses state changes a web page could send \
                 (see proto/openapi.yaml)"
            ),
        ))
    };
    if let Some(origin) = headers.get(header::ORIGIN) {
        let origin = origin.to_str().unwrap_or("\u{fffd}");
        if !policy.allows_origin(origin) {
            return refuse(format!("Origin `{}` is not this daemon", shown(origin)));
        }
    }
    let content_type = headers.get(header::CONTENT_TYPE).map(|v| {
        v.to_str()
            .unwrap_or("")
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase()
    });
    if let Some(ct) = content_type.as_deref()
        && matches!(
            ct,
            "text/plain" | "multipart/form-data" | "application/x-www-form-urlencoded"
        )
    {
        return refuse(format!("Content-Type `{ct}` can be sent by an HTML form"));
    }
    if *request.method() == Method::POST && content_type.as_deref() != Some("application/json") {
        return refuse(
            "POST needs `Content-Type: application/json` (an empty body is fine)".to_string(),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Host rule of the module docs, for a daemon on 127.0.0.1:7777 with two extra names.
    #[test]
    fn issue_17_host_policy_accepts_only_this_daemons_names() {
        let bound: SocketAddr = "127.0.0.1:7777".parse().unwrap();
        let p = HostPolicy::new(bound, &["kiln.lan".into(), "Proxy.Lan:8443".into()]);
        for ok in [
            "localhost:7777",
            "LOCALHOST:7777",
            "127.0.0.1:7777",
            "[::1]:7777",
            "kiln.lan",
            "kiln.lan:1234",
            "proxy.lan:8443",
        ] {
            assert!(p.allows_host(ok), "{ok}");
        }
        for bad in [
            "attacker.example:7777",
            "localhost",
            "localhost:7778",
            "127.0.0.2:7777",
            "proxy.lan",
            "proxy.lan:8444",
            "[127.0.0.1]:7777",
            "::1:7777",
            "localhost:7777/x",
            "user@localhost:7777",
            "localhost:port",
            "",
        ] {
            assert!(!p.allows_host(bad), "{bad}");
        }
        assert!(p.allows_origin("http://localhost:7777"));
        assert!(p.allows_origin("https://kiln.lan"));
        for bad in [
            "null",
            "http://localhost",
            "file://",
            "http://attacker.example:7777",
        ] {
            assert!(!p.allows_origin(bad), "{bad}");
        }
        // Bound to every interface: any IP literal on the port (a rebinding page names a
        // domain), still no foreign domain; `*` lets everything through.
        let any = HostPolicy::new("0.0.0.0:7777".parse().unwrap(), &[]);
        assert!(any.allows_host("192.168.1.20:7777"));
        assert!(any.allows_host("[fe80::1]:7777"));
        assert!(!any.allows_host("attacker.example:7777"));
        assert!(HostPolicy::new(bound, &["*".into()]).allows_host("attacker.example"));
    }
}
