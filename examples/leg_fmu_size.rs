fn main() {
    let s = tibiafmu::default_subject::subject();
    for (df, tol) in [(20.0, 1e-4), (20.0, 1e-3), (50.0, 1e-3)] {
        let t = std::time::Instant::now();
        let settings = tibiafmu::leg_reduction::ReductionSettings {
            frequencies: (0..=(1200.0 / df) as usize).map(|i| df * i as f64).collect(),
            tolerance: tol,
        };
        let r = tibiafmu::leg_fmu::LegResource::build(&s, tibiafmu::leg_mesh::MeshDensity::SEED, &settings).unwrap();
        println!("df {df} tol {tol}: r = {} in {:?}, json {} bytes", r.size, t.elapsed(), r.to_json().len());
    }
}
