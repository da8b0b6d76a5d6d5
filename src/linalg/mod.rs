//! Dense linear algebra at the beam's size (a few hundred DOF): the generalized symmetric
//! eigenproblem with mass-normalised vectors, and symmetric band matrices with the
//! complex-symmetric `L D Lᵀ` of the leg's dynamic stiffness.

mod band;
mod generalized_eigen;

pub use band::{BandFactor, SymBand};
pub use generalized_eigen::{generalized_symmetric, Eigen, EigenError};

#[cfg(test)]
pub(crate) use generalized_eigen::check_pairs;
