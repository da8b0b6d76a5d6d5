mod band;
pub use band::{BandFactor, SymBand};
mod generalized_eigen;
#[cfg(test)]
pub(crate) use generalized_eigen::check_pairs;
pub use generalized_eigen::{generalized_symmetric, Eigen, EigenError};
