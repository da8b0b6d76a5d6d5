//! Wall time of one `diagnose` over the whole effect library on seed 000's table 1, and of a
//! small withheld-effect bench, each as a ratio against one calibration of the base model in
//! the same process (the fit every candidate repeats); and of one leg diagnosis
//! (`--model leg`, the shipped synthetic FRFs) against one unreduced FRF sweep of the leg at
//! the same points; and of one strain diagnosis (the shipped synthetic walk strains) and a
//! one-replicate strain bench against one strain solve (the 12-load influence rows).
//! Run: `cargo bench --bench diagnosis` (`-- strains`: the strain part only).

use std::time::Instant;

use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::diagnosis::bench::{self, BenchSettings, DataKind};
use tibiafmu::diagnosis::tibia_model::TibiaModel;
use tibiafmu::diagnosis::{diagnose, select_effects, DiagnoseOptions, Problem};
use tibiafmu::estimation::{calibrate, CalibrationOptions, Measurements};

fn seconds(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64()
}

fn main() {
    if std::env::args().any(|a| a == "strains") {
        strains(&tibiafmu::subject::default_subject());
        return;
    }
    let table = include_str!("../examples/data/thomsen1990_measured.json");
    let s = tibiafmu::subject::default_subject();
    let model = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let freq = Measurements::from_json(table).unwrap();
    let calib = (0..3)
        .map(|_| seconds(|| drop(calibrate(&model, &s.materials, &freq, &CalibrationOptions::default()).unwrap())))
        .fold(f64::INFINITY, f64::min);
    let tibia = TibiaModel::new(&s, model.sections.clone(), 1);
    let problem = Problem { model: &tibia, subject: &s, base: Default::default() };
    let data = Measurements::from_json(table).unwrap();
    let all = select_effects(None).unwrap();
    let one = seconds(|| drop(diagnose(&problem, &data, &all, &DiagnoseOptions::default()).unwrap()));
    println!("calibration (base model, best of 3)        {:>8.3} s", calib);
    println!("diagnose, whole library ({} effects)       {:>8.3} s  = {:.0} calibrations", all.len(), one, one / calib);
    leg(&s);
    for kind in [DataKind::Frequencies, DataKind::Frf] {
        let settings = BenchSettings { replicates: 1, noise_levels: vec![1.0], data: vec![kind], ..Default::default() };
        let b = seconds(|| drop(bench::run(&s, &model.sections, &settings).unwrap()));
        println!("diagnose-bench {kind:?}, 1 replicate x {} truths {:>8.3} s  = {:.0} calibrations", all.len() + 1, b, b / calib);
    }
    strains(&s);
}

fn strains(s: &tibiafmu::subject::Subject) {
    use tibiafmu::diagnosis::strain;
    let model = BeamModel::build(s, ModelOptions::default()).unwrap();
    let tibia = TibiaModel::new(s, model.sections.clone(), 1);
    let b = s.materials.priors().map(|p| p.mean);
    let solve = (0..5).map(|_| seconds(|| drop(strain::influence(&tibia, b, &Default::default()).unwrap()))).fold(f64::INFINITY, f64::min);
    let data = Measurements::from_json(include_str!("../examples/data/strains_fibula.json")).unwrap();
    let problem = Problem { model: &tibia, subject: s, base: Default::default() };
    let all = select_effects(None).unwrap();
    let one = seconds(|| drop(diagnose(&problem, &data, &all, &DiagnoseOptions::default()).unwrap()));
    println!("strain solve, 12 load cases (best of 5)    {:>8.4} s", solve);
    println!("diagnose strains, whole library            {:>8.3} s  = {:.0} strain solves", one, one / solve);
    let settings = BenchSettings { replicates: 1, noise_levels: vec![1.0], data: vec![DataKind::Strains], ..Default::default() };
    let b = seconds(|| drop(bench::run(s, &model.sections, &settings).unwrap()));
    println!("diagnose-bench Strains, 1 replicate x {} truths {:>8.3} s  = {:.0} strain solves", all.len() + 1, b, b / solve);
}

fn leg(s: &tibiafmu::subject::Subject) {
    use tibiafmu::diagnosis::leg_model::{self as leg, DiagnosableLeg, LegProblem};
    use tibiafmu::leg::MeshDensity;
    use tibiafmu::leg::{LegTest, SensorSite};
    let run = tibiafmu::viscoelastic::seed_run(6).unwrap();
    let data = Measurements::from_json(include_str!("../examples/data/leg_frf_tight_ligament.json")).unwrap();
    let f = &data.frfs[0].f_hz;
    let test = LegTest::for_run(s, MeshDensity::SEED, &run).unwrap();
    let sweep = (0..3)
        .map(|_| seconds(|| [SensorSite::Bone, SensorSite::Skin].iter().for_each(|&site| drop(test.full(&run, site, None, f).unwrap()))))
        .fold(f64::INFINITY, f64::min);
    let problem = LegProblem::new(s, run, MeshDensity::SEED).unwrap();
    let finer = LegProblem::new(s, run, leg::finer(MeshDensity::SEED)).unwrap();
    let all = select_effects(None).unwrap();
    let model = DiagnosableLeg { problem: &problem, finer: &finer, subject: s };
    let one = seconds(|| drop(diagnose(&model, &data, &all, &DiagnoseOptions::default()).unwrap()));
    println!("leg FRF sweep, 2 sensors x {} points (best of 3) {:>8.3} s", f.len(), sweep);
    println!("diagnose --model leg, whole library           {:>8.3} s  = {:.0} sweeps", one, one / sweep);
}
