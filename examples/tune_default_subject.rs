//! How the default subject's free dimensions were chosen (run by hand, not by tests; it starts
//! from the current `Dimensions::published()`, so a rerun refines the shipped values):
//! a pattern search over scale factors of the published profiles, each kept within a
//! plausible anatomical range, minimising the calibrated misfit to Thomsen's table 1 while
//! keeping the calibrated materials near their priors (penalty beyond 1 prior sd). Prints the best scale factors.
//!
//! `cargo run --release --example tune_default_subject -- ../shared/data/thomsen1990_excised_tibia.json`

use tibiafmu::beam::BeamModel;
use tibiafmu::estimation::{calibrate, CalibrationOptions, Measurements};
use tibiafmu::subject::{default_subject_with, Dimensions, Profile};

/// (name, knots affected as s-range, which profile, bounds)
const KNOBS: [(&str, f64, f64, usize, f64, f64); 9] = [
    ("ml_proximal", 0.8, 1.0, 1, 1.0, 1.15),
    ("ap_proximal", 0.8, 1.0, 0, 0.85, 1.0),
    ("ml_distal", 0.0, 0.15, 1, 0.8, 1.15),
    ("ap_distal", 0.0, 0.15, 0, 0.85, 1.05),
    ("triangle_shaft", 0.2, 0.8, 3, 0.5, 2.0),
    ("cortex_shaft", 0.25, 0.7, 2, 0.9, 1.3),
    ("ap_shaft", 0.25, 0.75, 0, 0.9, 1.15),
    ("ml_shaft", 0.25, 0.75, 1, 0.9, 1.15),
    ("cortex_ends", 0.0, 1.0, 2, 0.7, 1.5),
];

fn dims(x: &[f64]) -> Dimensions {
    let mut d = Dimensions::published();
    for (k, &(_, lo, hi, which, _, _)) in KNOBS.iter().enumerate() {
        let prof: &mut Profile = match which {
            0 => &mut d.ap,
            1 => &mut d.ml,
            2 => &mut d.cortex,
            _ => &mut d.triangle,
        };
        for knot in prof.0.iter_mut() {
            let in_range = knot.0 >= lo && knot.0 <= hi;
            let ends = k == 8 && !(0.25..=0.7).contains(&knot.0);
            if (k != 8 && in_range) || ends {
                knot.1 *= x[k];
            }
        }
    }
    d
}

fn score(x: &[f64], data: &Measurements) -> (f64, String) {
    let s = default_subject_with(&dims(x));
    if s.validate().is_err() {
        return (1e9, "invalid".into());
    }
    let Ok(model) = BeamModel::build(&s, Default::default()) else { return (1e9, "model".into()) };
    match calibrate(&model, &s.materials, data, &CalibrationOptions::default()) {
        Ok(r) => {
            let z: f64 = r
                .parameters
                .iter()
                .map(|p| ((p.value - p.prior) / p.prior_sd.unwrap()).abs())
                .map(|z| if z > 1.0 { 4.0 * (z - 1.0).powi(2) } else { 0.0 })
                .sum();
            let f = r.rms_deviation_pct.powi(2) + 0.5 * r.max_abs_deviation_pct.powi(2) + z;
            (f, format!("rms {:.2} max {:.2} z-pen {:.2}", r.rms_deviation_pct, r.max_abs_deviation_pct, z))
        }
        Err(e) => (1e6, e.to_string()),
    }
}

fn main() {
    let path = std::env::args().nth(1).expect("measurement file");
    let data = Measurements::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut x = vec![1.0; KNOBS.len()];
    let (mut best, mut info) = score(&x, &data);
    println!("start: {best:.3} {info}");
    let mut step = 0.08;
    while step > 0.005 {
        let mut improved = false;
        for k in 0..x.len() {
            for dir in [1.0, -1.0] {
                let mut t = x.clone();
                t[k] = (t[k] + dir * step).clamp(KNOBS[k].4, KNOBS[k].5);
                let (f, i) = score(&t, &data);
                if f < best {
                    best = f;
                    info = i;
                    x = t;
                    improved = true;
                    println!("{:>14} -> {:.3}: {best:.3} {info}", KNOBS[k].0, x[k]);
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    println!("best {best:.3} {info}");
    for (k, v) in KNOBS.iter().zip(&x) {
        println!("{} = {v:.3}", k.0);
    }
    println!("{:#?}", dims(&x));
}
