// Compiles the printf-style logger shim used by the co-simulation driver (src/driver/).
fn main() {
    println!("cargo:rerun-if-changed=src/driver/logger.c");
    cc::Build::new().file("src/driver/logger.c").compile("tibiafmu_logger");
}
