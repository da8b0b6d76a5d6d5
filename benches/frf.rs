//! A 1000-point FRF sweep of the viscoelastic pinned tibia (seed 001 run 3): the modal
//! solution against the unreduced complex solve, in one run. `cargo bench --bench frf`

use std::time::Instant;

use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::viscoelastic::{seed_bone_law, sweep, DrivePoint, PinnedTibia};

fn main() {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let g = s.gauge("anteromedial_midshaft").unwrap();
    let p = DrivePoint {
        node: m.station_node(g.station),
        arm: g.point,
        direction: [std::f64::consts::FRAC_1_SQRT_2, 0.0, -std::f64::consts::FRAC_1_SQRT_2],
    };
    let t = PinnedTibia::new(&m, &s.materials.values(), seed_bone_law(3).unwrap()).unwrap();
    let f = sweep(1000.0, 1000);
    let time = |mut run: Box<dyn FnMut()>| {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t0 = Instant::now();
            run();
            best = best.min(t0.elapsed().as_secs_f64());
        }
        best
    };
    let full = time(Box::new(|| {
        std::hint::black_box(t.full(&p, m.ndof(), &f).unwrap());
    }));
    let modal = time(Box::new(|| {
        std::hint::black_box(t.modal(&p, m.ndof(), &f, 5000.0).unwrap());
    }));
    println!("1000-point FRF, pinned tibia ({} free DOF), best of 3:", m.ndof() - 7);
    println!("  unreduced complex LU per frequency  {:>9.1} ms   1x", full * 1e3);
    println!("  modal (eigen once + 1000 sums)      {:>9.1} ms   {:.0}x faster", modal * 1e3, full / modal);
    leg();
}

/// Seed 001 run 7 on the leg (seed mesh, 542 DOF): the trained reduced model against the
/// unreduced banded complex solve, one 1000-point sweep each, in the same process.
fn leg() {
    use tibiafmu::leg::MeshDensity;
    use tibiafmu::leg::{LegTest, SensorSite};
    use tibiafmu::viscoelastic::seed_run;
    let s = tibiafmu::subject::default_subject();
    let r = seed_run(7).unwrap();
    let t = LegTest::for_run(&s, MeshDensity::SEED, &r).unwrap();
    let f = sweep(1000.0, 1000);
    let t0 = Instant::now();
    let full = t.full(&r, SensorSite::Bone, None, &f).unwrap();
    let t_full = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let red = t.reduced(&Default::default(), SensorSite::Bone).unwrap();
    let t_train = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let rf = red.frf(&r, &t.drive, &t.drive, None, &f).unwrap();
    let t_red = t2.elapsed().as_secs_f64();
    let amax = full.accelerance.iter().cloned().fold(0.0, f64::max);
    let err = rf.complex.iter().zip(&full.complex).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max) / amax;
    println!("1000-point FRF, leg run 7 ({} DOF unreduced, {} reduced coordinates), one run each:", t.model.ndof(), red.size());
    println!("  unreduced banded complex solve      {:>9.1} ms   1x", t_full * 1e3);
    println!("  reduced, 1000 dense {}x{} solves   {:>9.1} ms   {:.2}x", red.size(), red.size(), t_red * 1e3, t_full / t_red);
    println!("  reduced basis training ({} solves)  {:>9.1} ms", red.training_solves, t_train * 1e3);
    println!("  max |reduced - unreduced| / peak    {:.1e}", err);
}
