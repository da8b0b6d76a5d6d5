//! Lofting mesher: a tetrahedral tibia from the subject's section contours, so every subject
//! with contours has a solid twin of its beam.
//!
//! Each station's periosteal contour is resampled at `sectors` points equally spaced in arc
//! length, starting on the anterior (+x) ray from the section centroid; the endosteal contour
//! is sampled on the rays through those points, so nodes line up radially. Between the two,
//! `cortex_layers` rings; inside the endosteal contour, `interior_layers` rings scaled toward
//! the centroid and a centre node (an O-grid). Rings of consecutive stations (and of
//! `axial_divisions` planes interpolated between them) are joined: every quadrilateral cell
//! of a section becomes a hexahedron, split into two prisms along the same diagonal in both
//! planes, every prism into three tets by the lowest-global-index rule (Dompierre et al. 1999),
//! so neighbouring cells always split their shared faces the same way (conforming).
//!
//! Interior cells are cancellous bone, or marrow where the subject's marrow contour covers
//! them (judged per cell along its sector's ray, layer by layer from the centre, so the bone
//! that remains is always connected outward to the cortex). Marrow has mass and no stiffness
//! (seed 000); its cells are not meshed. Their mass is kept per slab as a rigid body carried
//! by the nodes that border it ([`MarrowSlab`]), which is the beam's kinematics for marrow
//! (plane sections move rigidly) without adding stiffness.

use crate::polygon::Polygon;
use crate::solid::TetMesh;
use crate::subject::Subject;

/// Mesh density.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoftOptions {
    /// Nodes around each ring.
    pub sectors: usize,
    /// Element layers through the cortex.
    pub cortex_layers: usize,
    /// Element layers from the centre to the endosteal contour (the centre fan included).
    pub interior_layers: usize,
    /// Element slabs between two stations.
    pub axial_divisions: usize,
}

impl LoftOptions {
    /// The three meshes of the convergence study: 0 coarse (CI), 1 medium, 2 fine.
    pub fn level(level: usize) -> LoftOptions {
        match level {
            0 => LoftOptions { sectors: 12, cortex_layers: 1, interior_layers: 2, axial_divisions: 1 },
            1 => LoftOptions { sectors: 24, cortex_layers: 2, interior_layers: 3, axial_divisions: 2 },
            _ => LoftOptions { sectors: 36, cortex_layers: 3, interior_layers: 4, axial_divisions: 3 },
        }
    }
}

impl Default for LoftOptions {
    fn default() -> Self {
        LoftOptions::level(1)
    }
}

/// Element set names the lofting mesher writes.
pub const CORTICAL: &str = "cortical";
pub const CANCELLOUS: &str = "cancellous";
/// Node set names of the two end faces.
pub const KNEE: &str = "knee";
pub const ANKLE: &str = "ankle";

/// Unmeshed marrow between two node planes, as a rigid body carried by `nodes`.
#[derive(Clone, Debug, PartialEq)]
pub struct MarrowSlab {
    /// Mesh nodes bordering the marrow of this slab.
    pub nodes: Vec<usize>,
    /// Marrow volume [m³].
    pub volume: f64,
    /// ∫ x dV [m⁴] (first moment about the origin).
    pub first_moment: [f64; 3],
    /// ∫ x xᵀ dV [m⁵] (about the origin).
    pub second_moment: [[f64; 3]; 3],
}

/// A lofted solid tibia.
#[derive(Clone, Debug)]
pub struct LoftedMesh {
    /// Element sets `cortical`, `cancellous`; node sets `knee`, `ankle` (the end faces).
    pub mesh: TetMesh,
    /// Unit long axis of each tet (the axis between its two stations' centroids).
    pub axis: Vec<[f64; 3]>,
    pub marrow: Vec<MarrowSlab>,
    pub options: LoftOptions,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LoftError {
    #[error("{field}: {reason}")]
    Field { field: String, reason: String },
}

fn field_err(field: impl Into<String>, reason: impl Into<String>) -> LoftError {
    LoftError::Field { field: field.into(), reason: reason.into() }
}

/// `n` points equally spaced in arc length around a counter-clockwise polygon, starting where
/// the +x ray from `c` leaves it.
fn resample(poly: &Polygon, c: [f64; 2], n: usize) -> Option<Vec<[f64; 2]>> {
    let p = poly.counter_clockwise();
    let s0 = p.ray_exit(c, [1.0, 0.0])?;
    let start = [c[0] + s0, c[1]];
    let m = p.len();
    // the edge holding the start point
    let (e0, _) = p.nearest_edge(start);
    let mut pts = vec![start];
    for k in 1..=m {
        pts.push(p.0[(e0 + k) % m]);
    }
    pts.push(start);
    let mut cum = vec![0.0];
    for w in pts.windows(2) {
        let l = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        cum.push(cum.last().unwrap() + l);
    }
    let total = *cum.last().unwrap();
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for i in 0..n {
        let s = total * i as f64 / n as f64;
        while cum[j + 1] < s {
            j += 1;
        }
        let seg = cum[j + 1] - cum[j];
        let t = if seg > 0.0 { (s - cum[j]) / seg } else { 0.0 };
        out.push([pts[j][0] + t * (pts[j + 1][0] - pts[j][0]), pts[j][1] + t * (pts[j + 1][1] - pts[j][1])]);
    }
    Some(out)
}

/// Rings of one station, from the centre outward: `rings[level][sector]`, level 0 the centre.
struct StationRings {
    y: f64,
    centre: [f64; 2],
    rings: Vec<Vec<[f64; 2]>>,
    /// Marrow extent along each sector's mid ray as a fraction of the endosteal distance.
    marrow: Vec<f64>,
    has_endosteal: bool,
}

fn station_rings(subject: &Subject, i: usize, o: &LoftOptions) -> Result<StationRings, LoftError> {
    let st = &subject.stations[i];
    let f = format!("stations[{i}]");
    let c = st
        .contours
        .as_ref()
        .ok_or_else(|| field_err(format!("{f}.contours"), "the solid mesher needs section contours at every station"))?;
    let centre = c.periosteal.moments().centroid();
    let n = o.sectors;
    let peri = resample(&c.periosteal, centre, n)
        .ok_or_else(|| field_err(format!("{f}.contours.periosteal"), "no ray from the centroid leaves the contour"))?;
    let ray = |poly: &Polygon, q: [f64; 2], name: &str| -> Result<f64, LoftError> {
        let d = [q[0] - centre[0], q[1] - centre[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let s = poly
            .ray_exit(centre, [d[0] / len, d[1] / len])
            .ok_or_else(|| field_err(format!("{f}.contours.{name}"), "the contour is not star-shaped about the section centroid"))?;
        Ok(s / len)
    };
    // Endosteal: along the periosteal samples' rays; a solid section gets a virtual one at 60 %.
    let endo_frac: Vec<f64> = match &c.endosteal {
        Some(e) => peri.iter().map(|&q| ray(e, q, "endosteal")).collect::<Result<_, _>>()?,
        None => vec![0.6; n],
    };
    for (k, fr) in endo_frac.iter().enumerate() {
        if !(*fr > 0.0 && *fr < 1.0) {
            return Err(field_err(format!("{f}.contours.endosteal"), format!("must lie inside the periosteal contour along sector {k}")));
        }
    }
    let at = |k: usize, frac: f64| [centre[0] + frac * (peri[k][0] - centre[0]), centre[1] + frac * (peri[k][1] - centre[1])];
    let mut rings = vec![vec![centre]];
    let ni = o.interior_layers.max(1);
    for l in 1..=ni {
        rings.push((0..n).map(|k| at(k, endo_frac[k] * l as f64 / ni as f64)).collect());
    }
    let nc = o.cortex_layers.max(1);
    for l in 1..=nc {
        let t = l as f64 / nc as f64;
        rings.push((0..n).map(|k| at(k, endo_frac[k] + t * (1.0 - endo_frac[k]))).collect());
    }
    // marrow extent along each sector's mid ray
    let marrow: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (rings[ni][k], rings[ni][(k + 1) % n]);
            let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            match (&c.endosteal, &c.marrow) {
                (Some(e), Some(m)) if m == e => Ok(1.0),
                (Some(e), Some(m)) => Ok(ray(m, mid, "marrow")? / ray(e, mid, "endosteal")?),
                _ => Ok(0.0),
            }
        })
        .collect::<Result<_, LoftError>>()?;
    Ok(StationRings { y: st.y, centre, rings, marrow, has_endosteal: c.endosteal.is_some() })
}

/// The three tets of a prism `v[0..3]` (bottom) / `v[3..6]` (top, `v[i+3]` above `v[i]`),
/// splitting each quadrilateral face along the diagonal through its lowest-index vertex.
pub fn prism_to_tets(v: [usize; 6]) -> [[usize; 4]; 3] {
    const ROT: [[usize; 6]; 6] =
        [[0, 1, 2, 3, 4, 5], [1, 2, 0, 4, 5, 3], [2, 0, 1, 5, 3, 4], [3, 5, 4, 0, 2, 1], [4, 3, 5, 1, 0, 2], [5, 4, 3, 2, 1, 0]];
    let imin = (0..6).min_by_key(|&i| v[i]).unwrap();
    let w = ROT[imin].map(|i| v[i]);
    if w[1].min(w[5]) < w[2].min(w[4]) {
        [[w[0], w[1], w[2], w[5]], [w[0], w[1], w[5], w[4]], [w[0], w[4], w[5], w[3]]]
    } else {
        [[w[0], w[1], w[2], w[4]], [w[0], w[4], w[2], w[5]], [w[0], w[4], w[5], w[3]]]
    }
}

/// ∫ x dV and ∫ x xᵀ dV of a tet (about the origin).
fn tet_moments(p: &[[f64; 3]; 4]) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let v = crate::solid::vol6(p).abs() / 6.0;
    let mut s = [0.0; 3];
    for q in p {
        for a in 0..3 {
            s[a] += q[a];
        }
    }
    let first = s.map(|x| v * x / 4.0);
    let mut second = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            let sum_pp: f64 = p.iter().map(|q| q[a] * q[b]).sum();
            second[a][b] = v / 20.0 * (sum_pp + s[a] * s[b]);
        }
    }
    (v, first, second)
}

/// Lofts a solid mesh from the subject's contours.
pub fn loft(subject: &Subject, o: &LoftOptions) -> Result<LoftedMesh, LoftError> {
    if o.sectors < 6 || o.cortex_layers == 0 || o.interior_layers == 0 || o.axial_divisions == 0 {
        return Err(field_err("mesh", format!("need sectors >= 6 and at least one layer and division, found {o:?}")));
    }
    let stations: Vec<StationRings> = (0..subject.stations.len()).map(|i| station_rings(subject, i, o)).collect::<Result<_, _>>()?;
    let n = o.sectors;
    let ni = o.interior_layers;
    let levels = ni + o.cortex_layers + 1; // centre + rings
    let per_plane = 1 + (levels - 1) * n;
    let node_in_plane = |level: usize, k: usize| if level == 0 { 0 } else { 1 + (level - 1) * n + (k % n) };
    // node planes: stations and interpolated planes
    struct Plane {
        pts: Vec<[f64; 3]>,
        marrow: Vec<f64>,
        has_endosteal: bool,
        axis: [f64; 3],
    }
    let mut planes: Vec<Plane> = Vec::new();
    let ns = stations.len();
    for s in 0..ns - 1 {
        let (a, b) = (&stations[s], &stations[s + 1]);
        let axis = {
            let d = [b.centre[0] - a.centre[0], b.y - a.y, b.centre[1] - a.centre[1]];
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            d.map(|x| x / l)
        };
        let last = if s == ns - 2 { o.axial_divisions } else { o.axial_divisions - 1 };
        for d in 0..=last {
            let t = d as f64 / o.axial_divisions as f64;
            let mut pts = Vec::with_capacity(per_plane);
            for level in 0..levels {
                let cnt = if level == 0 { 1 } else { n };
                for k in 0..cnt {
                    let (pa, pb) = (a.rings[level][k], b.rings[level][k]);
                    pts.push([pa[0] + t * (pb[0] - pa[0]), a.y + t * (b.y - a.y), pa[1] + t * (pb[1] - pa[1])]);
                }
            }
            let marrow = (0..n).map(|k| a.marrow[k] + t * (b.marrow[k] - a.marrow[k])).collect();
            let has_endosteal = if t < 0.5 { a.has_endosteal } else { b.has_endosteal };
            planes.push(Plane { pts, marrow, has_endosteal, axis });
        }
    }
    // axis of slab p = axis of its station interval
    let slab_axis: Vec<[f64; 3]> = (0..planes.len() - 1).map(|p| planes[p].axis).collect();
    // 2D cells of a section: (triangle vertices as (level, sector)), interior layer or None (cortex)
    // (triangle as (level, sector) pairs, interior layer or None for the cortex, sector)
    type Cell = ([(usize, usize); 3], Option<usize>, usize);
    let mut cells: Vec<Cell> = Vec::new();
    for k in 0..n {
        cells.push(([(0, 0), (1, k), (1, k + 1)], Some(0), k));
        for level in 1..levels - 1 {
            let layer = if level < ni { Some(level) } else { None };
            cells.push(([(level, k), (level, k + 1), (level + 1, k + 1)], layer, k));
            cells.push(([(level, k), (level + 1, k + 1), (level + 1, k)], layer, k));
        }
    }
    let mut nodes: Vec<[f64; 3]> = planes.iter().flat_map(|p| p.pts.iter().copied()).collect();
    let mut tets = Vec::new();
    let mut tet_set = Vec::new();
    let mut axis = Vec::new();
    let mut marrow = Vec::new();
    for p in 0..planes.len() - 1 {
        let (off0, off1) = (p * per_plane, (p + 1) * per_plane);
        let mut slab = MarrowSlab { nodes: vec![], volume: 0.0, first_moment: [0.0; 3], second_moment: [[0.0; 3]; 3] };
        let mut marrow_nodes = Vec::new();
        for (tri, layer, k) in &cells {
            let v = tri.map(|(l, s)| node_in_plane(l, s));
            let prism = [off0 + v[0], off0 + v[1], off0 + v[2], off1 + v[0], off1 + v[1], off1 + v[2]];
            let set = match layer {
                None => 0,
                Some(j) => {
                    let extent = 0.5 * (planes[p].marrow[*k] + planes[p + 1].marrow[*k]);
                    let has_endo = planes[p].has_endosteal || planes[p + 1].has_endosteal;
                    if !has_endo {
                        0
                    } else if (*j as f64 + 0.5) / ni as f64 <= extent {
                        2
                    } else {
                        1
                    }
                }
            };
            for t in prism_to_tets(prism) {
                if set == 2 {
                    let pts = t.map(|i| nodes[i]);
                    let (vol, f1, f2) = tet_moments(&pts);
                    slab.volume += vol;
                    for a in 0..3 {
                        slab.first_moment[a] += f1[a];
                        for (s, f) in slab.second_moment[a].iter_mut().zip(&f2[a]) {
                            *s += f;
                        }
                    }
                    marrow_nodes.extend(t);
                } else {
                    tets.push(t);
                    tet_set.push(set);
                    axis.push(slab_axis[p]);
                }
            }
        }
        if slab.volume > 0.0 {
            marrow_nodes.sort_unstable();
            marrow_nodes.dedup();
            slab.nodes = marrow_nodes;
            marrow.push(slab);
        }
    }
    // drop nodes no bone tet uses (inside the marrow), renumber
    let mut used = vec![false; nodes.len()];
    tets.iter().flatten().for_each(|&i| used[i] = true);
    let mut new_index = vec![usize::MAX; nodes.len()];
    let mut kept = Vec::new();
    for (i, &u) in used.iter().enumerate() {
        if u {
            new_index[i] = kept.len();
            kept.push(nodes[i]);
        }
    }
    nodes = kept;
    for t in &mut tets {
        *t = t.map(|i| new_index[i]);
    }
    for s in &mut marrow {
        s.nodes = s.nodes.iter().filter(|&&i| new_index[i] != usize::MAX).map(|&i| new_index[i]).collect();
        if s.nodes.len() < 3 {
            return Err(field_err("mesh", "a marrow region is not bordered by bone nodes; refine the mesh"));
        }
    }
    let end_face = |plane: usize| -> Vec<usize> {
        let mut v: Vec<usize> =
            (plane * per_plane..(plane + 1) * per_plane).filter(|&i| new_index[i] != usize::MAX).map(|i| new_index[i]).collect();
        v.sort_unstable();
        v
    };
    let (ankle, knee) = (end_face(0), end_face(planes.len() - 1));
    // element sets in order of first use (the `TetMesh` convention the readers follow)
    let names = [CORTICAL, CANCELLOUS];
    let mut order: Vec<usize> = Vec::new();
    for &s in &tet_set {
        if !order.contains(&s) {
            order.push(s);
        }
    }
    let element_sets: Vec<String> = order.iter().map(|&s| names[s].to_string()).collect();
    for s in &mut tet_set {
        *s = order.iter().position(|o| o == s).unwrap();
    }
    let mut mesh = TetMesh { nodes, tets, tet_set, element_sets, node_sets: vec![(KNEE.into(), knee), (ANKLE.into(), ankle)] };
    mesh.validate_and_orient().map_err(|e| field_err("mesh", e.to_string()))?;
    Ok(LoftedMesh { mesh, axis, marrow, options: *o })
}

/// Writes a mesh as Gmsh MSH 2.2 ASCII: tets with physical volume tag = element set
/// (1-based); each node set as a physical surface of the tet faces whose three nodes all
/// belong to it, which is how [`crate::solid::read_gmsh`] reads node sets back.
pub fn write_gmsh22(mesh: &TetMesh) -> String {
    use std::fmt::Write;
    let faces: Vec<Vec<[usize; 3]>> = mesh
        .node_sets
        .iter()
        .map(|(_, ids)| {
            let inside: std::collections::HashSet<usize> = ids.iter().copied().collect();
            let mut f = Vec::new();
            for t in &mesh.tets {
                for skip in 0..4 {
                    let tri: Vec<usize> = (0..4).filter(|&i| i != skip).map(|i| t[i]).collect();
                    if tri.iter().all(|v| inside.contains(v)) {
                        f.push([tri[0], tri[1], tri[2]]);
                    }
                }
            }
            f
        })
        .collect();
    let mut s = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n");
    let _ = writeln!(s, "{}", mesh.element_sets.len() + mesh.node_sets.len());
    for (i, (name, _)) in mesh.node_sets.iter().enumerate() {
        let _ = writeln!(s, "2 {} \"{name}\"", i + 1);
    }
    for (i, name) in mesh.element_sets.iter().enumerate() {
        let _ = writeln!(s, "3 {} \"{name}\"", i + 1);
    }
    s.push_str("$EndPhysicalNames\n$Nodes\n");
    let _ = writeln!(s, "{}", mesh.nodes.len());
    for (i, p) in mesh.nodes.iter().enumerate() {
        let _ = writeln!(s, "{} {:.17e} {:.17e} {:.17e}", i + 1, p[0], p[1], p[2]);
    }
    s.push_str("$EndNodes\n$Elements\n");
    let ntri: usize = faces.iter().map(|f| f.len()).sum();
    let _ = writeln!(s, "{}", ntri + mesh.tets.len());
    let mut id = 1;
    for (g, f) in faces.iter().enumerate() {
        for t in f {
            let _ = writeln!(s, "{id} 2 2 {} {} {} {} {}", g + 1, g + 1, t[0] + 1, t[1] + 1, t[2] + 1);
            id += 1;
        }
    }
    for (t, &set) in mesh.tets.iter().zip(&mesh.tet_set) {
        let _ = writeln!(s, "{id} 4 2 {} {} {} {} {} {}", set + 1, set + 1, t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1);
        id += 1;
    }
    s.push_str("$EndElements\n");
    s
}
