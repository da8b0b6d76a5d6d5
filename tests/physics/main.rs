//! The mechanics against independent truths: closed forms, the full FE model, finer meshes,
//! other solvers and the seeds' measured tables. One test binary (one link of the library);
//! one module per subject of the physics. Reference tables are read from `tests/data/` and
//! `examples/data/` (provenance: `tests/data/README.md`).

#![allow(
    clippy::needless_range_loop,
    clippy::type_complexity,
    reason = "comparisons walk parallel arrays (frequencies, modes) by index; load cases are tables of closures"
)]

mod beam_closed_forms;
mod calibration;
mod craig_bampton;
mod frf;
mod leg;
mod muscles;
mod properties;
mod reduced_model;
mod reductions;
mod simulation;
mod solid;
mod sparse_eigen;
mod subject_file;
