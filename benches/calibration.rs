//! Subject file to calibrated modes, as a ratio against one dense eigen solve of the same
//! model (the unit of work a calibration iteration repeats). Run: `cargo bench --bench calibration`.
//!
//! A bench binary rather than criterion: the figure of merit is a ratio of two measurements
//! made in the same process, which criterion does not report.

use std::hint::black_box;
use std::time::{Duration, Instant};

use tibiafmu::beam::free_free;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::estimation::{calibrate, CalibrationOptions, Measurements};
use tibiafmu::linalg::generalized_symmetric;
use tibiafmu::section;
use tibiafmu::subject::Subject;

/// Median wall time of `f` over enough runs to fill about `budget`.
fn median(budget: Duration, mut f: impl FnMut()) -> Duration {
    f(); // warm-up
    let mut t = Vec::new();
    let start = Instant::now();
    while t.len() < 5 || (start.elapsed() < budget && t.len() < 1000) {
        let s = Instant::now();
        f();
        t.push(s.elapsed());
    }
    t.sort();
    t[t.len() / 2]
}

fn main() {
    let json = tibiafmu::subject::default_subject().to_json();
    let data = Measurements::from_json(include_str!("../examples/data/thomsen1990_measured.json")).unwrap();
    let s = Subject::from_json(&json).unwrap();
    let model = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let (k, m) = (model.stiffness(&v), model.mass(&v));
    let budget = Duration::from_secs(3);

    let eig = median(budget, || {
        black_box(generalized_symmetric(&k, &m).unwrap());
    });
    let parse = median(budget, || {
        black_box(Subject::from_json(&json).unwrap());
    });
    let sections = median(budget, || {
        black_box(section::analyse_stations(&s.stations, &section::SectionMaterials::of(&s.materials), &Default::default()).unwrap());
    });
    let modes = median(budget, || {
        black_box(free_free(&model, &v).unwrap());
    });
    let mut iterations = 0;
    let cal = median(budget, || {
        iterations = calibrate(&model, &s.materials, &data, &CalibrationOptions::default()).unwrap().iterations;
    });
    let total = median(budget, || {
        let s = Subject::from_json(&json).unwrap();
        let model = BeamModel::build(&s, ModelOptions::default()).unwrap();
        let r = calibrate(&model, &s.materials, &data, &CalibrationOptions::default()).unwrap();
        black_box(free_free(&model, &r.values).unwrap());
    });
    let ratio = |d: Duration| d.as_secs_f64() / eig.as_secs_f64();
    println!("model: {} DOF, {} elements; calibration {} iterations", model.ndof(), model.elements.len(), iterations);
    println!("one dense eigen solve (baseline) {:>10.3} ms   1.0x", eig.as_secs_f64() * 1e3);
    for (name, d) in [
        ("parse + validate subject", parse),
        ("section analysis (Prandtl FE)", sections),
        ("modes + classification", modes),
        ("calibration", cal),
        ("subject file -> calibrated modes", total),
    ] {
        println!("{name:<32} {:>10.3} ms {:>6.1}x", d.as_secs_f64() * 1e3, ratio(d));
    }
}
