//! The free-body balance of a load set on OpenSim's tibia_r: knee and ankle reactions, muscle
//! point forces and gravity against the segment's m a_COM and I α + ω × I ω (Newton–Euler about
//! the centre of mass), from the tables as OpenSim writes them (tibia_r frame, real geometry).
//! It says whether a load set is complete before it drives the bone: the joint reactions alone
//! leave the muscles' 2 kN out.

use crate::runtime::load_table::read_columns;
use crate::runtime::LoadError;

/// gait2392's tibia_r segment (the whole shank: tibia, fibula and soft tissue), from the
/// model file `subject01_simbody_adjusted_StaticOp.osim` as the kinematics table's header gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub mass: f64,
    /// Centre of mass in tibia_r [m].
    pub com: [f64; 3],
    /// Principal inertia about the COM, tibia_r axes [kg m²] (no products).
    pub inertia: [f64; 3],
    /// The ankle joint centre in tibia_r [m] (the knee's is the origin).
    pub ankle: [f64; 3],
}

pub const GAIT2392_TIBIA_R: Segment =
    Segment { mass: 3.581001, com: [0.0, -0.1845572, 0.0], inertia: [0.0486804, 0.00492599, 0.0493565], ankle: [0.0, -0.425065, 0.0] };

/// Largest free-body residuals over the rows [N, N m], and the scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Balance {
    pub force: f64,
    pub moment: f64,
    /// The same without the muscle forces.
    pub force_joints_only: f64,
    pub moment_joints_only: f64,
    /// Largest |knee force| [N].
    pub peak_knee_force: f64,
    /// Largest disagreement of the rigid COM acceleration a bone of `bone_mass` would get from
    /// the joint and muscle loads alone (what inertia relief computes) with the measured one [m/s²],
    /// and the largest measured |a_COM| for scale.
    pub load_vs_measured_acceleration: f64,
    pub peak_measured_acceleration: f64,
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The residuals of an OpenSim JointReaction table (`knee_fx … ankle_mz`), a gait2392 muscle
/// table (`<point>.px … fz`) and a kinematics table (`fd_aC_*`, `w_*`, `fd_al_*`, `grav_*`),
/// row by row (the same times). `bone_mass`: the flexible body's mass, for the acceleration
/// comparison (0 without it).
pub fn free_body_balance(
    loads: &str,
    muscles: &str,
    kinematics: &str,
    seg: &Segment,
    bone_mass: Option<f64>,
) -> Result<Balance, LoadError> {
    let names = crate::reduction::input_names(&[
        crate::subject::Port { name: "knee".into(), position: [0.0; 3] },
        crate::subject::Port { name: "ankle".into(), position: seg.ankle },
    ]);
    let joint = crate::runtime::LoadTable::parse(loads, crate::runtime::LoadFrame::OpensimTibia, &names)?;
    let lr: Vec<Vec<f64>> = joint.time.iter().zip(&joint.values).map(|(t, v)| [vec![*t], v.clone()].concat()).collect();
    let (mh, mr) = read_columns(muscles, "muscle table")?;
    let (kh, kr) = read_columns(kinematics, "kinematics table")?;
    if lr.len() != mr.len()
        || lr.len() != kr.len()
        || lr.iter().zip(&mr).zip(&kr).any(|((a, b), c)| (a[0] - b[0]).abs() > 1e-9 || (a[0] - c[0]).abs() > 1e-9)
    {
        return Err(LoadError::Header("balance: the joint-load, muscle and kinematics tables must have the same times".into()));
    }
    let col = |h: &[String], n: &str, what: &str| {
        h.iter().position(|x| x == n).ok_or_else(|| LoadError::Header(format!("{what}: missing column `{n}`")))
    };
    let v3 = |h: &[String], p: &str, what: &str| -> Result<[usize; 3], LoadError> {
        Ok([col(h, &format!("{p}x"), what)?, col(h, &format!("{p}y"), what)?, col(h, &format!("{p}z"), what)?])
    };
    // the joint table's rows: t, knee force, knee moment, ankle force, ankle moment
    let (kf, km, af, am) = ([1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]);
    let (ac, w, al, gr) =
        (v3(&kh, "fd_aC_", "kinematics")?, v3(&kh, "w_", "kinematics")?, v3(&kh, "fd_al_", "kinematics")?, v3(&kh, "grav_", "kinematics")?);
    let points: Vec<([usize; 3], [usize; 3])> = mh
        .iter()
        .filter_map(|h| h.strip_suffix(".fx"))
        .map(|p| Ok((v3(&mh, &format!("{p}.p"), "muscle table")?, v3(&mh, &format!("{p}.f"), "muscle table")?)))
        .collect::<Result<_, LoadError>>()?;
    let mut b = Balance {
        force: 0.0,
        moment: 0.0,
        force_joints_only: 0.0,
        moment_joints_only: 0.0,
        peak_knee_force: 0.0,
        load_vs_measured_acceleration: 0.0,
        peak_measured_acceleration: 0.0,
    };
    let c = seg.com;
    for ((l, m), k) in lr.iter().zip(&mr).zip(&kr) {
        let get = |row: &[f64], i: [usize; 3]| [row[i[0]], row[i[1]], row[i[2]]];
        let (fk, fa) = (get(l, kf), get(l, af));
        let mut f = [0.0; 3];
        // moments about the COM: the knee's is about the origin, the ankle's about its centre
        let mk = get(l, km);
        let ma = get(l, am);
        let (rk, ra) = ([-c[0], -c[1], -c[2]], [seg.ankle[0] - c[0], seg.ankle[1] - c[1], seg.ankle[2] - c[2]]);
        let (ck, ca) = (cross(rk, fk), cross(ra, fa));
        let mut mom = [0.0; 3];
        for i in 0..3 {
            f[i] = fk[i] + fa[i];
            mom[i] = mk[i] + ck[i] + ma[i] + ca[i];
        }
        let (mut fm, mut mm) = ([0.0; 3], [0.0; 3]);
        for (pi, fi) in &points {
            let (p, fo) = (get(m, *pi), get(m, *fi));
            let arm = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            let t = cross(arm, fo);
            for i in 0..3 {
                fm[i] += fo[i];
                mm[i] += t[i];
            }
        }
        let (a, om, alpha, g) = (get(k, ac), get(k, w), get(k, al), get(k, gr));
        let iw = [seg.inertia[0] * om[0], seg.inertia[1] * om[1], seg.inertia[2] * om[2]];
        let gyro = cross(om, iw);
        let mut rf = [0.0; 3];
        let mut rf_joint = [0.0; 3];
        let mut rm = [0.0; 3];
        let mut rm_joint = [0.0; 3];
        let mut load_acc = [0.0; 3];
        for i in 0..3 {
            let ma = seg.mass * a[i];
            rf_joint[i] = f[i] + g[i] - ma;
            rf[i] = rf_joint[i] + fm[i];
            let euler = seg.inertia[i] * alpha[i] + gyro[i];
            rm_joint[i] = mom[i] - euler;
            rm[i] = rm_joint[i] + mm[i];
            load_acc[i] = bone_mass.map_or(0.0, |mb| (f[i] + fm[i]) / mb - a[i]);
        }
        b.force = b.force.max(norm(rf));
        b.moment = b.moment.max(norm(rm));
        b.force_joints_only = b.force_joints_only.max(norm(rf_joint));
        b.moment_joints_only = b.moment_joints_only.max(norm(rm_joint));
        b.peak_knee_force = b.peak_knee_force.max(norm(fk));
        b.load_vs_measured_acceleration = b.load_vs_measured_acceleration.max(norm(load_acc));
        b.peak_measured_acceleration = b.peak_measured_acceleration.max(norm(a));
    }
    Ok(b)
}
