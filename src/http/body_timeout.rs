//! The body-read timeout (`--body-read-timeout-secs`): a request's whole
//! body must arrive within the limit, counted from the moment its headers
//! have been read. hyper's header-read timeout ends when the headers do, so
//! without this a client could send its headers and then its body a byte a
//! second, holding a connection (and a place under `--max-connections`) as
//! long as it liked.
//!
//! One middleware for every route ([`shed_slow_bodies`]): it wraps the body
//! in [`Deadline`], which fails once the limit has passed while the reader
//! is still waiting for the client. The extractor reading the body then
//! fails, so the handler stops before it stores anything, and whatever it
//! answered is replaced by 408 `request_timeout`, sent with `Connection:
//! close`: the rest of the body is never read, so the connection cannot
//! carry another request.

use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::{Request, State};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use hyper::body::{Body as HttpBody, Frame, SizeHint};
use tokio::time::Sleep;

use super::error::ApiError;

/// The time a request's body has to arrive, the middleware's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyReadTimeout(pub Duration);

/// The error a [`Deadline`] body fails with: its limit passed before the
/// body's end arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the request body did not arrive within {0:?}")]
pub struct BodyReadTimedOut(pub Duration);

/// Bounds the time the request's body has to arrive (see the module's
/// doc). A request without a body passes untouched, so that a GET costs no
/// timer.
pub async fn shed_slow_bodies(
    State(BodyReadTimeout(limit)): State<BodyReadTimeout>,
    request: Request,
    next: Next,
) -> Response {
    if request.body().is_end_stream() {
        return next.run(request).await;
    }
    let expired = Arc::new(AtomicBool::new(false));
    let request = request.map(|body| {
        Body::new(Deadline {
            inner: body,
            sleep: Box::pin(tokio::time::sleep(limit)),
            limit,
            expired: expired.clone(),
        })
    });
    let response = next.run(request).await;
    // Set only when the reader was given the error, i.e. it never saw the
    // whole body: whatever the handler made of that, the answer is the
    // timeout.
    if expired.load(Ordering::Acquire) {
        return ApiError::BodyReadTimeout { limit }.into_response();
    }
    response
}

/// A request body that fails with [`BodyReadTimedOut`] when its reader is
/// waiting for the client after `sleep` has ended.
struct Deadline {
    inner: Body,
    /// Boxed, so that the body stays `Unpin` (tokio's timer is not).
    sleep: Pin<Box<Sleep>>,
    limit: Duration,
    /// Raised when the error is handed to the reader.
    expired: Arc<AtomicBool>,
}

impl HttpBody for Deadline {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let this = &mut *self;
        // What has arrived is handed on even past the limit: the limit is
        // on waiting for the client, and a frame already here is no wait.
        // (With the body limit, what can be here at once is bounded.)
        if let Poll::Ready(frame) = Pin::new(&mut this.inner).poll_frame(cx) {
            return Poll::Ready(frame);
        }
        match this.sleep.as_mut().poll(cx) {
            Poll::Ready(()) => {
                this.expired.store(true, Ordering::Release);
                Poll::Ready(Some(Err(axum::Error::new(BodyReadTimedOut(this.limit)))))
            }
            // Both registered this task to be woken: by the next bytes or
            // by the timer, whichever comes first.
            Poll::Pending => Poll::Pending,
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::StatusCode;
    use axum::routing::post;
    use axum::Router;
    use tower::ServiceExt;

    /// An app whose one route reads the whole body and answers its length.
    fn app(limit: Duration) -> Router {
        Router::new()
            .route("/", post(|body: Bytes| async move { body.len().to_string() }))
            .layer(axum::middleware::from_fn_with_state(
                BodyReadTimeout(limit),
                shed_slow_bodies,
            ))
    }

    /// A body of `left` one-byte chunks, one every `gap`.
    struct Trickle {
        left: usize,
        gap: Duration,
        sleep: Pin<Box<Sleep>>,
    }

    impl Trickle {
        fn body(chunks: usize, gap: Duration) -> Body {
            Body::new(Trickle {
                left: chunks,
                gap,
                sleep: Box::pin(tokio::time::sleep(gap)),
            })
        }
    }

    impl HttpBody for Trickle {
        type Data = Bytes;
        type Error = std::io::Error;

        fn poll_frame(
            mut self: Pin<&mut Self>,
            cx: &mut Context<'_>,
        ) -> Poll<Option<Result<Frame<Bytes>, std::io::Error>>> {
            if self.left == 0 {
                return Poll::Ready(None);
            }
            if self.sleep.as_mut().poll(cx).is_pending() {
                return Poll::Pending;
            }
            self.left -= 1;
            let next = tokio::time::Instant::now() + self.gap;
            self.sleep.as_mut().reset(next);
            Poll::Ready(Some(Ok(Frame::data(Bytes::from_static(b"x")))))
        }

        fn is_end_stream(&self) -> bool {
            self.left == 0
        }
    }

    async fn answer(limit: Duration, body: Body) -> (StatusCode, Option<String>, String) {
        let request = Request::post("/").body(body).unwrap();
        let response = app(limit).oneshot(request).await.unwrap();
        let status = response.status();
        let connection = response
            .headers()
            .get("connection")
            .map(|v| v.to_str().unwrap().to_string());
        let bytes = axum::body::to_bytes(response.into_body(), 1 << 16).await.unwrap();
        (status, connection, String::from_utf8_lossy(&bytes).into_owned())
    }

    #[tokio::test]
    async fn a_body_that_arrives_within_the_limit_is_read_whole() {
        let (status, connection, text) = answer(
            Duration::from_secs(5),
            Trickle::body(3, Duration::from_millis(20)),
        )
        .await;
        assert_eq!((status, connection, text.as_str()), (StatusCode::OK, None, "3"));
    }

    #[tokio::test]
    async fn a_body_still_arriving_at_the_limit_is_answered_408_and_the_connection_closed() {
        let (status, connection, text) = answer(
            Duration::from_millis(200),
            Trickle::body(100, Duration::from_millis(50)),
        )
        .await;
        assert_eq!(status, StatusCode::REQUEST_TIMEOUT, "{text}");
        assert_eq!(connection.as_deref(), Some("close"));
        let body: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(body["error"]["code"], "request_timeout", "{text}");
        assert!(
            body["error"]["message"]
                .as_str()
                .unwrap()
                .contains("--body-read-timeout-secs"),
            "{text}"
        );
    }

    #[tokio::test]
    async fn a_request_without_a_body_is_not_timed() {
        let (status, _, text) = answer(Duration::from_millis(1), Body::empty()).await;
        assert_eq!((status, text.as_str()), (StatusCode::OK, "0"));
    }
}
