//! Craig–Bampton reduction with orthonormalisation (seed 002 eq. 2.7–2.14).
//!
//! Boundary = the ports' DOFs. Constraint modes `Φ_C = −K_II⁻¹ K_IB`, fixed-interface normal
//! modes `(K_II − ω² M_II) a = 0`, basis `[[I, 0], [Φ_C, Φ_N]]`, reduced `M_CB`, `K_CB`; then
//! the eigenvectors Ψ of `(K_CB, M_CB)` make the modal mass I and stiffness diag(ω*²), which
//! brings out the six rigid-body modes of the free body. The result maps modal coordinates
//! `p` to every DOF of the full model: `u = Φ p`, `Φ = T T_CB Ψ`.
//!
//! Optionally the basis is augmented with the six *inertia-relief vectors*
//! `K_II⁻¹ (M R)_I`: the static response of the clamped interior to the d'Alembert loads of
//! rigid-body acceleration. Pure Craig–Bampton misses those distributed loads (about 1 % of the
//! midshaft strain under an unbalanced knee load on the default tibia); with them the
//! quasi-static inertia-relief deformation of the floating body is exact.

use nalgebra::DMatrix;

use crate::beam::BeamModel;
use crate::linalg::{generalized_symmetric, EigenError};
use crate::material::MaterialValues;
use crate::reduction::{attach, Attachment, InterfaceError};
use crate::subject::Port;

/// How many fixed-interface modes to keep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModeSelection {
    /// This many fixed-interface modes.
    Count(usize),
    /// Every fixed-interface mode up to [`CUTOFF_FACTOR`] × this frequency [Hz], so that the
    /// free-free modes below it are accurate to 0.5 %.
    CutoffHz(f64),
}

/// Factor between the requested cutoff and the highest fixed-interface mode kept. Measured on
/// the default tibia: fixed-interface modes to 2.2× a free-free mode leave it 0.5-0.6 % high,
/// to 5× leave 0.07 % (the heavy cancellous ends make torsion and axial modes converge slowly).
pub const CUTOFF_FACTOR: f64 = 4.0;

#[derive(Debug, thiserror::Error)]
pub enum ReductionError {
    #[error(transparent)]
    Interface(#[from] InterfaceError),
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("interior stiffness K_II is singular: the ports do not hold the body")]
    SingularInterior,
    #[error("requested {0} fixed-interface modes, the model has {1} interior DOFs")]
    TooManyModes(usize, usize),
    #[error("the orthonormal reduced model has {0} near-zero eigenvalues, expected 6 rigid-body modes")]
    RigidBody(usize),
}

/// The reduced flexible body.
pub struct CraigBampton {
    pub attachments: Vec<Attachment>,
    /// Fixed-interface natural frequencies kept [Hz].
    pub fixed_interface_hz: Vec<f64>,
    /// ω*² of the orthonormal modes, ascending; the first six are the rigid-body modes (set to 0).
    pub omega2: Vec<f64>,
    /// Full-model DOFs per modal coordinate (6N × n_modes), mass-orthonormal: Φᵀ M Φ = I.
    pub phi: DMatrix<f64>,
    /// Port DOFs per modal coordinate (6 n_ports × n_modes): Ψ_B. Its transpose maps port
    /// forces and moments to modal forces.
    pub boundary: DMatrix<f64>,
}

/// Number of rigid-body modes of a free body.
pub const RIGID_MODES: usize = 6;

impl CraigBampton {
    pub fn n_modes(&self) -> usize {
        self.omega2.len()
    }

    /// Modal forces from port loads (force x y z, moment x y z per port, body frame).
    pub fn modal_forces(&self, port_loads: &[f64]) -> Vec<f64> {
        (self.boundary.transpose() * nalgebra::DVector::from_column_slice(port_loads)).iter().copied().collect()
    }

    /// Free-free frequencies of the elastic modes [Hz].
    pub fn elastic_hz(&self) -> Vec<f64> {
        self.omega2[RIGID_MODES..].iter().map(|w2| w2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect()
    }
}

/// Reduces a beam model with its materials at `values`.
pub fn craig_bampton(
    model: &BeamModel,
    values: &MaterialValues,
    ports: &[Port],
    modes: ModeSelection,
    inertia_relief: bool,
) -> Result<CraigBampton, ReductionError> {
    craig_bampton_with_loads(model, values, ports, modes, inertia_relief, &DMatrix::zeros(model.ndof(), 0))
}

/// As [`craig_bampton`], the basis also holding the static response of the clamped interior
/// to each column of `loads` (full-model nodal load vectors, e.g. muscle point loads): the
/// residual-flexibility (attachment) vectors `K_II⁻¹ (Tᵀ f)_I`. With them the quasi-static
/// deformation under any combination of these loads and the ports' is exact, as the
/// constraint modes make it exact for loads at the ports.
pub fn craig_bampton_with_loads(
    model: &BeamModel,
    values: &MaterialValues,
    ports: &[Port],
    modes: ModeSelection,
    inertia_relief: bool,
    loads: &DMatrix<f64>,
) -> Result<CraigBampton, ReductionError> {
    let cond = attach(model, ports)?;
    let (k, m) = (model.stiffness(values), model.mass(values));
    let kw = cond.t.transpose() * &k * &cond.t;
    let mw = cond.t.transpose() * &m * &cond.t;
    let (nb, n) = (cond.n_boundary, kw.nrows());
    let ni = n - nb;
    let kii = kw.view((nb, nb), (ni, ni)).into_owned();
    let kib = kw.view((nb, 0), (ni, nb)).into_owned();
    let mii = mw.view((nb, nb), (ni, ni)).into_owned();
    let chol = kii.clone().cholesky().ok_or(ReductionError::SingularInterior)?;
    let phi_c = -chol.solve(&kib);
    let fixed = generalized_symmetric(&kii, &mii)?;
    let to_hz = |l: f64| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI);
    let n_keep = match modes {
        ModeSelection::Count(c) => {
            if c > ni {
                return Err(ReductionError::TooManyModes(c, ni));
            }
            c
        }
        ModeSelection::CutoffHz(f) => fixed.values.iter().take_while(|&&l| to_hz(l) <= CUTOFF_FACTOR * f).count(),
    };
    let phi_n = fixed.vectors.columns(0, n_keep).into_owned();
    let mut interior_loads = DMatrix::zeros(ni, 0);
    if inertia_relief {
        let r = model.rigid_body_modes();
        let rw = cond.t.clone().lu().solve(&r).expect("the port condensation is invertible");
        interior_loads = (&mw * rw).rows(nb, ni).into_owned();
    }
    if loads.ncols() > 0 {
        let fw = cond.t.transpose() * loads;
        let mut all = DMatrix::zeros(ni, interior_loads.ncols() + fw.ncols());
        all.columns_mut(0, interior_loads.ncols()).copy_from(&interior_loads);
        all.columns_mut(interior_loads.ncols(), fw.ncols()).copy_from(&fw.rows(nb, ni));
        interior_loads = all;
    }
    let extra = static_vectors(&interior_loads, &chol, &mii, &phi_n);
    let nx = extra.ncols();
    // T_CB in w-order: boundary rows [I 0], interior rows [Φ_C Φ_N X].
    let mut tcb = DMatrix::zeros(n, nb + n_keep + nx);
    tcb.view_mut((0, 0), (nb, nb)).fill_with_identity();
    tcb.view_mut((nb, 0), (ni, nb)).copy_from(&phi_c);
    tcb.view_mut((nb, nb), (ni, n_keep)).copy_from(&phi_n);
    tcb.view_mut((nb, nb + n_keep), (ni, nx)).copy_from(&extra);
    let kcb = tcb.transpose() * &kw * &tcb;
    let mcb = tcb.transpose() * &mw * &tcb;
    let kcb = (&kcb + kcb.transpose()) * 0.5;
    let mcb = (&mcb + mcb.transpose()) * 0.5;
    let ortho = generalized_symmetric(&kcb, &mcb)?;
    let mut omega2 = ortho.values.clone();
    // The six rigid-body modes: eigenvalues at round-off level against the spectrum.
    let scale = omega2.last().copied().unwrap_or(1.0).abs().max(1.0);
    let rigid = omega2.iter().filter(|l| l.abs() < 1e-9 * scale).count();
    if rigid != RIGID_MODES {
        return Err(ReductionError::RigidBody(rigid));
    }
    omega2[..RIGID_MODES].iter_mut().for_each(|l| *l = 0.0);
    let q = &tcb * &ortho.vectors;
    let phi = &cond.t * &q;
    let boundary = q.rows(0, nb).into_owned();
    Ok(CraigBampton {
        attachments: cond.attachments,
        fixed_interface_hz: fixed.values[..n_keep].iter().map(|&l| to_hz(l)).collect(),
        omega2,
        phi,
        boundary,
    })
}

/// `K_II⁻¹ F_I` per column of the interior loads (the inertia-relief loads `(M_w R_w)_I`,
/// point loads), made M_II-orthonormal to the kept fixed-interface modes and to each other;
/// directions already spanned (norm below 1e-8 after projection) are dropped.
fn static_vectors(
    f: &DMatrix<f64>,
    kii: &nalgebra::Cholesky<f64, nalgebra::Dyn>,
    mii: &DMatrix<f64>,
    phi_n: &DMatrix<f64>,
) -> DMatrix<f64> {
    let ni = mii.nrows();
    if f.ncols() == 0 {
        return DMatrix::zeros(ni, 0);
    }
    let x = kii.solve(f);
    let mut kept: Vec<nalgebra::DVector<f64>> = Vec::new();
    for j in 0..x.ncols() {
        let mut v = x.column(j).into_owned();
        let norm0 = (v.transpose() * mii * &v)[0].sqrt();
        if norm0 == 0.0 {
            continue;
        }
        // twice (classical Gram-Schmidt re-orthogonalised): many nearly parallel load vectors
        for _ in 0..2 {
            for basis in phi_n.column_iter().map(|c| c.into_owned()).chain(kept.iter().cloned()) {
                let c = (basis.transpose() * mii * &v)[0];
                v -= basis * c;
            }
        }
        let norm = (v.transpose() * mii * &v)[0].sqrt();
        if norm > 1e-8 * norm0 {
            kept.push(v / norm);
        }
    }
    if kept.is_empty() {
        return DMatrix::zeros(ni, 0);
    }
    DMatrix::from_columns(&kept)
}

/// Mass, centre of mass and inertia tensor about the centre of mass, from the rigid-body
/// mass matrix `Rᵀ M R` of rigid motions about the origin (translations, then rotations).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MassProperties {
    pub mass: f64,
    pub center_of_mass: [f64; 3],
    /// Inertia tensor about the centre of mass, body axes [kg m²].
    pub inertia: [[f64; 3]; 3],
}

impl MassProperties {
    /// From a 6×6 rigid-body mass matrix `[[m I, −m[c]×], [m[c]×, J_O]]`.
    pub fn from_rigid_mass(mrr: &DMatrix<f64>) -> MassProperties {
        let m = (mrr[(0, 0)] + mrr[(1, 1)] + mrr[(2, 2)]) / 3.0;
        // lower-left block m[c]× = [[0, −m cz, m cy], [m cz, 0, −m cx], [−m cy, m cx, 0]]
        let c = [(mrr[(5, 1)] - mrr[(4, 2)]) / (2.0 * m), (mrr[(3, 2)] - mrr[(5, 0)]) / (2.0 * m), (mrr[(4, 0)] - mrr[(3, 1)]) / (2.0 * m)];
        let mut inertia = [[0.0; 3]; 3];
        let c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        for i in 0..3 {
            for j in 0..3 {
                // parallel axis: J_C = J_O − m (|c|² δ_ij − c_i c_j)
                let delta = if i == j { 1.0 } else { 0.0 };
                inertia[i][j] = mrr[(3 + i, 3 + j)] - m * (c2 * delta - c[i] * c[j]);
            }
        }
        MassProperties { mass: m, center_of_mass: c, inertia }
    }
}

/// Mass properties of the reduced model: the rigid motions about the origin projected on the
/// mass-orthonormal modes (`p_R = Φᵀ M R`), `M_RR = p_Rᵀ p_R`. Equal to the full model's when
/// the basis contains the rigid-body modes, as Craig–Bampton's does.
pub fn reduced_mass_properties(model: &BeamModel, values: &MaterialValues, cb: &CraigBampton) -> MassProperties {
    let r = model.rigid_body_modes();
    let pr = cb.phi.transpose() * model.mass(values) * r;
    MassProperties::from_rigid_mass(&(pr.transpose() * pr))
}

/// Mass properties of the full model.
pub fn full_mass_properties(model: &BeamModel, values: &MaterialValues) -> MassProperties {
    let r = model.rigid_body_modes();
    MassProperties::from_rigid_mass(&(r.transpose() * model.mass(values) * r))
}
