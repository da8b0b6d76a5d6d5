//! The reduced leg in the time domain through internal variables (seed 001's law, exactly):
//! every relaxing part `(B1 − B2) s/(s + B3)` of a deviatoric modulus (and the bone's
//! `(E_u − E_r) s/(s + β)`) is a spring in series with a dashpot, whose internal displacement
//! `z_g` obeys `ż_g = β_g (p − z_g)`, so that
//!
//! ```text
//! M p̈ = −K_el p − C_s ṗ − Σ_g Δ_g K_g (p − z_g) + Γᵀ B u,
//! K_el = E_r K_b + B2₁ K₁ᵈ + B4₁ K₁ʰ + B2₂ K₂ᵈ + B4₂ K₂ʰ + k_t K_st + k_r K_sr
//! ```
//!
//! and the transfer function equals `D_r(jω)⁻¹` term for term. The state `[p, ṗ, z_bone,
//! z_flesh, z_ligament]` is stepped exactly by [`crate::runtime`], like the tibia model.

use nalgebra::{DMatrix, DVector};

use crate::leg::LegError;
use crate::leg::ReducedLeg;
use crate::runtime::Lti;
use crate::viscoelastic::{EndConditions, LegRun};

pub struct LegStateSpace {
    pub lti: Lti,
    /// Acceleration outputs `y = C x + D u` (one row per sensor).
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// Reduced coordinates.
    pub r: usize,
}

impl LegStateSpace {
    /// `inputs`: force patterns (columns of B on the free DOFs); `sensors`: reading patterns.
    pub fn new(red: &ReducedLeg, run: &LegRun, inputs: &[DVector<f64>], sensors: &[DVector<f64>]) -> Result<LegStateSpace, LegError> {
        let gb = DMatrix::from_columns(&inputs.iter().map(|v| red.project(v)).collect::<Vec<_>>());
        let cs = DMatrix::from_rows(&sensors.iter().map(|v| red.project(v).transpose()).collect::<Vec<_>>());
        Self::from_reduced(&red.arrays, run, &gb, &cs)
    }

    /// From the reduced arrays (in [`crate::leg::ARRAY_NAMES`] order), the reduced
    /// input matrix `Γᵀ B` (r × inputs) and sensor rows `S Γ` (sensors × r): what an FMU
    /// rebuilds when a parameter changes, without the mesh.
    pub fn from_reduced(a: &[DMatrix<f64>], run: &LegRun, gb: &DMatrix<f64>, cs: &DMatrix<f64>) -> Result<LegStateSpace, LegError> {
        let r = a[0].nrows();
        if a.len() != 8 || a.iter().any(|x| x.shape() != (r, r)) || gb.nrows() != r || cs.ncols() != r {
            return Err(LegError::Law(format!("reduced arrays, inputs and sensors disagree on the size {r}")));
        }
        let minv = a[0].clone().try_inverse().ok_or(LegError::Law("reduced mass is singular".into()))?;
        let sls = run.bone.standard_linear_solid();
        // (array, relaxed, relaxation strength, rate) per relaxing part
        let mut relaxing: Vec<(&DMatrix<f64>, f64, f64)> = vec![(&a[1], sls.unrelaxed - sls.relaxed, sls.rate)];
        let mut k_el = &a[1] * sls.relaxed;
        for (law, dev, hyd) in [(run.flesh, 2, 3), (run.ligament, 4, 5)] {
            if let Some(l) = law {
                k_el += &a[dev] * l.b2 + &a[hyd] * l.b4;
                relaxing.push((&a[dev], l.b1 - l.b2, l.b3));
            }
        }
        let mut c_s = DMatrix::zeros(r, r);
        if let EndConditions::Elastic(e) = run.ends {
            k_el += &a[6] * e.translational + &a[7] * e.rotational;
            c_s += &a[6] * e.translational_damping + &a[7] * e.rotational_damping;
        }
        let ng = relaxing.len();
        let n = r * (2 + ng);
        let mut am = DMatrix::zeros(n, n);
        am.view_mut((0, r), (r, r)).fill_with_identity();
        let mut k_tot = k_el.clone();
        for (kg, delta, _) in &relaxing {
            k_tot += *kg * *delta;
        }
        am.view_mut((r, 0), (r, r)).copy_from(&(-(&minv * &k_tot)));
        am.view_mut((r, r), (r, r)).copy_from(&(-(&minv * &c_s)));
        for (g, (kg, delta, rate)) in relaxing.iter().enumerate() {
            let zg = r * (2 + g);
            am.view_mut((r, zg), (r, r)).copy_from(&(&minv * *kg * *delta));
            for i in 0..r {
                am[(zg + i, i)] = *rate;
                am[(zg + i, zg + i)] = -*rate;
            }
        }
        let m = gb.ncols();
        let mut bm = DMatrix::zeros(n, m);
        bm.view_mut((r, 0), (r, m)).copy_from(&(&minv * gb));
        // acceleration = the velocity rows of A and B, read through the sensors
        let c = cs * am.view((r, 0), (r, n));
        let d = cs * bm.view((r, 0), (r, m));
        Ok(LegStateSpace { lti: Lti::new(am, bm).map_err(LegError::Law)?, c, d, r })
    }
}
