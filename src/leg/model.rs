//! The assembled viscoelastic leg of seed 001 and its unreduced frequency response
//!
//! ```text
//! (−ω² M + sY^c(s) K_v + sY1^d K_v1^d + sY1^h K_v1^h + sY2^d K_v2^d + sY2^h K_v2^h + K_s(s)) U = F
//! ```
//!
//! with s = jω (seed eq. 1, 4, 5): the geometric arrays are formed once at unit moduli, so a
//! run is a set of eight scalar coefficients per frequency. Bones are the seed's 8-DOF bending
//! beams ([`bending_element`]), node DOFs `[u_x, u_x', u_z, u_z']`. Flesh tie-in points follow their bone
//! section rigidly: `u = (u_x, −a_x u_x' − a_z u_z', u_z)` for an arm `(a_x, a_z)` (plane
//! sections stay plane and normal); the hexahedra are split into five constant-strain
//! tetrahedra with deviatoric and hydrostatic arrays per tissue.
//!
//! DOFs are numbered station by station (tibia, fibula, free flesh nodes), so every array is
//! banded with about two stations' DOF of half bandwidth; the unreduced solve is a banded
//! complex-symmetric factorisation per frequency ([`crate::linalg`]).

use nalgebra::{Complex, DVector};

use crate::leg::{bending_element, curvatures, Bone, LegMesh, NodeKind, Tissue};
use crate::linalg::SymBand;
use crate::viscoelastic::{ElasticSupports, EndConditions, LegRun};
use crate::viscoelastic::{Frf, SensorMount};

type C = Complex<f64>;

/// Which bodies the model holds: seed runs 1-3 are the tibia alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parts {
    TibiaOnly,
    Leg,
}

/// Names of the geometric arrays, in [`LegArrays::all`] order.
pub const ARRAY_NAMES: [&str; 8] = ["mass", "bone", "soft_dev", "soft_hyd", "ligament_dev", "ligament_hyd", "support_trans", "support_rot"];

/// The geometric arrays on the free DOFs, each at unit modulus / stiffness.
#[derive(Clone, Debug)]
pub struct LegArrays {
    pub mass: SymBand<f64>,
    /// Both bones at E = 1 (the law's `sY^c` multiplies it).
    pub bone: SymBand<f64>,
    pub soft_dev: SymBand<f64>,
    pub soft_hyd: SymBand<f64>,
    pub ligament_dev: SymBand<f64>,
    pub ligament_hyd: SymBand<f64>,
    /// Unit springs on the end translations and rotations of both bones.
    pub support_trans: SymBand<f64>,
    pub support_rot: SymBand<f64>,
}

impl LegArrays {
    pub fn all(&self) -> [&SymBand<f64>; 8] {
        [
            &self.mass,
            &self.bone,
            &self.soft_dev,
            &self.soft_hyd,
            &self.ligament_dev,
            &self.ligament_hyd,
            &self.support_trans,
            &self.support_rot,
        ]
    }
}

/// The coefficient of each array at `s` (mass: s²).
pub fn coefficients(run: &LegRun, s: C) -> [C; 8] {
    let zero = C::new(0.0, 0.0);
    let (fd, fh) = dev_hyd(run.flesh, s);
    let (ld, lh) = dev_hyd(run.ligament, s);
    let (st, sr) = match run.ends {
        EndConditions::Pinned => (zero, zero),
        EndConditions::Elastic(e) => (e.translational + s * e.translational_damping, e.rotational + s * e.rotational_damping),
    };
    [s * s, run.bone.beam_modulus(s), fd, fh, ld, lh, st, sr]
}

fn dev_hyd(law: Option<crate::viscoelastic::ThreeParameterSolid>, s: C) -> (C, C) {
    match law {
        Some(l) => (l.deviatoric(s), C::new(l.hydrostatic(), 0.0)),
        None => (C::new(0.0, 0.0), C::new(0.0, 0.0)),
    }
}

/// Adds both bones' bending stiffness (at E = 1) and mass of elements `elements` (element j
/// joins stations j and j + 1) into `k` and `m`, station-numbered with `per` DOFs a station.
fn assemble_bones(mesh: &LegMesh, per: usize, bones: usize, elements: std::ops::Range<usize>, k: &mut SymBand<f64>, m: &mut SymBand<f64>) {
    for bone in [Bone::Tibia, Bone::Fibula].into_iter().take(bones) {
        let sec = if bone == Bone::Tibia { &mesh.tibia } else { &mesh.fibula };
        for j in elements.clone() {
            let (ke, me) =
                bending_element(mesh.y[j + 1] - mesh.y[j], sec[j].i, sec[j + 1].i, sec[j].mass_per_length, sec[j + 1].mass_per_length);
            let base = |node: usize| node * per + 4 * bone as usize;
            let d = |r: usize| if r < 4 { base(j) + r } else { base(j + 1) + r - 4 };
            for r in 0..8 {
                for c in 0..=r {
                    k.add(d(r), d(c), ke[r][c]);
                    m.add(d(r), d(c), me[r][c]);
                }
            }
        }
    }
}

/// The assembled leg (or tibia alone) on its end conditions.
pub struct LegModel {
    pub mesh: LegMesh,
    pub parts: Parts,
    pub pinned: bool,
    /// DOFs per station before supports: 4 per bone + 3 per free flesh node.
    pub per_station: usize,
    /// Kept DOFs (indices into the station numbering).
    pub free: Vec<usize>,
    /// Whether each kept DOF is a bone DOF (else flesh).
    pub is_bone: Vec<bool>,
    pub arrays: LegArrays,
}

#[derive(Debug, thiserror::Error)]
pub enum LegError {
    #[error("{0}")]
    Mesh(String),
    #[error("{0}")]
    Law(String),
    #[error("the unreduced solve at {f_hz} Hz lost accuracy (relative residual {residual:e})")]
    Inaccurate { f_hz: f64, residual: f64 },
    #[error("the reduced dynamic stiffness is singular at {0} Hz")]
    Singular(f64),
    #[error(transparent)]
    Eigen(#[from] crate::linalg::EigenError),
}

impl LegModel {
    /// Assembles the arrays once. `pinned` holds both bones' end translations (else the ends
    /// are free and the support arrays carry the springs).
    pub fn build(mesh: LegMesh, parts: Parts, pinned: bool) -> Result<LegModel, LegError> {
        let ns = mesh.y.len();
        let m_fl = if parts == Parts::Leg { mesh.flesh_nodes_per_station() } else { 0 };
        let bones = if parts == Parts::Leg { 2 } else { 1 };
        let per = 4 * bones + 3 * m_fl;
        let n = per * ns;
        let b = 2 * per - 1;
        let z = || SymBand::zeros(n, b);
        let mut a = LegArrays {
            mass: z(),
            bone: z(),
            soft_dev: z(),
            soft_hyd: z(),
            ligament_dev: z(),
            ligament_hyd: z(),
            support_trans: z(),
            support_rot: z(),
        };
        let bone_dof = |bone: Bone, j: usize| j * per + 4 * bone as usize;
        assemble_bones(&mesh, per, bones, 0..ns - 1, &mut a.bone, &mut a.mass);
        for bone in [Bone::Tibia, Bone::Fibula].into_iter().take(bones) {
            for j in [0, ns - 1] {
                let d = bone_dof(bone, j);
                a.support_trans.add(d, d, 1.0);
                a.support_trans.add(d + 2, d + 2, 1.0);
                a.support_rot.add(d + 1, d + 1, 1.0);
                a.support_rot.add(d + 3, d + 3, 1.0);
            }
        }
        if parts == Parts::Leg {
            // node maps: u_node = Σ coeff q_dof
            let per_mesh = mesh.density.around * (mesh.density.layers + 1);
            let map: Vec<Vec<(usize, [f64; 3])>> = mesh
                .kinds
                .iter()
                .enumerate()
                .map(|(id, k)| match *k {
                    NodeKind::TieIn { bone, station, arm } => {
                        let d = bone_dof(bone, station);
                        vec![(d, [1.0, 0.0, 0.0]), (d + 1, [0.0, -arm[0], 0.0]), (d + 2, [0.0, 0.0, 1.0]), (d + 3, [0.0, -arm[1], 0.0])]
                    }
                    NodeKind::Flesh => {
                        let (j, local) = (id / per_mesh, id % per_mesh - mesh.density.around);
                        let d = j * per + 8 + 3 * local;
                        vec![(d, [1.0, 0.0, 0.0]), (d + 1, [0.0, 1.0, 0.0]), (d + 2, [0.0, 0.0, 1.0])]
                    }
                })
                .collect();
            let mut tissue = [[z(), z()], [z(), z()]];
            for hex in &mesh.hexes {
                let (ti, rho) = match hex.tissue {
                    Tissue::Soft => (0, mesh.soft_density),
                    Tissue::Ligament => (1, mesh.ligament_density),
                };
                for (ids, t) in mesh.hex_tets(hex).map_err(LegError::Mesh)? {
                    for p in 0..4 {
                        for q in 0..4 {
                            for (da, ca) in &map[ids[p]] {
                                for (db, cb) in &map[ids[q]] {
                                    if da < db {
                                        continue;
                                    }
                                    let blk = |arr: &crate::solid::Mat12| {
                                        let mut s = 0.0;
                                        for r in 0..3 {
                                            for c in 0..3 {
                                                s += ca[r] * arr[(3 * p + r, 3 * q + c)] * cb[c];
                                            }
                                        }
                                        s
                                    };
                                    let (kd, kh, mm) = (blk(&t.k_dev), blk(&t.k_hyd), blk(&t.mass) * rho);
                                    tissue[ti][0].add(*da, *db, kd);
                                    tissue[ti][1].add(*da, *db, kh);
                                    a.mass.add(*da, *db, mm);
                                }
                            }
                        }
                    }
                }
            }
            let [[sd, sh], [ld, lh]] = tissue;
            (a.soft_dev, a.soft_hyd, a.ligament_dev, a.ligament_hyd) = (sd, sh, ld, lh);
        }
        let held = |d: usize| {
            let (j, r) = (d / per, d % per);
            pinned && (j == 0 || j == ns - 1) && r < 4 * bones && (r % 4 == 0 || r % 4 == 2)
        };
        let free: Vec<usize> = (0..n).filter(|&d| !held(d)).collect();
        let is_bone = free.iter().map(|&d| d % per < 4 * bones).collect();
        let sel = |x: &SymBand<f64>| x.select(&free);
        let arrays = LegArrays {
            mass: sel(&a.mass),
            bone: sel(&a.bone),
            soft_dev: sel(&a.soft_dev),
            soft_hyd: sel(&a.soft_hyd),
            ligament_dev: sel(&a.ligament_dev),
            ligament_hyd: sel(&a.ligament_hyd),
            support_trans: sel(&a.support_trans),
            support_rot: sel(&a.support_rot),
        };
        Ok(LegModel { mesh, parts, pinned, per_station: per, free, is_bone, arrays })
    }

    pub fn ndof(&self) -> usize {
        self.free.len()
    }

    fn bones(&self) -> usize {
        if self.parts == Parts::Leg {
            2
        } else {
            1
        }
    }

    fn zeros(&self) -> SymBand<f64> {
        SymBand::zeros(self.per_station * self.mesh.y.len(), 2 * self.per_station - 1)
    }

    /// Both bones' bending stiffness (E = 1) and mass of the elements `elements` alone, on
    /// the free DOFs: the bone arrays split by region (the diagnosis varies them separately).
    pub fn bone_arrays(&self, elements: std::ops::Range<usize>) -> (SymBand<f64>, SymBand<f64>) {
        let (mut k, mut m) = (self.zeros(), self.zeros());
        assemble_bones(&self.mesh, self.per_station, self.bones(), elements, &mut k, &mut m);
        (k.select(&self.free), m.select(&self.free))
    }

    /// Unit diagonal entries on both bones' end translations at `station` (0: ankle, last:
    /// knee): one end's share of `support_trans`.
    pub fn end_translations(&self, station: usize, tibia_only: bool) -> SymBand<f64> {
        let mut a = self.zeros();
        let bones = if tibia_only { 1 } else { self.bones() };
        for bone in 0..bones {
            let d = station * self.per_station + 4 * bone;
            a.add(d, d, 1.0);
            a.add(d + 2, d + 2, 1.0);
        }
        a.select(&self.free)
    }

    fn embed(&self, full: &[(usize, f64)]) -> DVector<f64> {
        let mut v = DVector::zeros(self.free.len());
        for &(d, c) in full {
            if let Ok(k) = self.free.binary_search(&d) {
                v[k] += c;
            }
        }
        v
    }

    /// Unit generalised force on DOF `k` of the tibia node of `station` (`[u_x, u_x', u_z,
    /// u_z']`): a transverse force for k = 0, 2, the moment conjugate to a slope for k = 1, 3.
    pub fn tibia_node_dof(&self, station: usize, k: usize) -> DVector<f64> {
        self.embed(&[(station * self.per_station + k, 1.0)])
    }

    /// Unit transverse force (or reading) at the tibia node of `station` along `[d_x, d_z]`.
    pub fn tibia_point(&self, station: usize, dir: [f64; 2]) -> DVector<f64> {
        let d = station * self.per_station;
        self.embed(&[(d, dir[0]), (d + 2, dir[1])])
    }

    /// Axial strain at a tibia surface point `[x, z]` (body frame) of `station`: the row `r`
    /// with `ε = r·U`, `ε = −(a_x u_x'' + a_z u_z'')` for the arm `a` from the section's
    /// centroid, the nodal curvature the mean of the two adjacent elements' end curvatures.
    pub fn tibia_axial_strain(&self, station: usize, point: [f64; 2]) -> DVector<f64> {
        let c = self.mesh.tibia[station].centroid;
        let arm = [point[0] - c[0], point[1] - c[1]];
        let ns = self.mesh.y.len();
        let mut terms: Vec<(usize, f64)> = Vec::new();
        let mut elems = vec![];
        if station > 0 {
            elems.push((station - 1, 1.0));
        }
        if station + 1 < ns {
            elems.push((station, 0.0));
        }
        let share = 1.0 / elems.len() as f64;
        for (e, xi) in elems {
            let l = self.mesh.y[e + 1] - self.mesh.y[e];
            let d2 = curvatures(l, xi);
            let (n0, n1) = (e * self.per_station, (e + 1) * self.per_station);
            for (plane, a) in [(0usize, arm[0]), (2, arm[1])] {
                let dofs = [n0 + plane, n0 + plane + 1, n1 + plane, n1 + plane + 1];
                for k in 0..4 {
                    terms.push((dofs[k], -share * a * d2[k]));
                }
            }
        }
        self.embed(&terms)
    }

    /// Reading along `[d_x, d_z]` at the skin node of `station` nearest to that direction
    /// from the tibia (a sensor strapped over flesh), and the node's id.
    pub fn skin_point(&self, station: usize, dir: [f64; 2]) -> Option<(DVector<f64>, usize)> {
        if self.parts != Parts::Leg {
            return None;
        }
        let c = self.mesh.tibia[station].centroid;
        let around = self.mesh.density.around;
        let per_mesh = around * (self.mesh.density.layers + 1);
        let best = self.mesh.skin[station].iter().copied().max_by(|&a, &b| {
            let score = |n: usize| {
                let p = self.mesh.nodes[n];
                let (dx, dz) = (p[0] - c[0], p[2] - c[1]);
                (dx * dir[0] + dz * dir[1]) / (dx * dx + dz * dz).sqrt()
            };
            score(a).total_cmp(&score(b))
        })?;
        let local = best % per_mesh - around;
        let d = station * self.per_station + 8 + 3 * local;
        Some((self.embed(&[(d, dir[0]), (d + 2, dir[1])]), best))
    }

    /// Unreduced accelerance `−ω² sᵀU` for a unit force along `drive`, banded complex
    /// solve per frequency (every solve's residual checked), optionally read through a
    /// mounted sensor.
    pub fn full_frf(
        &self,
        run: &LegRun,
        drive: &DVector<f64>,
        sensor: &DVector<f64>,
        mount: Option<&SensorMount>,
        f_hz: &[f64],
    ) -> Result<Frf, LegError> {
        let f: Vec<C> = drive.iter().map(|&v| C::new(v, 0.0)).collect();
        let c: Vec<C> = sensor.iter().map(|&v| C::new(v, 0.0)).collect();
        let arrays = self.arrays.all();
        let mut out = Vec::with_capacity(f_hz.len());
        for &fr in f_hz {
            let w = 2.0 * std::f64::consts::PI * fr;
            let coef = coefficients(run, C::new(0.0, w));
            let parts: Vec<(C, &SymBand<f64>)> = coef.iter().copied().zip(arrays.iter().copied()).collect();
            let d = SymBand::combine(&parts);
            let fac = d.factor();
            let u = fac.solve(&f);
            let res = d.residual(&u, &f);
            if !(res < 1e-8) {
                return Err(LegError::Inaccurate { f_hz: fr, residual: res });
            }
            let dot = |a: &[C], b: &[C]| a.iter().zip(b).map(|(x, y)| x * y).sum::<C>();
            let y = match mount {
                None => dot(&c, &u),
                Some(m) => {
                    let v = fac.solve(&c);
                    mounted(m, w, dot(&c, &u), dot(&c, &v))
                }
            };
            out.push(-(w * w) * y);
        }
        Ok(Frf::from_complex(f_hz, out))
    }

    /// Total mass [kg] (rigid translation along x through the mass array).
    pub fn total_mass(&self) -> f64 {
        // a unit translation: u_x = 1 on bone nodes and flesh x DOFs (held DOFs excluded)
        let per = self.per_station;
        let bones = self.bones();
        let mut full = vec![0.0; self.per_station * self.mesh.y.len()];
        for (d, v) in full.iter_mut().enumerate() {
            let r = d % per;
            *v = if r < 4 * bones {
                if r.is_multiple_of(4) {
                    1.0
                } else {
                    0.0
                }
            } else if (r - 4 * bones).is_multiple_of(3) {
                1.0
            } else {
                0.0
            };
        }
        let x: Vec<f64> = self.free.iter().map(|&d| full[d]).collect();
        let y = self.arrays.mass.mul_vec(&x);
        x.iter().zip(&y).map(|(a, b)| a * b).sum()
    }
}

/// The displacement a mounted sensor reads, from the bare structure's `cᵀD⁻¹F` and
/// `cᵀD⁻¹c`: the sensor (mass m on a contact k + jωc) adds the dynamic stiffness
/// `g = −ω²m k̃/(k̃ − ω²m)` at its point (a rank-one update of D) and reads
/// `T cᵀu` with `T = k̃/(k̃ − ω²m)`.
pub(crate) fn mounted(m: &SensorMount, w: f64, cu: C, cv: C) -> C {
    let k = C::new(m.stiffness, w * m.damping);
    let t = k / (k - w * w * m.mass);
    let g = -(w * w) * m.mass * k / (k - w * w * m.mass);
    let u = cu - cv * g * cu / (1.0 + g * cv);
    t * u
}

/// Elastic supports of a run, if any.
pub fn supports_of(run: &LegRun) -> Option<ElasticSupports> {
    match run.ends {
        EndConditions::Pinned => None,
        EndConditions::Elastic(e) => Some(e),
    }
}
