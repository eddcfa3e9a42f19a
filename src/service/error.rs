//! The one error type of the HTTP API: every failure a handler reports becomes a JSON body
//! `{"error": "...", "field": "/json/pointer", "limit": "..."}` with the matching status code, so
//! clients parse a single shape whatever went wrong.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::dem::SpecError;

/// An API failure: the status, a human-readable reason and optionally the offending field.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: StatusCode,
    pub error: String,
    /// JSON pointer into the request (spec errors) or the query parameter name.
    pub field: Option<String>,
    /// Name of the server limit that was exceeded (`max_particles`, `max_stages`,
    /// `max_steps_per_stage`).
    pub limit: Option<String>,
    /// Seconds for a `Retry-After` header (queue full).
    pub retry_after: Option<u64>,
}

/// The JSON body of an error response (schema `Error` in `api/openapi.yaml`).
#[derive(Serialize)]
struct ErrorBody<'a> {
    error: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    field: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    limit: Option<&'a str>,
}

impl ApiError {
    pub fn new(status: StatusCode, error: impl Into<String>) -> Self {
        Self {
            status,
            error: error.into(),
            field: None,
            limit: None,
            retry_after: None,
        }
    }

    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    pub fn bad_request(error: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, error)
    }

    pub fn not_found(error: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, error)
    }

    pub fn conflict(error: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, error)
    }

    pub fn unprocessable(error: impl Into<String>, field: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, error).with_field(field)
    }

    /// A request that exceeds a configurable server limit: 422 naming the limit.
    pub fn limit(limit: &str, error: impl Into<String>, field: impl Into<String>) -> Self {
        let mut e = Self::unprocessable(error, field);
        e.limit = Some(limit.to_string());
        e
    }

    /// The queue is full: 503 with `Retry-After`.
    pub fn queue_full(capacity: usize, retry_after: u64) -> Self {
        let mut e = Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            format!("the job queue is full ({capacity} jobs waiting); retry later"),
        );
        e.retry_after = Some(retry_after);
        e
    }

    pub fn internal(error: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, error)
    }

    pub fn unauthorized() -> Self {
        Self::new(
            StatusCode::UNAUTHORIZED,
            "this route requires the header `Authorization: Bearer <token>`",
        )
    }
}

impl From<SpecError> for ApiError {
    fn from(e: SpecError) -> Self {
        Self::unprocessable(e.message, e.field)
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.status, self.error)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status == StatusCode::SERVICE_UNAVAILABLE {
            tracing::warn!(status = %self.status, error = %self.error, "request refused");
        } else if self.status.is_server_error() {
            tracing::error!(status = %self.status, error = %self.error, "request failed");
        } else {
            tracing::debug!(status = %self.status, error = %self.error, "request rejected");
        }
        let body = ErrorBody {
            error: &self.error,
            field: self.field.as_deref(),
            limit: self.limit.as_deref(),
        };
        let mut response = (self.status, axum::Json(body)).into_response();
        if let Some(secs) = self.retry_after {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        if self.status == StatusCode::UNAUTHORIZED {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

/// Handler result type.
pub type ApiResult<T> = Result<T, ApiError>;
