//! The solid tibia reduced into the same [`ReducedModel`] file the beam produces, so the
//! FMU cannot tell them apart: knee and ankle ports tied to the end faces by spiders
//! ([`crate::solid`]), sparse Craig–Bampton on `Tᵀ K T`, `Tᵀ M T` with the 12 port DOFs as
//! boundary ([`crate::reduction`]), orthonormalised (six rigid-body modes first),
//! gauge rows from the element strain at the periosteal gauge point
//! ([`crate::solid`]), accelerometers by the holding tet's shape functions.
//!
//! The beam's inertia-relief augmentation is not applied here (`inertia_relief_vectors` must be
//! false): the modes are pure Craig–Bampton.

use nalgebra::DMatrix;

use crate::material::MaterialValues;
use crate::reduction::reduced_model::{invalid, mode_table};
use crate::reduction::{
    content_hash, input_names, GaugeModal, MeshFile, ModeSpec, PortInfo, ReducedModel, ReducedModelError, ReductionSettings, SensorModal,
    SolidSettings, REDUCED_MODEL_FORMAT, REDUCED_MODEL_VERSION,
};
use crate::reduction::{sparse_craig_bampton, ReductionReport};
use crate::reduction::{MassProperties, CUTOFF_FACTOR, RIGID_MODES};
use crate::solid::TransverselyIsotropic;
use crate::solid::{gauge_rows, joint_spiders};
use crate::solid::{loft, LoftOptions, CANCELLOUS, CORTICAL};
use crate::solid::{SolidMaterial, SolidModel, Spider, Tied};
use crate::sparse::LowRankMass;
use crate::sparse::{EigenOptions, ModeRequest};
use crate::subject::{joint_ports, Subject};

/// Reads and assembles an imported mesh with the subject's materials at `values`.
pub fn imported_model(subject: &Subject, file: &MeshFile, values: &MaterialValues) -> Result<SolidModel, ReducedModelError> {
    let f = "solid.mesh_file";
    if !(file.scale.is_finite() && file.scale > 0.0) {
        return Err(invalid(format!("{f}.scale"), format!("must be a positive number, found {}", file.scale)));
    }
    let text = crate::text_file::read_utf8(file.path.as_ref()).map_err(|e| invalid(f, format!("{}: {e}", file.path)))?;
    let lower = file.path.to_ascii_lowercase();
    let mut mesh = if lower.ends_with(".msh") {
        crate::solid::read_gmsh(&text)
    } else if lower.ends_with(".inp") {
        crate::solid::read_abaqus(&text)
    } else {
        return Err(invalid(f, format!("{}: expected a .msh (Gmsh) or .inp (Abaqus) file", file.path)));
    }
    .map_err(|e| invalid(f, format!("{}: {e}", file.path)))?;
    mesh.nodes.iter_mut().for_each(|p| *p = p.map(|c| c * file.scale));
    mesh.validate_and_orient().map_err(|e| invalid(f, format!("{}: {e}", file.path)))?;
    for set in [crate::solid::KNEE, crate::solid::ANKLE] {
        if !mesh.node_sets.iter().any(|(n, v)| n == set && !v.is_empty()) {
            return Err(invalid(f, format!("{}: needs a node set (or physical surface) named `{set}`", file.path)));
        }
    }
    // long axis per tet from the station centroids
    let centres: Vec<[f64; 3]> = subject
        .stations
        .iter()
        .map(|st| {
            let c = st.contours.as_ref().map_or([0.0, 0.0], |c| c.periosteal.moments().centroid());
            [c[0], st.y, c[1]]
        })
        .collect();
    let axis = mesh
        .tets
        .iter()
        .map(|t| {
            let y = t.iter().map(|&i| mesh.nodes[i][1]).sum::<f64>() / 4.0;
            let k = centres.windows(2).position(|w| y <= w[1][1]).unwrap_or(centres.len().saturating_sub(2));
            let (a, b) = (centres[k], centres[(k + 1).min(centres.len() - 1)]);
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if l > 0.0 {
                d.map(|x| x / l)
            } else {
                [0.0, 1.0, 0.0]
            }
        })
        .collect();
    let (cortical, cancellous) = bone_materials(subject, values);
    let mats = mesh
        .element_sets
        .iter()
        .map(|s| match s.as_str() {
            CORTICAL => Ok(cortical),
            CANCELLOUS => Ok(cancellous),
            other => Err(invalid(f, format!("{}: element set `{other}` names no material (use `cortical` or `cancellous`)", file.path))),
        })
        .collect::<Result<Vec<_>, _>>()?;
    SolidModel::assemble(mesh, axis, mats, vec![], values.rho[2]).map_err(|e| invalid(f, e.to_string()))
}

/// Cortical and cancellous bone of the solid at the material values (E1, E2, ρ1, ρ2, ρ3).
fn bone_materials(subject: &Subject, values: &MaterialValues) -> (SolidMaterial, SolidMaterial) {
    let m = &subject.materials;
    let cortical = SolidMaterial { elastic: TransverselyIsotropic::from_beam(&m.compact, values.e[0]), density: values.rho[0] };
    let cancellous = SolidMaterial { elastic: TransverselyIsotropic::from_beam(&m.cancellous, values.e[1]), density: values.rho[1] };
    (cortical, cancellous)
}

/// The solid twin of the settings (lofted or imported) with its knee and ankle spiders, and
/// the tie `u = T w` they make.
fn tied_twin(
    subject: &Subject,
    solid: &SolidSettings,
    values: &MaterialValues,
) -> Result<(SolidModel, Vec<Spider>, Tied), ReducedModelError> {
    let model = match &solid.mesh_file {
        Some(file) => imported_model(subject, file, values)?,
        None => solid_model(subject, &solid.mesh, values)?,
    };
    let spiders = joint_spiders(subject, &model, solid.coupling).map_err(|e| invalid("solid.coupling", e.to_string()))?;
    let tied = Tied::new(&model.mesh.nodes, &spiders).map_err(|e| invalid("solid.coupling", e.to_string()))?;
    Ok((model, spiders, tied))
}

/// The subject's solid twin with the material values of the settings (E1, E2, ρ1, ρ2, ρ3).
pub fn solid_model(subject: &Subject, mesh: &LoftOptions, values: &MaterialValues) -> Result<SolidModel, ReducedModelError> {
    let lofted = loft(subject, mesh).map_err(|e| invalid("solid.mesh", e.to_string()))?;
    let (cortical, cancellous) = bone_materials(subject, values);
    SolidModel::from_lofted(lofted, &[(CORTICAL, cortical), (CANCELLOUS, cancellous)], values.rho[2])
        .map_err(|e| invalid("solid", e.to_string()))
}

/// The lowest `count` free-free elastic modes of the full solid with its knee and ankle
/// spiders (what the reduction approximates; without them the end faces are freer), labelled
/// by family and order as the beam's (`FML-1`, ...).
pub fn free_free(
    subject: &Subject,
    solid: &SolidSettings,
    values: &MaterialValues,
    count: usize,
) -> Result<Vec<(String, f64)>, ReducedModelError> {
    let (model, _, tied) = tied_twin(subject, solid, values)?;
    // σ below zero: the free-free K is singular (six rigid-body modes)
    let modes = crate::solid::lowest_modes(&tied.congruence(&model.k), &tied.congruence(&model.m), count + RIGID_MODES, -1e4, 1e-9)
        .map_err(|e| invalid("solid", e.to_string()))?;
    let mut order = std::collections::HashMap::new();
    Ok((RIGID_MODES..modes.omega2.len())
        .map(|j| {
            let w: Vec<f64> = modes.vectors.column(j).iter().copied().collect();
            let shape = tied.expand(&w);
            let family = crate::solid::family_of(&model, &shape).name();
            let k = order.entry(family).or_insert(0);
            *k += 1;
            (format!("{family}-{k}"), modes.omega2[j].max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
        })
        .collect())
}

/// Mass terms `Gᵀ G` on the mesh's DOFs carried to the tied unknowns (u = T w): `G T`.
pub fn tied_terms(terms: &[LowRankMass], tied: &Tied) -> Vec<LowRankMass> {
    terms
        .iter()
        .map(|t| {
            let mut cols: std::collections::BTreeMap<usize, Vec<f64>> = Default::default();
            for (a, &d) in t.dofs.iter().enumerate() {
                for &(c, v) in &tied.rows[d] {
                    let col = cols.entry(c).or_insert_with(|| vec![0.0; t.g.nrows()]);
                    for (r, x) in col.iter_mut().enumerate() {
                        *x += v * t.g[(r, a)];
                    }
                }
            }
            let dofs: Vec<usize> = cols.keys().copied().collect();
            let g = DMatrix::from_fn(t.g.nrows(), dofs.len(), |r, c| cols[&dofs[c]][r]);
            LowRankMass { dofs, g }
        })
        .collect()
}

/// Reduces the solid twin of a subject (the damping ratio already checked), with a progress
/// bar on stderr if asked; returns the reduction's time and memory too.
pub(super) fn reduce_solid(
    subject: &Subject,
    settings: &ReductionSettings,
    solid: &SolidSettings,
    progress: bool,
) -> Result<(ReducedModel, ReductionReport), ReducedModelError> {
    if settings.inertia_relief_vectors {
        return Err(invalid("inertia_relief_vectors", "not available for the solid model; set it to false"));
    }
    if !settings.muscles.is_empty() {
        // the solid's surface spread (RBE3) of a point load is not built: joint loads only
        return Err(invalid("muscles", "muscle ports are available on the beam only; reduce the solid without them"));
    }
    let values = MaterialValues::from_vec(settings.materials);
    let (model, spiders, tied) = tied_twin(subject, solid, &values)?;
    let (kw, mw) = (tied.congruence(&model.k), tied.congruence(&model.m));
    let nb = tied.n_boundary;
    let request = match settings.modes {
        ModeSpec::Count(n) => ModeRequest::Count(n),
        ModeSpec::CutoffHz(f) => ModeRequest::BelowOmega2((2.0 * std::f64::consts::PI * CUTOFF_FACTOR * f).powi(2)),
    };
    // METIS ordering (the default): on the tibia it fills 37 % less than AMD or the axial
    // dissection; the marrow slabs apart, so the Sturm check factors K's pattern plus a border
    let marrow = model.marrow_terms().map_err(|e| invalid("solid", e.to_string()))?;
    let opts = EigenOptions { progress, mass_terms: tied_terms(&marrow, &tied), ..Default::default() };
    let boundary: Vec<usize> = (0..nb).collect();
    let cb = sparse_craig_bampton(&kw, &mw, &boundary, request, &opts).map_err(|e| invalid("modes", e.to_string()))?;
    let orth = cb.orthonormalise(RIGID_MODES).map_err(|e| invalid("modes", e.to_string()))?;
    let phi_w = cb.orthonormal_shapes(&orth);
    let n = orth.omega2.len();
    // full-DOF shape row d: Σ T[d][c] Φw[c, :]
    let full_row = |d: usize| -> Vec<f64> {
        let mut r = vec![0.0; n];
        for &(c, t) in &tied.rows[d] {
            for (j, rj) in r.iter_mut().enumerate() {
                *rj += t * phi_w[(c, j)];
            }
        }
        r
    };
    let project = |row: &[(usize, f64)]| -> Vec<f64> {
        let mut out = vec![0.0; n];
        for &(d, v) in row {
            for (o, x) in out.iter_mut().zip(full_row(d)) {
                *o += v * x;
            }
        }
        out
    };
    let mut gauges: Vec<GaugeModal> = gauge_rows(subject, &model)
        .map_err(|e| invalid("gauges", e))?
        .into_iter()
        .map(|g| GaugeModal { axial: project(&g.axial), shear: project(&g.shear), name: g.name, kind: g.kind, poisson: g.poisson })
        .collect();
    for g in &mut gauges {
        g.axial[..RIGID_MODES].fill(0.0);
        g.shear[..RIGID_MODES].fill(0.0);
    }
    let mut sensors = Vec::new();
    for a in &subject.accelerometers {
        let x = [a.point[0], subject.stations[a.station].y, a.point[1]];
        let e = *model.tets_at(x).first().ok_or_else(|| invalid("accelerometers", format!("`{}`: no element at its site", a.name)))?;
        let t = model.mesh.tets[e];
        let bary = crate::solid::barycentric(&t.map(|i| model.mesh.nodes[i]), x);
        let rows: [Vec<f64>; 3] =
            std::array::from_fn(|k| project(&t.iter().zip(bary).map(|(&node, w)| (3 * node + k, w)).collect::<Vec<_>>()));
        sensors.push(SensorModal { name: a.name.clone(), rows });
    }
    let modes = mode_table(&orth.omega2[..n], settings)?;
    // Mass properties of the full solid (the Craig–Bampton basis holds the rigid-body modes
    // exactly, so the reduced model's are the same).
    let r = model.rigid_body_modes();
    let mr = DMatrix::from_columns(
        &(0..6).map(|c| nalgebra::DVector::from_vec(crate::solid::spmv(&model.m, r.column(c).as_slice()))).collect::<Vec<_>>(),
    );
    let mass_properties = MassProperties::from_rigid_mass(&(r.transpose() * mr));
    let ports = joint_ports(subject);
    let port_info = spiders
        .iter()
        .map(|s| {
            let node = s.nodes[0];
            let p = model.mesh.nodes[node];
            PortInfo {
                name: s.port.name.clone(),
                position: s.port.position,
                node,
                offset: [p[0] - s.port.position[0], p[1] - s.port.position[1], p[2] - s.port.position[2]],
            }
        })
        .collect();
    let rm = ReducedModel {
        format: REDUCED_MODEL_FORMAT.into(),
        version: REDUCED_MODEL_VERSION,
        subject_id: subject.id.clone(),
        content_hash: content_hash(subject, settings),
        settings: settings.clone(),
        ports: port_info,
        point_loads: vec![],
        inputs: input_names(&ports),
        modes,
        input_matrix: (0..n).map(|j| (0..nb).map(|i| phi_w[(i, j)]).collect()).collect(),
        interface: (0..nb).map(|i| (0..n).map(|j| phi_w[(i, j)]).collect()).collect(),
        gauges,
        sensors,
        mass_properties,
        fixed_interface_hz: cb.fixed_interface.hz(),
    };
    rm.validate()?;
    Ok((rm, cb.report))
}
