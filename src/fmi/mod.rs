//! FMI 2.0 at the edge of the product: the C types written by hand (`types`, shared with the
//! `fmu/` cdylib), the packager that writes a `.fmu`, and a libloading master that runs any
//! FMI 2.0 Co-Simulation FMU through its C ABI.

mod driver;
mod package;
pub mod types;

pub use driver::{simulate, unzip, DriverError, FmuState, Instance, LoadedFmu, Run};
pub use package::{find_library, model_description, package, PackageError, LIBRARY_FILE};
