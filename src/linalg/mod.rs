mod band;
pub use band::{combine, factor, residual, solve, Factor, SymBand};
mod generalized_eigen;
pub use generalized_eigen::{generalized_symmetric, Eigen, EigenError};
