//! A 1000-point FRF sweep of the viscoelastic pinned tibia (seed 001 run 3): the modal
//! solution against the unreduced complex solve, in one run. `cargo bench --bench frf`

use std::time::Instant;

use tibiafmu::beam_model::{BeamModel, ModelOptions};
use tibiafmu::frf::{seed_bone_law, sweep, DrivePoint, PinnedTibia};

fn main() {
    let s = tibiafmu::default_subject::subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let g = s.gauge("anteromedial_midshaft").unwrap();
    let p = DrivePoint { node: m.station_node(g.station), arm: g.point, direction: [0.7071, 0.0, -0.7071] };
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
}
