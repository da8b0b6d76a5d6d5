// Compiles the printf-style logger shim used by the co-simulation driver (src/fmi/driver.rs).
fn main() {
    println!("cargo:rerun-if-changed=src/fmi/logger.c");
    cc::Build::new().file("src/fmi/logger.c").compile("tibiafmu_logger");
}
