//! Benchmark of `modal_stepper` (std only, `harness = false`):
//! 1. median ns per cached `Stepper::step` (ZOH, FOH) for a tibia-like system
//!    (6 rigid + 22 elastic modes 400–5000 Hz, ζ = 0.02, 12 inputs, h = 1e-3);
//! 2. speed-up of the exact FOH stepper over classical RK4 on the same modal system at
//!    equal accuracy, for a smooth input (sum of sines below 50 Hz) with an analytic reference.
//!
//! Also counts heap allocations during cached stepping (must be zero).

use std::alloc::{GlobalAlloc, Layout, System};
use std::f64::consts::PI;
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use tibiafmu::runtime::{Hold, ModalState, ModalSystem, Stepper};

/// Counts allocations so the bench can verify that a cached `step` never allocates.
struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

#[path = "../src/runtime/stepper_fixture.rs"]
mod stepper_fixture;
use stepper_fixture::{tibia_like_modes, Lcg, INPUTS as N_IN};

const H: f64 = 1e-3;

/// 6 rigid-body modes + 22 elastic modes, 400–5000 Hz (geometric), ζ = 0.02, 12 inputs.
fn tibia_like() -> ModalSystem {
    let (omega, zeta, input) = tibia_like_modes();
    ModalSystem::new(omega, zeta, input, N_IN).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// Median over `reps` repetitions of the mean ns per call of `f(k)` over a block of `block` calls.
fn time_ns(reps: usize, block: usize, mut f: impl FnMut(usize)) -> f64 {
    for k in 0..block * 20 {
        f(k); // warm-up
    }
    let mut samples = Vec::with_capacity(reps);
    let mut k = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        for _ in 0..block {
            f(k);
            k += 1;
        }
        samples.push(t0.elapsed().as_nanos() as f64 / block as f64);
    }
    median(samples)
}

// ------------------------------------------------------------------ smooth input, analytic

/// u_j(t) = Σ_m A_jm sin(Ω_m t + φ_jm), Ω_m = 2π·{7, 19, 43} Hz.
struct SmoothInput {
    freq: [f64; 3],
    amp: Vec<[f64; 3]>,
    phase: Vec<[f64; 3]>,
}

impl SmoothInput {
    fn new() -> Self {
        let mut rng = Lcg(1234);
        let amp = (0..N_IN).map(|_| [rng.next(), rng.next(), rng.next()]).collect();
        let phase = (0..N_IN).map(|_| [PI * rng.next(), PI * rng.next(), PI * rng.next()]).collect();
        Self { freq: [2.0 * PI * 7.0, 2.0 * PI * 19.0, 2.0 * PI * 43.0], amp, phase }
    }

    fn eval(&self, t: f64, u: &mut [f64]) {
        for (j, uj) in u.iter_mut().enumerate() {
            *uj = (0..3).map(|m| self.amp[j][m] * (self.freq[m] * t + self.phase[j][m]).sin()).sum();
        }
    }

    /// The periodic (particular) solution of every mode: starting from it, the exact response
    /// is this solution for all t (no transient), so it is an analytic reference. Works for
    /// rigid modes too (ω = 0 gives p = −g/Ω²).
    fn exact(&self, sys: &ModalSystem, t: f64) -> (Vec<f64>, Vec<f64>) {
        let n = sys.n_modes();
        let (mut p, mut v) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let (w, z) = (sys.omega[i], sys.zeta[i]);
            for m in 0..3 {
                let om = self.freq[m];
                // G = Σ_j B_ij A_jm e^{iφ_jm}; response Im(G H e^{iΩt}), H = 1/(ω² − Ω² + 2iζωΩ).
                let (mut gr, mut gi) = (0.0, 0.0);
                for j in 0..N_IN {
                    let b = sys.input[i * N_IN + j] * self.amp[j][m];
                    gr += b * self.phase[j][m].cos();
                    gi += b * self.phase[j][m].sin();
                }
                let (hr, hi) = (w * w - om * om, 2.0 * z * w * om);
                let d = hr * hr + hi * hi;
                let (xr, xi) = ((gr * hr + gi * hi) / d, (gi * hr - gr * hi) / d); // G/(hr + i hi)
                let (c, s) = ((om * t).cos(), (om * t).sin());
                let (er, ei) = (xr * c - xi * s, xr * s + xi * c); // X e^{iΩt}
                p[i] += ei;
                v[i] += om * er; // Im(iΩ X e^{iΩt}) = Ω Re(X e^{iΩt})
            }
        }
        (p, v)
    }
}

// ------------------------------------------------------------------ classical RK4

/// Classical RK4 on the same uncoupled modal system, written as its best case: each mode's
/// 4 stages fused in one loop, and B·u with the same register-blocked Bᵀ kernel as the
/// exact stepper.
struct Rk4 {
    c: Vec<f64>,
    w2: Vec<f64>,
    bt: Vec<f64>,
    ga: Vec<f64>,
    gm: Vec<f64>,
    gb: Vec<f64>,
}

const BLOCK: usize = 8;

/// g = B u from zero-padded Bᵀ (stride g.len(), a multiple of BLOCK).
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

impl Rk4 {
    fn new(sys: &ModalSystem) -> Self {
        let n = sys.n_modes();
        let n_pad = n.div_ceil(BLOCK) * BLOCK;
        let mut bt = vec![0.0; n_pad * N_IN];
        for i in 0..n {
            for j in 0..N_IN {
                bt[j * n_pad + i] = sys.input[i * N_IN + j];
            }
        }
        Self {
            c: sys.omega.iter().zip(&sys.zeta).map(|(w, z)| 2.0 * z * w).collect(),
            w2: sys.omega.iter().map(|w| w * w).collect(),
            bt,
            ga: vec![0.0; n_pad],
            gm: vec![0.0; n_pad],
            gb: vec![0.0; n_pad],
        }
    }

    /// One RK4 step of size k; `ga`, `gm`, `gb` must hold g at t, t + k/2, t + k.
    #[inline]
    fn substep(&self, x: &mut ModalState, k: f64) {
        for i in 0..x.p.len() {
            (x.p[i], x.v[i]) = rk4_mode(x.p[i], x.v[i], self.c[i], self.w2[i], k, self.ga[i], self.gm[i], self.gb[i]);
        }
    }

    /// One RK4 step of size k covering the fraction [f0, f1] of a communication step, with
    /// g linear between `ga` (= B·u0) and `gb` (= B·u1) over the communication step.
    #[inline]
    fn substep_lin(&self, x: &mut ModalState, k: f64, f0: f64, fm: f64, f1: f64) {
        for i in 0..x.p.len() {
            let (g0, dg) = (self.ga[i], self.gb[i] - self.ga[i]);
            (x.p[i], x.v[i]) = rk4_mode(x.p[i], x.v[i], self.c[i], self.w2[i], k, g0 + f0 * dg, g0 + fm * dg, g0 + f1 * dg);
        }
    }

    /// Sets `ga` = B·u0 for the first `comm_step_lin`.
    fn prime(&mut self, u0: &[f64; N_IN]) {
        mat_vec_t(&self.bt, u0, &mut self.ga);
    }

    /// One communication step as 2^m RK4 sub-steps seeing only what an FMU sees: u at t and
    /// t + H, linearly interpolated (B·u0 reused from the previous step, like the exact stepper).
    fn comm_step_lin(&mut self, x: &mut ModalState, m: u32, u1: &[f64; N_IN]) {
        mat_vec_t(&self.bt, u1, &mut self.gb);
        let n_sub = 1usize << m;
        let (k, inv) = (H / n_sub as f64, 1.0 / n_sub as f64);
        for s in 0..n_sub {
            let s = s as f64;
            self.substep_lin(x, k, s * inv, (s + 0.5) * inv, (s + 1.0) * inv);
        }
        std::mem::swap(&mut self.ga, &mut self.gb);
    }

    /// One communication step of size H as 2^m RK4 sub-steps; `u` holds the inputs at the
    /// 2·2^m + 1 stage times t + j·k/2 of this communication step (precomputed: the cost of
    /// evaluating the input is not the integrator's).
    fn comm_step(&mut self, x: &mut ModalState, m: u32, u: &[[f64; N_IN]]) {
        let n_sub = 1usize << m;
        let k = H / n_sub as f64;
        mat_vec_t(&self.bt, &u[0], &mut self.ga);
        for s in 0..n_sub {
            mat_vec_t(&self.bt, &u[2 * s + 1], &mut self.gm);
            mat_vec_t(&self.bt, &u[2 * s + 2], &mut self.gb);
            self.substep(x, k);
            std::mem::swap(&mut self.ga, &mut self.gb);
        }
    }
}

/// Classical RK4 stage sequence for one mode p̈ = g − c ṗ − w2 p (g at t, t + k/2, t + k).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rk4_mode(p: f64, v: f64, c: f64, w2: f64, k: f64, ga: f64, gm: f64, gb: f64) -> (f64, f64) {
    let (k2, k6) = (0.5 * k, k / 6.0);
    let (k1p, k1v) = (v, ga - c * v - w2 * p);
    let (p2, v2) = (p + k2 * k1p, v + k2 * k1v);
    let (k2p, k2v) = (v2, gm - c * v2 - w2 * p2);
    let (p3, v3) = (p + k2 * k2p, v + k2 * k2v);
    let (k3p, k3v) = (v3, gm - c * v3 - w2 * p3);
    let (p4, v4) = (p + k * k3p, v + k * k3v);
    let (k4p, k4v) = (v4, gb - c * v4 - w2 * p4);
    (p + k6 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p), v + k6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))
}

/// Per-mode normalised max error: max_i max_t |p_i − p_i,ref| / max_t |p_i,ref|.
struct ErrorMeter {
    err: Vec<f64>,
    peak: Vec<f64>,
}
impl ErrorMeter {
    fn new(n: usize) -> Self {
        Self { err: vec![0.0; n], peak: vec![0.0; n] }
    }
    fn add(&mut self, p: &[f64], p_ref: &[f64]) {
        for i in 0..p.len() {
            let e = (p[i] - p_ref[i]).abs();
            self.err[i] = if e.is_finite() { self.err[i].max(e) } else { f64::INFINITY };
            self.peak[i] = self.peak[i].max(p_ref[i].abs());
        }
    }
    fn value(&self) -> f64 {
        self.worst().1
    }
    /// (mode, normalised error) of the worst mode.
    fn worst(&self) -> (usize, f64) {
        self.err.iter().zip(&self.peak).map(|(e, p)| e / p).enumerate().fold((0, 0.0), |a, (i, e)| if e > a.1 { (i, e) } else { a })
    }
    /// Worst normalised error over the modes in `range`.
    fn worst_in(&self, range: std::ops::Range<usize>) -> f64 {
        range.map(|i| self.err[i] / self.peak[i]).fold(0.0, f64::max)
    }
}

fn main() {
    let sys = tibia_like();
    let n = sys.n_modes();
    println!("modal_stepper bench: {n} modes (6 rigid + 22 elastic, 400–5000 Hz, ζ = 0.02), {N_IN} inputs, state size {} (p, v)", 2 * n);

    // ------------------------------------------------------------ 1. cost per cached step
    let mut rng = Lcg(99);
    const NU: usize = 1024;
    let ua: Vec<[f64; N_IN]> = (0..NU).map(|_| std::array::from_fn(|_| rng.next())).collect();
    let ub: Vec<[f64; N_IN]> = (0..NU).map(|_| std::array::from_fn(|_| rng.next())).collect();
    let mut stp = Stepper::new(sys.clone());
    let mut x = ModalState::zeros(n);
    stp.step(&mut x, H, Hold::First, &ua[0], Some(&ua[1])).unwrap(); // fills the cache
    let (reps, block) = (401, 2000);
    // Allocation check: 3 × 10⁵ cached steps of each kind, nothing else in between.
    let allocs0 = ALLOCS.load(Ordering::Relaxed);
    for k in 0..100_000 {
        stp.step(&mut x, H, Hold::Zero, &ua[k % NU], None).unwrap();
        stp.step(&mut x, H, Hold::First, &ua[k % NU], Some(&ub[k % NU])).unwrap();
        stp.step(&mut x, H, Hold::First, &ub[k % NU], Some(&ua[(k + 1) % NU])).unwrap();
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - allocs0;
    // Inputs change every step, so B·u is recomputed each time.
    let zoh = time_ns(reps, block, |k| stp.step(black_box(&mut x), black_box(H), Hold::Zero, black_box(&ua[k % NU]), None).unwrap());
    // FOH with unrelated u0/u1 each step: two B·u products.
    let foh = time_ns(reps, block, |k| {
        stp.step(black_box(&mut x), black_box(H), Hold::First, black_box(&ua[k % NU]), Some(black_box(&ub[k % NU]))).unwrap()
    });
    // FOH chained as a master drives it (u0 of a step = u1 of the previous one): B·u0 reused.
    let foh_chain = time_ns(reps, block, |k| {
        stp.step(black_box(&mut x), black_box(H), Hold::First, black_box(&ua[k % NU]), Some(black_box(&ua[(k + 1) % NU]))).unwrap()
    });
    assert!(x.p.iter().chain(&x.v).all(|v| v.is_finite()));

    println!();
    println!("| Stepper::step, h = 1e-3 (cached)            | median ns/step |");
    println!("|---------------------------------------------|---------------:|");
    println!("| ZOH (new u0 every step)                     | {zoh:>14.1} |");
    println!("| FOH (unrelated u0, u1: 2 B·u products)      | {foh:>14.1} |");
    println!("| FOH chained (u0 = previous u1: 1 B·u)       | {foh_chain:>14.1} |");
    println!("heap allocations during 300000 cached steps (ZOH, FOH, FOH chained): {allocs}");

    // ------------------------------------------------------------ 2. RK4 at equal accuracy
    let input = SmoothInput::new();
    let n_comm = 200usize; // 0.2 s
    let (p_start, v_start) = input.exact(&sys, 0.0);
    let x_start = ModalState { p: p_start, v: v_start };
    let refs: Vec<Vec<f64>> = (1..=n_comm).map(|c| input.exact(&sys, c as f64 * H).0).collect();
    let u_comm: Vec<[f64; N_IN]> = (0..=n_comm)
        .map(|c| {
            let mut w = [0.0; N_IN];
            input.eval(c as f64 * H, &mut w);
            w
        })
        .collect();

    // Exact stepper, FOH (and ZOH for context) at the communication step.
    let exact_err = |hold: Hold| {
        let mut stp = Stepper::new(sys.clone());
        let mut x = x_start.clone();
        let mut meter = ErrorMeter::new(n);
        for c in 0..n_comm {
            stp.step(&mut x, H, hold, &u_comm[c], Some(&u_comm[c + 1])).unwrap();
            meter.add(&x.p, &refs[c]);
        }
        meter
    };
    let foh_meter = exact_err(Hold::First);
    let e_foh = foh_meter.value();
    let e_zoh = exact_err(Hold::Zero).value();

    // RK4 with 2^m sub-steps, given the exact input at every stage time (an advantage no
    // FMU-internal solver has, which only sees u at communication points: the speed-up
    // reported is therefore a lower bound).
    let stage_inputs = |m: u32| -> Vec<Vec<[f64; N_IN]>> {
        let n2 = 2usize << m;
        (0..n_comm)
            .map(|c| {
                (0..=n2)
                    .map(|j| {
                        let mut w = [0.0; N_IN];
                        input.eval(c as f64 * H + j as f64 * H / n2 as f64, &mut w);
                        w
                    })
                    .collect()
            })
            .collect()
    };
    let rk4_err = |m: u32, table: &[Vec<[f64; N_IN]>]| {
        let mut rk = Rk4::new(&sys);
        let mut x = x_start.clone();
        let mut meter = ErrorMeter::new(n);
        for c in 0..n_comm {
            rk.comm_step(&mut x, m, &table[c]);
            meter.add(&x.p, &refs[c]);
        }
        meter.value()
    };
    println!();
    println!("accuracy over 0.2 s, input = 12 sums of sines at 7/19/43 Hz, analytic reference;");
    println!("error = max over modes of max_t |p_i − p_i,ref| / max_t |p_i,ref|");
    println!("| integrator                          | ω_max·step | error    |");
    println!("|-------------------------------------|-----------:|----------|");
    println!("| exact ZOH, h = 1e-3                 |     {:>6.1} | {:<8} |", 2.0 * PI * 5000.0 * H, format!("{e_zoh:.2e}"));
    println!("| exact FOH, h = 1e-3                 |     {:>6.1} | {:<8} |", 2.0 * PI * 5000.0 * H, format!("{e_foh:.2e}"));
    let mut m_star = None;
    let mut e_star = f64::NAN;
    let mut table_star = Vec::new();
    for m in 0..=8u32 {
        let table = stage_inputs(m);
        let e = rk4_err(m, &table);
        let wk = 2.0 * PI * 5000.0 * H / (1u32 << m) as f64;
        let shown = if e.is_finite() && e < 1e3 { format!("{e:.2e}") } else { "unstable".to_string() };
        println!("| RK4, h/{:<4} = {:.3e} s, exact u   |     {wk:>6.3} | {shown:<8} |", 1u32 << m, H / (1u32 << m) as f64);
        if m_star.is_none() && e <= e_foh {
            m_star = Some(m);
            e_star = e;
            table_star = table;
            break;
        }
    }
    let m_star = m_star.expect("RK4 never reached the exact stepper's accuracy");
    // RK4 with only the FMU's information (u at communication points, linear in between):
    // its error cannot fall below the exact FOH stepper's, which solves that problem exactly.
    let rk4_lin_err = |m: u32| {
        let mut rk = Rk4::new(&sys);
        rk.prime(&u_comm[0]);
        let mut x = x_start.clone();
        let mut meter = ErrorMeter::new(n);
        for c in 0..n_comm {
            rk.comm_step_lin(&mut x, m, &u_comm[c + 1]);
            meter.add(&x.p, &refs[c]);
        }
        meter.value()
    };
    let e_lin_star = rk4_lin_err(m_star);
    for m in [m_star, m_star + 2] {
        let e = rk4_lin_err(m);
        println!(
            "| RK4, h/{:<4}, u linear in [t, t+h]   |     {:>6.3} | {:<8} |",
            1u32 << m,
            2.0 * PI * 5000.0 * H / (1u32 << m) as f64,
            format!("{e:.2e}")
        );
    }

    let (wm, _) = foh_meter.worst();
    println!(
        "exact FOH error breakdown: worst mode {wm} ({:.0} Hz); rigid modes {:.2e}, elastic modes {:.2e}",
        sys.omega[wm] / (2.0 * PI),
        foh_meter.worst_in(0..6),
        foh_meter.worst_in(6..n)
    );

    // Timing per communication step (median over repetitions of a 0.2 s run).
    let mut stp = Stepper::new(sys.clone());
    let mut x = x_start.clone();
    stp.step(&mut x, H, Hold::First, &u_comm[0], Some(&u_comm[1])).unwrap();
    let t_exact = time_ns(301, n_comm, |k| {
        let c = k % n_comm;
        stp.step(black_box(&mut x), H, Hold::First, black_box(&u_comm[c]), Some(black_box(&u_comm[c + 1]))).unwrap()
    });
    let mut rk = Rk4::new(&sys);
    let mut xr = x_start.clone();
    let t_rk4 = time_ns(151, n_comm, |k| {
        let c = k % n_comm;
        rk.comm_step(black_box(&mut xr), m_star, black_box(&table_star[c]));
    });
    assert!(xr.p.iter().all(|v| v.is_finite()));
    let mut rk = Rk4::new(&sys);
    rk.prime(&u_comm[0]);
    let mut xr = x_start.clone();
    let t_rk4_lin = time_ns(151, n_comm, |k| {
        let c = k % n_comm;
        rk.comm_step_lin(black_box(&mut xr), m_star, black_box(&u_comm[c + 1]));
    });
    assert!(xr.p.iter().all(|v| v.is_finite()));
    println!();
    println!("| per communication step (h = 1e-3)                       | error    | ns/comm step | ratio |");
    println!("|---------------------------------------------------------|----------|-------------:|------:|");
    let fmt = |e: f64| format!("{e:.2e}");
    println!("| exact FOH (1 step, chained inputs: 1 B·u)               | {:<8} | {t_exact:>12.1} |   1.0 |", fmt(e_foh));
    println!(
        "| RK4, {:>3} sub-steps, u linear in [t, t+h] (1 B·u)        | {:<8} | {t_rk4_lin:>12.1} | {:>5.1} |",
        1u32 << m_star,
        fmt(e_lin_star),
        t_rk4_lin / t_exact
    );
    println!(
        "| RK4, {:>3} sub-steps, exact u at stages (2 B·u/sub-step)  | {:<8} | {t_rk4:>12.1} | {:>5.1} |",
        1u32 << m_star,
        fmt(e_star),
        t_rk4 / t_exact
    );
    println!(
        "RK4 needs h/{} to be stable at ω_max = 2π·5 kHz; at that step it already matches (same-input \
         variant) or beats (exact-input variant) the exact FOH accuracy.",
        1u32 << m_star
    );
    println!(
        "speed-up of the exact stepper over RK4 at equal accuracy: {:.1}× (same input information), \
         {:.1}× (RK4 given exact inputs at every stage)",
        t_rk4_lin / t_exact,
        t_rk4 / t_exact
    );

    default_model_section();
}

/// The shipped default reduced model (`ReductionSettings::for_subject`): one FOH step plus the
/// outputs (5 gauges, 3 sensors, port displacements), as `fmi2DoStep` + `fmi2GetReal` will do.
fn default_model_section() {
    use tibiafmu::reduction::{reduce, ReductionSettings};
    use tibiafmu::runtime::{Outputs, Simulation};
    let s = tibiafmu::subject::default_subject();
    for (label, modes) in [("default (cutoff 3 kHz)", None), ("seed 002 size (10 fixed-interface modes)", Some(10))] {
        let mut settings = ReductionSettings::for_subject(&s);
        if let Some(n) = modes {
            settings.modes = tibiafmu::reduction::ModeSpec::Count(n);
            settings.inertia_relief_vectors = false;
        }
        let rm = reduce(&s, &settings).unwrap();
        let n = rm.n_modes();
        let mut sim = Simulation::new(rm).unwrap();
        let mut out = Outputs::default();
        let mut rng = Lcg(7);
        let inputs: Vec<Vec<f64>> = (0..1024).map(|_| (0..12).map(|_| 1000.0 * rng.next()).collect()).collect();
        let step = time_ns(200, 1000, |k| {
            let (u0, u1) = (&inputs[k % 1024], &inputs[(k + 1) % 1024]);
            sim.step(1e-3, Hold::First, u0, Some(u1)).unwrap();
            black_box(sim.state());
        });
        let with_outputs = time_ns(200, 1000, |k| {
            let (u0, u1) = (&inputs[k % 1024], &inputs[(k + 1) % 1024]);
            sim.step(1e-3, Hold::First, u0, Some(u1)).unwrap();
            sim.outputs(u1, &mut out);
            black_box(&out);
        });
        println!(
            "{label}: {n} modal coordinates ({} elastic, state size {}): step {step:.0} ns, step + outputs {with_outputs:.0} ns",
            n - 6,
            2 * (n - 6)
        );
    }
}
