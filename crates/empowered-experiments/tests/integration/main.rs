//! The crate's integration tests, one module per former test file, linked into one
//! binary: each test binary links the whole dependency graph, so fewer binaries keep
//! the test build affordable on two cores.

mod contextual_repro;
mod fuzz;
mod mixture_repro;
mod offline_contextual;
mod opponent_repro;
mod reaching_repro;
mod report_browser;
mod table_tennis_repro;
