//! Clients that send their headers and then their body a byte at a time,
//! against the real binary with `--body-read-timeout-secs 2`: each is
//! answered 408 `request_timeout` and closed once its body has had the
//! limit to arrive, nothing it half-sent is stored, the service answers
//! others meanwhile, and a body that arrives within the limit, even in
//! pieces, is served as before. (The slow-header case is
//! `edge::clients_that_send_half_a_header_...`.)
//!
//! Run with `--nocapture` to see the figures of docs/reliability.md: when
//! the 408 came, and the latency of `/healthz` while 20 slow senders are
//! connected.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::common::binary::{self, args, Server};
use crate::common::{quick_options, with_options};

/// The limit the tests start the binary with.
const LIMIT: Duration = Duration::from_secs(2);
/// Time between two bytes of a slow sender's body.
const GAP: Duration = Duration::from_millis(500);
/// When a slow sender's first body byte goes out, after its headers: off
/// the beat of the limit (2 s is four gaps), so that no byte arrives just as
/// the server closes the connection, which would reset it before the
/// client had read the answer.
const FIRST_BYTE: Duration = Duration::from_millis(250);

/// The binary, jobs in memory, with the body-read timeout of [`LIMIT`].
async fn start() -> Server {
    binary::start(&args([
        "--in-memory",
        "--workers",
        "1",
        "--body-read-timeout-secs",
        "2",
    ]))
    .await
}

fn addr(server: &Server) -> SocketAddr {
    server
        .base
        .trim_start_matches("http://")
        .parse()
        .expect("127.0.0.1:port")
}

/// The request line and headers of `POST /v1/jobs` with a JSON body of
/// `len` bytes.
fn job_headers(len: usize) -> String {
    format!(
        "POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n\
         Content-Length: {len}\r\n\r\n"
    )
}

/// How a slow sender's connection ended.
#[derive(Debug)]
struct Shed {
    /// Everything the server sent (empty if it closed without a word).
    answer: String,
    /// From the headers' sending to the answer's first byte, or to the
    /// close if there was no answer.
    answered_after: Duration,
    /// From the headers' sending to the close.
    closed_after: Duration,
}

/// Sends the headers of `body` then the body one byte every [`GAP`]
/// (the first [`FIRST_BYTE`] after them), reading meanwhile, until the
/// server closes the connection; at most `within`.
async fn send_slowly(addr: SocketAddr, body: &[u8], within: Duration) -> Result<Shed, String> {
    let stream = TcpStream::connect(addr).await.map_err(|e| e.to_string())?;
    let (mut read, mut write) = stream.into_split();
    let headers = job_headers(body.len());
    let body = body.to_vec();
    let sent = Instant::now();
    write
        .write_all(headers.as_bytes())
        .await
        .map_err(|e| e.to_string())?;
    let writer = tokio::spawn(async move {
        tokio::time::sleep(FIRST_BYTE).await;
        for byte in body {
            // A failed write: the server has closed; the reader sees it.
            if write.write_all(&[byte]).await.is_err() {
                return;
            }
            tokio::time::sleep(GAP).await;
        }
    });
    let mut got = Vec::new();
    let mut answered_after = None;
    let read_all = async {
        let mut buf = [0u8; 4096];
        loop {
            match read.read(&mut buf).await {
                Ok(0) | Err(_) => return,
                Ok(n) => {
                    answered_after.get_or_insert_with(|| sent.elapsed());
                    got.extend_from_slice(&buf[..n]);
                }
            }
        }
    };
    let ended = tokio::time::timeout(within, read_all).await;
    writer.abort();
    ended.map_err(|_| format!("still open after {within:?}"))?;
    let closed_after = sent.elapsed();
    Ok(Shed {
        answer: String::from_utf8_lossy(&got).into_owned(),
        answered_after: answered_after.unwrap_or(closed_after),
        closed_after,
    })
}

/// A job body that the service would accept and store, were it sent whole.
async fn job_body(server: &Server) -> Vec<u8> {
    let body = with_options(server.record(64, 1).await, quick_options());
    serde_json::to_vec(&body).unwrap()
}

/// The jobs the service holds.
async fn stored_jobs(server: &Server) -> Vec<Value> {
    let r = server.get("/v1/jobs").await;
    assert_eq!(r.status(), 200);
    let list: Value = r.json().await.unwrap();
    list["jobs"].as_array().expect("a list of jobs").clone()
}

#[tokio::test]
async fn a_body_sent_a_byte_every_half_second_is_answered_408_at_the_limit_and_nothing_is_stored() {
    let server = start().await;
    let body = job_body(&server).await;
    let shed = send_slowly(addr(&server), &body, LIMIT + Duration::from_secs(5))
        .await
        .unwrap_or_else(|e| panic!("the slow sender was not shed: {e}"));
    let text = &shed.answer;
    assert!(text.starts_with("HTTP/1.1 408 Request Timeout\r\n"), "{text:?}");
    let head = text.split("\r\n\r\n").next().unwrap().to_ascii_lowercase();
    assert!(head.contains("\r\nconnection: close\r\n"), "{text}");
    assert!(head.contains("\r\nx-request-id: "), "{text}");
    let error: Value = serde_json::from_str(text.split("\r\n\r\n").nth(1).unwrap_or("")).unwrap();
    assert_eq!(error["error"]["code"], "request_timeout", "{text}");
    let message = error["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("2 s") && message.contains("--body-read-timeout-secs"),
        "{message}"
    );
    // The deadline runs from the server's reading of the headers, which is
    // after their sending: never before the limit.
    assert!(
        shed.answered_after >= LIMIT - Duration::from_millis(50),
        "{shed:?}"
    );
    assert!(shed.closed_after < LIMIT + Duration::from_secs(3), "{shed:?}");
    eprintln!(
        "slow clients: a body sent one byte every {GAP:?} with --body-read-timeout-secs 2: \
         408 after {:?}, connection closed after {:?} (from the headers' sending)",
        shed.answered_after, shed.closed_after
    );
    assert!(
        stored_jobs(&server).await.is_empty(),
        "a half-sent job was stored"
    );
}

/// Median and largest of `samples`.
fn median_and_max(samples: &mut [Duration]) -> (Duration, Duration) {
    samples.sort();
    (samples[samples.len() / 2], samples[samples.len() - 1])
}

#[tokio::test]
async fn healthz_answers_promptly_while_twenty_slow_senders_are_connected() {
    const SENDERS: usize = 20;
    const PROBES: usize = 50;
    let server = start().await;
    let body = Arc::new(job_body(&server).await);
    let addr = addr(&server);
    // Each sender reconnects when it is shed, as an attacker would, so that
    // 20 are connected throughout the probes and not only for the first 2 s.
    let stop = Arc::new(AtomicBool::new(false));
    let (answered_408, closed_silently) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let mut senders = Vec::new();
    for i in 0..SENDERS {
        let (body, stop) = (body.clone(), stop.clone());
        let (answered_408, closed_silently) = (answered_408.clone(), closed_silently.clone());
        senders.push(tokio::spawn(async move {
            // Spread over one gap, so that their bytes do not all come at once.
            tokio::time::sleep(GAP * i as u32 / SENDERS as u32).await;
            while !stop.load(Ordering::Relaxed) {
                let shed = send_slowly(addr, &body, LIMIT + Duration::from_secs(5)).await?;
                if shed.answer.starts_with("HTTP/1.1 408 ") {
                    answered_408.fetch_add(1, Ordering::Relaxed);
                } else if shed.answer.is_empty() {
                    // Reset by the close before the answer was read.
                    closed_silently.fetch_add(1, Ordering::Relaxed);
                } else {
                    return Err(format!("unexpected answer: {}", shed.answer));
                }
            }
            Ok::<(), String>(())
        }));
    }
    // Every sender has its headers in and is sending its body.
    tokio::time::sleep(GAP + FIRST_BYTE).await;
    let probe = reqwest::Client::builder()
        .pool_max_idle_per_host(0)
        .timeout(Duration::from_secs(5))
        .build()
        .unwrap();
    let mut latencies = Vec::new();
    for _ in 0..PROBES {
        let asked = Instant::now();
        let r = probe
            .get(format!("{}/healthz", server.base))
            .send()
            .await
            .unwrap();
        let took = asked.elapsed();
        assert_eq!(r.status(), 200);
        assert!(took < Duration::from_secs(1), "/healthz took {took:?}");
        latencies.push(took);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    stop.store(true, Ordering::Relaxed);
    for s in senders {
        s.await.unwrap().unwrap_or_else(|e| panic!("a slow sender: {e}"));
    }
    let (shed, silent) = (
        answered_408.load(Ordering::Relaxed),
        closed_silently.load(Ordering::Relaxed),
    );
    // The probes took over 5 s: every sender was shed at least twice.
    assert!(
        shed + silent >= 2 * SENDERS,
        "{shed} answered 408, {silent} closed"
    );
    let (median, max) = median_and_max(&mut latencies);
    eprintln!(
        "slow clients: GET /healthz on a new connection each, {PROBES} probes 100 ms apart while \
         {SENDERS} slow senders were connected: median {median:?}, max {max:?}; \
         the senders were shed {} times ({shed} with a 408, {silent} closed before reading it)",
        shed + silent
    );
    assert!(
        stored_jobs(&server).await.is_empty(),
        "a half-sent job was stored"
    );
}

#[tokio::test]
async fn a_body_that_arrives_in_pieces_within_the_limit_is_accepted_as_before() {
    let server = start().await;
    let body = job_body(&server).await;
    // In four pieces a quarter of a second apart: under a second in all.
    let mut stream = TcpStream::connect(addr(&server)).await.unwrap();
    stream
        .write_all(job_headers(body.len()).as_bytes())
        .await
        .unwrap();
    for piece in body.chunks(body.len().div_ceil(4)) {
        tokio::time::sleep(Duration::from_millis(250)).await;
        stream.write_all(piece).await.unwrap();
    }
    let mut answer = vec![0u8; 16 * 1024];
    let n = tokio::time::timeout(Duration::from_secs(10), stream.read(&mut answer))
        .await
        .expect("an answer within 10 s")
        .unwrap();
    let text = String::from_utf8_lossy(&answer[..n]);
    assert!(text.starts_with("HTTP/1.1 202 Accepted\r\n"), "{text}");
    // And an ordinary client, the whole body at once.
    let r = server
        .client
        .post(format!("{}/v1/jobs", server.base))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    assert_eq!(stored_jobs(&server).await.len(), 2);
}
