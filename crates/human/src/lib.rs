//! The human teacher: a label store that loses nothing (SQLite, WAL, fsync before "saved") and
//! the local web server people label through.

pub mod server;
pub mod store;
