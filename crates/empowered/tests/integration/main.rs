//! The crate's integration tests, one module per former test file, linked into one
//! binary: each test binary links the whole dependency graph, so fewer binaries keep
//! the test build affordable on two cores.

mod algorithms;
mod cmaes;
mod contextual;
mod contextual_refined;
mod dual;
mod inverse;
mod mixture;
mod mixture_target;
mod more;
mod refined_quadrature;
mod state_serde;
mod target;
