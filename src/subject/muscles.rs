//! The muscle table beside the subject: where the 21 gait2392 muscles that attach to tibia_r
//! pull on it, as ports of the body frame (`muscle.<muscle>.<point>`, a 3-force input each).
//!
//! Source: the 42 tibia_r path points of OpenSim's gait2392 model (subject01, OpenSim 4.6),
//! bundled as `gait2392_tibia_r_muscle_points.csv` (taken from the point columns of
//! `examples/data/gait2392_walk_tibia_r_muscle_forces_fullpath.csv`; provenance in
//! `tests/data/README.md`). The table is in OpenSim's tibia_r frame: our axes (X anterior,
//! Y up, Z right) with the origin at the knee and the ankle at (0, −0.425065, 0) m.
//!
//! Decisions, made once here:
//! - **Scaling into the subject.** A point's height is mapped linearly between the joint
//!   centres (`s = (y + 0.425065)/0.425065`, point = ankle + s (knee − ankle)), so a point a
//!   third of the way up the OpenSim shank is a third of the way up the subject's (0.36 m
//!   knee–ankle in the default subject). X and Z are kept in metres: the lever arms about the
//!   shaft, which set bending and torsion, are the model's, not stretched by the length ratio.
//! - **No patella.** gait2392's quadriceps (rect_fem P3, vas_med/int/lat P4–P5) end at a moving
//!   point 19–27 mm above the knee centre, where the patella would be, and pull along their last
//!   segment, not along the patellar tendon. They are applied **as the data gives** (that point,
//!   that force), not moved to the tibial tuberosity: the data's knee reaction was computed with
//!   this extensor lump, and only this pairing balances. Every section below the tuberosity
//!   (all gauges) carries the same resultant either way; only the proximal metaphysis, which the
//!   beam does not resolve, would differ. The points lie above the beam's knee end, so their load
//!   enters at the top node with its full moment arm.
//! - **Moving points.** A port has one position: the quadriceps points sit at their mean over the
//!   walk (they travel up to 30 mm in x). The load table reader adds the moment of the difference,
//!   `(r(t) − r̄) × F`, to the knee moment; both enter the same end node of the beam, so the
//!   resultant and the deformation are exactly those of the moving point.
//! - **Conditional points** (semimem, semiten, grac P2) are ports like the others; the data gives
//!   them zero force when out of the path.
//! - **Fibula side.** tibia_r is tibia and fibula together; the peroneal, extensor, flex_hal and
//!   biceps points at z ≈ +0.02–0.036 m sit on the fibula. On the tibia-only beam they are
//!   transferred to the tibia rigidly (the tibiofibular joints as rigid links): the force acts on
//!   the tibial section at the point's height with its full moment arm about the shaft axis, so
//!   the free body balances exactly; the fibula's own share of the bending is not modelled.
//! - **Spread.** A point load never goes on one node alone: it is shared by the two beam nodes
//!   that bracket its height, linearly, each node taking its share of the force and the moment of
//!   that share about the node's centroid (`reduction::point_load_vectors`, the layer above).

use serde::{Deserialize, Serialize};

use crate::subject::{Port, Side, Subject};

/// Knee-to-ankle distance of OpenSim's tibia_r in gait2392 [m].
pub const OPENSIM_KNEE_ANKLE: f64 = 0.425065;

const TABLE: &str = include_str!("gait2392_tibia_r_muscle_points.csv");

/// How a path point moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointKind {
    Fixed,
    /// Its position is a function of the knee angle (the quadriceps ends); listed at the mean.
    Moving,
    /// In the path only over a knee-angle range.
    Conditional,
}

/// A muscle path point on tibia_r.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MusclePoint {
    /// `<muscle>.<point>`, e.g. `soleus_r.P1`.
    pub name: String,
    /// Position in OpenSim's tibia_r frame [m].
    pub opensim_position: [f64; 3],
    pub kind: PointKind,
    /// Carries force in OpenSim's own distribution (the other points only in the full-path one).
    pub opensim_loaded: bool,
}

/// The 42 tibia_r path points of gait2392.
pub fn gait2392_muscle_points() -> Vec<MusclePoint> {
    TABLE
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("name,") && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().expect("the bundled muscle table is numeric");
            let kind = match f[4] {
                "moving" => PointKind::Moving,
                "conditional" => PointKind::Conditional,
                _ => PointKind::Fixed,
            };
            MusclePoint { name: f[0].into(), opensim_position: [num(1), num(2), num(3)], kind, opensim_loaded: f[5] == "1" }
        })
        .collect()
}

/// A point of OpenSim's tibia_r frame in the subject's body frame (the height scaled between
/// the joint centres, x and z kept).
pub fn opensim_to_body(subject: &Subject, p: [f64; 3]) -> [f64; 3] {
    let (a, k) = (subject.joints.ankle, subject.joints.knee);
    let s = (p[1] + OPENSIM_KNEE_ANKLE) / OPENSIM_KNEE_ANKLE;
    [a[0] + s * (k[0] - a[0]) + p[0], a[1] + s * (k[1] - a[1]), a[2] + s * (k[2] - a[2]) + p[2]]
}

/// Port name of a muscle point: `muscle.<muscle>.<point>`.
pub fn muscle_port_name(point: &str) -> String {
    format!("muscle.{point}")
}

/// The muscle ports of a subject: every gait2392 tibia_r path point in its body frame.
pub fn muscle_ports(subject: &Subject) -> Result<Vec<Port>, String> {
    if subject.side != Side::Right {
        return Err("side: the gait2392 muscle table is of a right tibia; mirror the subject to a right one".into());
    }
    Ok(gait2392_muscle_points()
        .into_iter()
        .map(|m| Port { name: muscle_port_name(&m.name), position: opensim_to_body(subject, m.opensim_position) })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_the_42_points_and_the_joint_centres_map_onto_the_subjects() {
        let pts = gait2392_muscle_points();
        assert_eq!(pts.len(), 42);
        assert_eq!(pts.iter().filter(|p| p.opensim_loaded).count(), 24);
        assert_eq!(pts.iter().filter(|p| p.kind == PointKind::Moving).count(), 4);
        let s = crate::subject::default_subject();
        let knee = opensim_to_body(&s, [0.0, 0.0, 0.0]);
        let ankle = opensim_to_body(&s, [0.0, -OPENSIM_KNEE_ANKLE, 0.0]);
        for i in 0..3 {
            assert!((knee[i] - s.joints.knee[i]).abs() < 1e-15 && (ankle[i] - s.joints.ankle[i]).abs() < 1e-15);
        }
        // the soleus origin 0.1515 m below the OpenSim knee: 64.4 % of the way up
        let sol = muscle_ports(&s).unwrap().into_iter().find(|p| p.name == "muscle.soleus_r.P1").unwrap();
        let expected = (OPENSIM_KNEE_ANKLE - 0.1515406) / OPENSIM_KNEE_ANKLE * 0.36;
        assert!((sol.position[1] - expected).abs() < 1e-6, "{:?}", sol.position);
    }
}
