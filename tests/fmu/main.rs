//! The packaged FMUs as masters see them: the C ABI through the libloading driver, random call
//! sequences against the FMI 2.0 state table (`fuzz`), the leg variant, leaks under valgrind,
//! and other masters (fmpy, libcosim). The FMU library is built
//! and the default FMUs are packaged once for the whole binary (`support`).

#[path = "../support/mod.rs"]
mod support;

mod abi;
mod fuzz;
mod leaks;
mod leg;
mod portable;
mod python_masters;
