//! Lowest modes of a large sparse pencil `K φ = ω² M φ` (solid tibia, fixed interface).
//!
//! Shift-invert block Lanczos in the M inner product: the operator `(K − σM)⁻¹ M` maps the
//! lowest ω² to the largest, well separated eigenvalues `θ = 1/(ω² − σ)`, so a Krylov space a
//! few times the number of wanted modes captures them. One sparse Cholesky of `K − σM` (σ = 0:
//! K is positive definite with the interface held) is reused for every block solve. Every new
//! block is M-orthogonalised against the whole basis twice (full reorthogonalisation: no
//! ghost copies of converged modes), and the Rayleigh–Ritz matrix `Vᵀ M Op V` is formed from
//! those same coefficients. When the basis reaches its size limit it is restarted thick: the
//! best Ritz vectors are kept and the Krylov space grows again from the residual block.
//!
//! Blocks matter for bone: bending modes come in near-pairs (two planes) and a single-vector
//! Krylov space finds one member of a near-degenerate pair long before the other.
//!
//! Nothing is returned unverified: residuals `‖Kφ − ω²Mφ‖`, `‖ΦᵀMΦ − I‖` and the mode count
//! by Sturm sequence (the inertia of an LDLᵀ of `K − σ_c M` at a shift in a gap just above the
//! last returned mode = the number of eigenvalues below σ_c) must all pass, else an error.

use std::time::Instant;

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use nalgebra::{DMatrix, SymmetricEigen};

use crate::sparse::Ordering;
use crate::sparse::{inner, tall_times, Analysis, Cholesky, FactorError, PencilPattern};
use crate::sparse::{LowRankMass, Sturm};

/// Which modes to compute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModeRequest {
    /// The lowest `n` modes.
    Count(usize),
    /// Every mode with ω² below this value [rad²/s²].
    BelowOmega2(f64),
}

/// Solver settings.
#[derive(Clone, Debug)]
pub struct EigenOptions {
    /// Lanczos block size: at least the largest multiplicity expected (bone: pairs; 6 is safe).
    pub block_size: usize,
    /// Relative residual `‖Op y − θ y‖_M / θ` at which a Ritz pair counts as converged.
    pub tolerance: f64,
    /// Thick restarts allowed before giving up.
    pub max_restarts: usize,
    /// Fill-reducing ordering for the Cholesky.
    pub ordering: Ordering,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Threads for faer (0 = rayon's default pool).
    pub threads: usize,
    /// Seed of the random starting block (results are reproducible).
    pub seed: u64,
    /// Factorise the Sturm check's `K − σM` on a second thread while the Lanczos finishes,
    /// once the wanted modes are known to 1e-6 (then both factors are in memory at once, so
    /// only while the factor is below [`OVERLAP_LIMIT_ENTRIES`]); false: one after the other.
    /// Default: overlap on machines with more than two hardware threads.
    pub overlap_sturm: bool,
    /// Low-rank parts of M (`M = M₀ + Σ GᵀG`, e.g. the solid's marrow slabs), so the Sturm
    /// check factors K's pattern plus a border instead of M's all-to-all slab couplings (see
    /// [`crate::sparse`]). M itself must include them. Empty: the count is taken on `K − σM`.
    pub mass_terms: Vec<LowRankMass>,
}

/// Largest factor (entries) for which the Sturm factorisation overlaps the Lanczos: 2 × 3 GB.
pub const OVERLAP_LIMIT_ENTRIES: usize = 375_000_000;

impl Default for EigenOptions {
    fn default() -> Self {
        EigenOptions {
            block_size: 6,
            tolerance: 1e-10,
            max_restarts: 50,
            ordering: Ordering::Metis,
            progress: false,
            threads: 0,
            seed: 0x5eed,
            // beside faer's threads on two cores the LDLᵀ slows the Lanczos more than it hides
            // (tibia 200k, k = 10: 36.6 s overlapped, 30.6 s one after the other)
            overlap_sturm: std::thread::available_parallelism().is_ok_and(|n| n.get() > 2),
            mass_terms: Vec::new(),
        }
    }
}

impl EigenOptions {
    pub(crate) fn par(&self) -> Par {
        Par::rayon(self.threads)
    }
}

/// Why the modes could not be computed or verified.
#[derive(Debug, thiserror::Error)]
pub enum SparseEigenError {
    #[error(transparent)]
    Factor(#[from] FactorError),
    #[error("requested {0} modes of a {1}-unknown problem; use the dense solver for more than n/2")]
    TooManyModes(usize, usize),
    #[error("mode request: {0}")]
    BadRequest(String),
    #[error("option `{0}`: {1}")]
    BadOption(&'static str, String),
    #[error("Lanczos did not converge: {converged} of {wanted} modes after {restarts} restarts")]
    NotConverged { converged: usize, wanted: usize, restarts: usize },
    #[error("Sturm check failed: {below} eigenvalues lie below σ = {sigma:e}, the solver found {found}")]
    SturmMismatch { sigma: f64, below: usize, found: usize },
    #[error("modes are not M-orthonormal: max |ΦᵀMΦ − I| = {0:e}")]
    NotOrthonormal(f64),
    #[error("the dense eigensolver failed on the {0}x{0} projected matrix")]
    DenseEigen(usize),
    #[error("mode {mode} has relative residual {residual:e}")]
    Residual { mode: usize, residual: f64 },
}

/// What a solve cost and how it was verified.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SolveReport {
    pub n: usize,
    pub nnz_matrix: usize,
    /// Entries of the Sturm check's LDLᵀ factor (of `K − σM`, or of the bordered matrix when
    /// mass terms are split off, see [`crate::sparse`]).
    pub nnz_factor: usize,
    /// Entries of the Cholesky factor of K (on K's own pattern when sparser).
    pub nnz_cholesky: usize,
    pub analysis_s: f64,
    pub factor_s: f64,
    pub lanczos_s: f64,
    pub verify_s: f64,
    /// Columns solved with the factor (block size × block steps).
    pub solves: usize,
    /// Time in the triangular solves (part of `lanczos_s`).
    pub solve_s: f64,
    /// Time in M-orthogonalisation (part of `lanczos_s`).
    pub orthogonalise_s: f64,
    pub restarts: usize,
    /// Shift of the Sturm check and the number of eigenvalues below it.
    pub sturm_shift: f64,
    pub sturm_count: usize,
    /// Time of the Sturm check's LDLᵀ factorisation, and whether it ran beside the Lanczos
    /// (then its time is hidden in `lanczos_s`, not in `verify_s`).
    pub sturm_factor_s: f64,
    pub sturm_overlapped: bool,
    pub max_orthonormality_error: f64,
    pub max_relative_residual: f64,
    /// Peak resident memory of the process so far (VmHWM) [bytes], if known.
    pub peak_rss_bytes: Option<u64>,
}

/// Eigenpairs, ω² ascending, vectors M-orthonormal (n × modes).
pub struct GeneralizedModes {
    pub omega2: Vec<f64>,
    pub vectors: Mat<f64>,
    pub report: SolveReport,
}

impl GeneralizedModes {
    pub fn len(&self) -> usize {
        self.omega2.len()
    }
    pub fn is_empty(&self) -> bool {
        self.omega2.is_empty()
    }
    /// Natural frequencies [Hz].
    pub fn hz(&self) -> Vec<f64> {
        self.omega2.iter().map(|w| w.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect()
    }
}

/// Peak resident set size of this process (Linux VmHWM) [bytes].
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Lowest modes of `K φ = ω² M φ`; K symmetric positive definite, M symmetric positive
/// semi-definite with positive diagonal, both with both triangles stored.
pub fn lowest_modes(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    request: ModeRequest,
    opts: &EigenOptions,
) -> Result<GeneralizedModes, SparseEigenError> {
    let t0 = Instant::now();
    let pattern = PencilPattern::new(k.as_ref(), m.as_ref()).map_err(FactorError::from)?;
    let (sturm, own) = analyses(&pattern, &opts.mass_terms, &opts.ordering, opts.par())?;
    let mut report = SolveReport { analysis_s: t0.elapsed().as_secs_f64(), ..Default::default() };
    let plan = Plan::new(&pattern, &sturm, request, opts, &mut report)?;
    let t1 = Instant::now();
    let chol = cholesky_of_k(&pattern, &sturm, own.as_ref(), &mut report)?;
    report.factor_s = t1.elapsed().as_secs_f64();
    plan.solve(&pattern, &sturm, chol, opts, report)
}

/// The Sturm check's symbolic analysis and K's own (see [`stiffness_analysis`]; always
/// when the mass terms are split off, since the Sturm check then has no pencil analysis to
/// share). One after the other: METIS keeps its random state in globals.
pub(crate) fn analyses(
    pattern: &PencilPattern,
    terms: &[LowRankMass],
    ordering: &Ordering,
    par: Par,
) -> Result<(Sturm, Option<(PencilPattern, Analysis)>), FactorError> {
    let sturm = Sturm::new(pattern, terms, ordering, par)?;
    let own = match sturm.pencil_analysis() {
        Some(_) => stiffness_analysis(pattern, ordering, par)?,
        None => {
            let p = pattern.stiffness_part().unwrap_or_else(|| pattern.clone());
            let a = Analysis::new(&p, ordering, par)?;
            Some((p, a))
        }
    };
    Ok((sturm, own))
}

/// A symbolic analysis of K on its own pattern, when sparser than the pencil's (with its own
/// ordering: the pencil's METIS order on K's pattern fills 170M entries at 200k, K's own 128M).
fn stiffness_analysis(pattern: &PencilPattern, ordering: &Ordering, par: Par) -> Result<Option<(PencilPattern, Analysis)>, FactorError> {
    match pattern.stiffness_part() {
        Some(p) => {
            let a = Analysis::new(&p, ordering, par)?;
            Ok(Some((p, a)))
        }
        None => Ok(None),
    }
}

/// The Cholesky of K, on K's own analysis if there is one.
pub(crate) fn cholesky_of_k<'a>(
    pattern: &'a PencilPattern,
    sturm: &'a Sturm,
    own: Option<&'a (PencilPattern, Analysis)>,
    report: &mut SolveReport,
) -> Result<Cholesky<'a>, FactorError> {
    let (p, a) = match (own, sturm.pencil_analysis()) {
        (Some((p, a)), _) => (p, a),
        (None, Some(a)) => (pattern, a),
        (None, None) => unreachable!("analyses() gives K its own analysis when the Sturm check has none"),
    };
    report.nnz_cholesky = a.factor_nnz();
    a.cholesky(p.stiffness().as_ref())
}

/// The Sturm check's factorisation started early, on its own thread.
struct EarlySturm<'s> {
    sigma: f64,
    handle: std::thread::ScopedJoinHandle<'s, (Result<usize, FactorError>, f64)>,
}

/// What a request asks for, settled before any numeric factorisation (a cutoff is turned
/// into a count by the inertia of `K − ω²_max M`).
pub(crate) struct Plan {
    wanted: usize,
    cutoff: Option<f64>,
}

/// Converged Ritz pairs, ω² ascending, not yet verified.
pub(crate) struct Candidates {
    omega2: Vec<f64>,
    vectors: Mat<f64>,
}

impl Plan {
    /// Lanczos on `chol`, then verification. The Sturm factorisation overlaps the end of the
    /// Lanczos when allowed (see [`EigenOptions::overlap_sturm`]); otherwise the Cholesky is
    /// freed first (at 1M DOFs each factor is ~8 GB).
    pub(crate) fn solve(
        &self,
        pattern: &PencilPattern,
        sturm: &Sturm,
        chol: Cholesky<'_>,
        opts: &EigenOptions,
        mut report: SolveReport,
    ) -> Result<GeneralizedModes, SparseEigenError> {
        let overlap = opts.overlap_sturm && self.cutoff.is_none() && sturm.factor_nnz() <= OVERLAP_LIMIT_ENTRIES;
        let (candidates, early) = std::thread::scope(|scope| {
            let mut early: Option<EarlySturm<'_>> = None;
            let mut on_estimates = |omega2: &[f64]| {
                if !overlap || early.is_some() {
                    return;
                }
                if let Some((sigma, _)) = self.sturm_gap(omega2) {
                    let handle = scope.spawn(move || {
                        let t = Instant::now();
                        let r = sturm.count(pattern, sigma, Par::Seq);
                        (r, t.elapsed().as_secs_f64())
                    });
                    early = Some(EarlySturm { sigma, handle });
                }
            };
            let candidates = self.iterate(pattern, &chol, opts, &mut report, &mut on_estimates);
            let early = early.map(|e| {
                let (r, s) = e.handle.join().expect("the Sturm factorisation thread panicked");
                (e.sigma, r, s)
            });
            (candidates, early)
        });
        drop(chol);
        self.verify(pattern, sturm, candidates?, early, opts, report)
    }

    /// A Sturm shift for a count request: the midpoint of the widest relative gap between
    /// `omega2[j]` and `omega2[j + 1]` (ascending) for j ≥ wanted − 1, and the count expected
    /// below it.
    fn sturm_gap(&self, omega2: &[f64]) -> Option<(f64, usize)> {
        let wanted = self.wanted;
        if wanted == 0 || omega2.len() <= wanted {
            return None;
        }
        let j = (wanted - 1..omega2.len() - 1).max_by(|&a, &b| (omega2[a + 1] / omega2[a]).total_cmp(&(omega2[b + 1] / omega2[b])))?;
        Some((0.5 * (omega2[j] + omega2[j + 1]), j + 1))
    }

    pub(crate) fn new(
        pattern: &PencilPattern,
        sturm: &Sturm,
        request: ModeRequest,
        opts: &EigenOptions,
        report: &mut SolveReport,
    ) -> Result<Plan, SparseEigenError> {
        let n = pattern.n;
        if opts.block_size == 0 || opts.block_size > 64 {
            return Err(SparseEigenError::BadOption("block_size", format!("{} (must be 1..=64)", opts.block_size)));
        }
        if !(opts.tolerance > 0.0 && opts.tolerance < 1e-2) {
            return Err(SparseEigenError::BadOption("tolerance", format!("{} (must be in (0, 1e-2))", opts.tolerance)));
        }
        report.n = n;
        report.nnz_matrix = pattern.nnz();
        report.nnz_factor = sturm.factor_nnz();
        let plan = match request {
            ModeRequest::Count(c) => Plan { wanted: c, cutoff: None },
            ModeRequest::BelowOmega2(w) => {
                if !(w.is_finite() && w > 0.0) {
                    return Err(SparseEigenError::BadRequest(format!("BelowOmega2({w}) must be finite and positive")));
                }
                let c = sturm.count(pattern, w, opts.par())?;
                report.sturm_shift = w;
                report.sturm_count = c;
                Plan { wanted: c, cutoff: Some(w) }
            }
        };
        if 2 * plan.wanted + 2 > n {
            return Err(SparseEigenError::TooManyModes(plan.wanted, n));
        }
        Ok(plan)
    }

    /// Block Lanczos on the Cholesky factor of K.
    fn iterate(
        &self,
        pattern: &PencilPattern,
        chol: &Cholesky<'_>,
        opts: &EigenOptions,
        report: &mut SolveReport,
        on_estimates: &mut dyn FnMut(&[f64]),
    ) -> Result<Candidates, SparseEigenError> {
        let n = pattern.n;
        if self.wanted == 0 {
            return Ok(Candidates { omega2: vec![], vectors: Mat::zeros(n, 0) });
        }
        let t = Instant::now();
        let b = opts.block_size.min(n / 4).max(1);
        // Ritz pairs tracked: a block past the wanted ones; converged: two more than wanted, so
        // that the Sturm shift can sit in a gap between converged eigenvalues (for a cutoff the
        // count is known and the wanted ones suffice)
        let nev = (self.wanted + b).min(n / 2);
        let need = if self.cutoff.is_some() { self.wanted } else { (self.wanted + 2).min(nev) };
        let (theta, vectors) = BlockLanczos::run(chol, pattern, n, nev, need, b, opts, report, on_estimates)?;
        report.lanczos_s = t.elapsed().as_secs_f64();
        // θ descending ↔ ω² ascending
        Ok(Candidates { omega2: theta.iter().map(|t| 1.0 / t).collect(), vectors })
    }

    /// Sturm count, M-orthonormality and residuals; the modes are returned only if all pass.
    fn verify(
        &self,
        pattern: &PencilPattern,
        sturm: &Sturm,
        cand: Candidates,
        early: Option<(f64, Result<usize, FactorError>, f64)>,
        opts: &EigenOptions,
        mut report: SolveReport,
    ) -> Result<GeneralizedModes, SparseEigenError> {
        let n = pattern.n;
        let t3 = Instant::now();
        let wanted = self.wanted;
        if wanted == 0 {
            report.peak_rss_bytes = peak_rss_bytes();
            return Ok(GeneralizedModes { omega2: vec![], vectors: Mat::zeros(n, 0), report });
        }
        let omega2 = cand.omega2;
        // The early shift (chosen from Ritz values converged to 1e-6) serves if, on the final
        // values, it still lies in a gap (1e-4 relative clear of every converged ω²), above
        // the wanted modes and below the last converged one; else a fresh factorisation at
        // the final widest gap. Either way the inertia is compared with the final modes.
        let early_ok = early.and_then(|(sigma, r, secs)| {
            let below = r.ok()?;
            let found = omega2.iter().filter(|&&w| w < sigma).count();
            let clear = omega2.iter().all(|&w| (w / sigma - 1.0).abs() > 1e-4);
            (found >= wanted && found < omega2.len() && clear).then_some((sigma, found, below, secs))
        });
        let (sigma_c, expect_below, below) = match (self.cutoff, early_ok) {
            (Some(w), _) => (w, wanted, report.sturm_count),
            (None, Some((sigma, found, below, secs))) => {
                report.sturm_overlapped = true;
                report.sturm_factor_s = secs;
                (sigma, found, below)
            }
            (None, None) => {
                let Some((sigma, expect)) = self.sturm_gap(&omega2) else {
                    return Err(SparseEigenError::NotConverged { converged: omega2.len(), wanted: wanted + 1, restarts: report.restarts });
                };
                let t = Instant::now();
                let below = sturm.count(pattern, sigma, opts.par())?;
                report.sturm_factor_s = t.elapsed().as_secs_f64();
                (sigma, expect, below)
            }
        };
        let found_below = omega2.iter().filter(|&&w| w < sigma_c).count();
        report.sturm_shift = sigma_c;
        report.sturm_count = below;
        if below != found_below || found_below != expect_below {
            return Err(SparseEigenError::SturmMismatch { sigma: sigma_c, below, found: found_below });
        }
        let omega2 = omega2[..wanted].to_vec();
        let vectors = cand.vectors.get(.., ..wanted).to_owned();
        let par = opts.par();
        let _ = par;
        let mv = pattern.mass_times(vectors.as_ref());
        let kv = pattern.stiffness_times(vectors.as_ref());
        let gram = inner(vectors.as_ref(), mv.as_ref());
        let mut orth: f64 = 0.0;
        for i in 0..wanted {
            for j in 0..wanted {
                orth = orth.max((gram[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs());
            }
        }
        report.max_orthonormality_error = orth;
        if !(orth <= 1e-8) {
            return Err(SparseEigenError::NotOrthonormal(orth));
        }
        let mut worst: f64 = 0.0;
        for j in 0..wanted {
            let (mut r2, mut k2) = (0.0, 0.0);
            for i in 0..n {
                let r = kv[(i, j)] - omega2[j] * mv[(i, j)];
                r2 += r * r;
                k2 += kv[(i, j)] * kv[(i, j)];
            }
            let rel = (r2 / k2).sqrt();
            if std::env::var_os("TIBIAFMU_LANCZOS_DEBUG").is_some() {
                let rq: f64 = (0..n).map(|i| kv[(i, j)] * vectors[(i, j)]).sum();
                eprintln!("mode {j}: ω² {:.9e} Rayleigh {:.9e} residual {rel:.1e}", omega2[j], rq);
            }
            worst = worst.max(rel);
            if !(rel <= 1e-6) {
                return Err(SparseEigenError::Residual { mode: j, residual: rel });
            }
        }
        report.max_relative_residual = worst;
        report.verify_s = t3.elapsed().as_secs_f64();
        report.peak_rss_bytes = peak_rss_bytes();
        Ok(GeneralizedModes { omega2, vectors, report })
    }
}

/// Thick-restart block Lanczos: basis V (M-orthonormal columns), projected T = Vᵀ M Op V.
struct BlockLanczos;

impl BlockLanczos {
    /// Tracks the `nev` largest θ; returns, once at least the first `need` have converged, every
    /// leading converged θ (descending) with its M-orthonormal Ritz vector.
    #[allow(clippy::too_many_arguments, reason = "the factor, the pencil, the request and the scratch of one Lanczos run")]
    fn run(
        chol: &Cholesky<'_>,
        m: &PencilPattern,
        n: usize,
        nev: usize,
        need: usize,
        b: usize,
        opts: &EigenOptions,
        report: &mut SolveReport,
        on_estimates: &mut dyn FnMut(&[f64]),
    ) -> Result<(Vec<f64>, Mat<f64>), SparseEigenError> {
        let par = opts.par();
        // basis size: about twice the wanted count, in whole blocks, below n
        let max_cols = (2 * nev + 2 * b).max(nev + 6 * b).div_ceil(b) * b;
        let max_cols = max_cols.min((n - b) / b * b);
        if max_cols < nev + 3 * b {
            return Err(SparseEigenError::TooManyModes(nev, n));
        }
        // V and M V side by side: every M-inner product with the basis is then a dense
        // product, and the operator needs no M product (Op V_j = K⁻¹ (M V)_j)
        let mut v = Mat::<f64>::zeros(n, max_cols + b);
        let mut mv = Mat::<f64>::zeros(n, max_cols + b);
        let mut t = DMatrix::<f64>::zeros(max_cols, max_cols);
        let mut rng = SplitMix(opts.seed);
        let mut start = Mat::from_fn(n, b, |_, _| rng.next() - 0.5);
        let mstart = orthonormalise_block(m, v.get(.., ..0), mv.get(.., ..0), start.as_mut(), 0, &mut rng, par);
        v.get_mut(.., 0..b).copy_from(&start);
        mv.get_mut(.., 0..b).copy_from(&mstart);
        // columns before `active` are complete: their Op images are in T
        let mut active = 0usize;
        let bar = progress_bar(opts.progress, opts.max_restarts as u64 + 1);
        let mut restarts = 0;
        loop {
            let end = active + b;
            // W = K⁻¹ M V_active
            let mut w = mv.get(.., active..end).to_owned();
            let ts = Instant::now();
            chol.solve_in_place(w.as_mut());
            report.solve_s += ts.elapsed().as_secs_f64();
            report.solves += b;
            let tg = Instant::now();
            // first Gram–Schmidt pass: its coefficients are T's column block
            let coef = inner(mv.get(.., ..end), w.as_ref());
            for j in 0..b {
                for i in 0..end {
                    t[(i, active + j)] = coef[(i, j)];
                    t[(active + j, i)] = coef[(i, j)];
                }
            }
            tall_times(w.as_mut(), Accum::Add, v.get(.., ..end), coef.as_ref(), -1.0);
            let w_saved = w.clone();
            let mw = orthonormalise_block(m, v.get(.., ..end), mv.get(.., ..end), w.as_mut(), 1, &mut rng, par);
            // coupling of the new block: Op V_active = V T + V_new R
            let r = inner(mw.as_ref(), w_saved.as_ref());
            v.get_mut(.., end..end + b).copy_from(&w);
            mv.get_mut(.., end..end + b).copy_from(&mw);
            report.orthogonalise_s += tg.elapsed().as_secs_f64();
            active = end;
            if end < nev + b {
                continue;
            }
            // Rayleigh–Ritz on the complete columns
            let tt = t.view((0, 0), (end, end)).into_owned();
            let tt = (&tt + tt.transpose()) * 0.5;
            let eig = projected_eigen(tt)?;
            let mut order: Vec<usize> = (0..end).collect();
            order.sort_by(|&a, &c| eig.eigenvalues[c].total_cmp(&eig.eigenvalues[a]));
            // ‖Op y − θ y‖_M = ‖R s_last‖ for y = V s
            let residual = |k: usize| -> f64 {
                let col = eig.eigenvectors.column(order[k]);
                let mut acc = 0.0;
                for i in 0..b {
                    let x: f64 = (0..b).map(|j| r[(i, j)] * col[end - b + j]).sum();
                    acc += x * x;
                }
                acc.sqrt() / eig.eigenvalues[order[k]].abs()
            };
            let converged = (0..nev).take_while(|&k| residual(k) <= opts.tolerance).count();
            // eigenvalue estimates good to ~1e-12 (the error is of the order of the squared
            // residual): enough to place the Sturm shift in a gap
            let settled = (0..nev).take_while(|&k| residual(k) <= 1e-6).count();
            if settled >= need {
                let w: Vec<f64> = (0..settled).map(|k| 1.0 / eig.eigenvalues[order[k]]).collect();
                on_estimates(&w);
            }
            if let Some(bar) = &bar {
                bar.set_message(format!("{converged}/{need} modes converged, basis {end}, {} solves", report.solves));
            }
            // TIBIAFMU_LANCZOS_DEBUG=1 prints the convergence front at every Rayleigh–Ritz step
            if std::env::var_os("TIBIAFMU_LANCZOS_DEBUG").is_some() {
                let r: Vec<String> = (converged.saturating_sub(2)..(converged + 3).min(end))
                    .map(|k| format!("{k}:{:.1e}@{:.6e}", residual(k), 1.0 / eig.eigenvalues[order[k]]))
                    .collect();
                eprintln!("end {end} converged {converged}/{need}: {}", r.join(" "));
            }
            let done = converged >= need;
            if !done && end + b <= max_cols {
                continue;
            }
            // keep the tracked Ritz vectors and half the rest, leaving room for ≥ 3 block steps
            let keep = if done { converged } else { (nev + (max_cols - nev) / 2).min(max_cols - 3 * b).max(nev) };
            let s = Mat::<f64>::from_fn(end, keep, |r, c| eig.eigenvectors[(r, order[c])]);
            let theta: Vec<f64> = (0..keep).map(|c| eig.eigenvalues[order[c]]).collect();
            let mut y = Mat::<f64>::zeros(n, keep);
            tall_times(y.as_mut(), Accum::Replace, v.get(.., ..end), s.as_ref(), 1.0);
            if done {
                report.restarts = restarts;
                if let Some(bar) = bar {
                    bar.finish_and_clear();
                }
                return Ok((theta, y));
            }
            if restarts >= opts.max_restarts {
                if let Some(bar) = bar {
                    bar.finish_and_clear();
                }
                return Err(SparseEigenError::NotConverged { converged, wanted: need, restarts });
            }
            restarts += 1;
            if let Some(bar) = &bar {
                bar.inc(1);
            }
            // thick restart: V = [Y | V_new], T = diag(Θ) (its coupling to V_new is filled
            // by symmetry when Op V_new is projected)
            let mut my = Mat::<f64>::zeros(n, keep);
            tall_times(my.as_mut(), Accum::Replace, mv.get(.., ..end), s.as_ref(), 1.0);
            let next = v.get(.., end..end + b).to_owned();
            let mnext = mv.get(.., end..end + b).to_owned();
            v.get_mut(.., ..keep).copy_from(&y);
            v.get_mut(.., keep..keep + b).copy_from(&next);
            mv.get_mut(.., ..keep).copy_from(&my);
            mv.get_mut(.., keep..keep + b).copy_from(&mnext);
            t.fill(0.0);
            for c in 0..keep {
                t[(c, c)] = theta[c];
            }
            active = keep;
        }
    }
}

/// Eigenpairs of the small symmetric projected matrix T, checked: nalgebra's symmetric QR
/// first, cyclic Jacobi if any pair has a residual above 1e-12 ‖T‖. (nalgebra 0.33 was seen
/// to return pairs with residual 4e-4 ‖T‖ on thick-restart matrices — a near-diagonal block
/// beside a tridiagonal one — which mixed three Ritz vectors of the clamped tube.)
fn projected_eigen(t: DMatrix<f64>) -> Result<SymmetricEigen<f64, nalgebra::Dyn>, SparseEigenError> {
    let m = t.nrows();
    let ok = |e: &SymmetricEigen<f64, nalgebra::Dyn>| {
        let scale = e.eigenvalues.amax().max(f64::MIN_POSITIVE);
        (0..m).all(|c| {
            let v = e.eigenvectors.column(c);
            (&t * v - v * e.eigenvalues[c]).norm() <= 1e-12 * scale
        })
    };
    let e = SymmetricEigen::new(t.clone());
    if ok(&e) {
        return Ok(e);
    }
    let e = jacobi_eigen(t.clone());
    if ok(&e) {
        return Ok(e);
    }
    Err(SparseEigenError::DenseEigen(m))
}

/// Cyclic Jacobi rotations until the off-diagonal part is below round-off: slow (O(m³) per
/// sweep) but unconditionally accurate for symmetric matrices.
fn jacobi_eigen(mut a: DMatrix<f64>) -> SymmetricEigen<f64, nalgebra::Dyn> {
    let m = a.nrows();
    let mut v = DMatrix::<f64>::identity(m, m);
    for _sweep in 0..100 {
        let off: f64 = (0..m).flat_map(|i| (0..m).filter(move |&j| j != i).map(move |j| (i, j))).map(|(i, j)| a[(i, j)] * a[(i, j)]).sum();
        let diag: f64 = (0..m).map(|i| a[(i, i)] * a[(i, i)]).sum();
        if off <= 1e-32 * diag {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..m {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..m {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..m {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    SymmetricEigen { eigenvalues: nalgebra::DVector::from_fn(m, |i, _| a[(i, i)]), eigenvectors: v }
}

/// `Aᵀ M B`.
fn m_inner(m: &PencilPattern, a: MatRef<'_, f64>, bm: MatRef<'_, f64>, _par: Par) -> Mat<f64> {
    inner(a, m.mass_times(bm).as_ref())
}

/// Makes the columns of `w` M-orthonormal to `basis` (whose M image is `mbasis`) and to each
/// other, and returns `M w`. `done_passes` block Gram–Schmidt passes against the basis were
/// already made by the caller (the Lanczos step's first pass gives T's coefficients); passes
/// are added until two are done ("twice is enough", Giraud et al. 2005), and a third whenever
/// the last one still removed more than 1e-6 of a column (M-norms: the basis is M-orthonormal,
/// so ‖w_before‖² = ‖w_after‖² + ‖c‖²). Then Cholesky QR twice; if the block is
/// ill-conditioned, Gram–Schmidt column by column, where a column that vanishes (the Krylov
/// space became invariant in that direction) is replaced by a fresh random vector, which keeps
/// the block size.
fn orthonormalise_block(
    m: &PencilPattern,
    basis: MatRef<'_, f64>,
    mbasis: MatRef<'_, f64>,
    mut w: MatMut<'_, f64>,
    done_passes: usize,
    rng: &mut SplitMix,
    par: Par,
) -> Mat<f64> {
    let n = w.nrows();
    let b = w.ncols();
    let mut passes = done_passes;
    let mut last_removed: Option<Vec<f64>> = None;
    while basis.ncols() > 0 && passes < 2 {
        let c = inner(mbasis, w.rb());
        tall_times(w.rb_mut(), Accum::Add, basis, c.as_ref(), -1.0);
        last_removed = Some((0..b).map(|j| (0..c.nrows()).map(|i| c[(i, j)] * c[(i, j)]).sum()).collect());
        passes += 1;
    }
    let mut mw = m.mass_times(w.rb());
    if let Some(removed) = last_removed {
        let g = inner(w.rb(), mw.as_ref());
        if (0..b).any(|j| removed[j] > 1e-12 * g[(j, j)]) {
            let c = inner(mbasis, w.rb());
            tall_times(w.rb_mut(), Accum::Add, basis, c.as_ref(), -1.0);
            mw = m.mass_times(w.rb());
        }
    }
    // fast path, Cholesky QR twice: W ← W R⁻¹ with RᵀR = WᵀMW, while the block is well
    // conditioned (a linear combination of W stays M-orthogonal to the basis)
    let mut fast = true;
    for _pass in 0..2 {
        let g = inner(w.rb(), mw.as_ref());
        let g = DMatrix::from_fn(b, b, |i, j| 0.5 * (g[(i, j)] + g[(j, i)]));
        let gmax = (0..b).map(|i| g[(i, i)]).fold(0.0, f64::max);
        let Some(chol) = g.cholesky() else {
            fast = false;
            break;
        };
        let l = chol.l();
        if !(gmax > 0.0) || (0..b).any(|i| l[(i, i)] * l[(i, i)] < 1e-10 * gmax) {
            fast = false;
            break;
        }
        let rinv = l.transpose().try_inverse().expect("positive diagonal");
        let rinv = Mat::from_fn(b, b, |i, j| rinv[(i, j)]);
        let mut x = Mat::zeros(n, b);
        tall_times(x.as_mut(), Accum::Replace, w.rb(), rinv.as_ref(), 1.0);
        w.copy_from(&x);
        tall_times(x.as_mut(), Accum::Replace, mw.as_ref(), rinv.as_ref(), 1.0);
        mw = x;
    }
    if fast {
        return mw;
    }
    for j in 0..b {
        let mut attempts = 0;
        loop {
            let norm0 = m_norm(m, w.rb().get(.., j..j + 1), par);
            for _pass in 0..2 {
                if basis.ncols() > 0 {
                    let c = m_inner(m, basis, w.rb().get(.., j..j + 1), par);
                    tall_times(w.rb_mut().get_mut(.., j..j + 1), Accum::Add, basis, c.as_ref(), -1.0);
                }
                if j > 0 {
                    let c = m_inner(m, w.rb().get(.., ..j), w.rb().get(.., j..j + 1), par);
                    let (prev, mut cur) = w.rb_mut().split_at_col_mut(j);
                    tall_times(cur.rb_mut().get_mut(.., 0..1), Accum::Add, prev.rb(), c.as_ref(), -1.0);
                }
            }
            let norm = m_norm(m, w.rb().get(.., j..j + 1), par);
            if norm > 1e-8 * norm0 && norm > 0.0 {
                for i in 0..n {
                    w[(i, j)] /= norm;
                }
                break;
            }
            attempts += 1;
            assert!(attempts < 10, "cannot extend the Krylov basis: M is rank deficient");
            for i in 0..n {
                w[(i, j)] = rng.next() - 0.5;
            }
        }
    }
    m.mass_times(w.rb())
}

fn m_norm(m: &PencilPattern, x: MatRef<'_, f64>, par: Par) -> f64 {
    m_inner(m, x, x, par)[(0, 0)].max(0.0).sqrt()
}

fn progress_bar(show: bool, len: u64) -> Option<indicatif::ProgressBar> {
    if !show {
        return None;
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} Lanczos restarts {pos} [{elapsed_precise}] {msg}").unwrap());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    Some(bar)
}

/// Small deterministic generator for starting vectors (reproducible runs).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_matches_the_defining_property_on_an_arrowhead_with_pairs() {
        // The shape of a thick-restart projection: diag(Θ) with exact pairs, coupled through
        // one block row to a tridiagonal tail. Every pair must satisfy ‖T s − θ s‖ ≤ 1e-12 ‖T‖
        // (round-off of the rotations) and the vectors must be orthonormal to 1e-12.
        let (k, m) = (12, 20);
        let mut t = DMatrix::<f64>::zeros(m, m);
        for i in 0..k {
            t[(i, i)] = 1.0 / (1.0 + (i / 2) as f64);
        }
        for j in k..m {
            t[(j, j)] = 0.05 / (1 + j - k) as f64;
            if j + 1 < m {
                t[(j, j + 1)] = 0.01;
                t[(j + 1, j)] = 0.01;
            }
        }
        for i in 0..k {
            let c = 1e-9 * (i as f64 + 1.0);
            t[(i, k)] = c;
            t[(k, i)] = c;
        }
        let e = jacobi_eigen(t.clone());
        let scale = e.eigenvalues.amax();
        for c in 0..m {
            let v = e.eigenvectors.column(c);
            assert!((&t * v - v * e.eigenvalues[c]).norm() <= 1e-12 * scale, "pair {c}");
        }
        let g = e.eigenvectors.transpose() * &e.eigenvectors;
        assert!((g - DMatrix::<f64>::identity(m, m)).amax() < 1e-12);
        assert!(projected_eigen(t).is_ok());
    }
}
