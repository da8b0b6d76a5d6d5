//! Diagnostic: a uniform circular tube subject, solid vs beam vs closed forms.
use tibiafmu::beam::free_free;
use tibiafmu::beam::BeamModel;
use tibiafmu::polygon::ellipse;
use tibiafmu::solid::LoftOptions;
use tibiafmu::solid::SolidModel;
use tibiafmu::solid::{family_of, lowest_modes};
use tibiafmu::subject::Contours;

fn main() {
    let mut s = tibiafmu::subject::default_subject();
    let marrow_on = std::env::args().nth(1).is_none_or(|a| a != "nomarrow");
    for st in &mut s.stations {
        let e = ellipse(0.007, 0.007, [0.0, 0.0], 48);
        st.contours = Some(Contours { periosteal: ellipse(0.012, 0.012, [0.0, 0.0], 48), endosteal: Some(e.clone()), marrow: Some(e) });
    }
    if !marrow_on {
        s.materials.marrow.density.mean = 1e-9;
    }
    s.gauges.clear();
    s.accelerometers.clear();
    let beam = BeamModel::build(&s, Default::default()).unwrap();
    let bm = free_free(&beam, &s.materials.values()).unwrap();
    let bf: Vec<String> = bm.modes.iter().take(8).map(|m| format!("{} {:.1}", m.label(), m.f_hz)).collect();
    println!("beam: {bf:?}");
    for l in [0usize, 1] {
        let sm = SolidModel::from_subject(&s, &LoftOptions::level(l)).unwrap();
        let modes = lowest_modes(&sm.k, &sm.m, 14, -1e4, 1e-10).unwrap();
        let f: Vec<String> = (6..14)
            .map(|i| {
                let shape: Vec<f64> = modes.vectors.column(i).iter().copied().collect();
                format!("{:?} {:.1}", family_of(&sm, &shape), modes.omega2[i].max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            })
            .collect();
        println!("level {l}: dof {} mass {:.4} (beam {:.4})\n  {f:?}", sm.ndof(), sm.total_mass(), beam.total_mass(&s.materials.values()));
    }
}
