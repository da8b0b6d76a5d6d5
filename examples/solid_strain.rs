//! Solid vs beam: midshaft gauge strains, ankle clamped, knee load. `-- [levels...]`
use nalgebra::{DMatrix, DVector};
use tibiafmu::beam::gauge_rows;
use tibiafmu::beam::BeamModel;
use tibiafmu::solid::Coupling;
use tibiafmu::solid::LoftOptions;
use tibiafmu::solid::SolidModel;
use tibiafmu::solid::{clamped_ankle_static, gauge_rows as solid_rows};

fn beam_static(m: &BeamModel, v: &tibiafmu::material::MaterialValues, knee: &[f64; 6]) -> DVector<f64> {
    let k = m.stiffness(v);
    let n = m.ndof();
    let kff = DMatrix::from_fn(n - 6, n - 6, |i, j| k[(i + 6, j + 6)]);
    let mut f = DVector::zeros(n - 6);
    for i in 0..6 {
        f[n - 12 + i] = knee[i];
    }
    let uf = kff.cholesky().unwrap().solve(&f);
    let mut u = DVector::zeros(n);
    u.rows_mut(6, n - 6).copy_from(&uf);
    u
}

fn main() {
    let levels: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let levels = if levels.is_empty() { vec![0] } else { levels };
    let s = if std::env::var("ELLIPSE").is_ok() {
        let mut d = tibiafmu::subject::Dimensions::published();
        d.twist = tibiafmu::subject::Profile(vec![(0.0, 0.0), (1.0, 0.0)]);
        d.triangle = tibiafmu::subject::Profile(vec![(0.0, 0.0), (1.0, 0.0)]);
        tibiafmu::subject::default_subject_with(&d)
    } else {
        tibiafmu::subject::default_subject()
    };
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let v = s.materials.values();
    let rows = gauge_rows(&s, &beam).unwrap();
    let cases: [(&str, [f64; 6]); 4] = [
        ("axial -2 kN", [0.0, -2000.0, 0.0, 0.0, 0.0, 0.0]),
        ("anterior 300 N", [300.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ("lateral 300 N", [0.0, 0.0, 300.0, 0.0, 0.0, 0.0]),
        ("walking", [300.0, -2000.0, 100.0, 20.0, 5.0, -15.0]),
    ];
    for l in levels {
        let sm = SolidModel::from_subject(&s, &LoftOptions::level(l)).unwrap();
        let srows = solid_rows(&s, &sm).unwrap();
        for (name, load) in &cases {
            let ub = beam_static(&beam, &v, load);
            for coupling in [Coupling::Rigid, Coupling::Averaging] {
                let us = clamped_ankle_static(&s, &sm, coupling, *load).unwrap();
                let mut line = format!("L{l} {name:16} {coupling:?}:");
                for (g, sg) in rows.iter().zip(&srows) {
                    let eb = (&g.axial * &ub)[0] * 1e6;
                    let es = sg.axial_of(&us) * 1e6;
                    line += &format!(" {}={:.1}/{:.1}", &g.name[..g.name.len().min(22)], es, eb);
                }
                println!("{line}");
            }
        }
    }
}
