//! The label service: several people label one pool of preference pairs from their browsers.
//! `ddt-train serve` runs it: an HTTP API (axum) over a database (SQLite by default, PostgreSQL
//! for a team; one storage interface, sqlx's Any driver), invite links that give each annotator
//! a token, pairs handed out `overlap` times each, every answer acknowledged only once
//! committed (a retried answer stored once), agreement between annotators, and the consensus
//! export as a dataset file `ddt-train train` reads.
//!
//! The flow: [`store`] (rows, migrations) <- [`writer`] (batched commits) <- [`service`]
//! (pools, [`queue`], answers, results; in memory, rebuilt from the store at start) <- [`api`]
//! (routes, auth, limits) <- [`server`] (listen, stop). [`client`] calls a running service as its
//! admin (the RLHF loop's teacher).

pub mod answer;
pub mod api;
pub mod auth;
pub mod client;
pub mod clock;
pub mod error;
pub mod live_tree;
pub mod load;
pub mod queue;
pub mod server;
pub mod service;
pub mod store;
pub mod writer;

pub use error::ServiceError;
