//! Exact time stepping of an uncoupled (modal) linear time-invariant system
//!
//! ```text
//! p̈_i + 2 ζ_i ω_i ṗ_i + ω_i² p_i = g_i(t),   g = B u(t)
//! ```
//!
//! over a communication step `h`, with the inputs either held constant (zero-order hold)
//! or linear between the values at `t` and `t + h` (first-order hold). Each mode is a 2×2
//! system `ẋ = A x + b g`, `x = [p, v]`, whose step map is the matrix exponential in closed
//! form, so a piecewise-constant (ZOH) or piecewise-linear (FOH) input is reproduced to
//! round-off for *any* `h`: large steps are stable and exact, and no sub-stepping is needed.
//!
//! # How the coefficients are computed
//! Everything follows from the impulse response `s(t)` of a mode (`s(0) = 0`, `ṡ(0) = 1`)
//! and its first two integrals `S1 = ∫₀ʰ s`, `S2 = ∫₀ʰ (h − τ) s(τ) dτ`:
//!
//! ```text
//! Φ  = [[1 − ω² S1,   s               ],
//!       [−ω² s,       1 − 2ζω s − ω² S1]]
//! Γ0 = [S1, s]            (response to a constant g over the step)
//! Γ1 = [S2/h, S1/h]       (response to the ramp (g(t+h) − g(t))·τ/h)
//! ```
//!
//! The diagonal of `Φ` is stored per row either as `Φ_kk − 1` (when `|Φ_kk − 1| ≤ 1/2`: the
//! update is then `x += (Φ − I) x + …`, so for tiny `ω h` the small restoring terms are not
//! rounded away against the 1) or as `Φ_kk` itself, evaluated directly (when the state decays
//! or rotates a lot over the step, e.g. `ω h = 10⁴`, where `x + (Φ − I) x` would cancel).
//!
//! `s`, `S1`, `S2` are divided differences of `z ↦ e^{z t}` at the nodes `{λ1, λ2}`,
//! `{0, λ1, λ2}` and `{0, 0, λ1, λ2}` (`λ` the mode's eigenvalues), evaluated in one of two
//! ways chosen by `r = |λ_max| h`:
//! * `r ≤ 1`: a power series (Taylor coefficients by the ODE recurrence), free of the
//!   cancellation that `(1 − Φ11)/ω²` and friends suffer for small `ω h`; this also covers
//!   rigid-body modes (`ω = 0` gives `h`, `h²/2`, `h³/6` exactly).
//! * `r > 1`, `ζ ≤ 1`: `s = e^{−ζωh} sin(ω_d h)/ω_d` with `sin(x)/x` evaluated directly
//!   (accurate as `ω_d → 0`, so `ζ → 1⁻` is smooth), then `S1 = (1 − Φ11)/ω²` and
//!   `S2 = (h − s − 2ζω S1)/ω²` from the integrated ODE (benign once `ω h > 1`).
//! * `r > 1`, `ζ > 1`: the divided-difference recurrences
//!   `s = e^{λ1 h} h φ1(−2μh)`, `S1 = (h φ1(λ1 h) − s)/|λ2|`, `S2 = (h² φ2(λ1 h) − S1)/|λ2|`
//!   with `φ1(z) = (e^z − 1)/z`, `φ2(z) = (e^z − 1 − z)/z²` and the slow root computed as
//!   `λ1 = −ω²/|λ2|`; these lose at most a few bits for any `ζ > 1` (including `ζ → 1⁺` and
//!   very heavy damping where `λ1 h` is tiny), and never overflow for huge `h`.

/// Number of step sizes whose discretisations a [`Stepper`] keeps (least recently used is
/// replaced). A co-simulation master typically uses 1–3 distinct step sizes.
pub const CACHE_SIZE: usize = 4;

/// One mode's update record, in the order of `Discretisation::coef`'s rows.
type Coef = [f64; N_COEF];
const N_COEF: usize = 10;

/// Modal-force scratch vectors are padded to a multiple of this, so the B·u kernel works on
/// whole register blocks (4 SSE2 registers of accumulators).
const BLOCK: usize = 8;

/// Below this `r = |λ_max| h` the kernel integrals are summed as a power series.
const SERIES_LIMIT: f64 = 1.0;

/// How inputs vary over a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Inputs held at their value at `t` (zero-order hold): exact for piecewise-constant inputs.
    Zero,
    /// Inputs linear between `t` and `t + h` (first-order hold): exact for piecewise-linear inputs.
    First,
}

/// Why a system could not be built or a step could not be taken. A failed step never
/// modifies the state.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StepError {
    /// `h` must be finite and strictly positive (NaN and ±∞ are reported here too).
    #[error("step size must be finite and > 0, got {0}")]
    NonPositiveStep(f64),
    /// Input `j` (of `u0`, or of `u1` if `u0` is finite) is NaN or infinite.
    #[error("input {0} is not finite")]
    NonFiniteInput(usize),
    /// A vector or matrix has the wrong length.
    #[error("dimension mismatch for {what}: expected {expected}, got {got}")]
    Dimension { what: &'static str, expected: usize, got: usize },
    /// `Hold::First` needs the inputs at `t + h`.
    #[error("Hold::First requires the inputs at t+h (u1 was None)")]
    MissingNextInput,
    /// Negative or non-finite ω or ζ, non-finite input matrix, or a step size for which the
    /// coefficients are not representable.
    #[error("invalid modal system: {0}")]
    InvalidSystem(String),
}

/// The modal system. `input` is row-major n_modes × n_inputs.
#[derive(Clone, Debug)]
pub struct ModalSystem {
    /// Undamped natural frequencies ω_i [rad/s], ≥ 0 (0 = rigid-body mode).
    pub omega: Vec<f64>,
    /// Damping ratios ζ_i, ≥ 0 (ignored for ω_i = 0).
    pub zeta: Vec<f64>,
    /// Modal input matrix B (row-major, n_modes × n_inputs): g = B u.
    pub input: Vec<f64>,
    /// Number of inputs (columns of `input`).
    pub n_inputs: usize,
}

/// State: modal displacements and velocities.
#[derive(Clone, Debug, PartialEq)]
pub struct ModalState {
    pub p: Vec<f64>,
    pub v: Vec<f64>,
}

impl ModalState {
    /// The state at rest (all zeros) for `n_modes` modes.
    pub fn zeros(n_modes: usize) -> Self {
        Self { p: vec![0.0; n_modes], v: vec![0.0; n_modes] }
    }
}

/// Per-mode update coefficients for one step size h (computed once per h and cached):
/// [p, v](t+h) = Φ(h) [p, v](t) + Γ0(h) g(t) + Γ1(h) (g(t+h) - g(t))   (Γ1 used for FOH only)
#[derive(Clone, Debug)]
pub struct Discretisation {
    /// The step size these coefficients are for.
    pub h: f64,
    n: usize,
    /// Structure of arrays, `coef[k * n + i]` = coefficient k of mode i, k indexing
    /// [Φ11−k_p, Φ12, Φ21, Φ22−k_v, Γ0p, Γ0v, Γ1p, Γ1v, k_p, k_v] with k_p, k_v ∈ {0, 1}
    /// (see the module docs): p' = k_p p + (c0 p + c1 v + …), v' = k_v v + (c2 p + c3 v + …).
    /// One contiguous array per coefficient lets the update vectorise across modes.
    coef: Vec<f64>,
}

impl Discretisation {
    /// Number of modes.
    pub fn n_modes(&self) -> usize {
        self.n
    }

    /// All coefficients of mode `i`, in row order.
    fn record(&self, i: usize) -> Coef {
        std::array::from_fn(|k| self.coef[k * self.n + i])
    }

    /// The coefficient rows as slices of length n.
    #[inline]
    fn rows(&self) -> [&[f64]; N_COEF] {
        let n = self.n;
        std::array::from_fn(|k| &self.coef[k * n..(k + 1) * n])
    }

    /// Φ(h) of mode `i` (state transition matrix).
    pub fn phi(&self, i: usize) -> [[f64; 2]; 2] {
        let c = self.record(i);
        [[c[8] + c[0], c[1]], [c[2], c[9] + c[3]]]
    }

    /// Φ(h) − I of mode `i`; unlike `phi` this keeps full relative accuracy for tiny ω h.
    pub fn phi_minus_identity(&self, i: usize) -> [[f64; 2]; 2] {
        let c = self.record(i);
        [[c[0] - (1.0 - c[8]), c[1]], [c[2], c[3] - (1.0 - c[9])]]
    }

    /// Γ0(h) of mode `i`: response [p, v] to a unit modal force held over the step.
    pub fn gamma0(&self, i: usize) -> [f64; 2] {
        let c = self.record(i);
        [c[4], c[5]]
    }

    /// Γ1(h) of mode `i`: response [p, v] to a modal force rising linearly from 0 to 1.
    pub fn gamma1(&self, i: usize) -> [f64; 2] {
        let c = self.record(i);
        [c[6], c[7]]
    }
}

impl ModalSystem {
    /// Builds and validates a system (ω ≥ 0, ζ ≥ 0, all finite, consistent lengths).
    pub fn new(omega: Vec<f64>, zeta: Vec<f64>, input: Vec<f64>, n_inputs: usize) -> Result<Self, StepError> {
        let sys = Self { omega, zeta, input, n_inputs };
        sys.validate()?;
        Ok(sys)
    }

    /// Number of modes.
    pub fn n_modes(&self) -> usize {
        self.omega.len()
    }

    /// Re-checks the invariants (the fields are public, so `discretise` cannot trust `new`).
    fn validate(&self) -> Result<(), StepError> {
        let n = self.omega.len();
        if self.zeta.len() != n {
            return Err(StepError::Dimension { what: "zeta (one per mode)", expected: n, got: self.zeta.len() });
        }
        let expected = n.checked_mul(self.n_inputs).ok_or_else(|| StepError::InvalidSystem("n_modes × n_inputs overflows usize".into()))?;
        if self.input.len() != expected {
            return Err(StepError::Dimension { what: "input matrix (n_modes × n_inputs)", expected, got: self.input.len() });
        }
        for (i, (&w, &z)) in self.omega.iter().zip(&self.zeta).enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(StepError::InvalidSystem(format!("omega[{i}] = {w} must be finite and >= 0")));
            }
            if !(z.is_finite() && z >= 0.0) {
                return Err(StepError::InvalidSystem(format!("zeta[{i}] = {z} must be finite and >= 0")));
            }
        }
        if let Some(k) = self.input.iter().position(|b| !b.is_finite()) {
            return Err(StepError::InvalidSystem(format!(
                "input matrix entry ({}, {}) is not finite",
                k / self.n_inputs.max(1),
                k % self.n_inputs.max(1)
            )));
        }
        Ok(())
    }

    /// Exact ZOH/FOH coefficients for step size `h` (O(n_modes), a few transcendentals per mode).
    pub fn discretise(&self, h: f64) -> Result<Discretisation, StepError> {
        let mut d = Discretisation { h: f64::NAN, n: 0, coef: Vec::with_capacity(N_COEF * self.n_modes()) };
        self.discretise_into(h, &mut d)?;
        Ok(d)
    }

    /// As `discretise`, reusing `out`'s storage (no allocation when it already holds
    /// `n_modes` records). On error `out.h` is NaN, so a cache never matches it.
    fn discretise_into(&self, h: f64, out: &mut Discretisation) -> Result<(), StepError> {
        out.h = f64::NAN;
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::NonPositiveStep(h));
        }
        self.validate()?;
        let n = self.n_modes();
        out.n = n;
        out.coef.clear();
        out.coef.resize(N_COEF * n, 0.0); // reuses the capacity: no allocation on a refill
        for (i, (&w, &z)) in self.omega.iter().zip(&self.zeta).enumerate() {
            let c = mode_coefficients(w, z, h);
            if c.iter().any(|x| !x.is_finite()) {
                return Err(StepError::InvalidSystem(format!(
                    "mode {i} (omega = {w}, zeta = {z}) has non-finite coefficients for h = {h}"
                )));
            }
            for (k, ck) in c.into_iter().enumerate() {
                out.coef[k * n + i] = ck;
            }
        }
        out.h = h;
        Ok(())
    }

    /// Modal forces g = B u (writes into `g`, no allocation).
    ///
    /// Panics if `u.len() != n_inputs` or `g.len() != n_modes`.
    pub fn modal_forces(&self, u: &[f64], g: &mut [f64]) {
        assert_eq!(u.len(), self.n_inputs, "modal_forces: u has the wrong length");
        assert_eq!(g.len(), self.n_modes(), "modal_forces: g has the wrong length");
        mat_vec(&self.input, self.n_inputs, u, g);
    }

    /// Modal accelerations p̈ = g - 2ζω ṗ - ω² p for the current state and inputs u (needed for
    /// acceleration outputs with direct feedthrough).
    ///
    /// Panics if `u`, `out` or the state have the wrong length.
    pub fn accelerations(&self, state: &ModalState, u: &[f64], out: &mut [f64]) {
        let n = self.n_modes();
        assert!(state.p.len() == n && state.v.len() == n, "accelerations: state has the wrong length");
        self.modal_forces(u, out);
        for ((((a, &w), &z), &p), &v) in out.iter_mut().zip(&self.omega).zip(&self.zeta).zip(&state.p).zip(&state.v) {
            *a -= 2.0 * z * w * v + w * w * p;
        }
    }
}

/// A stepper that owns its scratch buffers and caches discretisations for the last few step
/// sizes (a co-simulation master typically uses 1–3 distinct h; `CACHE_SIZE` = 4 are kept,
/// keyed by the exact f64 bits of h). `step` does not allocate once the cache holds h.
///
/// It also remembers the last input vector it multiplied by B: if the next step's `u0` is
/// bitwise equal (FOH with `u0` = previous `u1`, or an unchanged held input), `B u0` is
/// reused: a chained FOH step then costs one B·u product instead of two, and no result bit
/// changes.
pub struct Stepper {
    system: ModalSystem,
    /// Most recently used first; at most `CACHE_SIZE` entries.
    cache: Vec<Discretisation>,
    /// Bᵀ, column j of B at `bt[j * n_pad ..][.. n_modes]`, zero-padded to `n_pad` rows
    /// (a multiple of `BLOCK`) so B·u is a register-blocked sum of columns.
    bt: Vec<f64>,
    /// `B · u_memo` when `memo_valid` (length `n_pad`).
    g_memo: Vec<f64>,
    /// Scratch for `B · u1` (length `n_pad`).
    g_next: Vec<f64>,
    u_memo: Vec<f64>,
    memo_valid: bool,
}

impl Stepper {
    /// Takes ownership of the system; the system is validated on the first step.
    pub fn new(system: ModalSystem) -> Self {
        let n = system.n_modes();
        let m = system.n_inputs;
        let n_pad = n.div_ceil(BLOCK) * BLOCK;
        let mut bt = vec![0.0; n_pad * m];
        // An inconsistent system (possible through the public fields) is rejected by the
        // first `step`, before `bt` is ever used.
        if n.checked_mul(m) == Some(system.input.len()) {
            for i in 0..n {
                for j in 0..m {
                    bt[j * n_pad + i] = system.input[i * m + j];
                }
            }
        }
        Self {
            system,
            cache: Vec::with_capacity(CACHE_SIZE),
            bt,
            g_memo: vec![0.0; n_pad],
            g_next: vec![0.0; n_pad],
            u_memo: vec![0.0; m],
            memo_valid: false,
        }
    }

    /// The system being stepped (read-only, so cached coefficients stay valid).
    pub fn system(&self) -> &ModalSystem {
        &self.system
    }

    /// Advances `state` by h. `u0` are the inputs at t; for Hold::First `u1` (inputs at t+h)
    /// must be Some; for Hold::Zero it is ignored.
    ///
    /// Errors (state untouched): non-finite or non-positive h, wrong lengths, missing `u1`,
    /// non-finite inputs, invalid system.
    pub fn step(&mut self, state: &mut ModalState, h: f64, hold: Hold, u0: &[f64], u1: Option<&[f64]>) -> Result<(), StepError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(StepError::NonPositiveStep(h));
        }
        let n = self.system.n_modes();
        let m = self.system.n_inputs;
        check_len("u0", m, u0.len())?;
        check_len("state.p", n, state.p.len())?;
        check_len("state.v", n, state.v.len())?;
        let u1 = match hold {
            Hold::Zero => None,
            Hold::First => {
                let u1 = u1.ok_or(StepError::MissingNextInput)?;
                check_len("u1", m, u1.len())?;
                Some(u1)
            }
        };
        if let Some(j) = u0.iter().position(|x| !x.is_finite()) {
            return Err(StepError::NonFiniteInput(j));
        }
        if let Some(j) = u1.and_then(|u1| u1.iter().position(|x| !x.is_finite())) {
            return Err(StepError::NonFiniteInput(j));
        }
        self.select(h)?;

        let hit = self.memo_valid && self.u_memo.iter().zip(u0).all(|(a, b)| a.to_bits() == b.to_bits());
        let d = &self.cache[0];
        match u1 {
            None => {
                if !hit {
                    mat_vec_t(&self.bt, u0, &mut self.g_memo);
                    self.u_memo.copy_from_slice(u0);
                    self.memo_valid = true;
                }
                advance_zoh(d, &mut state.p, &mut state.v, &self.g_memo);
            }
            Some(u1) => {
                if hit {
                    mat_vec_t(&self.bt, u1, &mut self.g_next);
                } else {
                    mat_vec2_t(&self.bt, u0, u1, &mut self.g_memo, &mut self.g_next);
                }
                advance_foh(d, &mut state.p, &mut state.v, &self.g_memo, &self.g_next);
                // g(t+h) becomes the memo for the next step's u0.
                std::mem::swap(&mut self.g_memo, &mut self.g_next);
                self.u_memo.copy_from_slice(u1);
                self.memo_valid = true;
            }
        }
        Ok(())
    }

    /// Moves the discretisation for `h` to the front of the cache, computing it on a miss
    /// (into the least recently used entry's storage once the cache is full).
    fn select(&mut self, h: f64) -> Result<(), StepError> {
        let bits = h.to_bits();
        if let Some(i) = self.cache.iter().position(|d| d.h.to_bits() == bits) {
            if i != 0 {
                self.cache[..=i].rotate_right(1);
            }
            return Ok(());
        }
        if self.cache.len() < CACHE_SIZE {
            let d = self.system.discretise(h)?;
            self.cache.push(d);
        } else {
            let lru = self.cache.last_mut().expect("cache is full, hence non-empty");
            self.system.discretise_into(h, lru)?;
        }
        self.cache.rotate_right(1);
        Ok(())
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), StepError> {
    if expected == got {
        Ok(())
    } else {
        Err(StepError::Dimension { what, expected, got })
    }
}

/// ZOH update: x' = K x + ((Φ − K) x + Γ0 g0), K = diag(k_p, k_v).
#[inline]
fn advance_zoh(d: &Discretisation, p: &mut [f64], v: &mut [f64], g0: &[f64]) {
    let n = d.n;
    let [c0, c1, c2, c3, c4, c5, _, _, kp, kv] = d.rows();
    let (p, v, g0) = (&mut p[..n], &mut v[..n], &g0[..n]);
    for i in 0..n {
        let (pi, vi, g) = (p[i], v[i], g0[i]);
        p[i] = kp[i] * pi + (c0[i] * pi + c1[i] * vi + c4[i] * g);
        v[i] = kv[i] * vi + (c2[i] * pi + c3[i] * vi + c5[i] * g);
    }
}

/// FOH update: x' = K x + ((Φ − K) x + Γ0 g0 + Γ1 (g1 − g0)).
#[inline]
fn advance_foh(d: &Discretisation, p: &mut [f64], v: &mut [f64], g0: &[f64], g1: &[f64]) {
    let n = d.n;
    let [c0, c1, c2, c3, c4, c5, c6, c7, kp, kv] = d.rows();
    let (p, v, g0, g1) = (&mut p[..n], &mut v[..n], &g0[..n], &g1[..n]);
    for i in 0..n {
        let (pi, vi, g) = (p[i], v[i], g0[i]);
        let dg = g1[i] - g;
        p[i] = kp[i] * pi + (c0[i] * pi + c1[i] * vi + c4[i] * g + c6[i] * dg);
        v[i] = kv[i] * vi + (c2[i] * pi + c3[i] * vi + c5[i] * g + c7[i] * dg);
    }
}

/// g = B u for row-major B with `n_in` columns; each g_i summed sequentially over j from 0,
/// which is bitwise the same as the stepper's `mat_vec_t`.
fn mat_vec(b: &[f64], n_in: usize, u: &[f64], g: &mut [f64]) {
    if n_in == 0 {
        g.fill(0.0);
        return;
    }
    for (row, gi) in b.chunks_exact(n_in).zip(g.iter_mut()) {
        let mut acc = 0.0;
        for (bij, uj) in row.iter().zip(u) {
            acc += bij * uj;
        }
        *gi = acc;
    }
}

/// g = B u from Bᵀ stored column by column with stride g.len() (a multiple of `BLOCK`):
/// `BLOCK` accumulators stay in registers while all columns stream past.
#[inline]
fn mat_vec_t(bt: &[f64], u: &[f64], g: &mut [f64]) {
    let n_pad = g.len();
    for (b, gb) in g.chunks_exact_mut(BLOCK).enumerate() {
        let mut acc = [0.0f64; BLOCK];
        for (j, &uj) in u.iter().enumerate() {
            let col = &bt[j * n_pad + b * BLOCK..][..BLOCK];
            for k in 0..BLOCK {
                acc[k] += col[k] * uj;
            }
        }
        gb.copy_from_slice(&acc);
    }
}

/// g0 = B u0 and g1 = B u1 in one pass over Bᵀ (bitwise equal to two `mat_vec_t` calls).
#[inline]
fn mat_vec2_t(bt: &[f64], u0: &[f64], u1: &[f64], g0: &mut [f64], g1: &mut [f64]) {
    let n_pad = g0.len();
    for (b, (gb0, gb1)) in g0.chunks_exact_mut(BLOCK).zip(g1.chunks_exact_mut(BLOCK)).enumerate() {
        let mut acc0 = [0.0f64; BLOCK];
        let mut acc1 = [0.0f64; BLOCK];
        for (j, (&a, &c)) in u0.iter().zip(u1).enumerate() {
            let col = &bt[j * n_pad + b * BLOCK..][..BLOCK];
            for k in 0..BLOCK {
                acc0[k] += col[k] * a;
                acc1[k] += col[k] * c;
            }
        }
        gb0.copy_from_slice(&acc0);
        gb1.copy_from_slice(&acc1);
    }
}

/// The update record of one mode (layout documented at `Discretisation::coef`).
fn mode_coefficients(omega: f64, zeta: f64, h: f64) -> Coef {
    let k = kernel(omega, zeta, h);
    let w2 = omega * omega;
    let two_a = 2.0 * zeta * omega;
    // Φ11 − 1 = −ω² S1 and Φ22 − 1 = ṡ − 1 = −(2ζω s + ω² S1) (both terms ≥ 0 wherever
    // cancellation could matter), accurate however small ω h is.
    let d11 = -w2 * k.s1;
    let d22 = -(two_a * k.s + w2 * k.s1);
    let (f11, f22) = k.direct.unwrap_or((1.0 + d11, 1.0 + d22));
    let (c11, kp) = if d11.abs() <= 0.5 { (d11, 1.0) } else { (f11, 0.0) };
    let (c22, kv) = if d22.abs() <= 0.5 { (d22, 1.0) } else { (f22, 0.0) };
    [c11, k.s, -w2 * k.s, c22, k.s1, k.s, k.s2 / h, k.s1 / h, kp, kv]
}

/// Impulse-response quantities of one mode over a step t.
#[derive(Clone, Copy, Debug)]
struct Kernel {
    /// s(t): impulse response (= Φ12 = Γ0v).
    s: f64,
    /// S1 = ∫₀ᵗ s.
    s1: f64,
    /// S2 = ∫₀ᵗ (t − τ) s(τ) dτ.
    s2: f64,
    /// (Φ11, Φ22) evaluated directly (relative-accurate when small), where available.
    direct: Option<(f64, f64)>,
}

/// Kernel quantities for p̈ + 2ζωṗ + ω²p = δ over a step t (branch choice: module docs).
fn kernel(omega: f64, zeta: f64, t: f64) -> Kernel {
    if omega == 0.0 {
        // Rigid-body mode: double integrator, ζ irrelevant.
        return Kernel { s: t, s1: 0.5 * t * t, s2: t * t * t / 6.0, direct: None };
    }
    if spectral_radius(omega, zeta) * t <= SERIES_LIMIT {
        kernel_series(omega, zeta, t)
    } else {
        kernel_closed(omega, zeta, t)
    }
}

/// |λ_max| of the mode: ω for ζ ≤ 1, ω(ζ + √(ζ²−1)) for ζ > 1.
fn spectral_radius(omega: f64, zeta: f64) -> f64 {
    if zeta <= 1.0 {
        omega
    } else {
        omega * (zeta + sqrt_zeta2_minus_1(zeta))
    }
}

/// √(ζ² − 1) for ζ ≥ 1, as √((ζ−1)(ζ+1)) (exact factors near ζ = 1), without overflow.
fn sqrt_zeta2_minus_1(zeta: f64) -> f64 {
    if zeta < 1e150 {
        ((zeta - 1.0) * (zeta + 1.0)).sqrt()
    } else {
        zeta // √(ζ² − 1) = ζ to double precision
    }
}

/// Power series of the kernel integrals, accurate (a few ulp) for |λ_max| t ≲ 2.
///
/// With s(t) = t Σ_k U_k, the ODE gives U_0 = 0, U_1 = 1,
/// U_{k+1} = −2α U_k/(k+1) − β U_{k−1}/(k(k+1)), α = ζωt, β = (ωt)²,
/// and S1 = t² Σ U_k/(k+1), S2 = t³ Σ U_k/((k+1)(k+2)).
fn kernel_series(omega: f64, zeta: f64, t: f64) -> Kernel {
    let alpha = zeta * omega * t;
    let beta = (omega * t) * (omega * t);
    let (mut u_prev, mut u) = (0.0f64, 1.0f64);
    let (mut s0, mut s1, mut s2) = (1.0f64, 0.5f64, 1.0 / 6.0);
    for k in 1..80 {
        let kf = k as f64;
        let next = -2.0 * alpha * u / (kf + 1.0) - beta * u_prev / (kf * (kf + 1.0));
        u_prev = u;
        u = next;
        let m = kf + 1.0; // index of `next`
        s0 += next;
        s1 += next / (m + 1.0);
        s2 += next / ((m + 1.0) * (m + 2.0));
        if next.abs() + u_prev.abs() <= 1e-18 * s0.abs() {
            break;
        }
    }
    Kernel { s: t * s0, s1: t * t * s1, s2: t * t * t * s2, direct: None }
}

/// Closed forms for |λ_max| t > 1 (see the module docs for why these are cancellation-free).
fn kernel_closed(omega: f64, zeta: f64, t: f64) -> Kernel {
    let w2 = omega * omega;
    let a = zeta * omega;
    if zeta <= 1.0 {
        // Under- or critically damped: s = e^{−at} sin(ω_d t)/ω_d.
        let wd = omega * ((1.0 - zeta) * (1.0 + zeta)).sqrt();
        let x = wd * t;
        let at = a * t;
        let e = (-at).exp();
        let sc = sinc(x);
        let c = x.cos();
        let s = e * t * sc;
        let phi11 = e * (c + at * sc);
        let phi22 = e * (c - at * sc);
        let s1 = (1.0 - phi11) / w2;
        let s2 = (t - s - 2.0 * a * s1) / w2;
        Kernel { s, s1, s2, direct: Some((phi11, phi22)) }
    } else {
        // Overdamped: real roots λ1 = −ω²/|λ2| (slow, computed without cancellation),
        // λ2 = −(ζω + μ), μ = ω√(ζ²−1).
        let mu = omega * sqrt_zeta2_minus_1(zeta);
        let big = a + mu;
        let l1 = -(w2 / big);
        let z1 = l1 * t;
        let e2 = (-big * t).exp();
        let s = z1.exp() * t * phi1(-2.0 * mu * t);
        let s1 = (t * phi1(z1) - s) / big;
        let s2 = (t * t * phi2(z1) - s1) / big;
        // ṡ = λ1 s + e^{λ2 t}; Φ11 = ṡ + 2ζω s = |λ2| s + e^{λ2 t} (sum of positives).
        Kernel { s, s1, s2, direct: Some((big * s + e2, l1 * s + e2)) }
    }
}

/// sin(x)/x (direct evaluation is accurate for all x ≠ 0).
fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        x.sin() / x
    }
}

/// φ1(z) = (e^z − 1)/z via expm1 (accurate for all z).
fn phi1(z: f64) -> f64 {
    if z == 0.0 {
        1.0
    } else {
        z.exp_m1() / z
    }
}

/// φ2(z) = (e^z − 1 − z)/z² (series for |z| < 1, where the closed form cancels).
fn phi2(z: f64) -> f64 {
    if z.abs() < 1.0 {
        // Σ_{k≥0} z^k/(k+2)!
        let mut term = 0.5;
        let mut sum = 0.5;
        for k in 1..40 {
            term *= z / (k as f64 + 2.0);
            sum += term;
            if term.abs() <= 1e-18 * sum.abs() {
                break;
            }
        }
        sum
    } else {
        (z.exp_m1() - z) / (z * z)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::runtime::stepper_fixture::{tibia_like_modes, Lcg, INPUTS};
    use std::f64::consts::PI;

    // ---------------------------------------------------------------- helpers

    fn single(omega: f64, zeta: f64) -> ModalSystem {
        ModalSystem::new(vec![omega], vec![zeta], vec![1.0], 1).unwrap()
    }

    /// [Φ11−1, Φ12, Φ21, Φ22−1, Γ0p, Γ0v, Γ1p, Γ1v] of mode i, whatever the storage choice.
    fn canon(d: &Discretisation, i: usize) -> [f64; 8] {
        let f = d.phi_minus_identity(i);
        let (g0, g1) = (d.gamma0(i), d.gamma1(i));
        [f[0][0], f[0][1], f[1][0], f[1][1], g0[0], g0[1], g1[0], g1[1]]
    }

    fn st(p: f64, v: f64) -> ModalState {
        ModalState { p: vec![p], v: vec![v] }
    }

    #[derive(Clone, Copy, Debug)]
    struct C {
        re: f64,
        im: f64,
    }
    impl C {
        fn new(re: f64, im: f64) -> Self {
            C { re, im }
        }
        fn add(self, o: C) -> C {
            C::new(self.re + o.re, self.im + o.im)
        }
        fn sub(self, o: C) -> C {
            C::new(self.re - o.re, self.im - o.im)
        }
        fn mul(self, o: C) -> C {
            C::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
        }
        fn div(self, o: C) -> C {
            let d = o.re * o.re + o.im * o.im;
            C::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
        }
        fn exp(self) -> C {
            let e = self.re.exp();
            C::new(e * self.im.cos(), e * self.im.sin())
        }
    }

    /// Independent analytic reference: solution at time t of
    /// p̈ + 2ζωṗ + ω²p = c0 + c1 τ from (p0, v0), by eigen-decomposition
    /// (particular A + Bτ plus homogeneous K1 e^{λ1 τ} + K2 e^{λ2 τ}). Well conditioned
    /// for ω t ≳ 0.5 and |ζ − 1| not tiny, which is where it is used.
    fn linear_input_reference(omega: f64, zeta: f64, p0: f64, v0: f64, c0: f64, c1: f64, t: f64) -> (f64, f64) {
        if omega == 0.0 {
            return (p0 + v0 * t + c0 * t * t / 2.0 + c1 * t * t * t / 6.0, v0 + c0 * t + c1 * t * t / 2.0);
        }
        let w2 = omega * omega;
        let a = zeta * omega;
        let bb = c1 / w2;
        let aa = (c0 - 2.0 * a * bb) / w2;
        let (y0, y1) = (p0 - aa, v0 - bb);
        if zeta == 1.0 {
            let k2 = y1 + omega * y0;
            let e = (-omega * t).exp();
            let p = (y0 + k2 * t) * e;
            let v = (k2 - omega * (y0 + k2 * t)) * e;
            return (aa + bb * t + p, bb + v);
        }
        let (l1, l2) = if zeta < 1.0 {
            let wd = omega * ((1.0 - zeta) * (1.0 + zeta)).sqrt();
            (C::new(-a, wd), C::new(-a, -wd))
        } else {
            let big = a + omega * ((zeta - 1.0) * (zeta + 1.0)).sqrt();
            (C::new(-w2 / big, 0.0), C::new(-big, 0.0))
        };
        let k1 = C::new(y1, 0.0).sub(l2.mul(C::new(y0, 0.0))).div(l1.sub(l2));
        let k2 = C::new(y0, 0.0).sub(k1);
        let e1 = l1.mul(C::new(t, 0.0)).exp();
        let e2 = l2.mul(C::new(t, 0.0)).exp();
        let p = k1.mul(e1).add(k2.mul(e2));
        let v = l1.mul(k1).mul(e1).add(l2.mul(k2).mul(e2));
        (aa + bb * t + p.re, bb + v.re)
    }

    /// Tibia-like system: 6 rigid modes + 22 elastic modes 400–5000 Hz, ζ = 0.02, 12 inputs.
    fn tibia_like() -> ModalSystem {
        let (omega, zeta, input) = tibia_like_modes();
        ModalSystem::new(omega, zeta, input, INPUTS).unwrap()
    }

    fn rel(a: f64, b: f64, scale: f64) -> f64 {
        (a - b).abs() / scale
    }

    // ---------------------------------------------------------------- accuracy

    /// Unit step force from rest vs the textbook formula.
    /// Tolerance 1e-12 of the static deflection 1/ω² (and 1/ω for v): the update is exact, so
    /// only round-off accumulated over up to 1000 steps (~N·ε ≈ 1e-13) remains.
    #[test]
    fn underdamped_step_response() {
        let (omega, zeta) = (2.0 * PI * 50.0, 0.05);
        let sys = single(omega, zeta);
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let mut worst: f64 = 0.0;
        // ωh = 0.31 (series branch) and ωh = 4.1 (closed-form branch).
        for &(h, n) in &[(1e-3, 1000usize), (1.3e-2, 100)] {
            let mut stp = Stepper::new(sys.clone());
            let mut x = st(0.0, 0.0);
            for k in 1..=n {
                stp.step(&mut x, h, Hold::Zero, &[1.0], None).unwrap();
                let t = k as f64 * h;
                let e = (-zeta * omega * t).exp();
                let p_ref = (1.0 - e * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())) / (omega * omega);
                let v_ref = e * (wd * t).sin() / wd;
                let ep = rel(x.p[0], p_ref, 1.0 / (omega * omega));
                let ev = rel(x.v[0], v_ref, 1.0 / omega);
                worst = worst.max(ep).max(ev);
            }
        }
        eprintln!("underdamped step response: max rel error {worst:.2e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// Same piecewise-constant input run with h = 1e-5 and h = 1e-2 on the tibia-like system
    /// (inputs change only at multiples of 1e-2). Requirement: 1e-9 relative, per mode, of the
    /// mode's peak |p| (resp. |v|) over the run; expected ~1e-13 (round-off of 1e4 steps).
    /// Also for FOH with inputs piecewise linear between the 1e-2 grid points.
    #[test]
    fn h_invariance_tibia_like() {
        let sys = tibia_like();
        let n = sys.n_modes();
        let mut rng = Lcg(7);
        let segs = 10usize;
        let knots: Vec<Vec<f64>> = (0..=segs).map(|_| (0..12).map(|_| rng.next()).collect()).collect();
        for hold in [Hold::Zero, Hold::First] {
            // Returns the states at the 1e-2 grid and each mode's peak |p|, |v| over all steps.
            let run = |h_fine: bool| -> (Vec<ModalState>, Vec<f64>, Vec<f64>) {
                let sub = if h_fine { 1000usize } else { 1 };
                let h = if h_fine { 1e-5 } else { 1e-2 };
                let mut stp = Stepper::new(sys.clone());
                let mut x = ModalState::zeros(n);
                let mut out = vec![x.clone()];
                let (mut pk_p, mut pk_v) = (vec![0.0f64; n], vec![0.0f64; n]);
                let mut u0 = vec![0.0; 12];
                let mut u1 = vec![0.0; 12];
                for s in 0..segs {
                    for k in 0..sub {
                        let f0 = k as f64 / sub as f64;
                        let f1 = (k + 1) as f64 / sub as f64;
                        for j in 0..12 {
                            let (a, b) = (knots[s][j], knots[s + 1][j]);
                            if hold == Hold::Zero {
                                u0[j] = a; // piecewise constant
                            } else {
                                u0[j] = a + (b - a) * f0; // piecewise linear
                            }
                            u1[j] = if k + 1 == sub { b } else { a + (b - a) * f1 };
                        }
                        stp.step(&mut x, h, hold, &u0, Some(&u1)).unwrap();
                        for i in 0..n {
                            pk_p[i] = pk_p[i].max(x.p[i].abs());
                            pk_v[i] = pk_v[i].max(x.v[i].abs());
                        }
                    }
                    out.push(x.clone());
                }
                (out, pk_p, pk_v)
            };
            let (fine, sp, sv) = run(true);
            let (coarse, _, _) = run(false);
            let mut worst: f64 = 0.0;
            for i in 0..n {
                for (a, b) in fine.iter().zip(&coarse) {
                    worst = worst.max(rel(a.p[i], b.p[i], sp[i])).max(rel(a.v[i], b.v[i], sv[i]));
                }
            }
            eprintln!("h invariance ({hold:?}): max per-mode rel diff {worst:.2e}");
            assert!(worst < 1e-9, "{worst:e}");
        }
    }

    /// FOH on a ramp (any ζ regime, rigid mode too) from a nonzero state vs the analytic
    /// solution. Tolerance 1e-12 of the peak |p|, |v|: FOH is exact for linear inputs, so only
    /// round-off (and the reference's own ~1e-14) remains.
    #[test]
    fn foh_exact_for_ramp() {
        let omega = 2.0 * PI * 20.0;
        let mut worst: f64 = 0.0;
        for &zeta in &[0.0, 0.05, 0.7, 1.0, 3.0, 40.0] {
            for &w in &[omega, 0.0] {
                for &(h, n) in &[(1e-3, 500usize), (0.037, 40)] {
                    let (p0, v0, c0, c1) = (2e-4, -0.03, 0.5, 30.0);
                    let mut stp = Stepper::new(single(w, zeta));
                    let mut x = st(p0, v0);
                    let mut traj = vec![];
                    for k in 0..n {
                        let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
                        stp.step(&mut x, h, Hold::First, &[c0 + c1 * t0], Some(&[c0 + c1 * t1])).unwrap();
                        traj.push((t1, x.p[0], x.v[0]));
                    }
                    let refs: Vec<(f64, f64)> = traj.iter().map(|&(t, _, _)| linear_input_reference(w, zeta, p0, v0, c0, c1, t)).collect();
                    let sp = refs.iter().map(|r| r.0.abs()).fold(p0.abs(), f64::max);
                    let sv = refs.iter().map(|r| r.1.abs()).fold(v0.abs(), f64::max);
                    for (&(_, p, v), &(pr, vr)) in traj.iter().zip(&refs) {
                        worst = worst.max(rel(p, pr, sp)).max(rel(v, vr, sv));
                    }
                }
            }
        }
        eprintln!("FOH ramp: max rel error {worst:.2e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// Sine input sin(Ωt), started on the steady-state orbit so the exact solution is the
    /// particular solution. Halving h must divide the max error by ~2 (ZOH, O(h)) and ~4
    /// (FOH, O(h²)): ratios checked to ±10 %.
    #[test]
    fn sine_input_convergence_orders() {
        let (omega, zeta, big_w) = (2.0 * PI * 10.0, 0.1, 2.0 * PI * 3.0);
        let hcoef = C::new(1.0, 0.0).div(C::new(omega * omega - big_w * big_w, 2.0 * zeta * omega * big_w));
        let exact = |t: f64| {
            let e = C::new(0.0, big_w * t).exp().mul(hcoef);
            (e.im, e.mul(C::new(0.0, big_w)).im)
        };
        let run = |hold: Hold, n: usize| {
            let h = 1.0 / n as f64;
            let (p0, v0) = exact(0.0);
            let mut stp = Stepper::new(single(omega, zeta));
            let mut x = st(p0, v0);
            let mut err: f64 = 0.0;
            for k in 0..n {
                let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
                let u0 = [(big_w * t0).sin()];
                let u1 = [(big_w * t1).sin()];
                stp.step(&mut x, h, hold, &u0, Some(&u1)).unwrap();
                err = err.max((x.p[0] - exact(t1).0).abs());
            }
            err
        };
        for (hold, order) in [(Hold::Zero, 2.0), (Hold::First, 4.0)] {
            let errs: Vec<f64> = [50usize, 100, 200, 400].iter().map(|&n| run(hold, n)).collect();
            let ratios: Vec<f64> = errs.windows(2).map(|w| w[0] / w[1]).collect();
            let es: Vec<String> = errs.iter().map(|e| format!("{e:.2e}")).collect();
            eprintln!("sine {hold:?}: errors {es:?}, ratios {ratios:.3?}");
            for r in ratios {
                assert!((r / order - 1.0).abs() < 0.1, "{hold:?} ratio {r}");
            }
        }
    }

    /// Critical, overdamped and near-critical damping against the analytic reference, one
    /// large FOH step and many small ones. Tolerance 1e-12 of peak |p|, |v| (ζ = 1 ± 1e-4:
    /// 1e-11, because the eigen-decomposition reference itself loses ~2 digits there).
    #[test]
    fn damping_regimes_vs_reference() {
        let omega = 2.0 * PI * 100.0;
        let mut worst: f64 = 0.0;
        for &(zeta, tol) in
            &[(1.0, 1e-12), (1.5, 1e-12), (3.0, 1e-12), (50.0, 1e-12), (1e3, 1e-12), (1.0 - 1e-4, 1e-11), (1.0 + 1e-4, 1e-11)]
        {
            for &(h, n) in &[(2e-4, 200usize), (0.01, 5), (0.5, 2)] {
                let (p0, v0, c0, c1) = (1e-3, 2.0, 50.0, -400.0);
                let mut stp = Stepper::new(single(omega, zeta));
                let mut x = st(p0, v0);
                let mut e: f64 = 0.0;
                for k in 0..n {
                    let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
                    stp.step(&mut x, h, Hold::First, &[c0 + c1 * t0], Some(&[c0 + c1 * t1])).unwrap();
                    let (pr, vr) = linear_input_reference(omega, zeta, p0, v0, c0, c1, t1);
                    let sp = p0.abs().max(pr.abs()).max(v0.abs() / omega);
                    let sv = v0.abs().max(vr.abs()).max(p0.abs() * omega);
                    e = e.max(rel(x.p[0], pr, sp)).max(rel(x.v[0], vr, sv));
                }
                assert!(e < tol, "zeta {zeta} h {h}: {e:e}");
                worst = worst.max(e);
            }
        }
        eprintln!("damping regimes: max rel error {worst:.2e}");
    }

    /// ζ = 1 ± δ (δ = 1e-9, 1e-6) against ζ = 1, across the series and both closed-form
    /// branches: (i) first difference ≤ 5δ(1 + ωh)² relative (smooth, no blow-up);
    /// (ii) symmetric second difference (d₊ + d₋)/2 − d₀ ≤ 2e-14 + δ²(1 + ωh)⁴ relative
    /// (the true O(δ²) term is ≈ δ²(ωh)⁴/30, from sinh(μh)/(μh) with μ² ≈ 2δω²).
    /// (ii) is what exposes cancellation: a naive (e^{λ1 h} − e^{λ2 h})/(λ1 − λ2) errs by
    /// ~ε/(μh) ≈ 1e-12 at δ = 1e-9, far above the O(δ²) truth.
    #[test]
    fn near_critical_continuity() {
        let omega = 2.0 * PI * 100.0;
        let (mut worst1, mut worst2): (f64, f64) = (0.0, 0.0);
        for &h in &[1e-7, 1e-4, 0.999 / omega, 1.001 / omega, 3e-3, 0.02, 0.1] {
            let wh = omega * h;
            let d0 = single(omega, 1.0).discretise(h).unwrap();
            for &dz in &[1e-9, 1e-6] {
                let dp = single(omega, 1.0 + dz).discretise(h).unwrap();
                let dm = single(omega, 1.0 - dz).discretise(h).unwrap();
                for k in 0..8 {
                    let (a, b, c) = (canon(&dp, 0)[k], canon(&d0, 0)[k], canon(&dm, 0)[k]);
                    let e1 = (a - b).abs().max((c - b).abs()) / b.abs();
                    let e2 = (0.5 * (a + c) - b).abs() / b.abs();
                    assert!(e1 < 5.0 * dz * (1.0 + wh).powi(2), "h {h} dz {dz} k {k}: first diff {e1:e}");
                    assert!(e2 < 2e-14 + dz * dz * (1.0 + wh).powi(4), "h {h} dz {dz} k {k}: second diff {e2:e}");
                    if dz == 1e-9 && wh <= 2.0 {
                        worst1 = worst1.max(e1);
                        worst2 = worst2.max(e2);
                    }
                }
            }
        }
        eprintln!("near-critical (δ = 1e-9, ωh ≤ 2): max first diff {worst1:.2e}, max second diff {worst2:.2e}");
    }

    /// Rigid-body mode: double integrator, exact polynomial, to 1e-14 (round-off of 1000 steps).
    #[test]
    fn rigid_mode_exact() {
        let mut stp = Stepper::new(single(0.0, 0.7));
        let (p0, v0, c0, c1) = (0.1, -0.2, 3.0, -1.5);
        let mut x = st(p0, v0);
        let h = 1e-3;
        let mut worst: f64 = 0.0;
        for k in 0..1000 {
            let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
            stp.step(&mut x, h, Hold::First, &[c0 + c1 * t0], Some(&[c0 + c1 * t1])).unwrap();
            let (pr, vr) = linear_input_reference(0.0, 0.0, p0, v0, c0, c1, t1);
            worst = worst.max(rel(x.p[0], pr, 1.0)).max(rel(x.v[0], vr, 1.0));
        }
        eprintln!("rigid mode: max error {worst:.2e}");
        assert!(worst < 1e-14, "{worst:e}");
        let d = single(0.0, 0.0).discretise(0.25).unwrap();
        assert_eq!(d.phi(0), [[1.0, 0.25], [0.0, 1.0]]);
        assert_eq!(d.gamma0(0), [0.03125, 0.25]);
        assert_eq!(d.gamma1(0), [0.25 * 0.25 / 6.0, 0.125]);
    }

    /// ω h = 1e4: one step must land on the quasi-static solution (transient e^{−200} or
    /// fully decayed), no NaN; undamped mode keeps ω²p² + v² to 1e-13 relative over 100 steps;
    /// heavily overdamped mode vs reference to 1e-12.
    #[test]
    fn very_large_step() {
        let omega = 2.0 * PI * 1000.0;
        let h = 1e4 / omega;
        // ζ = 0.02: unit held force → p = 1/ω², v = 0.
        let mut stp = Stepper::new(single(omega, 0.02));
        let mut x = st(1e-3, 5.0);
        stp.step(&mut x, h, Hold::Zero, &[1.0], None).unwrap();
        assert!(rel(x.p[0], 1.0 / (omega * omega), 1.0 / (omega * omega)) < 1e-14, "{:?}", x);
        assert!(x.v[0].abs() < 1e-14 / omega, "{:?}", x);
        // FOH ramp 1 → 2: quasi-static p = (g1 − 2ζ/ω·slope)/ω², v = slope/ω².
        let mut x = st(1e-3, 5.0);
        stp.step(&mut x, h, Hold::First, &[1.0], Some(&[2.0])).unwrap();
        let slope = 1.0 / h;
        let pr = (2.0 - 2.0 * 0.02 / omega * slope) / (omega * omega);
        assert!(rel(x.p[0], pr, pr) < 1e-14, "{:?}", x);
        assert!(rel(x.v[0], slope / (omega * omega), slope / (omega * omega)) < 1e-12, "{:?}", x);
        // ζ = 0: energy conservation, bounded.
        let mut stp = Stepper::new(single(omega, 0.0));
        let mut x = st(1e-3, 0.5);
        let e0 = omega * omega * x.p[0] * x.p[0] + x.v[0] * x.v[0];
        let mut worst: f64 = 0.0;
        for _ in 0..100 {
            stp.step(&mut x, h, Hold::Zero, &[0.0], None).unwrap();
            let e = omega * omega * x.p[0] * x.p[0] + x.v[0] * x.v[0];
            worst = worst.max((e / e0 - 1.0).abs());
        }
        eprintln!("undamped, ωh = 1e4: energy drift {worst:.2e}");
        assert!(worst < 1e-13, "{worst:e}");
        // Heavy overdamping (slow root λ1 h ≈ −5) against the reference.
        for &zeta in &[50.0, 1e3] {
            let mut stp = Stepper::new(single(omega, zeta));
            let mut x = st(1e-3, 5.0);
            stp.step(&mut x, h, Hold::First, &[1.0], Some(&[2.0])).unwrap();
            let (pr, vr) = linear_input_reference(omega, zeta, 1e-3, 5.0, 1.0, 1.0 / h, h);
            assert!(x.p[0].is_finite() && x.v[0].is_finite());
            assert!(rel(x.p[0], pr, pr.abs()) < 1e-12, "zeta {zeta}: {} vs {pr}", x.p[0]);
            assert!(rel(x.v[0], vr, vr.abs()) < 1e-11, "zeta {zeta}: {} vs {vr}", x.v[0]);
        }
    }

    /// Tiny steps vs a 4-term Taylor expansion (truncation (ωh)^4 ≤ 2e-17): every coefficient,
    /// including Φ − I, to 1e-13 relative (requirement: 1e-12 for h = 1e-7, ω = 2π·100 Hz).
    #[test]
    fn tiny_step_vs_taylor() {
        let mut worst: f64 = 0.0;
        for &(omega, h) in &[(2.0 * PI * 100.0, 1e-7), (2.0 * PI * 5000.0, 1e-9 / (2.0 * PI * 5000.0)), (1.0, 1e-9)] {
            for &zeta in &[0.0, 0.02, 1.0, 5.0] {
                let a = zeta * omega;
                let w2 = omega * omega;
                let c3 = 4.0 * a * a - w2;
                let c4 = -8.0 * a * a * a + 4.0 * a * w2;
                let s = h - a * h * h + c3 * h.powi(3) / 6.0 + c4 * h.powi(4) / 24.0;
                let s1 = h * h / 2.0 - 2.0 * a * h.powi(3) / 6.0 + c3 * h.powi(4) / 24.0 + c4 * h.powi(5) / 120.0;
                let s2 = h.powi(3) / 6.0 - 2.0 * a * h.powi(4) / 24.0 + c3 * h.powi(5) / 120.0 + c4 * h.powi(6) / 720.0;
                let expect = [-w2 * s1, s, -w2 * s, -(2.0 * a * s + w2 * s1), s1, s, s2 / h, s1 / h];
                let d = single(omega, zeta).discretise(h).unwrap();
                for k in 0..8 {
                    let e = (canon(&d, 0)[k] - expect[k]).abs() / expect[k].abs();
                    worst = worst.max(e);
                    assert!(e < 1e-13, "omega {omega} zeta {zeta} k {k}: {e:e}");
                }
            }
        }
        eprintln!("tiny h vs Taylor: max rel coef error {worst:.2e}");
    }

    /// Semigroup check over a grid of ω h and ζ crossing every branch boundary: one step of 2h
    /// equals two steps of h (ZOH with constant g, FOH with linear g) to 1e-14 of the size of
    /// the summands — the defining property of an exact discretisation.
    #[test]
    fn semigroup_grid() {
        let omega = 2.0 * PI * 100.0;
        let mut worst: f64 = 0.0;
        for &wh in &[0.0, 1e-9, 1e-4, 0.3, 0.49999, 0.50001, 0.99999, 1.00001, 2.0, 10.0, 1e4] {
            for &zeta in &[0.0, 0.02, 0.5, 1.0 - 1e-9, 1.0, 1.0 + 1e-9, 1.5, 10.0, 1e3] {
                let (w, h) = if wh == 0.0 { (0.0, 1e-3) } else { (omega, wh / omega) };
                let sys = single(w, zeta);
                let ws = w.max(1.0 / h);
                let (p0, v0) = (0.7 / (ws * ws), -0.3 / ws);
                let (g0, g2) = (0.5, -0.8);
                for hold in [Hold::Zero, Hold::First] {
                    let mut one = Stepper::new(sys.clone());
                    let mut xa = st(p0, v0);
                    one.step(&mut xa, 2.0 * h, hold, &[g0], Some(&[g2])).unwrap();
                    let mut two = Stepper::new(sys.clone());
                    let mut xb = st(p0, v0);
                    let gm = if hold == Hold::Zero { g0 } else { 0.5 * (g0 + g2) };
                    two.step(&mut xb, h, hold, &[g0], Some(&[gm])).unwrap();
                    two.step(&mut xb, h, hold, &[gm], Some(&[g2])).unwrap();
                    let d = sys.discretise(2.0 * h).unwrap();
                    let c = canon(&d, 0);
                    let sp = [p0, c[1] * v0, c[4] * g0, xa.p[0], c[6] * (g2 - g0)].iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    let sv = [v0, c[2] * p0, c[5] * g0, xa.v[0], c[7] * (g2 - g0)].iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    let e = rel(xa.p[0], xb.p[0], sp).max(rel(xa.v[0], xb.v[0], sv));
                    assert!(e < 1e-14, "wh {wh} zeta {zeta} {hold:?}: {e:e}");
                    worst = worst.max(e);
                }
            }
        }
        eprintln!("semigroup grid: max rel mismatch {worst:.2e}");
    }

    /// Series and closed forms agree where both are valid (0.3 ≤ r ≤ 2), to 1e-13 relative
    /// (s, S1, S2; Φ11, Φ22 on their natural scale 1).
    #[test]
    fn series_matches_closed_form() {
        let omega = 2.0 * PI * 100.0;
        let mut worst: f64 = 0.0;
        for &zeta in &[0.0, 0.02, 0.5, 1.0 - 1e-7, 1.0, 1.0 + 1e-7, 2.0, 30.0] {
            for &r in &[0.3, 0.7, 1.0, 1.5, 2.0] {
                let t = r / spectral_radius(omega, zeta);
                let a = kernel_series(omega, zeta, t);
                let b = kernel_closed(omega, zeta, t);
                let (f11, f22) = b.direct.unwrap();
                let (d11, d22) = (-omega * omega * a.s1, -(2.0 * zeta * omega * a.s + omega * omega * a.s1));
                // Φ11, Φ22 are O(1) quantities that may cross zero: compared on that scale.
                for (x, y, scale) in [(a.s, b.s, b.s), (a.s1, b.s1, b.s1), (a.s2, b.s2, b.s2), (1.0 + d11, f11, 1.0), (1.0 + d22, f22, 1.0)]
                {
                    let e = (x - y).abs() / scale.abs();
                    worst = worst.max(e);
                    assert!(e < 1e-13, "zeta {zeta} r {r}: {x} vs {y} ({e:e})");
                }
            }
        }
        eprintln!("series vs closed form: max rel diff {worst:.2e}");
    }

    // ---------------------------------------------------------------- API behaviour

    #[test]
    fn errors() {
        let sys = ModalSystem::new(vec![0.0, 10.0], vec![0.0, 0.1], vec![1.0, 2.0, 3.0, 4.0], 2).unwrap();
        let mut stp = Stepper::new(sys);
        let mut x = ModalState { p: vec![0.1, 0.2], v: vec![0.3, 0.4] };
        let x0 = x.clone();
        for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            let e = stp.step(&mut x, h, Hold::Zero, &[1.0, 1.0], None).unwrap_err();
            assert!(matches!(e, StepError::NonPositiveStep(_)), "{e:?}");
        }
        assert_eq!(stp.step(&mut x, 1e-3, Hold::Zero, &[1.0, f64::NAN], None), Err(StepError::NonFiniteInput(1)));
        assert_eq!(stp.step(&mut x, 1e-3, Hold::First, &[1.0, 1.0], Some(&[f64::INFINITY, 0.0])), Err(StepError::NonFiniteInput(0)));
        assert_eq!(stp.step(&mut x, 1e-3, Hold::First, &[1.0, 1.0], None), Err(StepError::MissingNextInput));
        assert!(matches!(stp.step(&mut x, 1e-3, Hold::Zero, &[1.0], None), Err(StepError::Dimension { expected: 2, got: 1, .. })));
        assert!(matches!(
            stp.step(&mut x, 1e-3, Hold::First, &[1.0, 2.0], Some(&[1.0, 2.0, 3.0])),
            Err(StepError::Dimension { expected: 2, got: 3, .. })
        ));
        assert_eq!(x, x0, "failed steps must not touch the state");
        let mut bad = ModalState { p: vec![0.0], v: vec![0.0, 0.0] };
        assert!(matches!(stp.step(&mut bad, 1e-3, Hold::Zero, &[1.0, 1.0], None), Err(StepError::Dimension { .. })));
        let mut bad = ModalState { p: vec![0.0, 0.0], v: vec![0.0] };
        assert!(matches!(stp.step(&mut bad, 1e-3, Hold::Zero, &[1.0, 1.0], None), Err(StepError::Dimension { .. })));
        // Hold::Zero ignores a malformed u1.
        stp.step(&mut x, 1e-3, Hold::Zero, &[1.0, 1.0], Some(&[f64::NAN])).unwrap();

        // Invalid systems.
        for (w, z) in [(-1.0, 0.1), (1.0, -0.1), (f64::NAN, 0.1), (1.0, f64::NAN), (f64::INFINITY, 0.0)] {
            assert!(matches!(ModalSystem::new(vec![w], vec![z], vec![1.0], 1), Err(StepError::InvalidSystem(_))));
        }
        assert!(matches!(ModalSystem::new(vec![1.0], vec![0.1], vec![f64::NAN], 1), Err(StepError::InvalidSystem(_))));
        assert!(matches!(ModalSystem::new(vec![1.0], vec![0.1, 0.2], vec![1.0], 1), Err(StepError::Dimension { .. })));
        assert!(matches!(ModalSystem::new(vec![1.0], vec![0.1], vec![1.0, 2.0], 1), Err(StepError::Dimension { .. })));
        // A system corrupted through its public fields is caught on the first step.
        let mut stp = Stepper::new(ModalSystem { omega: vec![-1.0], zeta: vec![0.0], input: vec![1.0], n_inputs: 1 });
        let mut x = st(0.0, 0.0);
        assert!(matches!(stp.step(&mut x, 1e-3, Hold::Zero, &[1.0], None), Err(StepError::InvalidSystem(_))));
        assert_eq!(x, st(0.0, 0.0));
        assert!(matches!(single(1.0, 0.0).discretise(-1.0), Err(StepError::NonPositiveStep(_))));
    }

    /// Cached stepping with many alternating step sizes (more than CACHE_SIZE, so entries are
    /// evicted and recomputed in place), mixed holds and chained/unchained FOH inputs, must be
    /// bitwise identical to fresh discretisations and fresh modal forces every step.
    #[test]
    fn cache_and_memo_bitwise() {
        let sys =
            ModalSystem::new(vec![0.0, 2.0 * PI * 700.0, 2.0 * PI * 3000.0], vec![0.0, 0.02, 4.0], vec![1.0, -0.5, 0.3, 2.0, -1.2, 0.7], 2)
                .unwrap();
        let hs = [1e-3, 5e-4, 1e-3, 5e-4, 2e-3, 3e-3, 7e-4, 1e-3, 5e-4, 1e-4, 1e-3, 1e-3, 2e-3];
        let mut stp = Stepper::new(sys.clone());
        let mut x = ModalState::zeros(3);
        let mut y = ModalState::zeros(3);
        let mut rng = Lcg(3);
        let mut u_prev = vec![rng.next(), rng.next()];
        for (k, &h) in hs.iter().cycle().take(60).enumerate() {
            let hold = if k % 3 == 2 { Hold::Zero } else { Hold::First };
            let u0 = if k % 4 == 1 { vec![rng.next(), rng.next()] } else { u_prev.clone() };
            let u1 = vec![rng.next(), rng.next()];
            stp.step(&mut x, h, hold, &u0, Some(&u1)).unwrap();
            assert!(stp.cache.len() <= CACHE_SIZE);
            assert_eq!(stp.cache[0].h, h);
            // Reference: everything from scratch.
            let d = sys.discretise(h).unwrap();
            let mut g0 = vec![0.0; 3];
            let mut g1 = vec![0.0; 3];
            sys.modal_forces(&u0, &mut g0);
            sys.modal_forces(&u1, &mut g1);
            match hold {
                Hold::Zero => advance_zoh(&d, &mut y.p, &mut y.v, &g0),
                Hold::First => advance_foh(&d, &mut y.p, &mut y.v, &g0, &g1),
            }
            assert_eq!(x, y, "step {k}");
            u_prev = if hold == Hold::First { u1 } else { u0 };
        }
    }

    #[test]
    fn forces_and_accelerations() {
        let sys = ModalSystem::new(vec![0.0, 3.0], vec![0.5, 0.1], vec![1.0, 2.0, -1.0, 0.5], 2).unwrap();
        let mut g = [0.0; 2];
        sys.modal_forces(&[2.0, -1.0], &mut g);
        assert_eq!(g, [0.0, -2.5]);
        let x = ModalState { p: vec![1.0, 0.2], v: vec![0.5, -0.4] };
        let mut a = [0.0; 2];
        sys.accelerations(&x, &[2.0, -1.0], &mut a);
        assert_eq!(a[0], 0.0); // rigid: ζ ignored
        assert!((a[1] - (-2.5 - 2.0 * 0.1 * 3.0 * -0.4 - 9.0 * 0.2)).abs() < 1e-15);
        // Consistency with the stepper: central difference of v over a tiny step.
        let mut stp = Stepper::new(sys.clone());
        let h = 1e-6;
        let mut xp = x.clone();
        stp.step(&mut xp, h, Hold::Zero, &[2.0, -1.0], None).unwrap();
        for i in 0..2 {
            let fd = (xp.v[i] - x.v[i]) / h;
            assert!((fd - a[i]).abs() < 1e-5 * (1.0 + a[i].abs()), "{i}: {fd} vs {}", a[i]);
        }
        // No inputs at all: free vibration.
        let sys0 = ModalSystem::new(vec![5.0], vec![0.0], vec![], 0).unwrap();
        let mut stp = Stepper::new(sys0);
        let mut x = st(1.0, 0.0);
        stp.step(&mut x, 0.1, Hold::First, &[], Some(&[])).unwrap();
        assert!((x.p[0] - 0.5f64.cos()).abs() < 1e-15);
    }
}
