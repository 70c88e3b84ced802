//! End-to-end tests across the crates (one test binary, one module per subject).

mod firmware;
mod golden;
mod panda;
mod planar;
mod table_tennis;
mod train_to_core;
