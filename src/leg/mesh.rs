//! Seed 001's leg mesh: equally spaced stations knee to ankle, a tibia and a fibula beam node
//! per station, and flesh hexahedra between tie-in points on the bones and the skin.
//!
//! Each section is an O-grid around the two bones: a loop of tie-in points (on the tibia's
//! periosteal contour, away from the fibula, then on the fibula's), `layers` rings of flesh
//! nodes out to the skin along rays from the gap between the bones, and one hexahedron of
//! interosseous ligament bridging the two bones (its corners are the two tie-ins on each
//! bone that face the other). Tie-in points are rigidly attached to their bone's section
//! (seed 001), so they carry no degrees of freedom of their own.
//!
//! `MeshDensity::SEED` (11 stations, 7 tie-ins, 2 layers) gives the seed's 15 hexahedra per
//! segment (14 soft tissue + 1 ligament). The seed's 23 flesh nodes per section cannot be
//! reconstructed from its text; this grid has 21 (7 tie-ins + 14 free).

use crate::beam::BeamModel;
use crate::leg::{hex_to_tets, tetrahedron, TetArrays};
use crate::material::MaterialValues;
use crate::polygon::Polygon;
use crate::subject::Subject;
use crate::subject::{bracket, LegGeometry};

/// How fine the leg mesh is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct MeshDensity {
    /// Stations from ankle to knee (segments = stations - 1).
    pub stations: usize,
    /// Tie-in points around the two bones per section (hexahedra per ring).
    pub around: usize,
    /// Rings of flesh hexahedra between the bones and the skin.
    pub layers: usize,
}

impl MeshDensity {
    /// Seed 001: eleven sections, fifteen hexahedra per segment.
    pub const SEED: MeshDensity = MeshDensity { stations: 11, around: 7, layers: 2 };

    /// Hexahedra per segment.
    pub fn hexes_per_segment(&self) -> usize {
        self.around * self.layers + 1
    }
}

/// Bending properties of a bone section (seed 001 beams: bending in two planes only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoneSection {
    /// Stiffness-weighted centroid `[x, z]` [m].
    pub centroid: [f64; 2],
    /// ∫x² dA, ∫z² dA, ∫xz dA about the centroid, in compact-bone units (cancellous scaled by
    /// E2/E1) [m⁴].
    pub i: [f64; 3],
    /// Mass per length [kg/m].
    pub mass_per_length: f64,
}

impl BoneSection {
    fn lerp(a: &BoneSection, b: &BoneSection, t: f64) -> BoneSection {
        let l = |x: f64, y: f64| x + t * (y - x);
        BoneSection {
            centroid: [l(a.centroid[0], b.centroid[0]), l(a.centroid[1], b.centroid[1])],
            i: [l(a.i[0], b.i[0]), l(a.i[1], b.i[1]), l(a.i[2], b.i[2])],
            mass_per_length: l(a.mass_per_length, b.mass_per_length),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bone {
    Tibia = 0,
    Fibula = 1,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tissue {
    Soft,
    Ligament,
}

/// What a mesh node is attached to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeKind {
    /// Rigidly attached to `bone` at `station`, offset `arm` `[x, z]` from its centroid.
    TieIn { bone: Bone, station: usize, arm: [f64; 2] },
    /// A free flesh node (3 DOF).
    Flesh,
}

/// A flesh hexahedron: 8 nodes in the convention of [`hex_to_tets`], its tissue and split.
#[derive(Clone, Debug)]
pub struct Hex {
    pub nodes: [usize; 8],
    pub tissue: Tissue,
    pub parity: bool,
}

pub struct LegMesh {
    pub density: MeshDensity,
    /// Station heights [m], ankle to knee.
    pub y: Vec<f64>,
    pub tibia: Vec<BoneSection>,
    pub fibula: Vec<BoneSection>,
    /// Node positions `[x, y, z]` [m].
    pub nodes: Vec<[f64; 3]>,
    pub kinds: Vec<NodeKind>,
    pub hexes: Vec<Hex>,
    /// Skin node ids per station, in loop order.
    pub skin: Vec<Vec<usize>>,
    pub soft_density: f64,
    pub ligament_density: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("leg.{field}: {reason}")]
    Geometry { field: String, reason: String },
    #[error("mesh density: {0}")]
    Density(String),
    #[error("station {station} (y = {y:.4} m): {reason}")]
    Section { station: usize, y: f64, reason: String },
}

/// Tibia bending section from the beam model's analysed section (compact + E2/E1 cancellous
/// for stiffness, all three materials for mass).
fn tibia_section(model: &BeamModel, i: usize, v: &MaterialValues) -> BoneSection {
    let s = &model.sections[i];
    let w = [1.0, v.e[1] / v.e[0], 0.0];
    let (mut a, mut cx, mut cz, mut mu) = (0.0, 0.0, 0.0, 0.0);
    for (m, sec) in s.materials.iter().enumerate() {
        if let Some(sec) = sec {
            a += w[m] * sec.area;
            cx += w[m] * sec.area * sec.centroid[0];
            cz += w[m] * sec.area * sec.centroid[1];
            mu += v.rho[m] * sec.area;
        }
    }
    let c = [cx / a, cz / a];
    let mut ii = [0.0; 3];
    for (m, sec) in s.materials.iter().enumerate() {
        if let Some(sec) = sec {
            let (dx, dz) = (sec.centroid[0] - c[0], sec.centroid[1] - c[1]);
            ii[0] += w[m] * (sec.ixx + sec.area * dx * dx);
            ii[1] += w[m] * (sec.izz + sec.area * dz * dz);
            ii[2] += w[m] * (sec.ixz + sec.area * dx * dz);
        }
    }
    BoneSection { centroid: c, i: ii, mass_per_length: mu }
}

fn fibula_section(leg: &LegGeometry, i: usize, v: &MaterialValues) -> BoneSection {
    let f = &leg.stations[i].fibula;
    let outer = f.periosteal.moments();
    let inner = f.endosteal.as_ref().map(|p| p.moments()).unwrap_or_default();
    let bone = outer.minus(&inner);
    let (ixx, izz, ixz) = bone.central();
    let c = bone.centroid();
    BoneSection {
        centroid: [f.centre[0] + c[0], f.centre[1] + c[1]],
        i: [ixx, izz, ixz],
        mass_per_length: v.rho[0] * bone.a + v.rho[2] * inner.a,
    }
}

/// Where the ray from `origin` at angle `t` (from +x toward +z) leaves `poly`, intersected in
/// the frame of the origin.
fn exit_point(poly: &Polygon, origin: [f64; 2], t: f64) -> Option<[f64; 2]> {
    let d = [t.cos(), t.sin()];
    let local = poly.transformed([1.0, 1.0], [-origin[0], -origin[1]]);
    local.ray_exit([0.0, 0.0], d).map(|s| [origin[0] + s * d[0], origin[1] + s * d[1]])
}

fn lerp2(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

impl LegMesh {
    pub fn build(subject: &Subject, model: &BeamModel, leg: &LegGeometry, density: MeshDensity) -> Result<LegMesh, MeshError> {
        let MeshDensity { stations: ns, around: m, layers: r } = density;
        if ns < 2 || m < 6 || r < 1 {
            return Err(MeshError::Density(format!("need stations >= 2, around >= 6, layers >= 1, found {ns}, {m}, {r}")));
        }
        let sy: Vec<f64> = subject.stations.iter().map(|s| s.y).collect();
        let (y0, y1) = (sy[0], sy[sy.len() - 1]);
        leg.validate(y0, y1).map_err(|(f, reason)| MeshError::Geometry { field: f.trim_start_matches("leg.").into(), reason })?;
        let periosteal: Vec<&Polygon> = subject
            .stations
            .iter()
            .enumerate()
            .map(|(i, s)| {
                s.contours.as_ref().map(|c| &c.periosteal).or(s.properties.as_ref().and_then(|p| p.periosteal.as_ref())).ok_or(
                    MeshError::Geometry {
                        field: format!("(stations[{i}])"),
                        reason: "the leg needs the tibia's periosteal contour at every station".into(),
                    },
                )
            })
            .collect::<Result<_, _>>()?;
        let v = subject.materials.values();
        let tib: Vec<BoneSection> = (0..sy.len()).map(|i| tibia_section(model, i, &v)).collect();
        let fib: Vec<BoneSection> = (0..leg.stations.len()).map(|i| fibula_section(leg, i, &v)).collect();
        let ly: Vec<f64> = leg.stations.iter().map(|s| s.y).collect();
        let n_t = ((4 * m) as f64 / 7.0).round() as usize;
        let n_f = m - n_t;
        let per = m * (r + 1);
        let mut mesh = LegMesh {
            density,
            y: (0..ns).map(|j| y0 + (y1 - y0) * j as f64 / (ns - 1) as f64).collect(),
            tibia: vec![],
            fibula: vec![],
            nodes: vec![],
            kinds: vec![],
            hexes: vec![],
            skin: vec![],
            soft_density: leg.soft_tissue_density,
            ligament_density: leg.ligament_density,
        };
        for j in 0..ns {
            let y = mesh.y[j];
            let serr = |reason: String| MeshError::Section { station: j, y, reason };
            let (ti, tt) = bracket(&sy, y);
            let ts = BoneSection::lerp(&tib[ti], &tib[ti + 1], tt);
            let (li, lt) = bracket(&ly, y);
            let fs = BoneSection::lerp(&fib[li], &fib[li + 1], lt);
            let (la, lb) = (&leg.stations[li], &leg.stations[li + 1]);
            let fc = lerp2(la.fibula.centre, lb.fibula.centre, lt);
            let phi = (fc[1] - ts.centroid[1]).atan2(fc[0] - ts.centroid[0]);
            let tau = 2.0 * std::f64::consts::PI;
            // tie-in loop, counter-clockwise in (x, z): tibia from +α to 2π−α about the line
            // to the fibula, then the fibula from π+β to 3π−β
            let (alpha, beta) = (35f64.to_radians(), 45f64.to_radians());
            let mut loop_pts = Vec::with_capacity(m);
            for k in 0..n_t {
                let t = phi + alpha + (tau - 2.0 * alpha) * k as f64 / (n_t - 1) as f64;
                let hit = |p: &Polygon| exit_point(p, ts.centroid, t);
                let (a, b) = (hit(periosteal[ti]), hit(periosteal[ti + 1]));
                let (Some(a), Some(b)) = (a, b) else { return Err(serr("tibia contour not star-shaped about its centroid".into())) };
                loop_pts.push((lerp2(a, b, tt), Bone::Tibia));
            }
            for k in 0..n_f {
                let t = phi + std::f64::consts::PI + beta + (tau - 2.0 * beta) * k as f64 / (n_f - 1) as f64;
                let hit = |p: &Polygon| exit_point(p, [0.0, 0.0], t);
                let (a, b) = (hit(&la.fibula.periosteal), hit(&lb.fibula.periosteal));
                let (Some(a), Some(b)) = (a, b) else { return Err(serr("fibula contour not star-shaped about its centre".into())) };
                let p = lerp2(a, b, lt);
                loop_pts.push(([fc[0] + p[0], fc[1] + p[1]], Bone::Fibula));
            }
            // rays to the skin from the middle of the interosseous gap
            let gap = lerp2(loop_pts[0].0, loop_pts[n_t - 1].0, 0.5);
            let gap2 = lerp2(loop_pts[n_t].0, loop_pts[m - 1].0, 0.5);
            let origin = lerp2(gap, gap2, 0.5);
            let base = mesh.nodes.len();
            let mut ring_skin = Vec::with_capacity(m);
            for (idx, &(p, bone)) in loop_pts.iter().enumerate() {
                // outward from both the gap and the own bone's centroid: rays of neighbouring
                // tie-ins neither cross nor run through a bone; the four ligament corners go
                // square off the tibia-fibula line, so the two rays over each side of the gap
                // run parallel
                let c = if bone == Bone::Tibia { ts.centroid } else { fs.centroid };
                let unit = |q: [f64; 2]| {
                    let (dx, dz) = (p[0] - q[0], p[1] - q[1]);
                    let n = (dx * dx + dz * dz).sqrt();
                    [dx / n, dz / n]
                };
                let (u1, u2) = (unit(origin), unit(c));
                let t = if idx == 0 || idx == m - 1 {
                    phi + std::f64::consts::FRAC_PI_2
                } else if idx == n_t - 1 || idx == n_t {
                    phi - std::f64::consts::FRAC_PI_2
                } else {
                    (u1[1] + u2[1]).atan2(u1[0] + u2[0])
                };
                let (a, b) = (exit_point(&la.skin, p, t), exit_point(&lb.skin, p, t));
                let (Some(a), Some(b)) = (a, b) else {
                    return Err(serr(format!("the skin does not enclose the {bone:?} at [{:.4}, {:.4}] m", p[0], p[1])));
                };
                let s = lerp2(a, b, lt);
                if ((s[0] - p[0]).powi(2) + (s[1] - p[1]).powi(2)).sqrt() < 1e-3 {
                    return Err(serr(format!("less than 1 mm of flesh over the {bone:?} at [{:.4}, {:.4}] m", p[0], p[1])));
                }
                ring_skin.push(s);
                mesh.kinds.push(NodeKind::TieIn { bone, station: j, arm: [p[0] - c[0], p[1] - c[1]] });
                mesh.nodes.push([p[0], y, p[1]]);
            }
            for k in 1..=r {
                for i in 0..m {
                    let q = lerp2(loop_pts[i].0, ring_skin[i], k as f64 / r as f64);
                    mesh.kinds.push(NodeKind::Flesh);
                    mesh.nodes.push([q[0], y, q[1]]);
                }
            }
            mesh.skin.push((0..m).map(|i| base + r * m + i).collect());
            mesh.tibia.push(ts);
            mesh.fibula.push(fs);
        }
        // hexahedra: ring quads (inner i, i+1, outer i+1, i) and the ligament (tibia's two
        // tie-ins facing the fibula and the fibula's two facing the tibia)
        for j in 0..ns - 1 {
            let id = |jj: usize, k: usize, i: usize| jj * per + k * m + i;
            let mut quads: Vec<([usize; 4], Tissue, bool)> = vec![];
            for k in 0..r {
                for i in 0..m {
                    let i1 = (i + 1) % m;
                    quads.push(([id(0, k, i), id(0, k, i1), id(0, k + 1, i1), id(0, k + 1, i)], Tissue::Soft, (i + k + j) % 2 == 1));
                }
            }
            quads.push(([id(0, 0, 0), id(0, 0, n_t - 1), id(0, 0, n_t), id(0, 0, m - 1)], Tissue::Ligament, j % 2 == 1));
            for (q, tissue, parity) in quads {
                let bottom = q.map(|n| n + j * per);
                let xz = |n: usize| [mesh.nodes[n][0], mesh.nodes[n][2]];
                let area: f64 = (0..4)
                    .map(|a| {
                        let (p, s) = (xz(bottom[a]), xz(bottom[(a + 1) % 4]));
                        p[0] * s[1] - s[0] * p[1]
                    })
                    .sum();
                // the hex convention wants the bottom face counter-clockwise seen from +y,
                // i.e. clockwise in (x, z)
                let b = if area > 0.0 { [bottom[0], bottom[3], bottom[2], bottom[1]] } else { bottom };
                let t = b.map(|n| n + per);
                mesh.hexes.push(Hex { nodes: [b[0], b[1], b[2], b[3], t[0], t[1], t[2], t[3]], tissue, parity });
            }
        }
        for (h, hex) in mesh.hexes.iter().enumerate() {
            let (seg, q) = (h / density.hexes_per_segment(), h % density.hexes_per_segment());
            mesh.hex_tets(hex).map_err(|e| MeshError::Section {
                station: seg,
                y: mesh.y[seg],
                reason: if q < m * r { format!("{e} (ring {}, hexahedron {} of {m} around)", q / m, q % m) } else { e },
            })?;
        }
        Ok(mesh)
    }

    /// The five tetrahedra of a hexahedron, with their global node ids.
    pub fn hex_tets(&self, hex: &Hex) -> Result<Vec<([usize; 4], TetArrays)>, String> {
        hex_to_tets(hex.parity)
            .iter()
            .map(|t| {
                let ids = t.map(|a| hex.nodes[a]);
                let arr = tetrahedron(ids.map(|n| self.nodes[n])).map_err(|e| format!("{:?} hexahedron: {e}", hex.tissue))?;
                Ok((ids, arr))
            })
            .collect()
    }

    /// The mesh station nearest to height `y`.
    pub fn nearest_station(&self, y: f64) -> usize {
        (0..self.y.len()).min_by(|&a, &b| (self.y[a] - y).abs().total_cmp(&(self.y[b] - y).abs())).unwrap_or(0)
    }

    /// Free flesh nodes per station.
    pub fn flesh_nodes_per_station(&self) -> usize {
        self.density.around * self.density.layers
    }

    /// Flesh volume and mass [m³, kg] by tissue.
    pub fn tissue_mass(&self) -> [(f64, f64); 2] {
        let mut out = [(0.0, 0.0); 2];
        for h in &self.hexes {
            let v: f64 = self.hex_tets(h).map(|t| t.iter().map(|(_, a)| a.volume).sum()).unwrap_or(0.0);
            let (k, rho) = match h.tissue {
                Tissue::Soft => (0, self.soft_density),
                Tissue::Ligament => (1, self.ligament_density),
            };
            out[k].0 += v;
            out[k].1 += v * rho;
        }
        out
    }
}
