//! The content-addressed store over HTTP, and decoded pixels of a stored layer.
//!
//! # Blob responses (`GET|HEAD /v1/cas/{blake3}`)
//!
//! - `ETag: "<digest>"` (strong: the name is the content), `Cache-Control: public,
//!   max-age=31536000, immutable`, `Accept-Ranges: bytes`, `Vary: Accept-Encoding`.
//! - `If-None-Match` listing the ETag (or `*`) gives `304` with no body.
//! - One `Range: bytes=a-b | a- | -n` gives `206` with `Content-Range: bytes a-b/len`; a range
//!   starting past the end gives `416` with `Content-Range: bytes */len`. A header with several
//!   ranges, or one that does not parse, is ignored as RFC 9110 allows: `200` with the whole blob.
//! - Without a range, `Accept-Encoding` including `zstd` (q > 0) gives the stored file as is
//!   with `Content-Encoding: zstd` (the store's files are valid zstd streams: a skippable header
//!   frame then the data frame; they were verified when written; the client checks the digest).
//!   Otherwise the body is decompressed while streaming and verified as it goes: a blob found
//!   corrupt is quarantined and the connection is cut before the last byte.

use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::Response;
use cas::Digest;
use futures_util::{Stream, StreamExt};
use proto::api::BlobStored;
use tokio::io::AsyncReadExt;
use tracing::warn;

use crate::baker::BakeErrorKind;
use crate::state::lock;

use super::error::{HttpError, HttpResult, body_timeout, is_body_timeout, shown};
use super::{App, IMMUTABLE, json};

/// `GET /v1/pixels/{blake3}`: a published layer's texels as `kiln.pixels/1` (module
/// `proto::pixels`), decoded by the baker. Named by the source layer's digest, so the answer
/// never changes: the blob headers (strong ETag, immutable caching) apply, with the format in
/// the ETag (`"kiln.pixels/1:<digest>"`) since these are not the blob's own bytes.
pub(super) async fn pixels(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    // Half floats of smooth lightmaps compress two to three times; each encoding is its own
    // representation, so it has its own ETag (RFC 9110 section 8.8.3).
    let zstd = accepts_zstd(&headers);
    let etag = match zstd {
        true => format!("\"{}:{digest}:zstd\"", proto::pixels::FORMAT),
        false => format!("\"{}:{digest}\"", proto::pixels::FORMAT),
    };
    let hex = digest.to_hex();
    let found = {
        let levels = lock(&app.shared.levels);
        levels.by_id.values().find_map(|level| {
            let published = level.published.as_ref()?;
            published.manifest.lightmaps.iter().find_map(|page| {
                page.layers
                    .iter()
                    .find(|(_, f)| f.blake3 == hex)
                    .map(|(name, f)| (name.clone(), f.clone(), page.width, page.height))
            })
        })
    };
    let (name, file, width, height) = found.ok_or_else(|| {
        HttpError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!(
                "no published layer has digest {digest}; the layers are listed in \
                 GET /v1/levels/{{id}}"
            ),
        )
    })?;
    if etag_matches(&headers, &etag) {
        return build(
            Response::builder()
                .status(StatusCode::NOT_MODIFIED)
                .header(header::ETAG, &etag)
                .header(header::CACHE_CONTROL, IMMUTABLE)
                .header(header::VARY, "Accept-Encoding"),
            Body::empty(),
        );
    }
    let slot = app.expensive_slot().await?;
    let shared = app.shared.clone();
    let answer = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let px = shared
            .baker
            .pixels(&shared.store, &name, &file, width, height)?;
        if !zstd {
            return Ok(px);
        }
        zstd::bulk::compress(&px, PIXELS_ZSTD_LEVEL).map_err(|e| {
            crate::BakeError::new(BakeErrorKind::Io, format!("compressing the pixels: {e}"))
        })
    })
    .await?;
    let bytes = answer.map_err(|e| match e.kind() {
        BakeErrorKind::NotFound => {
            HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
        }
        BakeErrorKind::InvalidLevel => HttpError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "not_an_image",
            e.to_string(),
        ),
        _ => HttpError::internal(e.to_string()),
    })?;
    let mut response = Response::builder()
        .status(StatusCode::OK)
        .header(header::CONTENT_TYPE, "application/octet-stream")
        .header(header::ETAG, &etag)
        .header(header::CACHE_CONTROL, IMMUTABLE)
        .header(header::VARY, "Accept-Encoding")
        .header("x-kiln-pixels", proto::pixels::FORMAT)
        .header(header::CONTENT_LENGTH, bytes.len());
    if zstd {
        response = response.header(header::CONTENT_ENCODING, "zstd");
    }
    build(response, Body::from(bytes))
}

/// zstd level of the pixel route's `Content-Encoding: zstd` answers: zstd's own default, a few
/// hundred MB/s, so a page's pixels cost milliseconds to compress.
const PIXELS_ZSTD_LEVEL: i32 = 3;

fn parse_digest(text: &str) -> HttpResult<Digest> {
    text.parse().map_err(|_| {
        HttpError::new(
            StatusCode::BAD_REQUEST,
            "bad_digest",
            format!(
                "`{}` is not a BLAKE3 digest: use 64 lowercase hex digits",
                shown(text)
            ),
        )
    })
}

/// A parsed `Range` header against a blob of `len` bytes.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum RangeSpec {
    /// No range, several ranges, or one that does not parse: the whole blob.
    Full,
    /// Bytes `start..=end`.
    Single(u64, u64),
    /// A well-formed single range that selects nothing.
    Unsatisfiable,
}

/// Parses `bytes=a-b`, `bytes=a-` and `bytes=-n` (see the module docs).
pub(crate) fn parse_range(value: &str, len: u64) -> RangeSpec {
    let Some(spec) = value.trim().strip_prefix("bytes=") else {
        return RangeSpec::Full;
    };
    if spec.contains(',') {
        return RangeSpec::Full;
    }
    let Some((a, b)) = spec.trim().split_once('-') else {
        return RangeSpec::Full;
    };
    let (a, b) = (a.trim(), b.trim());
    let num = |s: &str| -> Option<u64> {
        (!s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()))
            .then(|| s.parse().ok())
            .flatten()
    };
    match (a.is_empty(), b.is_empty()) {
        (true, true) => RangeSpec::Full,
        (true, false) => match num(b) {
            None => RangeSpec::Full,
            Some(0) => RangeSpec::Unsatisfiable,
            Some(_) if len == 0 => RangeSpec::Unsatisfiable,
            Some(n) => RangeSpec::Single(len - n.min(len), len - 1),
        },
        (false, _) => {
            let Some(start) = num(a) else {
                return RangeSpec::Full;
            };
            let end = if b.is_empty() {
                u64::MAX
            } else {
                match num(b) {
                    Some(end) if end >= start => end,
                    _ => return RangeSpec::Full,
                }
            };
            if start >= len {
                RangeSpec::Unsatisfiable
            } else {
                RangeSpec::Single(start, end.min(len - 1))
            }
        }
    }
}

fn accepts_zstd(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|item| {
            let mut parts = item.split(';');
            let name = parts.next().unwrap_or("").trim();
            let q_zero = parts.any(|p| {
                p.trim()
                    .strip_prefix("q=")
                    .and_then(|q| q.trim().parse::<f32>().ok())
                    .is_some_and(|q| q <= 0.0)
            });
            name.eq_ignore_ascii_case("zstd") && !q_zero
        })
}

pub(crate) fn etag_matches(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim())
        .any(|t| t == "*" || t == etag || t.strip_prefix("W/") == Some(etag))
}

fn blob_headers(
    builder: axum::http::response::Builder,
    etag: &str,
) -> axum::http::response::Builder {
    builder
        .header(header::ETAG, etag)
        .header(header::CACHE_CONTROL, IMMUTABLE)
        .header(header::ACCEPT_RANGES, "bytes")
        .header(header::VARY, "Accept-Encoding")
}

pub(super) fn build(builder: axum::http::response::Builder, body: Body) -> HttpResult<Response> {
    builder
        .body(body)
        .map_err(|e| HttpError::internal(format!("building the response: {e}")))
}

async fn blob_len(app: &App, digest: Digest) -> HttpResult<u64> {
    let store = app.shared.store.clone();
    tokio::task::spawn_blocking(move || store.len_of(&digest))
        .await?
        .map_err(HttpError::from)
}

pub(super) async fn head_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let len = blob_len(&app, digest).await?;
    let etag = format!("\"{digest}\"");
    if etag_matches(&headers, &etag) {
        return build(
            blob_headers(Response::builder().status(StatusCode::NOT_MODIFIED), &etag),
            Body::empty(),
        );
    }
    build(
        blob_headers(Response::builder().status(StatusCode::OK), &etag)
            .header(header::CONTENT_TYPE, "application/octet-stream")
            .header(header::CONTENT_LENGTH, len),
        Body::empty(),
    )
}

pub(super) async fn get_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let len = blob_len(&app, digest).await?;
    let etag = format!("\"{digest}\"");
    if etag_matches(&headers, &etag) {
        return build(
            blob_headers(Response::builder().status(StatusCode::NOT_MODIFIED), &etag),
            Body::empty(),
        );
    }
    let range = headers
        .get(header::RANGE)
        .and_then(|v| v.to_str().ok())
        .map_or(RangeSpec::Full, |v| parse_range(v, len));
    let store = app.shared.store.clone();
    match range {
        RangeSpec::Unsatisfiable => Err(HttpError::new(
            StatusCode::RANGE_NOT_SATISFIABLE,
            "bad_range",
            format!("the range selects no byte of a {len}-byte blob"),
        )
        .with_header(header::CONTENT_RANGE, format!("bytes */{len}"))),
        RangeSpec::Single(start, end) => {
            let n = end - start + 1;
            let bytes =
                tokio::task::spawn_blocking(move || store.get_range(&digest, start, n)).await??;
            build(
                blob_headers(
                    Response::builder().status(StatusCode::PARTIAL_CONTENT),
                    &etag,
                )
                .header(header::CONTENT_TYPE, "application/octet-stream")
                .header(header::CONTENT_RANGE, format!("bytes {start}-{end}/{len}"))
                .header(header::CONTENT_LENGTH, n),
                Body::from(bytes),
            )
        }
        RangeSpec::Full if accepts_zstd(&headers) => {
            let path = store.blob_path(&digest);
            let file = tokio::fs::File::open(&path).await.map_err(|_| {
                HttpError::new(
                    StatusCode::NOT_FOUND,
                    "not_found",
                    format!("blob {digest} is gone"),
                )
            })?;
            let size = file
                .metadata()
                .await
                .map_err(|e| HttpError::internal(format!("reading blob {digest}: {e}")))?
                .len();
            build(
                blob_headers(Response::builder().status(StatusCode::OK), &etag)
                    .header(header::CONTENT_TYPE, "application/octet-stream")
                    .header(header::CONTENT_ENCODING, "zstd")
                    .header(header::CONTENT_LENGTH, size),
                Body::from_stream(file_stream(file)),
            )
        }
        RangeSpec::Full => {
            let reader = tokio::task::spawn_blocking(move || store.reader(&digest)).await??;
            build(
                blob_headers(Response::builder().status(StatusCode::OK), &etag)
                    .header(header::CONTENT_TYPE, "application/octet-stream")
                    .header(header::CONTENT_LENGTH, len),
                Body::from_stream(blob_stream(reader)),
            )
        }
    }
}

/// Streams a file in 64 KiB chunks.
fn file_stream(file: tokio::fs::File) -> impl Stream<Item = std::io::Result<Bytes>> + Send {
    futures_util::stream::unfold(Some(file), |file| async move {
        let mut file = file?;
        let mut buf = vec![0u8; 64 * 1024];
        match file.read(&mut buf).await {
            Ok(0) => None,
            Ok(n) => {
                buf.truncate(n);
                Some((Ok(Bytes::from(buf)), Some(file)))
            }
            Err(e) => Some((Err(e), None)),
        }
    })
}

/// Streams a verifying blob reader from a blocking thread through a small channel.
fn blob_stream(mut reader: cas::BlobReader) -> impl Stream<Item = std::io::Result<Bytes>> + Send {
    let (tx, rx) = tokio::sync::mpsc::channel::<std::io::Result<Bytes>>(4);
    tokio::task::spawn_blocking(move || {
        use std::io::Read;
        loop {
            let mut buf = vec![0u8; 256 * 1024];
            match reader.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    buf.truncate(n);
                    if tx.blocking_send(Ok(Bytes::from(buf))).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    warn!(digest = %reader.digest(), error = %e, "blob failed verification while streaming");
                    let _ = tx.blocking_send(Err(e));
                    return;
                }
            }
        }
    });
    futures_util::stream::unfold(rx, |mut rx| async move {
        rx.recv().await.map(|item| (item, rx))
    })
}

pub(super) async fn put_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
    body: Body,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let limit = app.shared.max_upload_bytes;
    let too_large = || {
        HttpError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "too_large",
            format!("blob uploads are limited to {limit} bytes (set by the daemon's config)"),
        )
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit) {
        return Err(too_large());
    }
    // Spool to an anonymous temp file in the cache folder: bounded memory for any size.
    let root = app.shared.store.root().to_path_buf();
    let spool = tokio::task::spawn_blocking(move || tempfile::tempfile_in(root))
        .await?
        .map_err(|e| HttpError::storage("cannot spool the upload", &e))?;
    let mut spool = tokio::fs::File::from_std(spool);
    let mut stream = body.into_data_stream();
    let mut received: u64 = 0;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| {
            if is_body_timeout(&e) {
                body_timeout(&app)
            } else {
                HttpError::new(
                    StatusCode::BAD_REQUEST,
                    "bad_body",
                    format!("reading the upload: {e}"),
                )
            }
        })?;
        received += chunk.len() as u64;
        if received > limit {
            return Err(too_large());
        }
        tokio::io::AsyncWriteExt::write_all(&mut spool, &chunk)
            .await
            .map_err(|e| HttpError::storage("spooling the upload", &e))?;
    }
    tokio::io::AsyncWriteExt::flush(&mut spool)
        .await
        .map_err(|e| HttpError::storage("spooling the upload", &e))?;
    let mut spool = spool.into_std().await;
    let store = app.shared.store.clone();
    // The store says whether this call created the blob (decided by the rename itself), so
    // among concurrent uploads of one digest exactly one gets 201.
    let outcome = tokio::task::spawn_blocking(move || {
        use std::io::Seek;
        spool
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| HttpError::internal(e.to_string()))?;
        store
            .put_reader_expecting_outcome(spool, &digest)
            .map_err(HttpError::from)
    })
    .await??;
    let status = match outcome {
        cas::PutOutcome::Created => StatusCode::CREATED,
        cas::PutOutcome::Existed => StatusCode::OK,
    };
    Ok(json(
        status,
        &BlobStored {
            digest: digest.to_hex(),
            bytes: received,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    #[test]
    fn ranges_follow_rfc_9110() {
        // A 100-byte blob: bytes 0..=99.
        assert_eq!(parse_range("bytes=0-9", 100), RangeSpec::Single(0, 9));
        assert_eq!(parse_range("bytes=90-", 100), RangeSpec::Single(90, 99));
        assert_eq!(parse_range("bytes=90-1000", 100), RangeSpec::Single(90, 99));
        // The last 10 bytes; a suffix longer than the blob is the whole blob.
        assert_eq!(parse_range("bytes=-10", 100), RangeSpec::Single(90, 99));
        assert_eq!(parse_range("bytes=-1000", 100), RangeSpec::Single(0, 99));
        assert_eq!(parse_range("bytes=100-", 100), RangeSpec::Unsatisfiable);
        assert_eq!(parse_range("bytes=-0", 100), RangeSpec::Unsatisfiable);
        assert_eq!(parse_range("bytes=0-1,5-6", 100), RangeSpec::Full);
        assert_eq!(parse_range("bytes=5-1", 100), RangeSpec::Full);
        assert_eq!(parse_range("items=0-1", 100), RangeSpec::Full);
        assert_eq!(parse_range("bytes=0-0", 0), RangeSpec::Unsatisfiable);
    }

    proptest::proptest! {
        /// Any satisfiable single range selects bytes inside the blob, starting where asked,
        /// and never more than asked for.
        #[test]
        fn single_ranges_stay_inside_the_blob(len in 1u64..10_000, a in 0u64..12_000, extra in 0u64..12_000) {
            let b = a + extra;
            match parse_range(&format!("bytes={a}-{b}"), len) {
                RangeSpec::Single(s, e) => {
                    proptest::prop_assert!(a < len);
                    proptest::prop_assert_eq!(s, a);
                    proptest::prop_assert_eq!(e, b.min(len - 1));
                }
                RangeSpec::Unsatisfiable => proptest::prop_assert!(a >= len),
                RangeSpec::Full => proptest::prop_assert!(false, "a well-formed range was ignored"),
            }
        }
    }

    #[test]
    fn zstd_negotiation_honours_q_zero() {
        let mut h = HeaderMap::new();
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("gzip, zstd;q=0.5"),
        );
        assert!(accepts_zstd(&h));
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("gzip, zstd;q=0"),
        );
        assert!(!accepts_zstd(&h));
        h.insert(header::ACCEPT_ENCODING, HeaderValue::from_static("gzip"));
        assert!(!accepts_zstd(&h));
    }
}
