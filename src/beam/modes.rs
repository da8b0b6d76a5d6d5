//! Free-free modal analysis of the beam model and mode classification (seed 000 table 1).
//!
//! The six rigid-body modes are recognised and set aside; each elastic mode is labelled
//! FML (flexure, medio-lateral), FAP (flexure, anterior-posterior), T (torsion) or L
//! (longitudinal) by where its strain energy goes, and numbered within its family.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::beam::{local_axes, BeamModel};
use crate::linalg::{generalized_symmetric, EigenError};
use crate::material::MaterialValues;

/// Mode families of seed 000.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Family {
    FML,
    FAP,
    T,
    L,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::FML => "FML",
            Family::FAP => "FAP",
            Family::T => "T",
            Family::L => "L",
        }
    }
    pub fn parse(s: &str) -> Option<Family> {
        match s {
            "FML" => Some(Family::FML),
            "FAP" => Some(Family::FAP),
            "T" => Some(Family::T),
            "L" => Some(Family::L),
            _ => None,
        }
    }
    pub fn is_flexural(self) -> bool {
        matches!(self, Family::FML | Family::FAP)
    }
}

/// Share of a mode's strain energy in each kind of deformation (sums to 1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EnergyFractions {
    #[serde(rename = "FML")]
    pub fml: f64,
    #[serde(rename = "FAP")]
    pub fap: f64,
    #[serde(rename = "T")]
    pub t: f64,
    #[serde(rename = "L")]
    pub l: f64,
}

impl EnergyFractions {
    pub fn dominant(&self) -> Family {
        let v = [(Family::FML, self.fml), (Family::FAP, self.fap), (Family::T, self.t), (Family::L, self.l)];
        v.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap().0
    }
}

/// One elastic mode.
#[derive(Clone, Debug)]
pub struct Mode {
    /// ω² [rad²/s²].
    pub omega2: f64,
    pub f_hz: f64,
    pub family: Family,
    /// Number within the family, from 1.
    pub order: usize,
    pub fractions: EnergyFractions,
    /// Mass-normalised shape (global DOFs).
    pub shape: Vec<f64>,
}

impl Mode {
    /// Seed-style label, e.g. `FML-2`.
    pub fn label(&self) -> String {
        format!("{}-{}", self.family.name(), self.order)
    }
}

/// Free-free modes of a model.
pub struct ModalAnalysis {
    /// The six rigid-body eigenvalues (near zero).
    pub rigid_eigenvalues: Vec<f64>,
    /// Elastic modes, ascending.
    pub modes: Vec<Mode>,
}

impl ModalAnalysis {
    /// The mode with a seed label such as `FAP-2`.
    pub fn by_label(&self, label: &str) -> Option<&Mode> {
        self.modes.iter().find(|m| m.label() == label)
    }
}

/// Why the modal analysis failed.
#[derive(Debug, thiserror::Error)]
pub enum ModalError {
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("expected 6 rigid-body modes of the free body, the 6th eigenvalue {0:.3e} is not small against the 7th {1:.3e}")]
    RigidBody(f64, f64),
}

/// Strain-energy fractions of a mode shape.
pub fn energy_fractions(model: &BeamModel, values: &MaterialValues, shape: &[f64]) -> EnergyFractions {
    let mut f = EnergyFractions::default();
    for el in &model.elements {
        let u: nalgebra::SVector<f64, 12> = nalgebra::SVector::from_fn(|i, _| shape[6 * el.nodes[0] + i]);
        for part in &el.parts {
            let e = values.e[part.material as usize];
            let r = local_axes(part.angle);
            let mut ul = u;
            for b in 0..4 {
                let v = r * u.fixed_rows::<3>(3 * b);
                ul.fixed_rows_mut::<3>(3 * b).copy_from(&v);
            }
            let energy = |k: &crate::beam::Mat12| 0.5 * e * (ul.transpose() * k * ul)[(0, 0)];
            let (s, c) = part.angle.sin_cos();
            let (b2, b3) = (energy(&part.stiffness.bending[0]), energy(&part.stiffness.bending[1]));
            // e2 = sin(a) X + cos(a) Z is nearly medio-lateral, e3 nearly anterior-posterior.
            f.fml += b2 * c * c + b3 * s * s;
            f.fap += b2 * s * s + b3 * c * c;
            f.t += energy(&part.stiffness.torsion);
            f.l += energy(&part.stiffness.axial);
        }
    }
    let total = f.fml + f.fap + f.t + f.l;
    EnergyFractions { fml: f.fml / total, fap: f.fap / total, t: f.t / total, l: f.l / total }
}

/// Solves the free-free eigenproblem and classifies the elastic modes.
pub fn free_free(model: &BeamModel, values: &MaterialValues) -> Result<ModalAnalysis, ModalError> {
    let k = model.stiffness(values);
    let m = model.mass(values);
    let eig = generalized_symmetric(&k, &m)?;
    classify(model, values, &eig.values, &eig.vectors)
}

/// Classifies eigenpairs of the free body (6 rigid-body modes first).
pub fn classify(
    model: &BeamModel,
    values: &MaterialValues,
    eigenvalues: &[f64],
    vectors: &DMatrix<f64>,
) -> Result<ModalAnalysis, ModalError> {
    if eigenvalues.len() < 7 || eigenvalues[5].abs() > 1e-6 * eigenvalues[6] {
        let l5 = eigenvalues.get(5).copied().unwrap_or(f64::NAN);
        let l6 = eigenvalues.get(6).copied().unwrap_or(f64::NAN);
        return Err(ModalError::RigidBody(l5, l6));
    }
    let mut counts = std::collections::HashMap::new();
    let modes = (6..eigenvalues.len())
        .map(|i| {
            let shape: Vec<f64> = (0..vectors.nrows()).map(|r| vectors[(r, i)]).collect();
            let fractions = energy_fractions(model, values, &shape);
            let family = fractions.dominant();
            let order = counts.entry(family).and_modify(|c| *c += 1).or_insert(1usize);
            let omega2 = eigenvalues[i];
            Mode { omega2, f_hz: omega2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI), family, order: *order, fractions, shape }
        })
        .collect();
    Ok(ModalAnalysis { rigid_eigenvalues: eigenvalues[..6].to_vec(), modes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defining_property_on_the_free_free_tibia() {
        // The real model: six zero eigenvalues and a spectrum spanning 1e6..1e12.
        let s = crate::subject::default_subject();
        let model = BeamModel::build(&s, Default::default()).unwrap();
        let v = s.materials.values();
        let (k, m) = (model.stiffness(&v), model.mass(&v));
        let e = generalized_symmetric(&k, &m).unwrap();
        crate::linalg::check_pairs(&k, &m, &e, 1e-12);
        // rigid-body eigenvalues at round-off level: |λ| < 1e-12 λmax
        assert!(e.values[..6].iter().all(|l| l.abs() < 1e-12 * e.values[k.nrows() - 1]));
    }
}
