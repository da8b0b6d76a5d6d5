//! Dense linear algebra at the beam's size (a few hundred DOF): the generalized symmetric
//! eigenproblem with mass-normalised vectors, its lowest pairs alone through a band `L D Lᵀ`
//! and shift-invert Lanczos, and symmetric band matrices with the real and complex-symmetric
//! `L D Lᵀ` (the latter for the leg's dynamic stiffness).

mod band;
mod band_ordering;
mod generalized_eigen;
mod lowest_modes;

pub use band::{BandFactor, RealBandFactor, SymBand, ZeroPivot};
pub use band_ordering::BandOrdering;
pub use generalized_eigen::{generalized_symmetric, Eigen, EigenError};
pub use lowest_modes::{lowest_modes_below, LowestModes, PartialEigenError, PartialReport};

#[cfg(test)]
pub(crate) use generalized_eigen::check_pairs;
