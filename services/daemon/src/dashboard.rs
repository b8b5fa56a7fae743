//! The lighting dashboard: `GET /` and `GET /ui/{file}`, files embedded in the binary.
//!
//! The page (folder `services/daemon/dashboard/`) is plain HTML, CSS and native ES modules: no
//! build step, no CDN, no library, the same bytes in every build. One module per panel
//! (`levels.js`, `jobs.js`, `viewer.js`, `texel.js`, `health.js`), `api.js` the only one that
//! knows the routes of `proto/openapi.yaml`, `app.js` the state derived from `/v1/events`.
//! The page only reads; its one action (rebake) asks for the token and sends it as
//! `Authorization: Bearer`, never in a URL.
//!
//! Every answer carries a strict Content-Security-Policy ([`CSP`]): scripts, styles and
//! connections from the daemon's own origin only, no inline script or style, no plugins, no
//! framing, no forms; with `X-Content-Type-Options: nosniff` and `Referrer-Policy:
//! no-referrer`. The files are revalidated (`Cache-Control: no-cache`) against a strong ETag,
//! the BLAKE3 of their bytes, so a new daemon build is picked up at the next load.

use std::sync::LazyLock;

use axum::body::Body;
use axum::extract::Path;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};

/// The page's Content-Security-Policy.
pub const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; \
     img-src 'self' data:; connect-src 'self'; base-uri 'none'; form-action 'none'; \
     frame-ancestors 'none'";

/// One embedded file: name under `/ui/`, media type, bytes.
struct Asset {
    name: &'static str,
    media: &'static str,
    bytes: &'static [u8],
}

const JS: &str = "text/javascript; charset=utf-8";

/// Every file of the page (`index.html` is served at `/`).
static ASSETS: &[Asset] = &[
    Asset {
        name: "index.html",
        media: "text/html; charset=utf-8",
        bytes: include_bytes!("../dashboard/index.html"),
    },
    Asset {
        name: "style.css",
        media: "text/css; charset=utf-8",
        bytes: include_bytes!("../dashboard/style.css"),
    },
    Asset {
        name: "favicon.svg",
        media: "image/svg+xml",
        bytes: include_bytes!("../dashboard/favicon.svg"),
    },
    Asset {
        name: "app.js",
        media: JS,
        bytes: include_bytes!("../dashboard/app.js"),
    },
    Asset {
        name: "api.js",
        media: JS,
        bytes: include_bytes!("../dashboard/api.js"),
    },
    Asset {
        name: "levels.js",
        media: JS,
        bytes: include_bytes!("../dashboard/levels.js"),
    },
    Asset {
        name: "jobs.js",
        media: JS,
        bytes: include_bytes!("../dashboard/jobs.js"),
    },
    Asset {
        name: "viewer.js",
        media: JS,
        bytes: include_bytes!("../dashboard/viewer.js"),
    },
    Asset {
        name: "tonemap.js",
        media: JS,
        bytes: include_bytes!("../dashboard/tonemap.js"),
    },
    Asset {
        name: "texel.js",
        media: JS,
        bytes: include_bytes!("../dashboard/texel.js"),
    },
    Asset {
        name: "health.js",
        media: JS,
        bytes: include_bytes!("../dashboard/health.js"),
    },
];

/// The ETag of each asset, in [`ASSETS`] order.
static ETAGS: LazyLock<Vec<String>> = LazyLock::new(|| {
    ASSETS
        .iter()
        .map(|a| format!("\"{}\"", blake3::hash(a.bytes).to_hex()))
        .collect()
});

fn answer(index: usize, headers: &HeaderMap) -> Response {
    let asset = &ASSETS[index];
    let etag = &ETAGS[index];
    let not_modified = crate::http::etag_matches(headers, etag);
    let builder = Response::builder()
        .header(header::ETAG, etag.as_str())
        .header(header::CACHE_CONTROL, "no-cache")
        .header(header::CONTENT_SECURITY_POLICY, CSP)
        .header(header::X_CONTENT_TYPE_OPTIONS, "nosniff")
        .header(header::REFERRER_POLICY, "no-referrer")
        .header(header::X_FRAME_OPTIONS, "DENY");
    let built = if not_modified {
        builder.status(StatusCode::NOT_MODIFIED).body(Body::empty())
    } else {
        builder
            .status(StatusCode::OK)
            .header(header::CONTENT_TYPE, asset.media)
            .body(Body::from(asset.bytes))
    };
    built.unwrap_or_else(|_| StatusCode::INTERNAL_SERVER_ERROR.into_response())
}

/// `GET /`: the dashboard page.
pub(crate) async fn index(headers: HeaderMap) -> Response {
    answer(0, &headers)
}

/// `GET /ui/{file}`: one of the page's files; any other name is a JSON `404`.
pub(crate) async fn asset(Path(file): Path<String>, headers: HeaderMap) -> Response {
    match ASSETS.iter().position(|a| a.name == file) {
        Some(i) => answer(i, &headers),
        None => crate::http::not_found_named(&format!("/ui/{file}")).into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `/ui/` file the page names exists here, and nothing the page loads is inline or
    /// from another origin (what the CSP would block).
    #[test]
    fn the_page_names_only_embedded_files() {
        let html = std::str::from_utf8(ASSETS[0].bytes).unwrap();
        assert!(!html.contains("<script>"), "inline script in index.html");
        assert!(!html.contains(" style="), "inline style in index.html");
        assert!(!html.contains("http://") && !html.contains("https://"));
        for a in ASSETS {
            let text = String::from_utf8_lossy(a.bytes);
            let named = text
                .match_indices("/ui/")
                .map(|(i, _)| i + 4)
                .chain(text.match_indices("from './").map(|(i, _)| i + 8));
            for i in named {
                let rest = &text[i..];
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
                    .collect();
                if name.is_empty() {
                    continue;
                }
                assert!(
                    ASSETS.iter().any(|b| b.name == name),
                    "{} names /ui/{name}, which is not embedded",
                    a.name
                );
            }
            assert!(!text.contains("eval("), "{} calls eval", a.name);
        }
    }
}
