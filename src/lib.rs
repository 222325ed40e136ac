//! bpu-ssp: an HTTP service that identifies the structural size parameters
//! (SSP) of a beam pumping unit from a record of its motion, after Liu and
//! Ye. The numeric core is the `bpu-ssp-core` crate; this crate is the
//! service around it:
//!
//! - [`http`]: the edge: wire types, their conversion, handlers, errors,
//!   API keys, the OpenAPI document;
//! - [`jobs`]: the job model and the runner that executes jobs;
//! - [`callbacks`]: the worker that delivers finished jobs to their
//!   `callback_url`, signed;
//! - [`storage`]: where jobs live (memory, embedded redb);
//! - [`report`]: pictures of finished jobs for people (the fit plot);
//! - [`observability`]: metrics, logging, the health check;
//! - [`access`]: who may call it: the API keys, their tenants and the
//!   allowed web origins, as configured;
//! - [`config`]: flags and defaults; [`server`]: putting it together.

pub mod access;
pub mod callbacks;
pub mod channels;
pub mod config;
pub mod http;
pub mod jobs;
pub mod observability;
pub mod options;
pub mod report;
pub mod server;
pub mod storage;
pub mod unit_data;
