//! Writes a synthetic strain measurement file (`diagnose --data FILE`): the strain bench's
//! gauges and samples under the bundled OpenSim walk (`loads: "gait2392"`), made by the
//! default subject's tibia with two elements per station interval, material values drawn from
//! their priors, the named effect (if any) at a magnitude drawn in its physiological range,
//! and 10 µε noise. `examples/data/strains_fibula.json` is
//!
//! ```text
//! cargo run --release --example strain_data -- interosseous_ligament 1 > examples/data/strains_fibula.json
//! ```
use rand::SeedableRng;
use tibiafmu::diagnosis::bench::{draw_truth, measure, DataKind};
use tibiafmu::diagnosis::{effects, tibia_model::TibiaModel};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let effect = args.first().filter(|n| *n != "none").map(|n| effects::find(n).unwrap_or_else(|| panic!("no effect {n}")));
    let seed: u64 = args.get(1).map_or(1, |s| s.parse().expect("seed: an integer"));
    let subject = tibiafmu::subject::default_subject();
    let beam = tibiafmu::beam::BeamModel::build(&subject, Default::default()).unwrap();
    let truth = TibiaModel::new(&subject, beam.sections, 2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (b, kn, theta) = draw_truth(&subject, effect, DataKind::Strains, &mut rng);
    eprintln!("truth: materials {b:?}, effect parameters {theta:?}");
    let data = measure(&subject, &truth, b, &kn, DataKind::Strains, 1.0, &mut rng).expect("the truth model solves");
    println!("{}", serde_json::to_string(&data).unwrap());
}
