//! Sparse linear algebra for the solid twin (10⁵–10⁶ DOF): K and M on one pattern, one
//! symbolic analysis under a fill-reducing ordering reused for every factorisation of
//! `K − σM`, shift-invert block Lanczos for the lowest modes, and the Sturm count of the
//! eigenvalues below a shift that checks them.

mod factor;
mod lanczos;
mod ordering;
mod pattern;
mod products;
mod sturm;

pub use factor::{Analysis, Cholesky, FactorError};
pub use lanczos::{
    lowest_modes, peak_rss_bytes, EigenOptions, GeneralizedModes, ModeRequest, SolveReport, SparseEigenError, OVERLAP_LIMIT_ENTRIES,
};
pub use ordering::{metis_nested_dissection, nested_dissection, permutation, Ordering, METIS_LIMIT};
pub use pattern::{submatrix, PatternError, PencilPattern};
pub use products::{inner, symmetric_times, tall_times};
pub use sturm::{BorderedPencil, LowRankMass, Sturm};

pub(crate) use lanczos::{analyses, cholesky_of_k, Plan};
