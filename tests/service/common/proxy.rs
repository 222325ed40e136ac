//! A TCP proxy on 127.0.0.1 in front of a server, that a test can cut (every
//! connection dropped, the port closed, so that new ones are refused) and
//! restore (the same port open again): a database that goes away and comes
//! back.
//!
//! A cut is airtight: every connection and every listener belongs to the
//! generation it was opened in, and each one watches the generation and
//! closes as soon as it moves on. Aborting the tasks alone would leave a
//! gap: a connection accepted just as the cut came would be piped on, and
//! one pooled connection that survives would hide the outage from the
//! service.

use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::net::{TcpSocket, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::pg::TestDatabase;

/// The proxy.
pub struct Proxy {
    /// The port it listens on.
    pub port: u16,
    target: SocketAddr,
    /// Moves on at each cut.
    generation: watch::Sender<u64>,
    tasks: Arc<Mutex<Vec<JoinHandle<()>>>>,
    /// Connections piped to the target, since the start.
    connections: Arc<AtomicUsize>,
}

fn try_listener(port: u16) -> std::io::Result<tokio::net::TcpListener> {
    let socket = TcpSocket::new_v4()?;
    socket.set_reuseaddr(true)?;
    socket.bind(SocketAddr::from(([127, 0, 0, 1], port)))?;
    socket.listen(64)
}

fn listener(port: u16) -> tokio::net::TcpListener {
    try_listener(port).unwrap_or_else(|e| panic!("bind 127.0.0.1:{port}: {e}"))
}

/// Why a proxy cannot stand in front of the server at `url`, if it cannot:
/// the server is reached over a Unix socket, not TCP.
pub fn not_over_tcp(url: &str) -> Option<String> {
    let config = tokio_postgres::Config::from_str(url).ok()?;
    match config.get_hosts().first() {
        Some(tokio_postgres::config::Host::Tcp(_)) => None,
        _ => Some(format!("{url} is not reached over TCP, which a proxy needs")),
    }
}

/// A proxy in front of the PostgreSQL server of `db`, and the URL of `db`
/// through it. The harness runs the tests that call this only when
/// [`not_over_tcp`] finds nothing against the server.
pub async fn in_front_of(db: &TestDatabase) -> (Proxy, String) {
    let config = tokio_postgres::Config::from_str(&db.url).unwrap();
    let host = match config.get_hosts().first() {
        Some(tokio_postgres::config::Host::Tcp(h)) => h.clone(),
        _ => panic!("{}", not_over_tcp(&db.url).unwrap_or_default()),
    };
    let port = config.get_ports().first().copied().unwrap_or(5432);
    let target = tokio::net::lookup_host((host.as_str(), port))
        .await
        .unwrap()
        .next()
        .unwrap();
    let proxy = Proxy::start(target).await;
    let dbname = config.get_dbname().unwrap();
    let user = config.get_user().unwrap_or("postgres");
    let url = format!("host=127.0.0.1 port={} user={user} dbname={dbname}", proxy.port);
    (proxy, url)
}

impl Proxy {
    /// A proxy to `target` on a free port.
    pub async fn start(target: SocketAddr) -> Proxy {
        let l = listener(0);
        let port = l.local_addr().unwrap().port();
        let proxy = Proxy {
            port,
            target,
            generation: watch::channel(0).0,
            tasks: Arc::new(Mutex::new(Vec::new())),
            connections: Arc::new(AtomicUsize::new(0)),
        };
        proxy.serve(l);
        proxy
    }

    fn serve(&self, l: tokio::net::TcpListener) {
        let (target, tasks, connections) = (self.target, self.tasks.clone(), self.connections.clone());
        let born = *self.generation.borrow();
        let mut cut = self.generation.subscribe();
        let accept = tokio::spawn(async move {
            loop {
                let mut client = tokio::select! {
                    accepted = l.accept() => match accepted {
                        Ok((client, _)) => client,
                        Err(_) => return,
                    },
                    _ = cut.wait_for(|g| *g != born) => return,
                };
                if *cut.borrow() != born {
                    // Accepted as the cut came: refused like the rest.
                    return;
                }
                connections.fetch_add(1, Ordering::SeqCst);
                let mut cut = cut.clone();
                let pipe = tokio::spawn(async move {
                    let Ok(mut server) = TcpStream::connect(target).await else {
                        return;
                    };
                    tokio::select! {
                        _ = tokio::io::copy_bidirectional(&mut client, &mut server) => {}
                        _ = cut.wait_for(|g| *g != born) => {}
                    }
                });
                tasks.lock().unwrap().push(pipe);
            }
        });
        self.tasks.lock().unwrap().push(accept);
    }

    /// Drops every connection and closes the port.
    pub fn cut(&self) {
        self.generation.send_modify(|g| *g += 1);
        for t in self.tasks.lock().unwrap().drain(..) {
            t.abort();
        }
    }

    /// Opens the port again.
    pub fn restore(&self) {
        // The listener of the cut closes as its task ends, a moment after
        // the cut: a restore that follows at once waits for the port.
        let start = Instant::now();
        let l = loop {
            match try_listener(self.port) {
                Ok(l) => break l,
                Err(_) if start.elapsed() < Duration::from_secs(5) => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => panic!("bind 127.0.0.1:{}: {e}", self.port),
            }
        };
        self.serve(l);
    }

    /// Connections piped to the target since the start.
    pub fn connections(&self) -> usize {
        self.connections.load(Ordering::SeqCst)
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.cut();
    }
}
