//! The tests that need a PostgreSQL server, in a harness of their own
//! (libtest-mimic): it asks `common::pg::server` once, before any test
//! runs, and when none answers it reports every test that needs one as
//! `ignored`, so the summary counts them as not run. Cargo's own harness
//! cannot: a test there either passes or fails.
//!
//! The server is `BPU_SSP_TEST_DATABASE_URL`'s or, without the variable,
//! the machine's local one at 127.0.0.1:5432 when it answers. A server named
//! by the variable must answer: the tests then run and fail without it.
//!
//! Most of these tests sit beside their memory and redb siblings in the
//! `service` binary's modules, each module's in a `postgres` module that
//! the `service` binary compiles and never runs. This binary includes those
//! files and registers each test below by name; [`registered`] checks that
//! none is left out. The modules here are the ones about several instances
//! on one database.

use std::future::Future;
use std::process::ExitCode;

use libtest_mimic::{Arguments, Trial};

#[path = "../service/common/mod.rs"]
mod common;

// The `service` binary's modules, for their `postgres` modules and the
// helpers those share with the other stores' tests (whose `#[test]`s this
// harness leaves out, so their imports and helpers go unused here).
#[path = "../service/examples.rs"]
#[allow(dead_code, unused_imports)]
mod examples;
#[path = "../service/history.rs"]
#[allow(dead_code, unused_imports)]
mod history;
#[path = "../service/stores.rs"]
#[allow(dead_code, unused_imports)]
mod stores;
#[path = "../service/tenants.rs"]
#[allow(dead_code, unused_imports)]
mod tenants;
#[path = "../service/upgrades.rs"]
#[allow(dead_code, unused_imports)]
mod upgrades;

mod instances;
mod outage;

/// How a test runs: a plain function, or an async one on tokio's
/// current-thread runtime (`#[tokio::test]`'s default) or on a
/// two-worker multi-thread one.
fn current<F: Future<Output = ()>>(test: fn() -> F) -> impl FnOnce() {
    move || {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a runtime")
            .block_on(test())
    }
}

fn multi<F: Future<Output = ()>>(test: fn() -> F) -> impl FnOnce() {
    move || {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("a runtime")
            .block_on(test())
    }
}

fn plain(test: fn()) -> impl FnOnce() {
    test
}

fn trial(name: &str, test: impl FnOnce() + Send + 'static) -> Trial {
    Trial::test(name, move || {
        test();
        Ok(())
    })
}

/// `kind module::test` or `kind module::postgres::test`: the test, named
/// `module::test` as cargo's harness named it in the `service` binary.
macro_rules! trials {
    ($($kind:ident $($segment:ident)::+),* $(,)?) => {
        vec![$(trial(
            &[$(stringify!($segment)),+]
                .iter()
                .filter(|s| **s != "postgres")
                .copied()
                .collect::<Vec<_>>()
                .join("::"),
            $kind($($segment)::+),
        )),*]
    };
}

fn main() -> ExitCode {
    let mut args = Arguments::from_args();
    // The outage test takes about 21 s and a thread, mostly waiting on its
    // proxy, so a third thread keeps two for the rest on two cores: the
    // binary then takes about as long as that one test.
    if args.test_threads.is_none() && std::env::var_os("RUST_TEST_THREADS").is_none() {
        args.test_threads = Some(3);
    }
    // Through a TCP proxy that drops the database; the longest first, so
    // that the others run beside it.
    let proxied = trials![
        multi outage::a_ten_second_database_outage_under_a_stream_of_submissions_to_two_instances_answers_503s_and_loses_no_accepted_job,
        multi instances::a_database_lost_and_back_gets_503s_meanwhile_and_loses_no_accepted_job,
    ];
    let needing = trials![
        multi examples::postgres::every_example_that_needs_postgresql_runs_as_shown,
        current history::postgres::a_wells_history_is_its_own_succeeded_jobs_in_the_order_they_finished_page_by_page_on_postgres,
        current history::postgres::a_postgres_database_of_every_earlier_build_gets_the_history_index_and_serves_its_wells,
        current history::postgres::a_jobs_unit_match_reads_back_from_postgres_as_it_was_found,
        multi instances::two_instances_share_one_queue_and_finish_every_job_once_after_one_is_killed,
        multi instances::the_same_idempotency_key_sent_to_two_instances_at_once_makes_one_job,
        multi instances::a_job_running_on_one_instance_is_cancelled_from_the_other_and_stops,
        multi instances::two_instances_on_one_database_make_each_callback_attempt_once,
        plain stores::postgres::the_postgres_store_conforms,
        plain stores::postgres::a_lapsed_lease_on_postgres_passes_the_job_to_another_instance_and_the_first_one_loses_it,
        plain stores::postgres::a_lapsed_callback_lease_on_postgres_passes_the_attempt_to_another_instance,
        plain stores::postgres::a_database_of_schema_1_is_migrated_and_its_jobs_read_back,
        plain stores::postgres::instances_on_postgres_claim_every_job_once_and_share_idempotency_keys,
        plain stores::postgres::a_postgres_store_queries_on_the_runtime_it_was_opened_from_and_is_unavailable_once_that_stops,
        current tenants::postgres::another_tenants_job_is_not_found_on_get_plot_cancel_and_delete_on_postgres,
        current tenants::postgres::each_tenant_lists_only_its_jobs_page_by_page_and_an_admin_lists_all_on_postgres,
        current tenants::postgres::an_idempotency_key_makes_one_job_per_tenant_on_postgres,
        current tenants::postgres::a_tenant_whose_key_is_replaced_keeps_its_jobs_on_postgres,
        current upgrades::postgres::a_postgres_database_of_the_build_deployed_today_serves_every_job_as_it_did,
        current upgrades::postgres::a_postgres_database_of_migrations_1_and_2_serves_every_job_as_it_did,
        current upgrades::postgres::a_postgres_database_of_the_first_build_that_had_it_serves_every_job_as_it_did,
    ];
    // Needs no server: the one it names is not there.
    let without = trials![
        plain instances::a_database_that_cannot_be_reached_at_start_up_stops_it_with_a_message_naming_it,
    ];
    // `--list` asks nothing of the server.
    let (absent, not_tcp) = if args.list {
        (None, None)
    } else {
        match common::pg::server() {
            Ok(url) => (None, common::proxy::not_over_tcp(&url)),
            Err(why) => (Some(why), None),
        }
    };
    if let Some(why) = &absent {
        eprintln!(
            "PostgreSQL: {why}\nthe {} tests that need it are reported ignored",
            needing.len() + proxied.len()
        );
    } else if let Some(why) = &not_tcp {
        eprintln!(
            "PostgreSQL: {why}\nthe {} tests that need one are reported ignored",
            proxied.len()
        );
    }
    let mut names: Vec<String> = needing.iter().map(|t| t.name().to_string()).collect();
    names.extend(proxied.iter().map(|t| t.name().to_string()));
    let mut all: Vec<Trial> = proxied
        .into_iter()
        .map(|t| t.with_ignored_flag(absent.is_some() || not_tcp.is_some()))
        .collect();
    all.extend(needing.into_iter().map(|t| t.with_ignored_flag(absent.is_some())));
    all.extend(without);
    all.push(Trial::test(
        "every_test_of_a_postgres_module_is_registered_here",
        move || registered(&names),
    ));
    libtest_mimic::run(&args, all).exit_code()
}

/// The `service` binary's files whose `postgres` module this binary runs.
const INCLUDED: &[&str] = &["examples", "history", "stores", "tenants", "upgrades"];

/// Fails naming each test of an included file's `postgres` module (a
/// `pub(crate)` function of no argument there) that `names` leaves out:
/// the `service` binary compiles those modules without running them, and
/// an unregistered one would run nowhere.
fn registered(names: &[String]) -> Result<(), libtest_mimic::Failed> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/service");
    let mut missing = Vec::new();
    for module in INCLUDED {
        let text = std::fs::read_to_string(dir.join(format!("{module}.rs"))).map_err(|e| e.to_string())?;
        let Some((_, tests)) = text.split_once("pub(crate) mod postgres {") else {
            return Err(format!("tests/service/{module}.rs has no `postgres` module").into());
        };
        // rustfmt breaks a long signature after its `(`.
        let tests = tests.replace("(\n    ) {", "() {");
        for line in tests.lines().map(str::trim) {
            let Some(rest) = line
                .strip_prefix("pub(crate) async fn ")
                .or_else(|| line.strip_prefix("pub(crate) fn "))
            else {
                continue;
            };
            if let Some(test) = rest.strip_suffix("() {") {
                let name = format!("{module}::{test}");
                if !names.contains(&name) {
                    missing.push(name);
                }
            }
        }
    }
    if missing.is_empty() {
        Ok(())
    } else {
        Err(format!("not registered in tests/postgres/main.rs: {missing:?}").into())
    }
}
