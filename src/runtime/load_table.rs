//! Load tables: joint loads on the tibia over time, as CSV.
//!
//! Two layouts are read:
//! - `body` (ours): a header `t,knee.force.x,...,ankle.moment.z` (the reduced model's input
//!   names; columns in any order, all required), body-frame axes, N and N·m;
//! - `opensim-tibia`: the OpenSim JointReaction export bundled with the project
//!   (`# t,knee_fx,knee_fy,knee_fz,knee_mx,...,ankle_mz`, loads on tibia_r expressed in the
//!   tibia_r frame). That frame has the same axes as ours (X anterior, Y up, Z right) and its
//!   origin at the knee with the ankle at (0, −0.425065, 0) m. Each load is a force and a
//!   moment about its own joint centre, so components carry over unchanged and are applied at
//!   the subject's knee and ankle joint centres; only the distance between the centres
//!   differs (0.425 m in the OpenSim model, the subject's own in ours).
//!
//! A model need not take every load ([`LoadTable::parse_covering`]): the leg is a bending model
//! with a shaker, so an OpenSim table drives its knee and ankle forces and moments across the
//! bone and leaves the axial force and the torsion moment unused, and its shaker at rest.

use serde::{Deserialize, Serialize};

/// Layout of a load table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LoadFrame {
    #[default]
    Body,
    OpensimTibia,
}

/// Time series of the inputs, one row per time.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadTable {
    pub time: Vec<f64>,
    /// Input names in column order of `values`.
    pub names: Vec<String>,
    pub values: Vec<Vec<f64>>,
}

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The caller names the file; `path` is kept for programs that match on the error.
    #[error("{error}")]
    Io { path: String, error: std::io::Error },
    #[error("line {line}: {reason}")]
    Line { line: usize, reason: String },
    #[error("header: {0}")]
    Header(String),
}

/// What a table leaves out of a model's inputs, and which of its columns the model does not take.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Inputs with no column: they keep their start values.
    pub inputs_missing: Vec<String>,
    /// Load columns no input takes.
    pub columns_unused: Vec<String>,
}

const OPENSIM_COLUMNS: [&str; 12] = [
    "knee_fx", "knee_fy", "knee_fz", "knee_mx", "knee_my", "knee_mz", "ankle_fx", "ankle_fy", "ankle_fz", "ankle_mx", "ankle_my",
    "ankle_mz",
];

/// The input an OpenSim column drives: `knee_fx` → `knee.force.x`, `ankle_mz` → `ankle.moment.z`.
fn opensim_input(column: &str) -> String {
    let (port, qa) = column.split_once('_').unwrap_or((column, ""));
    let (q, a) = qa.split_at(1.min(qa.len()));
    format!("{port}.{}.{a}", if q == "f" { "force" } else { "moment" })
}

impl LoadTable {
    pub fn from_file(path: &std::path::Path, frame: LoadFrame, inputs: &[String]) -> Result<LoadTable, LoadError> {
        let text = crate::text_file::read_utf8(path).map_err(|error| LoadError::Io { path: path.display().to_string(), error })?;
        Self::parse(&text, frame, inputs)
    }

    /// Reads a table for a model that may take only some of its loads ([`Self::parse_covering`]).
    pub fn from_file_covering(path: &std::path::Path, frame: LoadFrame, inputs: &[String]) -> Result<(LoadTable, Coverage), LoadError> {
        let text = crate::text_file::read_utf8(path).map_err(|error| LoadError::Io { path: path.display().to_string(), error })?;
        Self::parse_covering(&text, frame, inputs)
    }

    /// Parses a table and orders its columns as `inputs`, every input required.
    pub fn parse(text: &str, frame: LoadFrame, inputs: &[String]) -> Result<LoadTable, LoadError> {
        Self::parse_inner(text, frame, inputs, true).map(|(t, _)| t)
    }

    /// Parses a table for the inputs it has columns for (`names`: those inputs, in the order of
    /// `inputs`); the coverage says which inputs it leaves at their start values and which of
    /// its load columns no input takes. A table that drives no input is refused.
    pub fn parse_covering(text: &str, frame: LoadFrame, inputs: &[String]) -> Result<(LoadTable, Coverage), LoadError> {
        Self::parse_inner(text, frame, inputs, false)
    }

    /// With `all`, an input without a column is an error (before any row is read).
    fn parse_inner(text: &str, frame: LoadFrame, inputs: &[String], all: bool) -> Result<(LoadTable, Coverage), LoadError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| LoadError::Header("empty file".into()))?;
        // a trailing parenthesised remark (units, frame) is not a column
        let header = header.trim_start_matches('#').split('(').next().unwrap_or_default();
        let header: Vec<String> = header.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
        if header.first().map(|s| s.as_str()) != Some("t") && header.first().map(|s| s.as_str()) != Some("time") {
            return Err(LoadError::Header(format!(
                "first column must be `t` or `time`, found `{}`",
                header.first().cloned().unwrap_or_default()
            )));
        }
        // (input, column name) of every input the table drives
        let mut coverage = Coverage::default();
        let mut driven: Vec<(String, String)> = Vec::new();
        match frame {
            LoadFrame::Body => {
                for i in inputs {
                    if header.contains(i) {
                        driven.push((i.clone(), i.clone()));
                    } else {
                        coverage.inputs_missing.push(i.clone());
                    }
                }
                coverage.columns_unused = header.iter().skip(1).filter(|h| !inputs.contains(h)).cloned().collect();
            }
            LoadFrame::OpensimTibia => {
                for c in OPENSIM_COLUMNS {
                    if !header.iter().any(|h| h == c) {
                        return Err(LoadError::Header(format!("missing column `{c}`")));
                    }
                }
                for i in inputs {
                    match OPENSIM_COLUMNS.iter().find(|c| opensim_input(c) == *i) {
                        Some(c) => driven.push((i.clone(), c.to_string())),
                        None => coverage.inputs_missing.push(i.clone()),
                    }
                }
                coverage.columns_unused =
                    OPENSIM_COLUMNS.iter().filter(|c| !inputs.contains(&opensim_input(c))).map(|c| c.to_string()).collect();
            }
        }
        match (all, frame, coverage.inputs_missing.first()) {
            (true, LoadFrame::Body, Some(m)) => return Err(LoadError::Header(format!("missing column `{m}`"))),
            (true, LoadFrame::OpensimTibia, Some(m)) => {
                return Err(LoadError::Header(format!(
                    "opensim-tibia tables drive the knee and ankle ports only: no column for input `{m}`"
                )))
            }
            _ => {}
        }
        if driven.is_empty() {
            return Err(LoadError::Header(format!("no column drives any of the inputs ({})", inputs.join(", "))));
        }
        let columns: Vec<usize> = driven
            .iter()
            .map(|(_, w)| header.iter().position(|h| h == w).ok_or_else(|| LoadError::Header(format!("missing column `{w}`"))))
            .collect::<Result<_, _>>()?;
        let mut reader = csv::ReaderBuilder::new().has_headers(false).comment(Some(b'#')).trim(csv::Trim::All).from_reader(text.as_bytes());
        let mut t = Vec::new();
        let mut values = Vec::new();
        for (k, rec) in reader.records().enumerate() {
            let line = rec.as_ref().ok().and_then(|r| r.position()).map_or(k + 2, |p| p.line() as usize);
            let rec = rec.map_err(|e| LoadError::Line { line, reason: e.to_string() })?;
            if k == 0 && !text.trim_start().starts_with('#') {
                continue; // the header line itself
            }
            let num = |i: usize| -> Result<f64, LoadError> {
                let s = rec.get(i).ok_or_else(|| LoadError::Line { line, reason: format!("missing column {}", i + 1) })?;
                let v: f64 =
                    s.parse().map_err(|_| LoadError::Line { line, reason: format!("`{s}` is not a number (column `{}`)", header[i]) })?;
                if !v.is_finite() {
                    return Err(LoadError::Line { line, reason: format!("non-finite value in column `{}`", header[i]) });
                }
                Ok(v)
            };
            let ti = num(0)?;
            if let Some(&last) = t.last() {
                if ti <= last {
                    return Err(LoadError::Line { line, reason: format!("time {ti} does not increase (after {last})") });
                }
            }
            t.push(ti);
            values.push(columns.iter().map(|&c| num(c)).collect::<Result<Vec<_>, _>>()?);
        }
        if t.len() < 2 {
            return Err(LoadError::Header("need at least two rows".into()));
        }
        Ok((LoadTable { time: t, names: driven.into_iter().map(|(i, _)| i).collect(), values }, coverage))
    }

    /// Inputs at time `t` by linear interpolation (held at the ends).
    pub fn at(&self, t: f64, out: &mut [f64]) {
        let n = self.time.len();
        let i = self.time.partition_point(|&x| x <= t);
        if i == 0 {
            out.copy_from_slice(&self.values[0]);
        } else if i >= n {
            out.copy_from_slice(&self.values[n - 1]);
        } else {
            let (t0, t1) = (self.time[i - 1], self.time[i]);
            let w = (t - t0) / (t1 - t0);
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.values[i - 1][k] * (1.0 - w) + self.values[i][k] * w;
            }
        }
    }
}

/// A CSV's header (after the `#` comment lines) and its numeric rows, for the muscle and
/// kinematics tables (`t` first).
pub(super) fn read_columns(text: &str, what: &str) -> Result<(Vec<String>, Vec<Vec<f64>>), LoadError> {
    let mut reader = csv::ReaderBuilder::new().has_headers(true).comment(Some(b'#')).trim(csv::Trim::All).from_reader(text.as_bytes());
    let header: Vec<String> =
        reader.headers().map_err(|e| LoadError::Header(format!("{what}: {e}")))?.iter().map(|s| s.to_string()).collect();
    if header.first().map(|s| s.as_str()) != Some("t") {
        return Err(LoadError::Header(format!("{what}: first column must be `t`")));
    }
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for rec in reader.records() {
        let line = rec.as_ref().ok().and_then(|r| r.position()).map_or(0, |p| p.line() as usize);
        let rec = rec.map_err(|e| LoadError::Line { line, reason: format!("{what}: {e}") })?;
        let row: Vec<f64> = rec
            .iter()
            .enumerate()
            .map(|(i, s)| match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(LoadError::Line { line, reason: format!("{what}: `{s}` is not a finite number (column `{}`)", header[i]) }),
            })
            .collect::<Result<_, _>>()?;
        if row.len() != header.len() {
            return Err(LoadError::Line { line, reason: format!("{what}: {} values for {} columns", row.len(), header.len()) });
        }
        if let Some(last) = rows.last() {
            if row[0] <= last[0] {
                return Err(LoadError::Line { line, reason: format!("{what}: time {} does not increase", row[0]) });
            }
        }
        rows.push(row);
    }
    if rows.len() < 2 {
        return Err(LoadError::Header(format!("{what}: need at least two rows")));
    }
    Ok((header, rows))
}

/// Linear interpolation of a column of `rows` at time `t` (held at the ends).
fn interpolate(rows: &[Vec<f64>], col: usize, t: f64) -> f64 {
    let i = rows.partition_point(|r| r[0] <= t);
    if i == 0 {
        return rows[0][col];
    }
    if i >= rows.len() {
        return rows[rows.len() - 1][col];
    }
    let (a, b) = (&rows[i - 1], &rows[i]);
    let w = (t - a[0]) / (b[0] - a[0]);
    a[col] * (1.0 - w) + b[col] * w
}

/// Whether an input is a joint load (not a muscle port's or the frame's kinematics).
fn is_joint_input(name: &str) -> bool {
    !name.starts_with("muscle.") && !name.starts_with("frame.")
}

impl LoadTable {
    /// Reads the inputs of a model from a joint-load table and, optionally, a muscle-force table
    /// and a kinematics table, on the joint table's times (the others interpolated linearly).
    /// Inputs no table gives are zero.
    ///
    /// Muscle tables use the columns of the gait2392 files: `<muscle>.<point>.fx|fy|fz`
    /// (and optionally `.px|py|pz`), the force on the tibia at the point, driving the input
    /// `muscle.<muscle>.<point>.force.x|y|z`. With `opensim-tibia`, a point whose position in the
    /// table moves away from its port's (the quadriceps ends) adds the moment of the difference,
    /// `(r(t) − r_port) × F`, to the knee moment (the OpenSim frame's metres; both points enter
    /// the beam's knee end). Kinematics tables: `w_x|y|z` (angular velocity, rad/s),
    /// `fd_al_x|y|z` (angular acceleration, rad/s²) and `fd_aO_x|y|z` (acceleration of the
    /// table frame's origin, m/s²), or the inputs' own names `frame.angular_velocity.x`, ….
    pub fn from_files(
        loads: &std::path::Path,
        muscles: Option<&std::path::Path>,
        kinematics: Option<&std::path::Path>,
        frame: LoadFrame,
        inputs: &[String],
    ) -> Result<LoadTable, LoadError> {
        let read =
            |p: &std::path::Path| crate::text_file::read_utf8(p).map_err(|error| LoadError::Io { path: p.display().to_string(), error });
        let muscles = muscles.map(read).transpose()?;
        let kinematics = kinematics.map(read).transpose()?;
        Self::parse_all(&read(loads)?, muscles.as_deref(), kinematics.as_deref(), frame, inputs)
    }

    /// As [`LoadTable::from_files`], from the texts.
    pub fn parse_all(
        loads: &str,
        muscles: Option<&str>,
        kinematics: Option<&str>,
        frame: LoadFrame,
        inputs: &[String],
    ) -> Result<LoadTable, LoadError> {
        let joint: Vec<String> = inputs.iter().filter(|n| is_joint_input(n)).cloned().collect();
        let base = Self::parse(loads, frame, &joint)?;
        let col = |name: &str| inputs.iter().position(|n| n == name);
        let mut values = vec![vec![0.0; inputs.len()]; base.time.len()];
        for (row, b) in values.iter_mut().zip(&base.values) {
            for (j, name) in joint.iter().enumerate() {
                row[col(name).expect("joint inputs are inputs")] = b[j];
            }
        }
        if let Some(text) = muscles {
            let (header, rows) = read_columns(text, "muscle table")?;
            let points = crate::subject::gait2392_muscle_points();
            let knee: Option<Vec<usize>> = ["x", "y", "z"].iter().map(|a| col(&format!("knee.moment.{a}"))).collect();
            for (c, h) in header.iter().enumerate() {
                let Some(point) = h.strip_suffix(".fx") else { continue };
                let port = crate::subject::muscle_port_name(point);
                let cols: Vec<usize> = ["x", "y", "z"]
                    .iter()
                    .map(|a| col(&format!("{port}.force.{a}")))
                    .collect::<Option<_>>()
                    .ok_or_else(|| LoadError::Header(format!("muscle table column `{h}`: the model has no input `{port}.force.x`")))?;
                let f_cols = [c, c + 1, c + 2];
                if header.get(c + 1).map(|s| s.as_str()) != Some(&format!("{point}.fy")[..])
                    || header.get(c + 2).map(|s| s.as_str()) != Some(&format!("{point}.fz")[..])
                {
                    return Err(LoadError::Header(format!("muscle table: `{h}` must be followed by `{point}.fy`, `{point}.fz`")));
                }
                let p_cols: Option<Vec<usize>> =
                    ["px", "py", "pz"].iter().map(|a| header.iter().position(|x| x == &format!("{point}.{a}"))).collect();
                let nominal = points.iter().find(|m| m.name == point).map(|m| m.opensim_position);
                for (k, &t) in base.time.iter().enumerate() {
                    let f: Vec<f64> = f_cols.iter().map(|&j| interpolate(&rows, j, t)).collect();
                    for a in 0..3 {
                        values[k][cols[a]] = f[a];
                    }
                    if let (LoadFrame::OpensimTibia, Some(pc), Some(r0), Some(kc)) = (frame, &p_cols, nominal, &knee) {
                        let d: Vec<f64> = (0..3).map(|a| interpolate(&rows, pc[a], t) - r0[a]).collect();
                        let m = [d[1] * f[2] - d[2] * f[1], d[2] * f[0] - d[0] * f[2], d[0] * f[1] - d[1] * f[0]];
                        for a in 0..3 {
                            values[k][kc[a]] += m[a];
                        }
                    }
                }
            }
        }
        // a model without frame inputs takes no kinematics (the table then serves the balance)
        if let Some(text) = kinematics.filter(|_| inputs.iter().any(|n| n.starts_with("frame."))) {
            let (header, rows) = read_columns(text, "kinematics table")?;
            let quantities = [("angular_velocity", "w"), ("angular_acceleration", "fd_al"), ("acceleration", "fd_aO")];
            let mut found = false;
            for (q, short) in quantities {
                for a in ["x", "y", "z"] {
                    let name = format!("frame.{q}.{a}");
                    let source = header.iter().position(|h| *h == name || *h == format!("{short}_{a}"));
                    let (Some(src), Some(dst)) = (source, col(&name)) else { continue };
                    found = true;
                    for (k, &t) in base.time.iter().enumerate() {
                        values[k][dst] = interpolate(&rows, src, t);
                    }
                }
            }
            if !found {
                return Err(LoadError::Header(
                    "kinematics table: the model has no frame.* inputs, or the table none of their columns".into(),
                ));
            }
        }
        Ok(LoadTable { time: base.time, names: inputs.to_vec(), values })
    }
}
