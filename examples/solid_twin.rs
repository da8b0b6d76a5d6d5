//! Solid vs beam twin of the default subject: free-free frequencies per mesh level.
//! `cargo run --release --example solid_twin -- [levels...]` (no level: the beam only, with each
//! shear method; the solid's numbers do not depend on it).
use std::time::Instant;
use tibiafmu::beam::free_free;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::section::{SectionOptions, ShearMethod};
use tibiafmu::solid::LoftOptions;
use tibiafmu::solid::SolidModel;
use tibiafmu::solid::{family_of, lowest_modes};

fn main() {
    let levels: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let s = tibiafmu::subject::default_subject();
    for shear in [ShearMethod::Cowper, ShearMethod::SectionFe, ShearMethod::SectionFeEnergy, ShearMethod::CompositeFe] {
        let t0 = Instant::now();
        let options = ModelOptions { section: SectionOptions { shear, ..Default::default() }, ..Default::default() };
        let beam = BeamModel::build(&s, options).unwrap();
        let t1 = t0.elapsed();
        let bm = free_free(&beam, &s.materials.values()).unwrap();
        let bf: Vec<String> = bm.modes.iter().take(8).map(|m| format!("{} {:.1}", m.label(), m.f_hz)).collect();
        println!("beam, shear {shear:?} (sections {t1:.2?}): {bf:?}");
    }
    for l in levels {
        let t0 = Instant::now();
        let sm = SolidModel::from_subject(&s, &LoftOptions::level(l)).unwrap();
        let t1 = t0.elapsed();
        let modes = lowest_modes(&sm.k, &sm.m, 14, -1e4, 1e-10).unwrap();
        let t2 = t0.elapsed();
        let f: Vec<String> = (6..14)
            .map(|i| {
                let shape: Vec<f64> = modes.vectors.column(i).iter().copied().collect();
                format!("{:?} {:.1}", family_of(&sm, &shape), modes.omega2[i].max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            })
            .collect();
        println!(
            "level {l}: {} nodes, {} dof, {} tets, mass {:.4}, build {:.2?}, eig {:.2?} ({} it)\n  rigid {:?}\n  {f:?}",
            sm.mesh.nodes.len(),
            sm.ndof(),
            sm.mesh.tets.len(),
            sm.total_mass(),
            t1,
            t2 - t1,
            modes.iterations,
            &modes.omega2[..6].iter().map(|x| format!("{x:.1e}")).collect::<Vec<_>>()
        );
    }
}
