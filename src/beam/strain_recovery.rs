//! Strain and acceleration recovery: linear maps from the full model's DOFs to what gauges
//! and accelerometers read, `ε = D u` (so `ε = D Φ p` in modal coordinates, seed 002).
//!
//! A gauge on the periosteal surface reads, in the compact bone's principal frame at its
//! station, axial strain `ε = u1' − s2 ψ3' − s3 ψ2'` (stretch and both curvatures at the
//! surface point `s`), and engineering shear strain along the hoop direction `t = Y × n`:
//! torsion `θ1' |∇φ|` from the section's computed Prandtl stress function at that point, plus
//! the beam's transverse shear strain projected on `t`. The hoop strain (`−ν ε`, free surface)
//! and the principal strains follow in [`crate::rosette`]. Values at a station node average
//! the two adjacent elements.

use nalgebra::{DMatrix, RowDVector, SVector};

use crate::beam::{local_axes, BeamModel};
use crate::section::prandtl_torsion;
use crate::subject::{GaugeKind, Subject};

/// Rows of the strain-displacement operator for one gauge (each 1 × 6N).
#[derive(Clone, Debug)]
pub struct GaugeRows {
    pub name: String,
    pub kind: GaugeKind,
    pub axial: RowDVector<f64>,
    pub shear: RowDVector<f64>,
    /// Poisson ratio giving hoop = −ν axial.
    pub poisson: f64,
}

/// Rows giving an accelerometer's three acceleration components from nodal accelerations.
#[derive(Clone, Debug)]
pub struct SensorRows {
    pub name: String,
    pub rows: [RowDVector<f64>; 3],
}

#[derive(Debug, thiserror::Error)]
pub enum RecoveryError {
    #[error("gauge `{0}`: station {1} is not a node of the model")]
    Station(String, usize),
    #[error("gauge `{0}`: torsion analysis of its section failed: {1}")]
    Torsion(String, String),
}

/// Hoop unit vector `Y × n` at a surface point, in section coordinates `[x, z]`.
fn hoop_direction(poly: &crate::polygon::Polygon, p: [f64; 2]) -> [f64; 2] {
    let n = poly.len();
    let sign = if poly.signed_area() > 0.0 { 1.0 } else { -1.0 };
    // Outward unit normal of edge i of the contour (counter-clockwise orientation).
    let normal = |i: usize| {
        let (a, b) = (poly.0[i % n], poly.0[(i + 1) % n]);
        let (dx, dz) = ((b[0] - a[0]) * sign, (b[1] - a[1]) * sign);
        let len = (dx * dx + dz * dz).sqrt();
        [dz / len, -dx / len]
    };
    let (best, _) = poly.nearest_edge(p);
    // At a vertex the two edges meeting there share the normal (the contour samples a smooth
    // surface), so average them.
    let at = |v: [f64; 2]| ((v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2)).sqrt() < 1e-9;
    let nrm = if at(poly.0[best]) {
        let (a, b) = (normal(best + n - 1), normal(best));
        [a[0] + b[0], a[1] + b[1]]
    } else if at(poly.0[(best + 1) % n]) {
        let (a, b) = (normal(best), normal(best + 1));
        [a[0] + b[0], a[1] + b[1]]
    } else {
        normal(best)
    };
    let len = (nrm[0] * nrm[0] + nrm[1] * nrm[1]).sqrt();
    [nrm[1] / len, -nrm[0] / len] // Y × n = (n_z, 0, −n_x)
}

/// What a gauge's strain rows need of its section, independent of the beam's discretisation:
/// its point relative to the compact bone's centroid, the hoop direction there and the
/// torsion stress-function gradient (the costly part: a Prandtl solve on the contours).
#[derive(Clone, Debug)]
pub struct GaugeSite {
    pub name: String,
    pub kind: GaugeKind,
    pub station: usize,
    /// Gauge point minus compact-bone centroid, section coordinates `[x, z]` [m].
    s: [f64; 2],
    /// Hoop unit vector `Y × n`.
    t: [f64; 2],
    /// |∇φ| of the Prandtl stress function at the gauge.
    grad: f64,
    pub poisson: f64,
}

/// The sections' part of every gauge's rows (`model` supplies the centroids).
pub fn gauge_sites(subject: &Subject, model: &BeamModel) -> Result<Vec<GaugeSite>, RecoveryError> {
    let nu = subject.materials.compact.poisson;
    // one Prandtl solve per station, however many gauges it carries
    let mut torsion: Vec<(usize, crate::section::TorsionSolution)> = Vec::new();
    subject
        .gauges
        .iter()
        .map(|g| {
            let st = &subject.stations[g.station];
            let sec = model.sections[g.station].materials[0].expect("validated: every station has compact bone");
            let s = [g.point[0] - sec.centroid[0], g.point[1] - sec.centroid[1]];
            // |∇φ| at the gauge from the station's own stress function (contours), else the
            // circular-section value |s|·K/J.
            let (grad, outer) = match &st.contours {
                Some(c) => {
                    if !torsion.iter().any(|t| t.0 == g.station) {
                        let size = c.periosteal.moments().a.sqrt();
                        let sol = prandtl_torsion(&c.periosteal, c.endosteal.as_ref(), size / 60.0)
                            .map_err(|e| RecoveryError::Torsion(g.name.clone(), e.to_string()))?;
                        torsion.push((g.station, sol));
                    }
                    let sol = &torsion.iter().find(|t| t.0 == g.station).expect("solved above").1;
                    let gr = sol.gradient_at(g.point);
                    ((gr[0] * gr[0] + gr[1] * gr[1]).sqrt(), c.periosteal.clone())
                }
                None => {
                    let poly = st
                        .properties
                        .as_ref()
                        .and_then(|p| p.periosteal.clone())
                        .expect("validated: gauge station has a periosteal contour");
                    ((s[0] * s[0] + s[1] * s[1]).sqrt() * sec.torsion_constant / sec.polar(), poly)
                }
            };
            let t = hoop_direction(&outer, g.point);
            Ok(GaugeSite { name: g.name.clone(), kind: g.kind, station: g.station, s, t, grad, poisson: nu })
        })
        .collect()
}

impl GaugeSite {
    /// The gauge's strain rows on `model`'s DOFs (cheap: element shape functions only).
    pub fn rows(&self, model: &BeamModel) -> Result<GaugeRows, RecoveryError> {
        let (s, t, grad) = (self.s, self.t, self.grad);
        let node = model.station_node(self.station);
        let n = model.ndof();
        let (mut axial, mut shear) = (RowDVector::zeros(n), RowDVector::zeros(n));
        let adjacent: Vec<_> = model.elements.iter().filter(|e| e.nodes.contains(&node)).collect();
        if adjacent.is_empty() {
            return Err(RecoveryError::Station(self.name.clone(), self.station));
        }
        let w = 1.0 / adjacent.len() as f64;
        for e in adjacent {
            let l = e.length;
            let x = if e.nodes[0] == node { 0.0 } else { l };
            let (sa, ca) = e.frame_angle.sin_cos();
            let (e2, e3) = ([sa, ca], [ca, -sa]); // in section coordinates [x, z]
            let s2 = s[0] * e2[0] + s[1] * e2[1];
            let s3 = s[0] * e3[0] + s[1] * e3[1];
            let (k0, g0) = crate::beam::plane_strain_rows(l, e.shape_c[0], x);
            let (k1, g1) = crate::beam::plane_strain_rows(l, e.shape_c[1], x);
            let mut ra = SVector::<f64, 12>::zeros();
            let mut rs = SVector::<f64, 12>::zeros();
            ra[0] -= 1.0 / l;
            ra[6] += 1.0 / l;
            let (t2, t3) = (e2[0] * t[0] + e2[1] * t[1], e3[0] * t[0] + e3[1] * t[1]);
            for (j, (dof, sign)) in [(1, 1.0), (5, 1.0), (7, 1.0), (11, 1.0)].into_iter().enumerate() {
                ra[dof] -= s2 * k0[j] * sign;
                rs[dof] += t2 * g0[j] * sign;
            }
            for (j, (dof, sign)) in [(2, 1.0), (4, -1.0), (8, 1.0), (10, -1.0)].into_iter().enumerate() {
                ra[dof] -= s3 * k1[j] * sign;
                rs[dof] += t3 * g1[j] * sign;
            }
            rs[3] -= grad / l;
            rs[9] += grad / l;
            // local rows → global: row_l · T_e
            let r = local_axes(e.frame_angle);
            for b in 0..4 {
                let la = ra.fixed_rows::<3>(3 * b).transpose() * r;
                let ls = rs.fixed_rows::<3>(3 * b).transpose() * r;
                for k in 0..3 {
                    axial[6 * e.nodes[0] + 3 * b + k] += w * la[k];
                    shear[6 * e.nodes[0] + 3 * b + k] += w * ls[k];
                }
            }
        }
        Ok(GaugeRows { name: self.name.clone(), kind: self.kind, axial, shear, poisson: self.poisson })
    }
}

/// Strain rows of every gauge of the subject.
pub fn gauge_rows(subject: &Subject, model: &BeamModel) -> Result<Vec<GaugeRows>, RecoveryError> {
    gauge_sites(subject, model)?.iter().map(|g| g.rows(model)).collect()
}

/// Acceleration rows of every accelerometer: `a = ü_n + θ̈_n × r`, r the sensor's arm from
/// its station's node on the axis.
pub fn sensor_rows(subject: &Subject, model: &BeamModel) -> Vec<SensorRows> {
    let n = model.ndof();
    subject
        .accelerometers
        .iter()
        .map(|a| {
            let d = 6 * model.station_node(a.station);
            let (rx, rz) = (a.point[0], a.point[1]);
            let mut rows = [RowDVector::zeros(n), RowDVector::zeros(n), RowDVector::zeros(n)];
            for k in 0..3 {
                rows[k][d + k] = 1.0;
            }
            // θ × (rx, 0, rz) = (θy rz, θz rx − θx rz, −θy rx)
            rows[0][d + 4] = rz;
            rows[1][d + 5] = rx;
            rows[1][d + 3] = -rz;
            rows[2][d + 4] = -rx;
            SensorRows { name: a.name.clone(), rows }
        })
        .collect()
}

/// Rows projected on a modal basis: `R Φ`.
pub fn modal_rows(row: &RowDVector<f64>, phi: &DMatrix<f64>) -> Vec<f64> {
    (row * phi).iter().copied().collect()
}
