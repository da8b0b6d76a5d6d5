//! The leg's time and frequency domains, dense against modal, in one run (`cargo bench --bench
//! leg`; std timing, `harness = false`). Prints the load average first: ratios are comparable
//! within a run, absolute figures only on an idle machine.
//!
//! 1. The leg FMU's slave (the test resource: seed mesh, 140 coordinates, 700 states) stepped
//!    through the `Slave` trait with all nine inputs set each step, against the dense Van Loan
//!    stepper of the same state space (the slave's engine before its modal form): steady step,
//!    first step after initialization, a step at a new step size, a step after a retune.
//! 2. A 1000-point FRF of seed run 7 (pinned) on the leg: unreduced banded solve, the reduced
//!    model's dense r × r solves, and its modal form (eigen-decomposition once + sums).

use std::hint::black_box;
use std::time::Instant;

use nalgebra::DVector;
use tibiafmu::cosim::{LegSlave, Slave};
use tibiafmu::leg::{LegModalResponse, LegResource, LegStateSpace, MeshDensity, ReductionSettings};
use tibiafmu::leg::{LegTest, SensorSite};
use tibiafmu::viscoelastic::{seed_run, sweep};

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// Median over 7 blocks of the mean seconds per call over `block` calls.
fn per_call(block: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut v: Vec<f64> = (0..7)
        .map(|b| {
            let t = Instant::now();
            for k in 0..block {
                f(b * block + k);
            }
            secs(t) / block as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[3]
}

fn main() {
    let up =
        std::process::Command::new("uptime").output().map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string()).unwrap_or_default();
    println!("uptime: {up}");
    let s = tibiafmu::subject::default_subject();
    let settings = ReductionSettings { frequencies: (0..=24).map(|i| 50.0 * i as f64).collect(), tolerance: 1e-3 };
    let t = Instant::now();
    let res = LegResource::build(&s, MeshDensity::SEED, &settings).unwrap();
    let t_build = secs(t);
    let json = res.to_json();
    let t = Instant::now();
    let res = LegResource::from_json(&json).unwrap();
    let t_read = secs(t);
    let m = res.inputs.len();
    println!(
        "leg resource: {} coordinates, {} states, {} inputs; packaging {:.1} s (with the modal form), {:.1} MB JSON read in {:.0} ms",
        res.size,
        5 * res.size,
        m,
        t_build,
        json.len() as f64 / 1e6,
        t_read * 1e3
    );

    // the slave, modal
    let t = Instant::now();
    let mut slave = LegSlave::new(res.clone()).unwrap();
    let t_new = secs(t);
    slave.initialize().unwrap();
    let cond = slave.modal_condition().unwrap_or(f64::NAN);
    let sig = |j: usize, k: usize| ((k as f64) * 0.01 * (1.0 + j as f64)).sin() * 10.0;
    let set_inputs = |slave: &mut LegSlave, k: usize| {
        for j in 0..m {
            slave.set(j, sig(j, k)).unwrap();
        }
    };
    let h = 1e-4;
    set_inputs(&mut slave, 0);
    let t = Instant::now();
    slave.do_step(h).unwrap();
    let first = secs(t);
    let steady = per_call(4000, |k| {
        set_inputs(&mut slave, k);
        slave.do_step(h).unwrap();
    });
    // every step a step size the cache does not hold (1e-6 apart, beyond its 1e-10 reuse)
    let new_h = per_call(400, |k| {
        set_inputs(&mut slave, k);
        slave.do_step(h * (1.0 + 1e-6 * (1 + k % 2) as f64)).unwrap();
    });
    let y0 = 16 + m;
    let n_out = slave.variables().len() - y0;
    let read_all = per_call(4000, |_| {
        for o in 0..n_out {
            black_box(slave.get(y0 + o).unwrap());
        }
    });
    let t = Instant::now();
    let blob = slave.snapshot();
    let t_snap = secs(t);
    let t = Instant::now();
    slave.restore(&blob).unwrap();
    slave.do_step(h).unwrap();
    let t_restore = secs(t);
    let k = slave.variables().iter().position(|v| v.name == "flesh.B1").unwrap();
    let v = 2.0 * slave.get(k).unwrap();
    slave.set(k, v).unwrap();
    let t = Instant::now();
    slave.do_step(h).unwrap();
    let t_retune = secs(t);

    // the dense reference of the same state space
    let run = res.defaults.run().unwrap();
    let ss = LegStateSpace::from_reduced(&res.array_matrices(), &run, &res.input_matrix(), &res.sensor_matrix()).unwrap();
    let n = ss.lti.a.nrows();
    let t = Instant::now();
    let dense = ss.lti.discretise(h).unwrap();
    let d_first = secs(t);
    let (mut x, mut tmp, mut u) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(m));
    let d_steady = per_call(200, |k| {
        for j in 0..m {
            u[j] = sig(j, k);
        }
        dense.step(&mut x, &u, None, &mut tmp);
        black_box(&ss.c * &x);
    });

    println!("leg FMU slave, h = 0.1 ms, nine inputs set per step (modal form κ₁ = {cond:.2e}):");
    println!("  {:<44} {:>12} {:>12} {:>9}", "", "dense", "modal", "dense/modal");
    let row = |what: &str, d: f64, md: f64| println!("  {what:<44} {:>9.3} ms {:>9.4} ms {:>8.0}x", d * 1e3, md * 1e3, d / md);
    row("steady doStep", d_steady, steady);
    row("first doStep after initialization", d_first + d_steady, first);
    row("doStep at a new step size", d_first + d_steady, new_h);
    println!("  modal: new step size / steady step            {:>9.2}x", new_h / steady);
    println!("  modal: reading all {n_out} outputs                  {:>9.4} ms", read_all * 1e3);
    println!("  modal: instantiate (resource to slave)        {:>9.1} ms", t_new * 1e3);
    println!("  modal: snapshot {:.2} ms; restore + step {:.1} ms (first restore forms V⁻¹)", t_snap * 1e3, t_restore * 1e3);
    println!(
        "  modal: step after a retune (eigen-decomposition) {:>6.0} ms   (dense: one exponential, {:.0} ms)",
        t_retune * 1e3,
        d_first * 1e3
    );

    frf();
}

/// Seed run 7 on the leg (seed mesh), default reduction settings, 1000 points.
fn frf() {
    let s = tibiafmu::subject::default_subject();
    let r = seed_run(7).unwrap();
    let t = LegTest::for_run(&s, MeshDensity::SEED, &r).unwrap();
    let f = sweep(1000.0, 1000);
    let t0 = Instant::now();
    let full = t.full(&r, SensorSite::Bone, None, &f).unwrap();
    let t_full = secs(t0);
    let t0 = Instant::now();
    let red = t.reduced(&Default::default(), SensorSite::Bone).unwrap();
    let t_train = secs(t0);
    let t0 = Instant::now();
    let dense = red.frf(&r, &t.drive, &t.drive, None, &f).unwrap();
    let t_dense = secs(t0);
    let t0 = Instant::now();
    let modal = LegModalResponse::new(&red, &r, &t.drive, &t.drive).unwrap();
    let t_eig = secs(t0);
    let t0 = Instant::now();
    let fast = modal.frf(None, &f).unwrap();
    let t_sum = secs(t0);
    let amax = full.accelerance.iter().cloned().fold(0.0, f64::max);
    let dev = |a: &[nalgebra::Complex<f64>], b: &[nalgebra::Complex<f64>]| {
        a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max) / amax
    };
    println!(
        "1000-point FRF, leg run 7 ({} DOF unreduced, {} coordinates, {} states), one run each:",
        t.model.ndof(),
        red.size(),
        modal.form.states()
    );
    println!("  unreduced banded complex solve        {:>9.1} ms   1x", t_full * 1e3);
    println!("  reduced, dense {}x{} solves         {:>9.1} ms   {:.2}x", red.size(), red.size(), t_dense * 1e3, t_full / t_dense);
    println!("  reduced, modal sums (sweep only)       {:>9.2} ms   {:.0}x", t_sum * 1e3, t_full / t_sum);
    println!(
        "  reduced, modal incl. eigen-decomposition {:>7.1} ms   {:.2}x (eigen {:.0} ms, κ₁ {:.2e})",
        (t_eig + t_sum) * 1e3,
        t_full / (t_eig + t_sum),
        t_eig * 1e3,
        modal.form.condition
    );
    println!("  basis training ({} solves)            {:>9.1} ms", red.training_solves, t_train * 1e3);
    println!("  max |modal − dense reduced| / peak     {:.1e}", dev(&fast.complex, &dense.complex));
    println!("  max |modal − unreduced| / peak         {:.1e}", dev(&fast.complex, &full.complex));
    let peaks = |x: &tibiafmu::viscoelastic::Frf| x.peaks.iter().filter(|p| p.amplitude > 0.05 * amax).map(|p| p.f_hz).collect::<Vec<_>>();
    println!("  peaks > 5 %: unreduced {:?}, dense {:?}, modal {:?}", peaks(&full), peaks(&dense), peaks(&fast));
}
