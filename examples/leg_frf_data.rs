//! Writes a synthetic leg measurement file (`diagnose --model leg --data FILE`): the shaker FRFs
//! of the diagnosis bench (anteromedial mid-shaft drive, bone and skin sensors, 80 log-spaced
//! points over 30-1000 Hz, 2 % noise) made by seed 001 run 6's leg on a mesh with three times the
//! stations, with the interosseous ligament 30x stiffer than the run's (log10 factor 1.5) and
//! the bone modulus 5 % above its prior mean. `examples/data/leg_frf_tight_ligament.json` is its
//! output with the default seed:
//!
//! ```text
//! cargo run --release --example leg_frf_data > examples/data/leg_frf_tight_ligament.json
//! ```
use rand::SeedableRng;
use tibiafmu::diagnosis::bench::{measure_leg, LEG_SD_REL};
use tibiafmu::diagnosis::effects::LegKnobs;
use tibiafmu::diagnosis::leg_model::LegProblem;
use tibiafmu::leg::MeshDensity;

fn main() {
    let subject = tibiafmu::subject::default_subject();
    let run = tibiafmu::viscoelastic::seed_run(6).unwrap();
    let truth = LegProblem::new(&subject, run, MeshDensity { stations: 31, ..MeshDensity::SEED }).unwrap();
    let kn = LegKnobs { ligament_log10: 1.5, bone_modulus: 1.05, ..Default::default() };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let data = measure_leg(&truth, &subject, &kn, LEG_SD_REL, &mut rng).unwrap();
    println!("{}", serde_json::to_string(&data).unwrap());
}
