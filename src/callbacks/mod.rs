//! Callback deliveries: the worker that POSTs a finished job's view to its
//! `callback_url`, signed ([`signature`]), to a target checked after name
//! resolution ([`resolve`]).
//!
//! - The delivery's state lives in the job's record and changes only by
//!   the model's methods ([`crate::jobs::callback`]); this worker takes a
//!   due delivery from the store under a lease (so that one instance makes
//!   each attempt), makes the attempt, and has the store record its outcome.
//! - Attempts run as tokio tasks, a few at once, so that a receiver that
//!   answers slowly holds up no other delivery; every store call runs on
//!   tokio's blocking pool. A job that ends on this instance wakes the
//!   worker; deliveries due later, or whose job ended on another instance,
//!   are found by polling the store a few times a second.
//! - An attempt is the job's view as `GET /v1/jobs/{id}` answers it at that
//!   moment (its callback `pending`, this attempt counted), with
//!   `Content-Type: application/json` and `Bpu-Ssp-Signature`. Redirects
//!   are not followed and no proxy is used: the service connects to the
//!   receiver's checked address itself. A 2xx answer within
//!   [`ATTEMPT_TIMEOUT`] delivers it; anything else is a failed attempt,
//!   with its reason in `last_error`.
//! - Delivery is at least once: an instance that dies after the receiver's
//!   2xx and before recording it leaves the delivery to be made again.
//!   Receivers deduplicate by the job's `id`.

pub mod resolve;
pub mod signature;

use std::sync::Arc;
use std::time::Duration;

use chrono::Utc;
use tokio::sync::{watch, Notify};
use tokio::task::JoinSet;
use url::{Host, Url};

use self::resolve::CheckedResolver;
use self::signature::{CallbackSecret, SIGNATURE_HEADER};
use crate::jobs::callback::{
    check_target, Attempt, AttemptOutcome, Backoff, DeliveryState, TargetError, ATTEMPT_TIMEOUT,
    DELIVERY_LEASE,
};
use crate::jobs::model::{Job, JobId};
use crate::jobs::store::{ClaimedDelivery, JobStore, StoreError};
use crate::observability::metrics;

/// How often the worker looks for due deliveries it was not told about.
pub const POLL_INTERVAL: Duration = Duration::from_millis(250);
/// Most attempts in flight at once on one instance.
pub const MAX_IN_FLIGHT: usize = 4;
/// Longest `last_error` kept, so that a receiver's long error cannot bloat
/// the record.
const MAX_ERROR_CHARS: usize = 500;
/// How long recording an outcome is retried while the store is down (the
/// lease then lapses and the attempt is made again).
const RECORD_RETRY: Duration = Duration::from_secs(15);

/// The job's view as the body of a delivery: the same JSON as `GET
/// /v1/jobs/{id}`. (A function, so that the worker need not know the wire
/// types.)
pub type ViewBody = Arc<dyn Fn(&Job) -> Vec<u8> + Send + Sync>;

/// What the worker needs to know.
#[derive(Clone)]
pub struct DelivererConfig {
    /// The secret deliveries are signed with; without one, attempts fail
    /// (jobs with a callback are refused at submission then).
    pub secret: Option<CallbackSecret>,
    /// Whether loopback, private and link-local targets are allowed.
    pub allow_private: bool,
    /// This instance's name in the leases.
    pub instance: String,
    /// When failed attempts are made again.
    pub backoff: Backoff,
    /// The body of a delivery.
    pub view: ViewBody,
}

struct Inner {
    store: Arc<dyn JobStore>,
    client: reqwest::Client,
    config: DelivererConfig,
    ended: Arc<Notify>,
    stop: watch::Sender<bool>,
}

/// The delivery worker; cheap to clone.
#[derive(Clone)]
pub struct Deliverer {
    inner: Arc<Inner>,
    done: watch::Receiver<bool>,
}

/// Runs `f` on tokio's blocking pool and awaits it.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, String> {
    tokio::task::spawn_blocking(f).await.map_err(|e| e.to_string())
}

/// The client of the deliveries: checked name resolution, no redirects, no
/// proxy, the attempt's time limit.
pub fn client(allow_private: bool) -> Result<reqwest::Client, String> {
    reqwest::Client::builder()
        .dns_resolver(Arc::new(CheckedResolver { allow_private }))
        // A redirect could lead anywhere, an address included, which the
        // resolver would not see; a 3xx is a failed attempt.
        .redirect(reqwest::redirect::Policy::none())
        // A proxy would resolve the receiver itself, unchecked.
        .no_proxy()
        .timeout(ATTEMPT_TIMEOUT)
        .user_agent(concat!("bpu-ssp/", env!("CARGO_PKG_VERSION"), " (callbacks)"))
        .build()
        .map_err(|e| format!("cannot build the callback client: {e}"))
}

impl Deliverer {
    /// Starts the worker on the current tokio runtime (call it from within
    /// one, a blocking thread of it included). At the start of the only
    /// process using the store, the attempts a stopped process had in
    /// flight are due again at once. `ended` is notified when a job ends
    /// here ([`crate::jobs::Runner::job_ended`]). Blocking, like
    /// [`crate::jobs::Runner::start`].
    pub fn start(
        config: DelivererConfig,
        store: Arc<dyn JobStore>,
        ended: Arc<Notify>,
    ) -> Result<Self, String> {
        if !store.is_shared() {
            let n = store
                .release_deliveries()
                .map_err(|e| format!("cannot recover the stored callbacks: {e}"))?;
            if n > 0 {
                tracing::info!(
                    callbacks = n,
                    "callback attempts interrupted by the last stop are due again"
                );
            }
        }
        let client = client(config.allow_private)?;
        let runtime = tokio::runtime::Handle::try_current()
            .map_err(|_| "the callback worker needs a tokio runtime".to_string())?;
        let (stop, _) = watch::channel(false);
        let (finished, done) = watch::channel(false);
        let inner = Arc::new(Inner {
            store,
            client,
            config,
            ended,
            stop,
        });
        let worker = inner.clone();
        runtime.spawn(async move {
            worker.run().await;
            // Let go of the store before saying so, as the job workers do.
            drop(worker);
            let _ = finished.send(true);
        });
        Ok(Deliverer { inner, done })
    }

    /// Stops taking deliveries and waits up to `wait` for the attempts in
    /// flight (each ends within [`ATTEMPT_TIMEOUT`]). Returns whether the
    /// worker had stopped by then.
    pub async fn shutdown(&self, wait: Duration) -> bool {
        self.begin_shutdown();
        let mut done = self.done.clone();
        let stopped = tokio::time::timeout(wait, done.wait_for(|d| *d)).await.is_ok();
        stopped
    }

    /// The first half of [`Deliverer::shutdown`], for callers that cannot
    /// await.
    pub fn begin_shutdown(&self) {
        self.inner.stop.send_replace(true);
    }
}

impl Inner {
    fn stopping(&self) -> bool {
        *self.stop.borrow()
    }

    async fn run(self: &Arc<Self>) {
        let mut stop = self.stop.subscribe();
        let mut in_flight = JoinSet::new();
        while !self.stopping() {
            while in_flight.len() < MAX_IN_FLIGHT && !self.stopping() {
                let (store, owner) = (self.store.clone(), self.config.instance.clone());
                match blocking(move || store.claim_delivery(&owner, DELIVERY_LEASE)).await {
                    Ok(Ok(Some(claimed))) => {
                        let me = self.clone();
                        in_flight.spawn(async move { me.attempt(claimed).await });
                    }
                    Ok(Ok(None)) => break,
                    Ok(Err(e)) => {
                        tracing::warn!(error = %e, "cannot take a due callback");
                        break;
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "the callback claim failed");
                        break;
                    }
                }
            }
            tokio::select! {
                _ = self.ended.notified() => {}
                _ = tokio::time::sleep(POLL_INTERVAL) => {}
                Some(_) = in_flight.join_next(), if !in_flight.is_empty() => {}
                _ = stop.changed() => {}
            }
        }
        // Let the attempts in flight end and record their outcome, so that
        // none is left to its lease; each is bounded by its time limit.
        let drained = tokio::time::timeout(ATTEMPT_TIMEOUT + Duration::from_secs(2), async {
            while in_flight.join_next().await.is_some() {}
        })
        .await;
        if drained.is_err() {
            tracing::warn!("callback attempts still in flight at exit; their leases will lapse");
            in_flight.abort_all();
        }
    }

    async fn attempt(&self, claimed: ClaimedDelivery) {
        let ClaimedDelivery { job, attempt } = claimed;
        let id = job.id;
        let error = match &self.config.secret {
            Some(secret) => self.send(&job, &attempt, secret).await.err(),
            None => Some("the service has no --callback-secret to sign the delivery with".to_string()),
        };
        let error = error.map(|e| truncate(&e));
        metrics::record_callback_attempt(if error.is_none() { "delivered" } else { "failed" });
        let outcome = AttemptOutcome {
            owner: self.config.instance.clone(),
            number: attempt.number,
            error,
            backoff: self.config.backoff,
        };
        self.record(id, outcome).await;
    }

    /// Records `outcome`, retrying a while if the store is unavailable.
    async fn record(&self, id: JobId, outcome: AttemptOutcome) {
        let deadline = tokio::time::Instant::now() + RECORD_RETRY;
        let mut pause = Duration::from_millis(50);
        loop {
            let (store, o) = (self.store.clone(), outcome.clone());
            let recorded = blocking(move || store.finish_delivery(id, &o))
                .await
                .map_err(StoreError::unavailable)
                .and_then(|r| r);
            match recorded {
                Ok(Some(state)) => {
                    match (&outcome.error, state) {
                        (None, _) => {
                            tracing::info!(job_id = %id, attempt = outcome.number, "callback delivered")
                        }
                        (Some(e), DeliveryState::Failed) => tracing::error!(
                            job_id = %id, attempt = outcome.number, error = %e,
                            "callback failed: no attempt succeeded for 24 h"
                        ),
                        (Some(e), _) => tracing::warn!(
                            job_id = %id, attempt = outcome.number, error = %e,
                            "callback attempt failed; it will be made again"
                        ),
                    }
                    return;
                }
                Ok(None) => {
                    tracing::warn!(job_id = %id, attempt = outcome.number, "a callback attempt's lease was lost; its outcome is not recorded");
                    return;
                }
                Err(e) if tokio::time::Instant::now() < deadline => {
                    tracing::warn!(job_id = %id, error = %e, "cannot record a callback attempt yet; retrying");
                    tokio::time::sleep(pause).await;
                    pause = (pause * 2).min(Duration::from_secs(2));
                }
                Err(e) => {
                    tracing::error!(job_id = %id, error = %e, "cannot record a callback attempt; it will be made again");
                    return;
                }
            }
        }
    }

    /// Makes one attempt: Ok on a 2xx answer, else why not.
    async fn send(&self, job: &Job, attempt: &Attempt, secret: &CallbackSecret) -> Result<(), String> {
        let url = Url::parse(&attempt.url).map_err(|e| format!("callback_url does not parse: {e}"))?;
        // The client resolves names through the checked resolver, but a URL
        // that names an address is not resolved: check it here.
        let literal = match url.host() {
            Some(Host::Ipv4(ip)) => Some(ip.into()),
            Some(Host::Ipv6(ip)) => Some(ip.into()),
            _ => None,
        };
        if let Some(ip) = literal {
            check_target(url.host_str().unwrap_or(""), ip, self.config.allow_private)
                .map_err(|e| e.to_string())?;
        }
        let body = (self.config.view)(job);
        let signature = secret.sign(Utc::now().timestamp(), &body);
        let response = self
            .client
            .post(url)
            .header(reqwest::header::CONTENT_TYPE, "application/json")
            .header(SIGNATURE_HEADER, signature)
            .body(body)
            .send()
            .await
            .map_err(describe)?;
        let status = response.status();
        if status.is_success() {
            Ok(())
        } else {
            Err(format!("the receiver answered {status}"))
        }
    }
}

/// Why a request failed, in words: a refused target as the check says it,
/// a time-out as such, else the error with its causes. Without the URL,
/// which may carry a receiver's token and would go into the logs.
fn describe(e: reqwest::Error) -> String {
    let e = e.without_url();
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(&e);
    let mut causes = Vec::new();
    while let Some(s) = source {
        if let Some(refused) = s.downcast_ref::<TargetError>() {
            return refused.to_string();
        }
        causes.push(s.to_string());
        source = s.source();
    }
    if e.is_timeout() {
        return format!("no answer within {} s", ATTEMPT_TIMEOUT.as_secs());
    }
    // Each cause repeats less of the one before; keep what each adds.
    causes.dedup();
    causes.join(": ")
}

fn truncate(s: &str) -> String {
    match s.char_indices().nth(MAX_ERROR_CHARS) {
        Some((at, _)) => format!("{}...", &s[..at]),
        None => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_error_is_cut_to_a_bounded_length() {
        let long = "x".repeat(2000);
        assert_eq!(truncate(&long).chars().count(), MAX_ERROR_CHARS + 3);
        assert_eq!(truncate("short"), "short");
    }
}
