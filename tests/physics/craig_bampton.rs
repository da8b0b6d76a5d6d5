//! Craig–Bampton reduction against the full FE model, and strain recovery against closed-form
//! beam solutions.

use nalgebra::{DMatrix, DVector};

use tibiafmu::beam::free_free;
use tibiafmu::beam::gauge_rows;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::material::Materials;
use tibiafmu::polygon::ellipse;
use tibiafmu::reduction::{craig_bampton, full_mass_properties, reduced_mass_properties, ModeSelection, RIGID_MODES};
use tibiafmu::rosette::Rosette;
use tibiafmu::subject::joint_ports;
use tibiafmu::subject::{Gauge, GaugeKind, Joints, MaterialSection, PrecomputedSection, Side, Station, Subject};

fn default_model() -> (Subject, BeamModel) {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    (s, m)
}

#[test]
fn reduced_free_free_frequencies_match_the_full_model_below_the_cutoff() {
    // Every elastic free-free frequency below the cutoff within 0.5 %.
    let (s, m) = default_model();
    let v = s.materials.values();
    let full = free_free(&m, &v).unwrap();
    let cutoff = 4000.0;
    let cb = craig_bampton(&m, &v, &joint_ports(&s), ModeSelection::CutoffHz(cutoff), false).unwrap();
    let red = cb.elastic_hz();
    let below: Vec<f64> = full.modes.iter().map(|m| m.f_hz).take_while(|&f| f <= cutoff).collect();
    assert!(below.len() >= 10, "{} modes below {cutoff} Hz", below.len());
    for (i, f) in below.iter().enumerate() {
        let e = red[i] / f - 1.0;
        // Rayleigh–Ritz: reduced frequencies bound the full ones from above
        assert!((-1e-9..5e-3).contains(&e), "mode {}: full {f} reduced {} ({:.3} %)", i + 1, red[i], 100.0 * e);
    }
}

#[test]
fn orthonormal_modes_and_mass_properties() {
    // Φᵀ M Φ = I and Φᵀ K Φ = diag(ω*²) on the full model (1e-8: round-off of the two dense
    // eigen solves); the first six ω*² are the rigid-body modes; the reduced mass, centre of
    // mass and inertia equal the full model's (1e-10 relative: the basis spans rigid motion).
    let (s, m) = default_model();
    let v = s.materials.values();
    let cb = craig_bampton(&m, &v, &joint_ports(&s), ModeSelection::Count(10), false).unwrap();
    assert_eq!(cb.n_modes(), 12 + 10);
    let (k, mm) = (m.stiffness(&v), m.mass(&v));
    let gm = cb.phi.transpose() * &mm * &cb.phi;
    let gk = cb.phi.transpose() * &k * &cb.phi;
    let n = cb.n_modes();
    assert!((gm - DMatrix::<f64>::identity(n, n)).amax() < 1e-8);
    let wmax = cb.omega2[n - 1];
    for i in 0..n {
        for j in 0..n {
            let expect = if i == j { cb.omega2[i] } else { 0.0 };
            assert!((gk[(i, j)] - expect).abs() < 1e-8 * wmax, "K_red[{i},{j}] = {}", gk[(i, j)]);
        }
    }
    assert!(cb.omega2[..RIGID_MODES].iter().all(|&w| w == 0.0) && cb.omega2[RIGID_MODES] > 1e6);
    let (a, b) = (full_mass_properties(&m, &v), reduced_mass_properties(&m, &v, &cb));
    assert!((a.mass / b.mass - 1.0).abs() < 1e-10, "{} vs {}", a.mass, b.mass);
    assert!((a.mass / m.total_mass(&v) - 1.0).abs() < 1e-12);
    for i in 0..3 {
        assert!((a.center_of_mass[i] - b.center_of_mass[i]).abs() < 1e-10, "com {:?} vs {:?}", a.center_of_mass, b.center_of_mass);
        for j in 0..3 {
            assert!((a.inertia[i][j] - b.inertia[i][j]).abs() < 1e-10 * a.inertia[0][0]);
        }
    }
    // the centre of mass lies on the axis, above mid-length (heavier proximal end)
    assert!(a.center_of_mass[1] > 0.18 && a.center_of_mass[1] < 0.25, "{:?}", a.center_of_mass);
}

/// Reduced static solution with the ankle port clamped: min ½pᵀΩ²p − gᵀp subject to
/// u_ankle = Ψ_ankle p = 0 (KKT system).
fn reduced_static_clamped_ankle(cb: &tibiafmu::reduction::CraigBampton, load: &[f64]) -> DVector<f64> {
    let n = cb.n_modes();
    let c = cb.boundary.rows(6, 6).into_owned(); // ankle is the second port
    let mut kkt = DMatrix::zeros(n + 6, n + 6);
    for i in 0..n {
        kkt[(i, i)] = cb.omega2[i];
    }
    kkt.view_mut((0, n), (n, 6)).copy_from(&c.transpose());
    kkt.view_mut((n, 0), (6, n)).copy_from(&c);
    let mut rhs = DVector::zeros(n + 6);
    rhs.rows_mut(0, n).copy_from(&DVector::from_vec(cb.modal_forces(load)));
    let sol = kkt.lu().solve(&rhs).unwrap();
    sol.rows(0, n).into_owned()
}

/// Full static solution with the ankle node clamped and a load at the knee node.
fn full_static_clamped_ankle(m: &BeamModel, v: &tibiafmu::material::MaterialValues, knee_load: &[f64]) -> DVector<f64> {
    let k = m.stiffness(v);
    let n = m.ndof();
    let free: Vec<usize> = (6..n).collect(); // node 0 is the ankle
    let kff = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let mut f = DVector::zeros(free.len());
    for i in 0..6 {
        f[n - 6 + i - 6] = knee_load[i];
    }
    let uf = kff.cholesky().unwrap().solve(&f);
    let mut u = DVector::zeros(n);
    u.rows_mut(6, free.len()).copy_from(&uf);
    u
}

#[test]
fn clamped_static_knee_load_matches_the_full_model() {
    // Ankle clamped, static knee load: tip displacement and every gauge strain within
    // 1 % of the full FE (constraint modes are exact static shapes, so we get ~1e-9), and the
    // strains recovered from modal coordinates equal D applied to the full displacement field.
    let (s, m) = default_model();
    let v = s.materials.values();
    let cb = craig_bampton(&m, &v, &joint_ports(&s), ModeSelection::Count(10), false).unwrap();
    let rows = gauge_rows(&s, &m).unwrap();
    // a walking-like knee load: 2 kN compression, 300 N anterior, 100 N lateral, 20 N·m moments
    let knee = [300.0, -2000.0, 100.0, 20.0, 5.0, -15.0];
    let mut load = vec![0.0; 12];
    load[..6].copy_from_slice(&knee);
    let p = reduced_static_clamped_ankle(&cb, &load);
    let u_full = full_static_clamped_ankle(&m, &v, &knee);
    let u_red = &cb.phi * &p;
    let top = m.ndof() - 6;
    for i in 0..6 {
        let (a, b) = (u_red[top + i], u_full[top + i]);
        assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-12), "tip dof {i}: {a} vs {b}");
    }
    for g in &rows {
        for (name, row) in [("axial", &g.axial), ("shear", &g.shear)] {
            let direct = (row * &u_full)[0];
            let recovered = (nalgebra::RowDVector::from_vec(tibiafmu::beam::modal_rows(row, &cb.phi)) * &p)[0];
            assert!((recovered - direct).abs() <= 1e-6 * direct.abs().max(1e-9), "{} {name}: {recovered} vs {direct}", g.name);
        }
    }
    // a pure anterior knee force bends the tibia forward: anterior gauges in compression,
    // posterior in tension, of the order of a thousand microstrain for 300 N
    let u_bend = full_static_clamped_ankle(&m, &v, &[300.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let read = |n: &str| (&rows.iter().find(|g| g.name == n).unwrap().axial * &u_bend)[0];
    for side in ["medial", "lateral"] {
        let (a, p) = (read(&format!("midshaft_anterior_{side}")), read(&format!("midshaft_posterior_{side}")));
        assert!(a < 0.0 && p > 0.0 && a > -5e-3 && p < 5e-3, "{side}: anterior {a}, posterior {p}");
    }
}

/// A uniform hollow circular tube (outer R, inner r) as a subject with precomputed properties
/// and a gauge on the anterior surface at mid-length.
fn tube(r_out: f64, r_in: f64, stations: usize) -> Subject {
    use std::f64::consts::PI;
    let area = PI * (r_out * r_out - r_in * r_in);
    let i = PI * (r_out.powi(4) - r_in.powi(4)) / 4.0;
    let compact = MaterialSection {
        area,
        centroid: [0.0, 0.0],
        ixx: i,
        izz: i,
        ixz: 0.0,
        torsion_constant: 2.0 * i,
        shear_coefficient: 0.6,
        shear_coefficients: None,
    };
    let circle = ellipse(r_out, r_out, [0.0, 0.0], 256);
    let st: Vec<Station> = (0..stations)
        .map(|k| Station {
            y: 0.36 * k as f64 / (stations - 1) as f64,
            contours: None,
            properties: Some(PrecomputedSection { compact, cancellous: None, marrow: None, periosteal: Some(circle.clone()) }),
        })
        .collect();
    let mut materials = Materials::thomsen1990();
    materials.cancellous.youngs_modulus.mean = 0.0;
    Subject {
        format: "tibiafmu-subject".into(),
        version: 1,
        id: "tube".into(),
        side: Side::Right,
        description: String::new(),
        sources: vec![],
        materials,
        stations: st,
        joints: Joints { knee: [0.0, 0.36, 0.0], ankle: [0.0, 0.0, 0.0] },
        gauges: vec![Gauge { name: "mid".into(), kind: GaugeKind::Rosette, station: (stations - 1) / 2, point: [r_out, 0.0] }],
        accelerometers: vec![],
        leg: None,
    }
}

#[test]
fn recovered_strains_match_cantilever_closed_forms() {
    // Tube clamped at the ankle, loads at the knee (L = 0.36 m), gauge on the anterior surface
    // (x = R) at y = L/2:
    //  - tip force +X bends the tube toward +X: the anterior face is compressed,
    //    ε = −F (L − y) R / (E I);
    //  - axial force: ε = F/(EA);
    //  - torque T about +Y: γ = T R / (G K), hoop = −ν axial.
    // Timoshenko elements are exact for these load cases; tolerance 1e-9 (round-off).
    let (ro, ri) = (0.012, 0.007);
    let s = tube(ro, ri, 13);
    s.validate().unwrap();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let v = s.materials.values();
    let rows = gauge_rows(&s, &m).unwrap();
    let g = &rows[0];
    let e = v.e[0];
    let (area, i, k) = {
        let c = m.sections[0].materials[0].unwrap();
        (c.area, c.izz, c.torsion_constant)
    };
    let gm = 0.23 * e;
    let y = 0.18;
    let cases: [([f64; 6], f64, f64); 3] = [
        ([100.0, 0.0, 0.0, 0.0, 0.0, 0.0], -100.0 * (0.36 - y) * ro / (e * i), 0.0),
        ([0.0, -1000.0, 0.0, 0.0, 0.0, 0.0], -1000.0 / (e * area), 0.0),
        ([0.0, 0.0, 0.0, 0.0, 10.0, 0.0], 0.0, 10.0 * ro / (gm * k)),
    ];
    for (load, axial, shear) in cases {
        let u = full_static_clamped_ankle(&m, &v, &load);
        let (ea, gs) = ((&g.axial * &u)[0], (&g.shear * &u)[0]);
        assert!((ea - axial).abs() <= 1e-9 * axial.abs().max(1e-6), "axial {ea} vs {axial} for {load:?}");
        assert!((gs - shear).abs() <= 1e-9 * shear.abs().max(1e-6), "shear {gs} vs {shear} for {load:?}");
    }
    // rosette of pure torsion: principal strains ±γ/2, maximum shear strain γ
    let r = Rosette::from_components(0.0, 0.0, 2e-4);
    assert!((r.principal_max - 1e-4).abs() < 1e-15 && (r.principal_min + 1e-4).abs() < 1e-15 && (r.shear_max - 2e-4).abs() < 1e-15);
}
