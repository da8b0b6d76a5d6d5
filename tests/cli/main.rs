//! The `tibiafmu` command line, run as a user runs it (the built binary in a child process).

#[path = "../support/mod.rs"]
mod support;

mod bad_input;
mod commands;
mod cosim;
mod minimal_subject;
mod packaging;
