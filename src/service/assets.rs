//! The status page: every file of `static/` embedded at build time (by `build.rs`) and served
//! at `GET /` (index.html) and `GET /static/{*path}` with its content type.

use axum::extract::Path;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};

use super::error::ApiError;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/assets.rs"));
}

/// The bytes of an embedded file, by its path under `static/`.
pub fn file(path: &str) -> Option<&'static [u8]> {
    embedded::FILES
        .iter()
        .find(|(p, _)| *p == path)
        .map(|(_, bytes)| *bytes)
}

/// Content type from the file extension.
pub fn content_type(path: &str) -> &'static str {
    match path.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("ico") => "image/x-icon",
        Some("txt") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

fn serve_file(path: &str) -> Result<Response, ApiError> {
    let bytes = file(path).ok_or_else(|| ApiError::not_found(format!("no file {path:?}")))?;
    Ok((
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(content_type(path)),
            ),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        bytes,
    )
        .into_response())
}

/// `GET /`: the status page.
pub async fn index() -> Result<Response, ApiError> {
    serve_file("index.html")
}

/// `GET /static/{*path}`: a page file.
pub async fn static_file(Path(path): Path<String>) -> Result<Response, ApiError> {
    serve_file(&path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_files_are_embedded() {
        for f in ["index.html", "app.js", "style.css"] {
            assert!(file(f).is_some(), "{f} embedded");
        }
        assert!(file("../Cargo.toml").is_none());
        assert_eq!(content_type("app.js"), "text/javascript; charset=utf-8");
    }
}
