//! Muscle ports on the beam: the balanced gait2392 walk (joint reactions + 21 muscles) against
//! the full FE's quasi-static solution, the free-body balance of the load set, a cantilever
//! with one off-axis point force against its closed form, and a muscle load cancelled by a
//! joint load.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use tibiafmu::beam::{gauge_rows, BeamModel, ModelOptions};
use tibiafmu::material::MaterialValues;
use tibiafmu::reduction::{attach, point_load_vectors, reduce, ReducedModel, ReductionSettings, RIGID_MODES};
use tibiafmu::runtime::{LoadFrame, LoadTable, Outputs, Simulation};
use tibiafmu::section::{SectionOptions, StationSection};
use tibiafmu::subject::{default_subject, joint_ports, muscle_ports, MaterialSection, Subject};

fn data(name: &str) -> String {
    format!("{}/examples/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn settings(s: &Subject, load_vectors: bool) -> ReductionSettings {
    let mut settings = ReductionSettings::for_subject(s);
    settings.muscles = muscle_ports(s).unwrap();
    settings.muscle_load_vectors = load_vectors;
    settings
}

/// The balanced walk as the model's inputs: 10-digit joint reactions and a muscle table.
fn walk(rm: &ReducedModel, muscles: &str) -> LoadTable {
    let (loads, muscles) = (data("gait2392_walk_tibia_r_joint_loads_check.csv"), data(muscles));
    LoadTable::from_files(loads.as_ref(), Some(muscles.as_ref()), None, LoadFrame::OpensimTibia, &rm.inputs).unwrap()
}

/// The beam the reduction builds from these settings.
fn beam(s: &Subject, settings: &ReductionSettings) -> BeamModel {
    let options = ModelOptions {
        elements_per_segment: settings.elements_per_segment,
        section: SectionOptions { torsion: settings.torsion, shear: settings.shear, ..Default::default() },
        ..Default::default()
    };
    BeamModel::build(s, options).unwrap()
}

/// Full-model nodal loads per input (6N × inputs): the joint ports through their rigid tie,
/// the muscle ports through their point-load spread.
fn full_input_matrix(s: &Subject, model: &BeamModel, settings: &ReductionSettings) -> DMatrix<f64> {
    let ports = joint_ports(s);
    let cond = attach(model, &ports).unwrap();
    let n = model.ndof();
    let mut b = DMatrix::zeros(n, 6 * ports.len() + 3 * settings.muscles.len());
    for (k, a) in cond.attachments.iter().enumerate() {
        // force F and moment M at the port = F and M + (p − n) × F at the node
        let d = 6 * a.node;
        let r = a.offset.map(|v| -v);
        for i in 0..3 {
            b[(d + i, 6 * k + i)] = 1.0;
            b[(d + 3 + i, 6 * k + 3 + i)] = 1.0;
            let mut e = [0.0; 3];
            e[i] = 1.0;
            let m = [r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0]];
            for j in 0..3 {
                b[(d + 3 + j, 6 * k + i)] = m[j];
            }
        }
    }
    for (i, p) in settings.muscles.iter().enumerate() {
        let (f, _) = point_load_vectors(model, p).unwrap();
        b.columns_mut(6 * ports.len() + 3 * i, 3).copy_from(&f);
    }
    b
}

/// Quasi-static deformation of the free body (inertia relief): `K u = f − M R a`, `a` the
/// rigid acceleration `(Rᵀ M R)⁻¹ Rᵀ f`, the ankle node held (the load is self-equilibrated, so
/// any support gives the same strains).
fn inertia_relief_static(k: &DMatrix<f64>, m: &DMatrix<f64>, r: &DMatrix<f64>, f: &DVector<f64>) -> DVector<f64> {
    let mr = m * r;
    let a = (r.transpose() * &mr).lu().solve(&(r.transpose() * f)).unwrap();
    let fe = f - &mr * a;
    let n = k.nrows();
    let kf = k.view((6, 6), (n - 6, n - 6)).into_owned();
    let uf = kf.cholesky().unwrap().solve(&fe.rows(6, n - 6).into_owned());
    let mut u = DVector::zeros(n);
    u.rows_mut(6, n - 6).copy_from(&uf);
    u
}

/// Largest error of the reduced model's quasi-static gauge strains (axial and shear) over the
/// walk, as a fraction of each gauge's peak |strain| in the full FE; and the peaks.
fn reduced_vs_full(s: &Subject, settings: &ReductionSettings, muscles: &str) -> (f64, usize, Vec<f64>) {
    let rm = reduce(s, settings).unwrap();
    let n_modes = rm.n_modes();
    let table = walk(&rm, muscles);
    let model = beam(s, settings);
    let values = MaterialValues::from_vec(settings.materials);
    let (k, m, r) = (model.stiffness(&values), model.mass(&values), model.rigid_body_modes());
    let b = full_input_matrix(s, &model, settings);
    let rows = gauge_rows(s, &model).unwrap();
    let mut sim = Simulation::new(rm).unwrap();
    let mut out = Outputs::default();
    let ng = rows.len();
    let (mut full, mut red) = (vec![vec![]; 2 * ng], vec![vec![]; 2 * ng]);
    for u in &table.values {
        let uf = inertia_relief_static(&k, &m, &r, &(&b * DVector::from_column_slice(u)));
        sim.equilibrate(u);
        sim.outputs(u, &mut out);
        for (g, row) in rows.iter().enumerate() {
            full[2 * g].push((&row.axial * &uf)[0]);
            full[2 * g + 1].push((&row.shear * &uf)[0]);
            red[2 * g].push(out.gauges[g].axial);
            red[2 * g + 1].push(out.gauges[g].shear);
        }
    }
    let mut worst: f64 = 0.0;
    let mut peaks = vec![];
    for (f, r) in full.iter().zip(&red) {
        let peak = f.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let err = f.iter().zip(r).fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        worst = worst.max(err / peak);
        peaks.push(peak);
    }
    (worst, n_modes, peaks)
}

#[test]
fn reduced_gauge_strains_match_the_full_fe_under_the_balanced_walk() {
    // Craig–Bampton with the muscle attachment vectors: the quasi-static solution lies in the
    // basis, so reduced and full FE agree to round-off at every gauge; the target is 1 % of peak.
    let s = default_subject();
    for muscles in ["gait2392_walk_tibia_r_muscle_forces.csv", "gait2392_walk_tibia_r_muscle_forces_fullpath.csv"] {
        let (with, n_with, peaks) = reduced_vs_full(&s, &settings(&s, true), muscles);
        let (without, n_without, _) = reduced_vs_full(&s, &settings(&s, false), muscles);
        eprintln!(
            "{muscles}: worst gauge error {:.2e} of peak with attachment vectors ({n_with} modal coordinates), {:.2e} without ({n_without}); peaks {:.0?} µε",
            with,
            without,
            peaks.iter().map(|p| p * 1e6).collect::<Vec<_>>()
        );
        assert!(with < 0.01, "{muscles}: {with}");
        assert!(with < 1e-6, "the quasi-static solution is in the basis: {with}");
        assert!(peaks.iter().all(|&p| p > 1e-5), "every gauge strained: {peaks:?}");
    }
}

#[test]
fn the_walk_balances_on_the_free_body_once_the_segment_mass_is_accounted_for() {
    // OpenSim's free body tibia_r (3.581 kg: bone, fibula and soft tissue): knee + ankle +
    // muscles + gravity = m a_COM. The FMU's inputs are knee, ankle and muscles; their resultant
    // on our beam (Rᵀ f of the nodal loads) must equal m (a_COM − g) of the segment.
    let s = default_subject();
    let settings = settings(&s, true);
    let rm = reduce(&s, &settings).unwrap();
    let table = walk(&rm, "gait2392_walk_tibia_r_muscle_forces.csv");
    let model = beam(&s, &settings);
    let b = full_input_matrix(&s, &model, &settings);
    let resultant = model.rigid_body_modes().transpose() * &b;
    let kin = std::fs::read_to_string(data("gait2392_walk_tibia_r_kinematics.csv")).unwrap();
    let mut lines = kin.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let mass = 3.581001;
    let (mut worst, mut worst_joint_only): (f64, f64) = (0.0, 0.0);
    let peak_knee = table.values.iter().map(|u| (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt()).fold(0.0, f64::max);
    for (u, line) in table.values.iter().zip(lines) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let f = &resultant * DVector::from_column_slice(u);
        let mut joint = u.clone();
        joint[12..].iter_mut().for_each(|x| *x = 0.0);
        let fj = &resultant * DVector::from_column_slice(&joint);
        for i in 0..3 {
            let ma_minus_g = mass * v[col(["fd_aC_x", "fd_aC_y", "fd_aC_z"][i])] - v[col(["grav_x", "grav_y", "grav_z"][i])];
            worst = worst.max((f[i] - ma_minus_g).abs());
            worst_joint_only = worst_joint_only.max((fj[i] - ma_minus_g).abs());
        }
    }
    eprintln!(
        "free-body force residual: {worst:.2e} N with muscles, {worst_joint_only:.1} N joints only (peak knee force {peak_knee:.1} N)"
    );
    assert!((peak_knee - 2644.9).abs() < 0.1, "{peak_knee}");
    // the same balance from the OpenSim tables (real geometry, moments too), and the rigid COM
    // acceleration inertia relief gives the bone (0.368 kg) against the measured one
    let text = |n: &str| std::fs::read_to_string(data(n)).unwrap();
    let bone = rm.mass_properties.mass;
    let bal = tibiafmu::runtime::free_body_balance(
        &text("gait2392_walk_tibia_r_joint_loads_check.csv"),
        &text("gait2392_walk_tibia_r_muscle_forces.csv"),
        &kin,
        &tibiafmu::runtime::GAIT2392_TIBIA_R,
        Some(bone),
    )
    .unwrap();
    eprintln!("{bal:?}");
    assert!(bal.force < 1e-5 && bal.moment < 1e-5, "{bal:?}");
    assert!((bal.force_joints_only - 2093.5).abs() < 0.1 && (bal.moment_joints_only - 267.3).abs() < 0.1, "{bal:?}");
    // inertia relief puts the segment's m (a − g) on the bone: (m_seg/m_bone)(a − g) − a
    let mut expected: f64 = 0.0;
    for line in kin.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let d: Vec<f64> = (0..3)
            .map(|i| {
                (mass * v[col(["fd_aC_x", "fd_aC_y", "fd_aC_z"][i])] - v[col(["grav_x", "grav_y", "grav_z"][i])]) / bone
                    - v[col(["fd_aC_x", "fd_aC_y", "fd_aC_z"][i])]
            })
            .collect();
        expected = expected.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
    }
    assert!((bal.load_vs_measured_acceleration / expected - 1.0).abs() < 1e-6, "{} vs {expected}", bal.load_vs_measured_acceleration);
    assert!(worst < 0.01 * peak_knee, "{worst}");
    assert!(worst_joint_only > 0.5 * peak_knee, "without muscles the walk is out of balance: {worst_joint_only}");
}

#[test]
fn a_muscle_load_cancelled_by_a_joint_load_gives_no_rigid_acceleration() {
    let s = default_subject();
    let rm = reduce(&s, &settings(&s, true)).unwrap();
    let at = |name: &str| rm.inputs.iter().position(|n| n == name).unwrap();
    let sol = rm.point_loads.iter().find(|p| p.name == "muscle.soleus_r.P1").unwrap().position;
    let knee = s.joints.knee;
    let f = [120.0, -1800.0, 45.0];
    let mut u = vec![0.0; rm.inputs.len()];
    let arm = [sol[0] - knee[0], sol[1] - knee[1], sol[2] - knee[2]];
    let m = [arm[1] * f[2] - arm[2] * f[1], arm[2] * f[0] - arm[0] * f[2], arm[0] * f[1] - arm[1] * f[0]];
    for (i, a) in ["x", "y", "z"].iter().enumerate() {
        u[at(&format!("muscle.soleus_r.P1.force.{a}"))] = f[i];
        u[at(&format!("knee.force.{a}"))] = -f[i];
        u[at(&format!("knee.moment.{a}"))] = -m[i];
    }
    let rigid: Vec<f64> = rm.input_matrix[..RIGID_MODES].iter().map(|row| row.iter().zip(&u).map(|(a, b)| a * b).sum()).collect();
    // the muscle force alone: its rigid modal force, for scale
    let mut alone = vec![0.0; u.len()];
    for a in ["x", "y", "z"] {
        let i = at(&format!("muscle.soleus_r.P1.force.{a}"));
        alone[i] = u[i];
    }
    let scale: f64 = rm.input_matrix[..RIGID_MODES].iter().map(|row| row.iter().zip(&alone).map(|(a, b)| a * b).sum::<f64>().abs()).sum();
    let left: f64 = rigid.iter().map(|g| g.abs()).sum();
    assert!(left < 1e-12 * scale, "rigid modal forces {rigid:?} against {scale}");
    // but the bone between them deforms (the midshaft gauges below both see nothing)
    let mut sim = Simulation::new(rm).unwrap();
    sim.equilibrate(&u);
    let mut out = Outputs::default();
    sim.outputs(&u, &mut out);
    let (knee_dy, ankle_dy) = (out.interface[1], out.interface[7]);
    assert!((knee_dy - ankle_dy).abs() > 1e-7, "the soleus stretches the proximal shaft against the knee: {knee_dy} {ankle_dy}");
    assert!(out.gauges[0].axial.abs() < 1e-12, "{:?}", out.gauges[0]);
}

/// A uniform circular compact-bone beam (radius `a`), `n` stations over `l`.
fn rod(a: f64, l: f64, n: usize) -> Vec<StationSection> {
    let sec = MaterialSection {
        area: PI * a * a,
        centroid: [0.0, 0.0],
        ixx: PI * a.powi(4) / 4.0,
        izz: PI * a.powi(4) / 4.0,
        ixz: 0.0,
        torsion_constant: PI * a.powi(4) / 2.0,
        shear_coefficient: 0.9,
        shear_coefficients: None,
    };
    (0..n).map(|i| StationSection { y: l * i as f64 / (n - 1) as f64, materials: [Some(sec), None, None] }).collect()
}

#[test]
fn an_off_axis_point_force_on_a_cantilever_bends_and_twists_it_as_the_closed_form() {
    // Clamped at y = 0, a force Fz on the surface point (a, y_p, 0) between two nodes: below
    // it the section carries M_x = (y_p − y) Fz and the torque T = −a Fz (statically
    // determinate), so at a gauge on the surface (radius a) below the load the axial strain is
    // a M_x/(EI) and the shear strain a T/(GJ), whatever the shear deformation.
    let (a, l, e, g_over_e) = (0.012, 0.36, 17.0e9, 0.23);
    let model = BeamModel::from_sections(rod(a, l, 37), [g_over_e, g_over_e], ModelOptions::default()).unwrap();
    let values = MaterialValues { e: [e, 0.0], rho: [2000.0, 0.0, 0.0] };
    let yp = 0.2537; // between the nodes at 0.25 and 0.26
    let port = tibiafmu::subject::Port { name: "muscle.test".into(), position: [a, yp, 0.0] };
    let (f, info) = point_load_vectors(&model, &port).unwrap();
    assert_eq!(info.nodes.len(), 2, "shared by the two bracketing nodes");
    let fz = 400.0;
    let load = f.column(2) * fz;
    let k = model.stiffness(&values);
    let n = k.nrows();
    let u_free = k.view((6, 6), (n - 6, n - 6)).into_owned().cholesky().unwrap().solve(&load.rows(6, n - 6).into_owned());
    // the element between the nodes at y = 0.10 and 0.11: mean curvature and twist rate
    let (i, h) = (10, l / 36.0);
    let theta = |node: usize, dof: usize| if node == 0 { 0.0 } else { u_free[6 * (node - 1) + dof] };
    let kappa = (theta(i + 1, 3) - theta(i, 3)) / h;
    let twist = (theta(i + 1, 4) - theta(i, 4)) / h;
    let y_mid = (i as f64 + 0.5) * h;
    let ei = e * PI * a.powi(4) / 4.0;
    let gj = g_over_e * e * PI * a.powi(4) / 2.0;
    let (axial, shear) = (a * kappa, a * twist);
    let (axial_cf, shear_cf) = (a * (yp - y_mid) * fz / ei, a * (-a * fz) / gj);
    assert!((axial / axial_cf - 1.0).abs() < 1e-6, "bending: {axial} vs {axial_cf}");
    assert!((shear / shear_cf - 1.0).abs() < 1e-6, "torsion: {shear} vs {shear_cf}");
    assert!(axial_cf.abs() > 1e-4 && shear_cf.abs() > 1e-5, "a measurable strain: {axial_cf} {shear_cf}");
}
