//! The crate's integration tests, one module per former test file, linked into one
//! binary: each test binary links the whole dependency graph, so fewer binaries keep
//! the test build affordable on two cores.

mod harden;
mod reproduce_all;
mod run;
mod update;
