//! The solid tibia at the three mesh levels, one run each: lofting + assembly, spider
//! congruence, sparse Craig–Bampton reduction (fixed-interface modes to 12 kHz), and the
//! free-free subspace iteration, with peak memory. Times are also given as ratios to the
//! assembly of the same mesh, measured in the same process. `cargo bench --bench solid [-- 0 1 2]`

use std::time::Instant;

use tibiafmu::reduction::SolidSettings;
use tibiafmu::reduction::{reduce, ReductionSettings};
use tibiafmu::solid::LoftOptions;
use tibiafmu::solid::SolidModel;
use tibiafmu::solid::{Coupling, Tied};

fn main() {
    let levels: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let levels = if levels.is_empty() { vec![0, 1, 2] } else { levels };
    let s = tibiafmu::subject::default_subject();
    for level in levels {
        let o = LoftOptions::level(level);
        let t0 = Instant::now();
        let sm = SolidModel::from_subject(&s, &o).unwrap();
        let assembly = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let spiders = tibiafmu::solid::joint_spiders(&s, &sm, Coupling::Rigid).unwrap();
        let tied = Tied::new(&sm.mesh.nodes, &spiders).unwrap();
        let (_kw, _mw) = (tied.congruence(&sm.k), tied.congruence(&sm.m));
        let congruence = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let modes = tibiafmu::solid::lowest_modes(&sm.k, &sm.m, 12, -1e4, 1e-9).unwrap();
        let eig = t2.elapsed().as_secs_f64();
        let mut settings = ReductionSettings::for_subject(&s);
        settings.inertia_relief_vectors = false;
        settings.solid = Some(SolidSettings { mesh: o, coupling: Coupling::Rigid, mesh_file: None });
        let t3 = Instant::now();
        let rm = reduce(&s, &settings).unwrap();
        let reduction = t3.elapsed().as_secs_f64();
        let rss = tibiafmu::sparse::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e9);
        println!(
            "level {level}: {} DOF, {} tets, nnz(K) {} | assembly {:.2} s | spiders {:.2} s ({:.1}x) | free-free 12 modes {:.2} s ({:.1}x, {} it) | \
             package-ready reduction {:.2} s ({:.1}x, {} modal coordinates) | peak RSS so far {:.2} GB",
            sm.ndof(),
            sm.mesh.tets.len(),
            sm.k.val().len(),
            assembly,
            congruence,
            congruence / assembly,
            eig,
            eig / assembly,
            modes.iterations,
            reduction,
            reduction / assembly,
            rm.n_modes(),
            rss
        );
    }
}
