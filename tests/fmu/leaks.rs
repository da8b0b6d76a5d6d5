//! No leak over 1000 instantiate/free cycles of the FMU, FMU states the master never frees
//! included (valgrind memcheck, definite and indirect leaks are errors; the one possibly-lost
//! block is std's main-thread handle).
//!
//! The FMU is unpacked here, outside valgrind: memcheck flags a conditional jump in
//! `std::io::copy` on a partly initialised stack value made by the zip crate's
//! `by_index_with_optional_password` (`--track-origins=yes`), which appears or not with the
//! optimiser's inlining; the zip reader is test tooling, not the FMU under test.

use crate::support;

use std::process::Command;

#[test]
fn thousand_instantiate_free_cycles_leak_nothing() {
    if Command::new("valgrind").arg("--version").output().is_err() {
        // the test command installs what it needs (CI runs as root on Debian)
        let ok = Command::new("sh")
            .args(["-c", "apt-get update -qq && apt-get install -y -qq valgrind"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        assert!(ok, "valgrind is required for this test and could not be installed (apt-get install valgrind)");
    }
    let fmu = support::default_fmu();
    let unpacked = tempfile::tempdir().unwrap();
    tibiafmu::fmi::unzip(&fmu, unpacked.path()).unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let ok = Command::new(cargo)
        .args(["build", "--release", "--example", "instantiate_cycles"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .unwrap();
    assert!(ok.success());
    let exe = support::target_dir().join("examples/instantiate_cycles");
    let out = Command::new("valgrind")
        .args(["--leak-check=full", "--errors-for-leak-kinds=definite,indirect", "--error-exitcode=9"])
        .arg(&exe)
        .arg(unpacked.path())
        .arg("1000")
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "valgrind reported errors:\n{log}");
    assert!(log.contains("definitely lost: 0 bytes") && log.contains("indirectly lost: 0 bytes"), "{log}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("1000 instantiate/free cycles done"));
}
