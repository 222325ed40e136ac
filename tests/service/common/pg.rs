//! A PostgreSQL database of its own for a test, dropped when the test ends,
//! on the server named by `BPU_SSP_TEST_DATABASE_URL` or, without the
//! variable, on the machine's local server ([`LOCAL_SERVER`]) when one
//! answers there, so that `cargo test --release` runs them wherever a
//! PostgreSQL is installed.
//!
//! The tests that need one are the `postgres` test binary's
//! (`tests/postgres/main.rs`). Its harness asks [`server`] once, before any
//! test runs, and reports every one of them `ignored` when none answers,
//! so the summary a user reads counts them as not run (cargo's own harness
//! has no way for a test to say so at run time).

use std::str::FromStr;
use std::sync::OnceLock;
use std::time::Duration;

/// The variable naming the test server.
pub const TEST_DATABASE_URL: &str = "BPU_SSP_TEST_DATABASE_URL";

/// The server tried without the variable: the machine's own, as the
/// packages of most systems install it (trust authentication on loopback).
pub const LOCAL_SERVER: &str = "postgres://postgres@127.0.0.1:5432/postgres";

/// The server, once found: its URL, or why there is none.
static SERVER: OnceLock<Result<String, String>> = OnceLock::new();

/// The server the tests make their databases on, or why there is none.
/// A server named by the variable must answer (the tests fail otherwise);
/// the local one is used only when it does.
pub fn server() -> Result<String, String> {
    SERVER
        .get_or_init(|| {
            if let Ok(url) = std::env::var(TEST_DATABASE_URL) {
                return Ok(url);
            }
            let answered = run(async {
                let connect = tokio_postgres::connect(LOCAL_SERVER, tokio_postgres::NoTls);
                match tokio::time::timeout(Duration::from_secs(3), connect).await {
                    Ok(Ok((client, connection))) => {
                        drop(client);
                        let _ = connection.await;
                        Ok(())
                    }
                    Ok(Err(e)) => Err(match std::error::Error::source(&e) {
                        Some(cause) => format!("{e}: {cause}"),
                        None => e.to_string(),
                    }),
                    Err(_) => Err("no answer within 3 s".to_string()),
                }
            });
            answered.map(|()| LOCAL_SERVER.to_string()).map_err(|e| {
                format!(
                    "{TEST_DATABASE_URL} is not set and no server answered at {LOCAL_SERVER} ({e}); \
                     set {TEST_DATABASE_URL} to a server the tests may create databases on"
                )
            })
        })
        .clone()
}

/// A fresh database, dropped on drop.
pub struct TestDatabase {
    admin: String,
    name: String,
    /// Its URL.
    pub url: String,
}

fn run<T: Send + 'static>(f: impl std::future::Future<Output = T> + Send + 'static) -> T {
    // A thread of its own, so that this works from sync and async tests alike.
    std::thread::spawn(move || {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
            .block_on(f)
    })
    .join()
    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

async fn execute(url: String, sql: String) {
    let (client, connection) = tokio_postgres::connect(&url, tokio_postgres::NoTls)
        .await
        .unwrap_or_else(|e| panic!("{TEST_DATABASE_URL}: cannot connect: {e}"));
    let driver = tokio::spawn(connection);
    client
        .batch_execute(&sql)
        .await
        .unwrap_or_else(|e| panic!("{sql}: {e}"));
    drop(client);
    let _ = driver.await;
}

/// `url` with its database replaced by `name` (URL or key-value form).
fn with_database(url: &str, name: &str) -> String {
    if url.starts_with("postgres://") || url.starts_with("postgresql://") {
        let (base, query) = url.split_once('?').map_or((url, None), |(b, q)| (b, Some(q)));
        let authority_end = base.find("://").map(|i| i + 3).unwrap();
        let path_start = base[authority_end..].find('/').map(|i| authority_end + i);
        let base = path_start.map_or(base, |i| &base[..i]);
        match query {
            Some(q) => format!("{base}/{name}?{q}"),
            None => format!("{base}/{name}"),
        }
    } else {
        format!("{url} dbname={name}")
    }
}

impl TestDatabase {
    /// A new database for `test`. The harness runs the tests that call this
    /// only when [`server`] found one, so a failure here is the server's.
    pub fn create(test: &str) -> TestDatabase {
        let admin = server().unwrap_or_else(|why| panic!("{test} needs PostgreSQL: {why}"));
        tokio_postgres::Config::from_str(&admin)
            .unwrap_or_else(|e| panic!("{TEST_DATABASE_URL} does not parse: {e}"));
        let name = format!("bpu_ssp_test_{}", uuid::Uuid::new_v4().simple());
        run(execute(admin.clone(), format!("CREATE DATABASE {name}")));
        let url = with_database(&admin, &name);
        TestDatabase { admin, name, url }
    }
}

impl TestDatabase {
    /// Runs `sql` (one or more statements) on the database.
    pub fn execute(&self, sql: &str) {
        run(execute(self.url.clone(), sql.to_string()));
    }
}

impl Drop for TestDatabase {
    fn drop(&mut self) {
        run(execute(
            self.admin.clone(),
            format!("DROP DATABASE IF EXISTS {} WITH (FORCE)", self.name),
        ));
    }
}

#[test]
fn a_database_name_replaces_the_one_in_a_url() {
    assert_eq!(
        with_database("postgres://u@h:5432/postgres", "x"),
        "postgres://u@h:5432/x"
    );
    assert_eq!(with_database("postgres://u@h:5432", "x"), "postgres://u@h:5432/x");
    assert_eq!(
        with_database("postgres://u@h/db?sslmode=disable", "x"),
        "postgres://u@h/x?sslmode=disable"
    );
    assert_eq!(with_database("host=h user=u", "x"), "host=h user=u dbname=x");
}

/// A database of its own for `test` holding the PostgreSQL dump an earlier
/// build left (`tests/fixtures/NAME/dump.sql`), and a service of one worker
/// on it.
pub async fn open_fixture(test: &str, name: &str) -> (super::TestApp, TestDatabase) {
    let db = TestDatabase::create(test);
    db.execute(&std::fs::read_to_string(super::fixture(name).join("dump.sql")).unwrap());
    let app = super::spawn_app_with(bpu_ssp::config::ServiceConfig {
        workers: 1,
        storage: bpu_ssp::config::Storage::Postgres(db.url.clone()),
        ..bpu_ssp::config::ServiceConfig::default()
    })
    .await;
    (app, db)
}
