mod factor;
pub use factor::{Analysis, Cholesky, FactorError};
mod lanczos;
pub(crate) use lanczos::{analyses, cholesky_of_k, Plan};
pub use lanczos::{
    lowest_modes, peak_rss_bytes, EigenOptions, GeneralizedModes, ModeRequest, SolveReport, SparseEigenError, OVERLAP_LIMIT_ENTRIES,
};
mod ordering;
pub use ordering::{metis_nested_dissection, nested_dissection, permutation, Ordering, METIS_LIMIT};
mod pattern;
pub use pattern::{submatrix, PatternError, PencilPattern};
mod products;
pub use products::{inner, symmetric_times, tall_times};
mod sturm;
pub use sturm::{BorderedPencil, LowRankMass, Sturm};
