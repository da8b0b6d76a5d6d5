//! Diagnostic: which solid effect lowers the higher bending modes against the beam?
//! Level-1 twin with (a) the subject's materials, (b) transverse stiffness raised to E_L
//! (sections nearly undeformable in their plane, like the beam), (c) cancellous as stiff as...
use tibiafmu::solid::TransverselyIsotropic;
use tibiafmu::solid::{family_of, lowest_modes};
use tibiafmu::solid::{loft, LoftOptions, CANCELLOUS, CORTICAL};
use tibiafmu::solid::{SolidMaterial, SolidModel};

fn main() {
    let level: usize = std::env::args().nth(1).map_or(1, |a| a.parse().unwrap());
    let s = tibiafmu::subject::default_subject();
    let m = &s.materials;
    let base_c = TransverselyIsotropic::from_beam(&m.compact, m.compact.youngs_modulus.mean);
    let base_s = TransverselyIsotropic::from_beam(&m.cancellous, m.cancellous.youngs_modulus.mean);
    let stiff = |t: TransverselyIsotropic, f: f64| TransverselyIsotropic { e_trans: t.e_trans * f, g_trans: t.g_trans * f, ..t };
    let cases = [
        ("subject", base_c, base_s),
        ("transverse to E_L (all)", stiff(base_c, 1.7), stiff(base_s, 1.7)),
        ("cortical G_LT x2", TransverselyIsotropic { g_long: base_c.g_long * 2.0, ..base_c }, base_s),
        (
            "cancellous x10 (all)",
            base_c,
            TransverselyIsotropic {
                e_long: base_s.e_long * 10.0,
                g_long: base_s.g_long * 10.0,
                e_trans: base_s.e_trans * 10.0,
                g_trans: base_s.g_trans * 10.0,
                ..base_s
            },
        ),
    ];
    for (name, c, k) in cases {
        let l = loft(&s, &LoftOptions::level(level)).unwrap();
        let sm = SolidModel::from_lofted(
            l,
            &[
                (CORTICAL, SolidMaterial { elastic: c, density: m.compact.density.mean }),
                (CANCELLOUS, SolidMaterial { elastic: k, density: m.cancellous.density.mean }),
            ],
            m.marrow.density.mean,
        )
        .unwrap();
        let modes = lowest_modes(&sm.k, &sm.m, 12, -1e4, 1e-9).unwrap();
        let f: Vec<String> = (6..12)
            .map(|i| {
                let shape: Vec<f64> = modes.vectors.column(i).iter().copied().collect();
                format!("{:?} {:.1}", family_of(&sm, &shape), modes.omega2[i].sqrt() / (2.0 * std::f64::consts::PI))
            })
            .collect();
        println!("{name:28} {f:?}");
    }
}
