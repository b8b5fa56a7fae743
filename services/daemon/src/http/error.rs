//! Error answers: one type for every failure a route returns.
//!
//! Ids, keys and paths taken from the request are echoed shortened to 64 characters (then
//! `…`), and a whole message to 1024 bytes, so a client cannot make the daemon amplify input.
//! A full disk (`ENOSPC`, or a quota) while storing an upload is `507` (`insufficient_storage`).
//! An internal error (`500`, `internal`) is logged with its cause at `error` level, inside the
//! request's span (method, route template, request number), and the client gets only
//! `internal error (request N; the daemon's log has the cause)`: causes name files and paths of
//! the daemon's machine, which are not the client's business.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use cas::ErrorKind as CasErrorKind;
use proto::api::ApiError;

use crate::baker::BakeErrorKind;

use super::{App, REQUEST};

/// Longest echo of a request's id, key or path in an error message, in characters.
const MAX_ECHO: usize = 64;

/// Longest error message, in bytes.
const MAX_MESSAGE: usize = 1024;

/// `text` shortened to [`MAX_ECHO`] characters, with `…` where it was cut.
pub(super) fn shown(text: &str) -> String {
    match text.char_indices().nth(MAX_ECHO) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text.to_string(),
    }
}

/// An error answer: status, code and message, as `{"error": {"code", "message"}}`.
#[derive(Debug)]
pub(crate) struct HttpError {
    status: StatusCode,
    code: &'static str,
    message: String,
    headers: Vec<(header::HeaderName, String)>,
}

impl HttpError {
    pub(crate) fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        let mut message = message.into();
        if message.len() > MAX_MESSAGE {
            let mut cut = MAX_MESSAGE;
            while !message.is_char_boundary(cut) {
                cut -= 1;
            }
            message.truncate(cut);
            message.push('…');
        }
        Self {
            status,
            code,
            message,
            headers: Vec::new(),
        }
    }

    /// A file system failure while handling the request: `507` when the disk (or a quota) is
    /// full, otherwise an internal error.
    pub(crate) fn storage(context: &str, e: &(dyn std::error::Error + 'static)) -> Self {
        if is_storage_full(e) {
            Self::new(
                StatusCode::INSUFFICIENT_STORAGE,
                "insufficient_storage",
                format!("{context}: the daemon's disk is full; free space and retry"),
            )
        } else {
            Self::internal(format!("{context}: {e}"))
        }
    }

    pub(crate) fn with_header(mut self, name: header::HeaderName, value: String) -> Self {
        self.headers.push((name, value));
        self
    }

    pub(crate) fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }
}

impl IntoResponse for HttpError {
    fn into_response(self) -> Response {
        let message = if self.status == StatusCode::INTERNAL_SERVER_ERROR {
            tracing::error!(code = self.code, "internal error: {}", self.message);
            let n = REQUEST.try_with(|n| *n).ok();
            match n {
                Some(n) => {
                    format!("internal error (request {n}; the daemon's log has the cause)")
                }
                None => "internal error (the daemon's log has the cause)".to_owned(),
            }
        } else {
            self.message
        };
        let body = serde_json::to_vec(&ApiError::new(self.code, message)).unwrap_or_default();
        let mut response = (self.status, body).into_response();
        let h = response.headers_mut();
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        );
        for (name, value) in self.headers {
            if let Ok(v) = HeaderValue::from_str(&value) {
                h.insert(name, v);
            }
        }
        response
    }
}

pub(super) type HttpResult<T> = Result<T, HttpError>;

/// Whether `e`, or an error it was caused by, is an `io::Error` saying the disk or a quota is
/// full (`ENOSPC` 28, `EDQUOT` 122 on Linux, whatever kind the standard library gave them).
pub(crate) fn is_storage_full(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut next = Some(e);
    while let Some(e) = next {
        if let Some(io) = e.downcast_ref::<std::io::Error>() {
            let full = matches!(
                io.kind(),
                std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded
            ) || matches!(io.raw_os_error(), Some(28 | 122));
            if full {
                return true;
            }
        }
        next = e.source();
    }
    false
}

/// Whether a request body error is the body idle timeout.
pub(super) fn is_body_timeout(e: &axum::Error) -> bool {
    let mut next: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(e) = next {
        if e.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        next = e.source();
    }
    false
}

/// The `404` of a path no route serves.
pub(crate) fn not_found_named(path: &str) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no route GET {}; see proto/openapi.yaml", shown(path)),
    )
}

/// A blocking task that panicked or was cancelled: internal.
impl From<tokio::task::JoinError> for HttpError {
    fn from(e: tokio::task::JoinError) -> Self {
        HttpError::internal(format!("a blocking task failed: {e}"))
    }
}

/// A baker's answer to a query: `404` for what is not there, `422` for a level it cannot read,
/// otherwise internal.
impl From<crate::baker::BakeError> for HttpError {
    fn from(e: crate::baker::BakeError) -> Self {
        match e.kind() {
            BakeErrorKind::NotFound => {
                HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
            }
            BakeErrorKind::InvalidLevel => HttpError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid_level",
                e.to_string(),
            ),
            _ => HttpError::internal(e.to_string()),
        }
    }
}

/// A store failure: `404` for a missing or quarantined blob, `416` for a bad range, `422` for a
/// digest mismatch, `507` for a full disk, otherwise internal.
impl From<cas::Error> for HttpError {
    fn from(e: cas::Error) -> Self {
        match e.kind() {
            CasErrorKind::NotFound => {
                HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
            }
            CasErrorKind::InvalidRange => HttpError::new(
                StatusCode::RANGE_NOT_SATISFIABLE,
                "bad_range",
                e.to_string(),
            ),
            CasErrorKind::DigestMismatch => HttpError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "digest_mismatch",
                e.to_string(),
            ),
            CasErrorKind::Corrupt => HttpError::new(
                StatusCode::NOT_FOUND,
                "corrupt",
                format!("{e} (the blob was quarantined; put it again)"),
            ),
            _ if is_storage_full(&e) => HttpError::storage("storing the blob", &e),
            _ => HttpError::internal(e.to_string()),
        }
    }
}

pub(super) fn body_timeout(app: &App) -> HttpError {
    HttpError::new(
        StatusCode::REQUEST_TIMEOUT,
        "timeout",
        format!(
            "the request body stalled for {} s; send it without pauses",
            app.edge.body_read_timeout.as_secs_f64()
        ),
    )
    .with_header(header::CONNECTION, "close".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An internal error is answered without its cause (it names the daemon's files), but with
    /// the request's number, which the log line of the cause carries too; other errors keep
    /// their message.
    #[tokio::test]
    async fn internal_errors_are_logged_not_sent() {
        let body = |e: HttpError| async move {
            let r = e.into_response();
            let status = r.status();
            let bytes = axum::body::to_bytes(r.into_body(), 1 << 16).await.unwrap();
            (status, String::from_utf8(bytes.to_vec()).unwrap())
        };
        let (status, text) = REQUEST
            .scope(
                7,
                body(HttpError::internal("reading /home/artist/cache/x: EIO")),
            )
            .await;
        assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
        assert!(!text.contains("/home/artist"), "{text}");
        assert!(
            text.contains("request 7") && text.contains("\"internal\""),
            "{text}"
        );
        let (status, text) = body(HttpError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            "no level x",
        ))
        .await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert!(text.contains("no level x"), "{text}");
    }

    /// A full disk (ENOSPC, or EDQUOT) anywhere in an error's source chain is 507; other io
    /// failures stay 500.
    #[test]
    fn issue_17_full_disk_maps_to_507() {
        #[derive(Debug)]
        struct Wrapped(std::io::Error);
        impl std::fmt::Display for Wrapped {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "cannot write temp file: {}", self.0)
            }
        }
        impl std::error::Error for Wrapped {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let full = [
            std::io::Error::from_raw_os_error(28),
            std::io::Error::from_raw_os_error(122),
            std::io::Error::from(std::io::ErrorKind::StorageFull),
        ];
        for e in full {
            let wrapped = Wrapped(e);
            assert!(is_storage_full(&wrapped), "{wrapped}");
            let answer = HttpError::storage("spooling the upload", &wrapped);
            assert_eq!(answer.status, StatusCode::INSUFFICIENT_STORAGE);
            assert_eq!(answer.code, "insufficient_storage");
        }
        let denied = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        assert!(!is_storage_full(&denied));
        assert_eq!(
            HttpError::storage("spooling", &denied).status,
            StatusCode::INTERNAL_SERVER_ERROR
        );
    }

    /// Echoes are cut at 64 characters (not bytes: never inside a UTF-8 sequence), messages
    /// at 1024 bytes.
    #[test]
    fn issue_17_echoes_and_messages_are_bounded() {
        assert_eq!(shown("short"), "short");
        assert_eq!(shown(&"x".repeat(64)), "x".repeat(64));
        assert_eq!(shown(&"é".repeat(100)), format!("{}…", "é".repeat(64)));
        let e = HttpError::new(StatusCode::BAD_REQUEST, "bad_request", "ü".repeat(2000));
        assert!(e.message.len() <= MAX_MESSAGE + '…'.len_utf8());
        assert!(e.message.ends_with('…'));
    }
}
