//! FMI 2.0 at the edge of the product: the C types written by hand (`types`, shared with the
//! `fmu/` cdylib), the packager that writes a `.fmu`, and a libloading master that runs any
//! FMI 2.0 Co-Simulation FMU through its C ABI.

mod driver;
mod package;
mod platform;
pub mod types;

pub use driver::{simulate, unzip, DriverError, FmuState, Instance, LoadedFmu, Run};
pub use package::{find_library, model_description, package, package_for, PackageError, Packaged, LIBRARY_FILE, PORTABLE_LIBRARY};
pub use platform::{check_library, glibc_needed, LibraryFacts, Platform, PlatformLibrary, GLIBC_BASELINE};
