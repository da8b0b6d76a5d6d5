//! The beam half of the reduction: the subject's Timoshenko beam ([`crate::beam`]), its ports
//! tied to the nearest nodes by rigid offsets, Craig–Bampton with the inertia-relief vectors if
//! asked, and the gauge and accelerometer rows carried to the modal coordinates.

use crate::beam::{gauge_rows, modal_rows, sensor_rows};
use crate::beam::{BeamModel, ModelOptions};
use crate::material::MaterialValues;
use crate::reduction::reduced_model::invalid;
use crate::reduction::reduced_model::mode_table;
use crate::reduction::{
    content_hash, input_names, GaugeModal, ModeSpec, PortInfo, ReducedModel, ReducedModelError, ReductionSettings, SensorModal,
    REDUCED_MODEL_FORMAT, REDUCED_MODEL_VERSION,
};
use crate::reduction::{
    craig_bampton_with_loads, point_input_names, point_load_vectors, reduced_mass_properties, ModeSelection, RIGID_MODES,
};
use crate::section::SectionOptions;
use crate::subject::{joint_ports, Subject};

/// Builds the beam model of a subject and reduces it (the damping ratio already checked).
pub(super) fn reduce_beam(subject: &Subject, settings: &ReductionSettings) -> Result<ReducedModel, ReducedModelError> {
    let options = ModelOptions {
        elements_per_segment: settings.elements_per_segment,
        section: SectionOptions { torsion: settings.torsion, shear: settings.shear, ..Default::default() },
        ..Default::default()
    };
    let model = BeamModel::build(subject, options)?;
    let values = MaterialValues::from_vec(settings.materials);
    let ports = joint_ports(subject);
    let selection = match settings.modes {
        ModeSpec::Count(n) => ModeSelection::Count(n),
        ModeSpec::CutoffHz(f) => ModeSelection::CutoffHz(f),
    };
    // muscle ports: unit-force nodal load vectors, three columns each
    let mut loads = nalgebra::DMatrix::zeros(model.ndof(), 3 * settings.muscles.len());
    let mut point_loads = Vec::with_capacity(settings.muscles.len());
    for (i, port) in settings.muscles.iter().enumerate() {
        let (f, info) = point_load_vectors(&model, port).map_err(|e| invalid("muscles", e))?;
        loads.columns_mut(3 * i, 3).copy_from(&f);
        point_loads.push(info);
    }
    let basis_loads = if settings.muscle_load_vectors { loads.clone() } else { nalgebra::DMatrix::zeros(model.ndof(), 0) };
    let cb = craig_bampton_with_loads(&model, &values, &ports, selection, settings.inertia_relief_vectors, &basis_loads)?;
    let n = cb.n_modes();
    // modal force per unit point-load input: Φᵀ f
    let point_columns = cb.phi.transpose() * &loads;
    let modes = mode_table(&cb.omega2[..n], settings)?;
    let gauges = gauge_rows(subject, &model)?
        .into_iter()
        .map(|g| GaugeModal {
            axial: modal_rows(&g.axial, &cb.phi),
            shear: modal_rows(&g.shear, &cb.phi),
            name: g.name,
            kind: g.kind,
            poisson: g.poisson,
        })
        .collect();
    let sensors = sensor_rows(subject, &model)
        .into_iter()
        .map(|s| SensorModal { rows: s.rows.clone().map(|r| modal_rows(&r, &cb.phi)), name: s.name })
        .collect();
    let mut rm = ReducedModel {
        format: REDUCED_MODEL_FORMAT.into(),
        version: REDUCED_MODEL_VERSION,
        subject_id: subject.id.clone(),
        content_hash: content_hash(subject, settings),
        settings: settings.clone(),
        ports: cb
            .attachments
            .iter()
            .map(|a| PortInfo { name: a.port.name.clone(), position: a.port.position, node: a.node, offset: a.offset })
            .collect(),
        point_loads,
        inputs: [input_names(&ports), point_input_names(&settings.muscles)].concat(),
        modes,
        input_matrix: (0..n).map(|i| cb.boundary.column(i).iter().chain(point_columns.row(i).iter()).copied().collect()).collect(),
        interface: (0..cb.boundary.nrows()).map(|r| cb.boundary.row(r).iter().copied().collect()).collect(),
        gauges,
        sensors,
        mass_properties: reduced_mass_properties(&model, &values, &cb),
        fixed_interface_hz: cb.fixed_interface_hz.clone(),
    };
    // Rigid-body motion strains nothing: clear round-off in the rigid columns of the strain
    // rows so a drifting frame can never leak into strains.
    for g in &mut rm.gauges {
        for i in 0..RIGID_MODES {
            g.axial[i] = 0.0;
            g.shear[i] = 0.0;
        }
    }
    Ok(rm)
}
