//! The crate's integration tests, one module per former test file, linked into one
//! binary: each test binary links the whole dependency graph, so fewer binaries keep
//! the test build affordable on two cores.

mod contextual;
mod dmp;
mod reaching;
mod table_tennis_digest;
mod table_tennis_episode;
mod table_tennis_physics;
mod table_tennis_player;
mod table_tennis_robot;
mod table_tennis_task;
