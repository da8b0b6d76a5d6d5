//! The sim-to-real gap diagnosis end to end, on synthetic data from a richer truth than the
//! model diagnosed: `modal` from natural frequencies and FRFs, `strain` from strain time
//! series.

mod modal;
mod strain;
