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
        let text = std::fs::read_to_string(path).map_err(|error| LoadError::Io { path: path.display().to_string(), error })?;
        Self::parse(&text, frame, inputs)
    }

    /// Reads a table for a model that may take only some of its loads ([`Self::parse_covering`]).
    pub fn from_file_covering(path: &std::path::Path, frame: LoadFrame, inputs: &[String]) -> Result<(LoadTable, Coverage), LoadError> {
        let text = std::fs::read_to_string(path).map_err(|error| LoadError::Io { path: path.display().to_string(), error })?;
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
