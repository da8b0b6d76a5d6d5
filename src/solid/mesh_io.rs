//! Import of solid linear-tetrahedral meshes as users bring them from CT/MRI segmentation
//! and meshing tools: Gmsh MSH 4.1 / 2.2 ASCII and Abaqus `.inp`.
//!
//! Both readers produce the same plain [`TetMesh`]: coordinates as written, 0-based
//! connectivity, one element set (material) per tet and named node sets (boundary faces).
//! Readers keep the file's vertex order; call [`TetMesh::validate_and_orient`] before
//! assembling so every tet has positive volume.
//!
//! Malformed input is reported as [`MeshError::Line`] with the 1-based line number, because
//! the files are usually written by other tools and the user has to find the bad spot.

use std::collections::{HashMap, HashSet};
use std::str::FromStr;

/// A tetrahedral mesh with named element and node sets.
#[derive(Clone, Debug, PartialEq)]
pub struct TetMesh {
    /// Coordinates as in the file (units are the caller's business).
    pub nodes: Vec<[f64; 3]>,
    /// 0-based node indices, linear tetrahedra (C3D4 / gmsh type 4).
    pub tets: Vec<[usize; 4]>,
    /// For each tet, the index into `element_sets` of the set (material) it belongs to.
    pub tet_set: Vec<usize>,
    /// E.g. "cortical", "cancellous"; in order of the first tet that uses each.
    pub element_sets: Vec<String>,
    /// E.g. ("knee", [...]), ("ankle", [...]); indices sorted ascending, no duplicates.
    pub node_sets: Vec<(String, Vec<usize>)>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    #[error("line {line}: {reason}")]
    Line { line: usize, reason: String },
    #[error("{0}")]
    Format(String),
}

/// Shared wording so both readers refuse quadratic tets the same way.
const QUADRATIC: &str = "quadratic tetrahedra (C3D10 / type 11) are not supported yet";

/// Set name for tets that carry no set in the file, so every tet still has one.
const UNASSIGNED: &str = "unassigned";

fn at(line: usize, reason: impl Into<String>) -> MeshError {
    MeshError::Line { line, reason: reason.into() }
}

/// Parses one field; `what` names it in the error so the user knows which column is wrong.
fn parse<T: FromStr>(tok: &str, line: usize, what: &str) -> Result<T, MeshError> {
    tok.trim().parse().map_err(|_| at(line, format!("non-numeric {what} '{}'", tok.trim())))
}

/// Parses a coordinate; NaN/inf parse as f64 but would poison every later computation.
fn coord(tok: &str, line: usize) -> Result<f64, MeshError> {
    let x: f64 = parse(tok, line, "coordinate")?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(at(line, format!("non-finite coordinate '{}'", tok.trim())))
    }
}

/// Non-blank lines with their 1-based numbers (both formats are line oriented).
struct Lines<'a> {
    all: Vec<&'a str>,
    pos: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        Lines { all: text.lines().collect(), pos: 0 }
    }

    fn next(&mut self) -> Option<(usize, &'a str)> {
        while self.pos < self.all.len() {
            self.pos += 1;
            let s = self.all[self.pos - 1].trim();
            if !s.is_empty() {
                return Some((self.pos, s));
            }
        }
        None
    }

    /// Peeks without consuming (Abaqus data blocks end at the next keyword line).
    fn peek(&mut self) -> Option<(usize, &'a str)> {
        let save = self.pos;
        let r = self.next();
        self.pos = save;
        r
    }

    /// Line number reported for a truncated file: the last line there is.
    fn last(&self) -> usize {
        self.all.len().max(1)
    }
}

// ---------------------------------------------------------------------------------------------
// Shared assembly: resolve labels, check degeneracy with the element's line number.
// ---------------------------------------------------------------------------------------------

/// A tet as read: node labels as in the file, its set name and the line it came from.
struct RawTet {
    line: usize,
    labels: [usize; 4],
    set: String,
}

/// Six times the signed volume (positive when node 3 sees 0-1-2 counter-clockwise).
fn vol6(p: &[[f64; 3]], t: &[usize; 4]) -> f64 {
    let d = |i: usize| [p[t[i]][0] - p[t[0]][0], p[t[i]][1] - p[t[0]][1], p[t[i]][2] - p[t[0]][2]];
    let (a, b, c) = (d(1), d(2), d(3));
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
}

/// Volume below which a tet counts as degenerate: 1e-12 of the bounding-box diagonal cubed,
/// so the test is independent of the file's units.
fn degenerate_tol(nodes: &[[f64; 3]]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in nodes {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diag2: f64 = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum();
    1e-12 * diag2.max(0.0).powf(1.5)
}

fn assemble(
    nodes: Vec<[f64; 3]>,
    index: &HashMap<usize, usize>,
    raw: Vec<RawTet>,
    raw_sets: Vec<(String, Vec<(usize, usize)>)>,
) -> Result<TetMesh, MeshError> {
    let lookup = |label: usize, line: usize| {
        index.get(&label).copied().ok_or_else(|| at(line, format!("node {label} is referenced but never defined")))
    };
    let tol = degenerate_tol(&nodes);
    let mut mesh = TetMesh { nodes: Vec::new(), tets: Vec::new(), tet_set: Vec::new(), element_sets: Vec::new(), node_sets: Vec::new() };
    for t in raw {
        let mut tet = [0; 4];
        for (v, &label) in tet.iter_mut().zip(&t.labels) {
            *v = lookup(label, t.line)?;
        }
        if vol6(&nodes, &tet).abs() / 6.0 <= tol {
            return Err(at(t.line, "degenerate tetrahedron: zero volume (its 4 nodes are coplanar or repeated)"));
        }
        let set = match mesh.element_sets.iter().position(|s| *s == t.set) {
            Some(i) => i,
            None => {
                mesh.element_sets.push(t.set);
                mesh.element_sets.len() - 1
            }
        };
        mesh.tets.push(tet);
        mesh.tet_set.push(set);
    }
    for (name, members) in raw_sets {
        let mut ids = members.iter().map(|&(line, label)| lookup(label, line)).collect::<Result<Vec<_>, _>>()?;
        ids.sort_unstable();
        ids.dedup();
        mesh.node_sets.push((name, ids));
    }
    mesh.nodes = nodes;
    Ok(mesh)
}

// ---------------------------------------------------------------------------------------------
// Gmsh
// ---------------------------------------------------------------------------------------------

/// Gmsh MSH 4.1 ASCII (and 2.2 ASCII): $MeshFormat, $PhysicalNames, $Entities (to map entity
/// tags to physical tags), $Nodes, $Elements; other sections are skipped.
///
/// Tetrahedra (type 4) become tets; their element set is the name of the physical volume of
/// their entity (`physical_<tag>` if the group is unnamed, `volume_<entity>` if the entity has
/// no physical group, since gmsh then saves every element). An entity in several physical
/// volumes is refused: a tet carries one material. Triangles (type 2) of physical *surfaces*
/// become node sets named by the physical name. Other types are skipped, except type 11
/// (10-node tet), which is refused. Binary files and MSH 4.0 are refused.
pub fn read_gmsh(text: &str) -> Result<TetMesh, MeshError> {
    let mut lines = Lines::new(text);
    let mut version: Option<u8> = None; // 4 for 4.1, 2 for 2.x
    let mut names: HashMap<(usize, usize), String> = HashMap::new();
    let mut entity_phys: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    let mut nodes = Vec::new();
    let mut index = HashMap::new();
    let mut raw_tets = Vec::new();
    // (physical surface key, line, node tags of a triangle)
    let mut raw_tris: Vec<((usize, usize), usize, [usize; 3])> = Vec::new();

    while let Some((open, s)) = lines.next() {
        let Some(name) = s.strip_prefix('$') else {
            return Err(at(open, format!("expected a $Section line, found '{s}'")));
        };
        let sec = Section { name, open };
        if name != "MeshFormat" && version.is_none() {
            return Err(at(open, format!("${name} before $MeshFormat: not a Gmsh MSH file?")));
        }
        match name {
            "MeshFormat" => {
                let (l, f) = sec.fields(&mut lines)?;
                if f.len() < 3 {
                    return Err(at(l, "$MeshFormat needs 'version file-type data-size'"));
                }
                if f[1] != "0" {
                    return Err(at(l, "binary MSH files are not supported: re-export as ASCII (gmsh option Mesh.Binary=0)"));
                }
                version = Some(match f[0] {
                    "4.1" => 4,
                    "2" | "2.0" | "2.1" | "2.2" => 2,
                    v => return Err(at(l, format!("MSH version {v} is not supported: re-export as MSH 4.1 or 2.2 ASCII"))),
                });
                sec.end(&mut lines)?;
            }
            "PhysicalNames" => {
                let (l, f) = sec.fields(&mut lines)?;
                let n: usize = parse(field(&f, 0, l, "count of physical names")?, l, "count of physical names")?;
                for _ in 0..n {
                    let (l, s) = sec.data(&mut lines)?;
                    let f: Vec<&str> = s.split_whitespace().collect();
                    let dim = parse(field(&f, 0, l, "dimension")?, l, "dimension")?;
                    let tag = parse(field(&f, 1, l, "physical tag")?, l, "physical tag")?;
                    let (Some(a), Some(b)) = (s.find('"'), s.rfind('"')) else {
                        return Err(at(l, "physical name must be in double quotes"));
                    };
                    if a == b {
                        return Err(at(l, "physical name must be in double quotes"));
                    }
                    names.insert((dim, tag), s[a + 1..b].to_string());
                }
                sec.end(&mut lines)?;
            }
            "Entities" if version == Some(4) => {
                let (l, f) = sec.fields(&mut lines)?;
                if f.len() != 4 {
                    return Err(at(l, "$Entities header needs 4 counts (points curves surfaces volumes)"));
                }
                for (dim, count) in f.iter().enumerate() {
                    let n: usize = parse(count, l, "entity count")?;
                    // points: tag x y z nPhys ...; others: tag + 6 bbox values + nPhys ...
                    let at_n = if dim == 0 { 4 } else { 7 };
                    for _ in 0..n {
                        let (l, s) = sec.data(&mut lines)?;
                        let e: Vec<&str> = s.split_whitespace().collect();
                        let tag = parse(field(&e, 0, l, "entity tag")?, l, "entity tag")?;
                        let np: usize = parse(field(&e, at_n, l, "number of physical tags")?, l, "number of physical tags")?;
                        if e.len() < at_n + 1 + np {
                            return Err(at(l, format!("entity line announces {np} physical tags but has fewer fields")));
                        }
                        let phys = e[at_n + 1..at_n + 1 + np]
                            .iter()
                            .map(|t| parse::<i64>(t, l, "physical tag").map(|p| p.unsigned_abs() as usize))
                            .collect::<Result<Vec<_>, _>>()?;
                        entity_phys.insert((dim, tag), phys);
                    }
                }
                sec.end(&mut lines)?;
            }
            "Nodes" => {
                if version == Some(4) {
                    read_nodes41(&sec, &mut lines, &mut nodes, &mut index)?;
                } else {
                    let (l, f) = sec.fields(&mut lines)?;
                    let n: usize = parse(field(&f, 0, l, "node count")?, l, "node count")?;
                    for _ in 0..n {
                        let (l, f) = sec.fields(&mut lines)?;
                        if f.len() != 4 {
                            return Err(at(l, format!("node line needs 'tag x y z', found {} fields", f.len())));
                        }
                        add_node(&mut nodes, &mut index, parse(f[0], l, "node tag")?, &f[1..4], l)?;
                    }
                }
                sec.end(&mut lines)?;
            }
            "Elements" => {
                let mut keep = |dim: usize, entity: usize, phys: &[usize], etype: usize, l: usize, tags: &[&str]| {
                    gmsh_element(dim, entity, phys, etype, l, tags, &names, &mut raw_tets, &mut raw_tris)
                };
                if version == Some(4) {
                    let (hl, f) = sec.fields(&mut lines)?;
                    if f.len() != 4 {
                        return Err(at(hl, "$Elements header needs 'numEntityBlocks numElements minTag maxTag'"));
                    }
                    let blocks: usize = parse(f[0], hl, "block count")?;
                    let total: usize = parse(f[1], hl, "element count")?;
                    let mut seen = 0;
                    for _ in 0..blocks {
                        let (bl, b) = sec.fields(&mut lines)?;
                        if b.len() != 4 {
                            return Err(at(bl, "element block header needs 'entityDim entityTag elementType numElements'"));
                        }
                        let dim: usize = parse(b[0], bl, "entity dimension")?;
                        let entity: usize = parse(b[1], bl, "entity tag")?;
                        let etype: usize = parse(b[2], bl, "element type")?;
                        let n: usize = parse(b[3], bl, "element count")?;
                        if etype == 11 {
                            return Err(at(bl, QUADRATIC));
                        }
                        let phys = entity_phys.get(&(dim, entity)).cloned().unwrap_or_default();
                        if etype == 4 && phys.len() > 1 {
                            return Err(at(
                                bl,
                                format!("volume {entity} is in {} physical volumes; a tet can carry only one material", phys.len()),
                            ));
                        }
                        for _ in 0..n {
                            let (l, e) = sec.fields(&mut lines)?;
                            keep(dim, entity, &phys, etype, l, &e[1..])?;
                        }
                        seen += n;
                    }
                    if seen != total {
                        return Err(at(hl, format!("wrong count: header announces {total} elements but the blocks hold {seen}")));
                    }
                } else {
                    let (l, f) = sec.fields(&mut lines)?;
                    let n: usize = parse(field(&f, 0, l, "element count")?, l, "element count")?;
                    for _ in 0..n {
                        let (l, e) = sec.fields(&mut lines)?;
                        let etype: usize = parse(field(&e, 1, l, "element type")?, l, "element type")?;
                        if etype == 11 {
                            return Err(at(l, QUADRATIC));
                        }
                        let nt: usize = parse(field(&e, 2, l, "number of tags")?, l, "number of tags")?;
                        let tag = |i: usize| if i < nt { e.get(3 + i).map(|t| parse(t, l, "element tag")).transpose() } else { Ok(None) };
                        let phys: Vec<usize> = tag(0)?.filter(|&p| p != 0).into_iter().collect();
                        let entity = tag(1)?.unwrap_or(0);
                        let dim = match etype {
                            15 => 0,
                            1 | 8 => 1,
                            2 | 3 | 9 | 10 => 2,
                            _ => 3,
                        };
                        keep(dim, entity, &phys, etype, l, e.get(3 + nt..).unwrap_or(&[]))?;
                    }
                }
                sec.end(&mut lines)?;
            }
            _ => sec.skip(&mut lines)?,
        }
    }
    if version.is_none() {
        return Err(MeshError::Format("not a Gmsh MSH file: no $MeshFormat section".into()));
    }
    // Node sets in order of first appearance, named by their physical surface.
    let mut order: Vec<(usize, usize)> = Vec::new();
    let mut members: HashMap<(usize, usize), Vec<(usize, usize)>> = HashMap::new();
    for (key, l, tri) in raw_tris {
        if !members.contains_key(&key) {
            order.push(key);
        }
        members.entry(key).or_default().extend(tri.iter().map(|&t| (l, t)));
    }
    let raw_sets = order
        .into_iter()
        .map(|key| {
            let name = names.get(&key).cloned().unwrap_or_else(|| format!("physical_{}", key.1));
            (name, members.remove(&key).unwrap_or_default())
        })
        .collect();
    assemble(nodes, &index, raw_tets, raw_sets)
}

/// One `$Section ... $EndSection` block; knows where it opened for truncation messages.
struct Section<'s> {
    name: &'s str,
    open: usize,
}

impl Section<'_> {
    /// Next data line. A `$` line or end of input here means the block is shorter than its
    /// headers announced, which is the usual symptom of a wrong count or a cut-off file.
    fn data<'a>(&self, lines: &mut Lines<'a>) -> Result<(usize, &'a str), MeshError> {
        match lines.next() {
            None => Err(self.truncated(lines)),
            Some((l, s)) if s.starts_with('$') => Err(at(
                l,
                format!(
                    "${} (opened at line {}) ended early at '{s}': its headers announce more entries (wrong count?)",
                    self.name, self.open
                ),
            )),
            Some(x) => Ok(x),
        }
    }

    fn fields<'a>(&self, lines: &mut Lines<'a>) -> Result<(usize, Vec<&'a str>), MeshError> {
        self.data(lines).map(|(l, s)| (l, s.split_whitespace().collect()))
    }

    fn end(&self, lines: &mut Lines<'_>) -> Result<(), MeshError> {
        match lines.next() {
            None => Err(self.truncated(lines)),
            Some((_, s)) if s.strip_prefix("$End") == Some(self.name) => Ok(()),
            Some((l, s)) => Err(at(l, format!("expected $End{}, found '{s}' (more entries than the headers announce?)", self.name))),
        }
    }

    fn skip(&self, lines: &mut Lines<'_>) -> Result<(), MeshError> {
        loop {
            match lines.next() {
                None => return Err(self.truncated(lines)),
                Some((_, s)) if s.strip_prefix("$End") == Some(self.name) => return Ok(()),
                _ => {}
            }
        }
    }

    fn truncated(&self, lines: &Lines<'_>) -> MeshError {
        at(lines.last(), format!("truncated file: ${} (opened at line {}) has no $End{}", self.name, self.open, self.name))
    }
}

fn field<'a>(f: &[&'a str], i: usize, line: usize, what: &str) -> Result<&'a str, MeshError> {
    f.get(i).copied().ok_or_else(|| at(line, format!("missing {what}")))
}

fn add_node(nodes: &mut Vec<[f64; 3]>, index: &mut HashMap<usize, usize>, tag: usize, xyz: &[&str], line: usize) -> Result<(), MeshError> {
    let p = [coord(xyz[0], line)?, coord(xyz[1], line)?, coord(xyz[2], line)?];
    if index.insert(tag, nodes.len()).is_some() {
        return Err(at(line, format!("node {tag} is defined twice")));
    }
    nodes.push(p);
    Ok(())
}

/// MSH 4.1 `$Nodes`: blocks of `n` tag lines followed by `n` coordinate lines.
fn read_nodes41(
    sec: &Section<'_>,
    lines: &mut Lines<'_>,
    nodes: &mut Vec<[f64; 3]>,
    index: &mut HashMap<usize, usize>,
) -> Result<(), MeshError> {
    let (hl, f) = sec.fields(lines)?;
    if f.len() != 4 {
        return Err(at(hl, "$Nodes header needs 'numEntityBlocks numNodes minTag maxTag'"));
    }
    let blocks: usize = parse(f[0], hl, "block count")?;
    let total: usize = parse(f[1], hl, "node count")?;
    let mut seen = 0;
    for _ in 0..blocks {
        let (bl, b) = sec.fields(lines)?;
        if b.len() != 4 {
            return Err(at(bl, "node block header needs 'entityDim entityTag parametric numNodes'"));
        }
        let n: usize = parse(b[3], bl, "node count")?;
        let mut tags = Vec::with_capacity(n);
        for _ in 0..n {
            let (l, t) = sec.fields(lines)?;
            if t.len() != 1 {
                return Err(at(l, format!("expected one node tag, found {} fields (wrong count in block header at line {bl}?)", t.len())));
            }
            tags.push(parse(t[0], l, "node tag")?);
        }
        for tag in tags {
            let (l, c) = sec.fields(lines)?;
            if c.len() < 3 {
                return Err(at(l, format!("expected x y z, found {} fields (wrong count in block header at line {bl}?)", c.len())));
            }
            add_node(nodes, index, tag, &c[..3], l)?;
        }
        seen += n;
    }
    if seen != total {
        return Err(at(hl, format!("wrong count: header announces {total} nodes but the blocks hold {seen}")));
    }
    Ok(())
}

/// Keeps a gmsh element if it is a tet or a triangle of a physical surface.
/// `nodes` are the node-tag fields after the element tag (and, in 2.2, after the tags).
#[allow(clippy::too_many_arguments)]
fn gmsh_element(
    dim: usize,
    entity: usize,
    phys: &[usize],
    etype: usize,
    line: usize,
    nodes: &[&str],
    names: &HashMap<(usize, usize), String>,
    tets: &mut Vec<RawTet>,
    tris: &mut Vec<((usize, usize), usize, [usize; 3])>,
) -> Result<(), MeshError> {
    let need = match etype {
        4 => 4,
        2 if !phys.is_empty() => 3,
        _ => return Ok(()), // points, lines, unlabelled faces, other types: not part of the solid
    };
    if nodes.len() != need {
        return Err(at(line, format!("element type {etype} needs {need} node tags, found {}", nodes.len())));
    }
    let mut t = [0; 4];
    for k in 0..need {
        t[k] = parse(nodes[k], line, "node tag")?;
    }
    if etype == 4 {
        let set = match phys.first() {
            Some(&p) => names.get(&(3, p)).cloned().unwrap_or_else(|| format!("physical_{p}")),
            None => format!("volume_{entity}"),
        };
        tets.push(RawTet { line, labels: t, set });
    } else {
        for &p in phys {
            tris.push(((dim, p), line, [t[0], t[1], t[2]]));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Abaqus
// ---------------------------------------------------------------------------------------------

/// Named sets of labels; Abaqus set names are case-insensitive and repeated definitions append.
#[derive(Default)]
struct Sets {
    names: Vec<String>,
    keys: HashMap<String, usize>,
    members: Vec<Vec<(usize, usize)>>, // (line, label)
}

impl Sets {
    fn id(&mut self, name: &str) -> usize {
        let key = name.to_lowercase();
        if let Some(&i) = self.keys.get(&key) {
            return i;
        }
        self.names.push(name.to_string());
        self.members.push(Vec::new());
        self.keys.insert(key, self.names.len() - 1);
        self.names.len() - 1
    }

    /// One data line of *NSET / *ELSET: labels, other set names, or `first, last[, step]`.
    fn add_line(&mut self, set: usize, s: &str, line: usize, generate: bool) -> Result<(), MeshError> {
        let f: Vec<&str> = s.split(',').map(str::trim).filter(|t| !t.is_empty()).collect();
        if generate {
            if f.len() != 2 && f.len() != 3 {
                return Err(at(line, "GENERATE needs 'first, last[, increment]'"));
            }
            let a: usize = parse(f[0], line, "label")?;
            let b: usize = parse(f[1], line, "label")?;
            let step: usize = if f.len() == 3 { parse(f[2], line, "increment")? } else { 1 };
            if step == 0 || b < a {
                return Err(at(line, "GENERATE needs first <= last and a positive increment"));
            }
            self.members[set].extend((a..=b).step_by(step).map(|k| (line, k)));
            return Ok(());
        }
        for t in f {
            if let Ok(k) = t.parse::<usize>() {
                self.members[set].push((line, k));
            } else if let Some(&other) = self.keys.get(&t.to_lowercase()) {
                let m = self.members[other].clone();
                self.members[set].extend(m);
            } else {
                return Err(at(line, format!("non-numeric label '{t}' (and no set of that name defined before)")));
            }
        }
        Ok(())
    }
}

/// What the current keyword's data lines mean.
enum Block {
    Skip,
    Node(Option<usize>),
    Element(Option<usize>),
    Nset(usize, bool),
    Elset(usize, bool),
}

/// Abaqus `.inp`: *NODE [NSET=], *ELEMENT TYPE=C3D4 [ELSET=] (a line ending in ',' continues
/// on the next), *NSET / *ELSET [GENERATE], *SOLID SECTION ELSET=; `**` comments;
/// keywords and set names case-insensitive; node labels are arbitrary integers.
///
/// A tet's element set is the smallest set containing it, chosen among the ELSETs named by
/// *SOLID SECTION if there are any (that is what assigns materials in Abaqus), else among all
/// element sets; so an "ALL" set does not hide "cortical". Tets in no set go to "unassigned".
/// C3D10 is refused, other element types are errors; *INCLUDE is refused.
pub fn read_abaqus(text: &str) -> Result<TetMesh, MeshError> {
    let mut lines = Lines::new(text);
    let mut nodes = Vec::new();
    let mut index = HashMap::new();
    let mut nsets = Sets::default();
    let mut elsets = Sets::default();
    let mut sections: Vec<usize> = Vec::new();
    let mut elems: Vec<(usize, usize, [usize; 4])> = Vec::new(); // (line, label, node labels)
    let mut block = Block::Skip;
    // An element whose data continues on the next line: (first line, values so far).
    let mut pending: Option<(usize, Vec<usize>)> = None;

    while let Some((l, s)) = lines.next() {
        if s.starts_with("**") {
            continue;
        }
        if let Some(kw) = s.strip_prefix('*') {
            if let Some((pl, _)) = pending.take() {
                return Err(at(pl, "incomplete element: a C3D4 line needs a label and 4 node labels"));
            }
            let mut parts = kw.split(',');
            let name = parts.next().unwrap_or("").trim().to_uppercase();
            let mut params: HashMap<String, String> = HashMap::new();
            for p in parts {
                let (k, v) = p.split_once('=').unwrap_or((p, ""));
                params.insert(k.trim().to_uppercase(), v.trim().to_string());
            }
            let generate = params.contains_key("GENERATE");
            let required = |k: &str| match params.get(k) {
                Some(v) if !v.is_empty() => Ok(v.clone()),
                _ => Err(at(l, format!("*{name} needs {k}="))),
            };
            block = match name.as_str() {
                "NODE" => Block::Node(params.get("NSET").map(|n| nsets.id(n))),
                "ELEMENT" => {
                    let ty = required("TYPE")?.to_uppercase();
                    if ty.starts_with("C3D10") {
                        return Err(at(l, QUADRATIC));
                    }
                    if ty != "C3D4" && ty != "C3D4H" {
                        return Err(at(l, format!("unknown or unsupported element type '{ty}' (only C3D4 is read)")));
                    }
                    Block::Element(params.get("ELSET").map(|n| elsets.id(n)))
                }
                "NSET" if params.contains_key("ELSET") => return Err(at(l, "*NSET built from an ELSET is not supported")),
                "NSET" => Block::Nset(nsets.id(&required("NSET")?), generate),
                "ELSET" => Block::Elset(elsets.id(&required("ELSET")?), generate),
                "SOLID SECTION" => {
                    sections.push(elsets.id(&required("ELSET")?));
                    Block::Skip
                }
                "INCLUDE" => return Err(at(l, "*INCLUDE is not supported: paste the included file in")),
                _ => Block::Skip,
            };
            continue;
        }
        match block {
            Block::Skip => {}
            Block::Node(set) => {
                let f: Vec<&str> = s.split(',').map(str::trim).filter(|t| !t.is_empty()).collect();
                if f.len() != 4 {
                    return Err(at(l, format!("node line needs 'label, x, y, z', found {} values", f.len())));
                }
                let label = parse(f[0], l, "node label")?;
                add_node(&mut nodes, &mut index, label, &f[1..], l)?;
                if let Some(set) = set {
                    nsets.members[set].push((l, label));
                }
            }
            Block::Element(set) => {
                let (first, mut vals) = pending.take().unwrap_or((l, Vec::new()));
                for t in s.split(',').map(str::trim).filter(|t| !t.is_empty()) {
                    vals.push(parse(t, l, "label")?);
                }
                let continues = s.ends_with(',') && lines.peek().is_some_and(|(_, n)| !n.starts_with('*'));
                if vals.len() < 5 && continues {
                    pending = Some((first, vals));
                    continue;
                }
                if vals.len() != 5 {
                    return Err(at(first, format!("a C3D4 element needs a label and 4 node labels, found {} values", vals.len())));
                }
                if elems.iter().any(|e| e.1 == vals[0]) {
                    return Err(at(first, format!("element {} is defined twice", vals[0])));
                }
                if let Some(set) = set {
                    elsets.members[set].push((first, vals[0]));
                }
                elems.push((first, vals[0], [vals[1], vals[2], vals[3], vals[4]]));
            }
            Block::Nset(set, generate) => nsets.add_line(set, s, l, generate)?,
            Block::Elset(set, generate) => elsets.add_line(set, s, l, generate)?,
        }
    }
    if let Some((pl, _)) = pending {
        return Err(at(pl, "incomplete element at end of file"));
    }

    // Resolve element sets to tets, then give each tet its smallest candidate set.
    let by_label: HashMap<usize, usize> = elems.iter().enumerate().map(|(i, e)| (e.1, i)).collect();
    let mut tets_of: Vec<HashSet<usize>> = Vec::new();
    for m in &elsets.members {
        let mut ids = HashSet::new();
        for &(line, label) in m {
            ids.insert(*by_label.get(&label).ok_or_else(|| at(line, format!("element {label} is referenced but never defined")))?);
        }
        tets_of.push(ids);
    }
    let candidates: Vec<usize> = if sections.is_empty() { (0..elsets.names.len()).collect() } else { sections };
    let mut chosen: Vec<Option<usize>> = vec![None; elems.len()];
    for &c in &candidates {
        for &t in &tets_of[c] {
            if chosen[t].is_none_or(|cur| tets_of[c].len() < tets_of[cur].len()) {
                chosen[t] = Some(c);
            }
        }
    }
    let raw = elems
        .iter()
        .zip(&chosen)
        .map(|(&(line, _, labels), c)| RawTet { line, labels, set: c.map_or(UNASSIGNED.to_string(), |c| elsets.names[c].clone()) })
        .collect();
    let raw_sets = nsets.names.into_iter().zip(nsets.members).collect();
    assemble(nodes, &index, raw, raw_sets)
}

// ---------------------------------------------------------------------------------------------
// Checks
// ---------------------------------------------------------------------------------------------

impl TetMesh {
    /// Checks: every tet references existing nodes, no degenerate tet (zero volume, 1e-12
    /// relative to the bounding box), node sets reference existing nodes, set indices valid.
    /// Then swaps vertices 1 and 2 of every inverted tet so all volumes are positive, and
    /// returns how many it re-oriented. Nothing is changed if a check fails.
    pub fn validate_and_orient(&mut self) -> Result<usize, MeshError> {
        let n = self.nodes.len();
        if self.tet_set.len() != self.tets.len() {
            return Err(MeshError::Format(format!("{} tets but {} tet_set entries", self.tets.len(), self.tet_set.len())));
        }
        let tol = degenerate_tol(&self.nodes);
        for (i, (t, &s)) in self.tets.iter().zip(&self.tet_set).enumerate() {
            if let Some(&bad) = t.iter().find(|&&v| v >= n) {
                return Err(MeshError::Format(format!("tet {i} references node {bad} but the mesh has {n} nodes")));
            }
            if s >= self.element_sets.len() {
                return Err(MeshError::Format(format!("tet {i} is in element set {s}, which does not exist")));
            }
            if vol6(&self.nodes, t).abs() / 6.0 <= tol {
                return Err(MeshError::Format(format!("tet {i} {t:?} is degenerate: zero volume")));
            }
        }
        for (name, ids) in &self.node_sets {
            if let Some(&bad) = ids.iter().find(|&&v| v >= n) {
                return Err(MeshError::Format(format!("node set '{name}' references node {bad} but the mesh has {n} nodes")));
            }
        }
        let mut flipped = 0;
        for t in &mut self.tets {
            if vol6(&self.nodes, t) < 0.0 {
                t.swap(1, 2);
                flipped += 1;
            }
        }
        Ok(flipped)
    }

    /// Total volume, as the sum of |tet volume| so it is meaningful before orienting too.
    pub fn volume(&self) -> f64 {
        self.tets.iter().map(|t| vol6(&self.nodes, t).abs() / 6.0).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit cube as 6 positively oriented Kuhn tets around the diagonal 1–8: three in
    /// "cortical" (volume 1), three in "cancellous" (volume 2), the z = 0 face as physical
    /// surface "ankle" (2 triangles). Physical tag 1 is used in dim 2 and dim 3 on purpose:
    /// gmsh physical tags are per dimension. A point element checks that other types are skipped.
    const CUBE_MSH41: &str = "\
$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
3
2 1 \"ankle\"
3 1 \"cortical\"
3 2 \"cancellous\"
$EndPhysicalNames
$Entities
1 0 1 2
1 0 0 0 0
1 0 0 0 1 1 0 1 1 0
1 0 0 0 1 1 1 1 1 0
2 0 0 0 1 1 1 1 2 0
$EndEntities
$Nodes
2 8 1 8
2 1 0 4
1
2
3
4
0 0 0
1 0 0
0 1 0
1 1 0
3 1 0 4
5
6
7
8
0 0 1
1 0 1
0 1 1
1 1 1
$EndNodes
$Elements
4 9 1 9
0 1 15 1
9 1
2 1 2 2
7 1 2 4
8 1 3 4
3 1 4 3
1 1 2 4 8
2 1 3 7 8
3 1 5 6 8
3 2 4 3
4 1 6 2 8
5 1 4 3 8
6 1 7 5 8
$EndElements
";

    /// The same cube in Abaqus form: shuffled, non-contiguous node labels; "cortical" given on
    /// *ELEMENT, "cancellous" by *ELSET GENERATE, an "ALL" set that must not win, a continued
    /// element line, mixed-case keywords and comments.
    const CUBE_INP: &str = "\
** unit cube, 6 tets
*Heading
cube
*NODE, NSET=allnodes
1080, 1, 1, 1
1010, 0, 0, 0
1030, 0, 1, 0
1020, 1, 0, 0
1040, 1, 1, 0
1050, 0, 0, 1
1070, 0, 1, 1
1060, 1, 0, 1
*ELEMENT, TYPE=C3D4, ELSET=cortical
1, 1010, 1020, 1040, 1080
2, 1010, 1030, 1070, 1080
3, 1010, 1050, 1060, 1080
*element, type=c3d4
** the next element is continued on a second line
4, 1010, 1060,
   1020, 1080
5, 1010, 1040, 1030, 1080
6, 1010, 1070, 1050, 1080
*Elset, elset=cancellous, generate
4, 6, 1
*ELSET, ELSET=ALL
cortical, cancellous
*NSET, NSET=ankle
1010, 1020, 1030,
1040
";

    fn set_volumes(m: &TetMesh) -> HashMap<String, f64> {
        let mut v = HashMap::new();
        for (t, &s) in m.tets.iter().zip(&m.tet_set) {
            *v.entry(m.element_sets[s].clone()).or_insert(0.0) += vol6(&m.nodes, t).abs() / 6.0;
        }
        v
    }

    fn node_set_coords(m: &TetMesh, name: &str) -> Vec<[f64; 3]> {
        let ids = &m.node_sets.iter().find(|s| s.0 == name).unwrap_or_else(|| panic!("no node set {name}")).1;
        let mut c: Vec<[f64; 3]> = ids.iter().map(|&i| m.nodes[i]).collect();
        c.sort_by(|a, b| a.partial_cmp(b).unwrap());
        c
    }

    fn line_err(r: Result<TetMesh, MeshError>) -> (usize, String) {
        match r {
            Err(MeshError::Line { line, reason }) => (line, reason),
            other => panic!("expected a line error, got {other:?}"),
        }
    }

    /// Why: the 4.1 reader must map entities to per-dimension physical groups correctly,
    /// otherwise materials or boundary faces end up on the wrong tets.
    #[test]
    fn gmsh41_cube_counts_sets_and_volume() {
        let mut m = read_gmsh(CUBE_MSH41).unwrap();
        assert_eq!(m.nodes.len(), 8);
        assert_eq!(m.tets.len(), 6);
        assert_eq!(m.element_sets, ["cortical", "cancellous"]);
        assert_eq!(m.tet_set, [0, 0, 0, 1, 1, 1]);
        assert_eq!(m.node_sets.len(), 1);
        assert_eq!(m.node_sets[0].0, "ankle");
        assert_eq!(m.node_sets[0].1.len(), 4);
        assert!(node_set_coords(&m, "ankle").iter().all(|p| p[2] == 0.0));
        assert_eq!(m.validate_and_orient(), Ok(0), "hand-written cube is positively oriented");
        assert!((m.volume() - 1.0).abs() < 1e-12);
        let v = set_volumes(&m);
        assert!((v["cortical"] - 0.5).abs() < 1e-12 && (v["cancellous"] - 0.5).abs() < 1e-12);
    }

    /// Why: 2.2 is still what many segmentation pipelines write; it must give the same mesh.
    #[test]
    fn gmsh22_cube_matches_41() {
        let msh22 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n3\n2 1 \"ankle\"\n3 1 \"cortical\"\n3 2 \"cancellous\"\n\
            $EndPhysicalNames\n$Nodes\n8\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 1 1 0\n5 0 0 1\n6 1 0 1\n7 0 1 1\n8 1 1 1\n$EndNodes\n\
            $Elements\n9\n9 15 2 0 1 1\n7 2 2 1 1 1 2 4\n8 2 2 1 1 1 3 4\n1 4 2 1 1 1 2 4 8\n2 4 2 1 1 1 3 7 8\n3 4 2 1 1 1 5 6 8\n\
            4 4 2 2 2 1 6 2 8\n5 4 2 2 2 1 4 3 8\n6 4 2 2 2 1 7 5 8\n$EndElements\n";
        assert_eq!(read_gmsh(msh22).unwrap(), read_gmsh(CUBE_MSH41).unwrap());
    }

    /// Why: the two readers must agree on the same model (up to node order), including label
    /// mapping, GENERATE, continued element lines and "smallest set wins" over an ALL set.
    #[test]
    fn abaqus_cube_matches_gmsh() {
        let a = read_abaqus(CUBE_INP).unwrap();
        let g = read_gmsh(CUBE_MSH41).unwrap();
        assert_eq!(a.nodes.len(), 8);
        assert_eq!(a.tets.len(), 6);
        assert_eq!(a.element_sets, ["cortical", "cancellous"]);
        let (va, vg) = (set_volumes(&a), set_volumes(&g));
        for s in ["cortical", "cancellous"] {
            assert!((va[s] - vg[s]).abs() < 1e-12, "{s}: {} vs {}", va[s], vg[s]);
        }
        assert_eq!(node_set_coords(&a, "ankle"), node_set_coords(&g, "ankle"));
        assert_eq!(node_set_coords(&a, "allnodes").len(), 8);
        assert!((a.volume() - 1.0).abs() < 1e-12);
    }

    /// Why: segmentation tools do not all use the same vertex order; the FE assembly needs
    /// positive Jacobians, so inverted tets must be fixed and counted.
    #[test]
    fn inverted_tet_is_reoriented() {
        let mut m = read_gmsh(&CUBE_MSH41.replace("4 1 6 2 8", "4 1 2 6 8")).unwrap();
        assert!(vol6(&m.nodes, &m.tets[3]) < 0.0);
        assert_eq!(m.validate_and_orient(), Ok(1));
        assert!(m.tets.iter().all(|t| vol6(&m.nodes, t) > 0.0));
        assert!((m.volume() - 1.0).abs() < 1e-12);
        assert_eq!(m.validate_and_orient(), Ok(0), "idempotent");
    }

    /// Why: a typo'd connectivity must point the user at the element line, not fail later.
    #[test]
    fn undefined_node_is_reported_with_line() {
        let (line, why) = line_err(read_gmsh(&CUBE_MSH41.replace("5 1 4 3 8", "5 1 4 3 99")));
        assert_eq!(line, 51);
        assert!(why.contains("99") && why.contains("never defined"), "{why}");
        let (line, why) = line_err(read_abaqus(&CUBE_INP.replace("5, 1010, 1040", "5, 1010, 1041")));
        assert_eq!(line, 21);
        assert!(why.contains("1041") && why.contains("never defined"), "{why}");
    }

    /// Why: a corrupt coordinate must not silently become 0 or NaN.
    #[test]
    fn non_numeric_coordinate() {
        let (line, why) = line_err(read_gmsh(&CUBE_MSH41.replace("1 1 0\n3 1 0 4", "1 1 x\n3 1 0 4")));
        assert_eq!(line, 27);
        assert!(why.contains("non-numeric coordinate 'x'"), "{why}");
        let (line, why) = line_err(read_abaqus(&CUBE_INP.replace("1030, 0, 1, 0", "1030, 0, 1.0.0, 0")));
        assert_eq!(line, 7);
        assert!(why.contains("non-numeric"), "{why}");
    }

    /// Why: a cut-off download or disk-full write must be refused, not read as a smaller mesh.
    #[test]
    fn truncated_and_miscounted_blocks() {
        let cut = &CUBE_MSH41[..CUBE_MSH41.find("0 1 1\n").unwrap()];
        let (line, why) = line_err(read_gmsh(cut));
        assert_eq!(line, cut.lines().count());
        assert!(why.contains("truncated") && why.contains("$EndNodes"), "{why}");
        let no_end = CUBE_MSH41.replace("$EndElements\n", "");
        let (_, why) = line_err(read_gmsh(&no_end));
        assert!(why.contains("truncated") && why.contains("$EndElements"), "{why}");
        // block header announces 4 tets but only 3 follow
        let (line, why) = line_err(read_gmsh(&CUBE_MSH41.replace("3 2 4 3", "3 2 4 4")));
        assert_eq!(line, 53, "the block runs into $EndElements");
        assert!(why.contains("wrong count"), "{why}");
        // total in the $Nodes header disagrees with the blocks
        let (line, why) = line_err(read_gmsh(&CUBE_MSH41.replace("2 8 1 8", "2 9 1 8")));
        assert_eq!(line, 18);
        assert!(why.contains("wrong count"), "{why}");
    }

    /// Why: reading 10-node tets as 4-node ones (or dropping them) would give a wrong model.
    #[test]
    fn quadratic_tets_refused() {
        let msh = CUBE_MSH41.replace("3 2 4 3\n4 1 6 2 8", "3 2 11 3\n4 1 6 2 8 9 10 11 12 13 14 15");
        let (line, why) = line_err(read_gmsh(&msh));
        assert_eq!(line, 49);
        assert!(why.contains("quadratic") && why.contains("not supported yet"), "{why}");
        let (line, why) = line_err(read_abaqus(&CUBE_INP.replace("*element, type=c3d4", "*Element, type=C3D10")));
        assert_eq!(line, 17);
        assert_eq!(why, QUADRATIC);
        let (line, why) = line_err(read_abaqus(&CUBE_INP.replace("*element, type=c3d4", "*ELEMENT, TYPE=C3D8")));
        assert_eq!(line, 17);
        assert!(why.contains("C3D8"), "{why}");
    }

    /// Why: binary MSH must get a clear "re-export as ASCII", not a cryptic parse error.
    #[test]
    fn binary_gmsh_refused() {
        let (line, why) = line_err(read_gmsh("$MeshFormat\n4.1 1 8\n\u{1}\0\0\0\n$EndMeshFormat\n"));
        assert_eq!(line, 2);
        assert!(why.contains("binary"), "{why}");
        assert!(matches!(read_gmsh("solid ascii stl"), Err(MeshError::Line { line: 1, .. })));
    }

    /// Why: a flat tet has a singular Jacobian and would break the stiffness assembly.
    #[test]
    fn degenerate_tet_refused() {
        // nodes 1, 2, 3, 4 all lie on z = 0
        let (line, why) = line_err(read_gmsh(&CUBE_MSH41.replace("5 1 4 3 8", "5 1 4 3 2")));
        assert_eq!(line, 51);
        assert!(why.contains("degenerate"), "{why}");
        let (line, why) = line_err(read_abaqus(&CUBE_INP.replace("6, 1010, 1070, 1050, 1080", "6, 1010, 1070, 1050, 1030")));
        assert_eq!(line, 22);
        assert!(why.contains("degenerate"), "{why}");
        let mut m = read_gmsh(CUBE_MSH41).unwrap();
        m.nodes[7] = [0.5, 0.5, 0.0]; // flattens every tet onto z = 0
        assert!(matches!(m.validate_and_orient(), Err(MeshError::Format(s)) if s.contains("degenerate")));
    }

    /// Optional: real gmsh 4.1 output of a meshed two-material cylinder, with the end face as
    /// a node set. gmsh's own API reports tet counts and volumes per physical group, which the
    /// reader must reproduce. Skipped with a note when no Python with the `gmsh` module is
    /// available; set TIBIAFMU_GMSH_PYTHON or create /tmp/gmsh_venv (`pip install gmsh`).
    #[test]
    fn real_gmsh_cylinder_if_available() {
        let py = std::env::var("TIBIAFMU_GMSH_PYTHON").unwrap_or_else(|_| "/tmp/gmsh_venv/bin/python".into());
        if !std::path::Path::new(&py).exists() {
            eprintln!("skipped: no gmsh Python at {py}");
            return;
        }
        let out = std::env::temp_dir().join(format!("tibiafmu_cyl_{}.msh", std::process::id()));
        let script = r#"
import sys, gmsh
gmsh.initialize(); gmsh.option.setNumber("General.Terminal", 0)
inner = gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, 10, 0.5)
outer = gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, 10, 1.0)
gmsh.model.occ.fragment([(3, outer)], [(3, inner)])
gmsh.model.occ.synchronize()
vols = sorted(gmsh.model.getEntities(3), key=lambda e: gmsh.model.occ.getMass(*e))
gmsh.model.addPhysicalGroup(3, [vols[0][1]], name="cancellous")
gmsh.model.addPhysicalGroup(3, [vols[1][1]], name="cortical")
bottom = [s for d, s in gmsh.model.getEntities(2) if abs(gmsh.model.occ.getCenterOfMass(2, s)[2]) < 1e-9]
gmsh.model.addPhysicalGroup(2, bottom, name="ankle")
gmsh.option.setNumber("Mesh.MeshSizeMax", 0.3)
gmsh.model.mesh.generate(3)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.write(sys.argv[1])
tags, xyz, _ = gmsh.model.mesh.getNodes()
p = {int(t): xyz[3 * i:3 * i + 3] for i, t in enumerate(tags)}
for dim, tag in gmsh.model.getPhysicalGroups():
    name = gmsh.model.getPhysicalName(dim, tag)
    if dim == 2:
        print(name, len(gmsh.model.mesh.getNodesForPhysicalGroup(2, tag)[0]), 0)
        continue
    n, v = 0, 0.0
    for e in gmsh.model.getEntitiesForPhysicalGroup(3, tag):
        conn = gmsh.model.mesh.getElementsByType(4, e)[1]
        for i in range(0, len(conn), 4):
            a, b, c, d = (p[int(k)] for k in conn[i:i + 4])
            u = [b[j] - a[j] for j in range(3)]; w = [c[j] - a[j] for j in range(3)]; z = [d[j] - a[j] for j in range(3)]
            v += abs(u[0] * (w[1] * z[2] - w[2] * z[1]) - u[1] * (w[0] * z[2] - w[2] * z[0]) + u[2] * (w[0] * z[1] - w[1] * z[0])) / 6
            n += 1
    print(name, n, repr(v))
gmsh.finalize()
"#;
        let run = std::process::Command::new(&py).arg("-c").arg(script).arg(&out).output();
        let Ok(run) = run.as_ref().map_err(|e| e.to_string()).and_then(|o| {
            if o.status.success() {
                Ok(o)
            } else {
                Err(String::from_utf8_lossy(&o.stderr).into())
            }
        }) else {
            eprintln!("skipped: gmsh script failed: {run:?}");
            return;
        };
        let text = std::fs::read_to_string(&out).unwrap();
        let _ = std::fs::remove_file(&out);
        let mut m = read_gmsh(&text).unwrap();
        m.validate_and_orient().unwrap();
        let v = set_volumes(&m);
        for row in String::from_utf8_lossy(&run.stdout).lines() {
            let f: Vec<&str> = row.split_whitespace().collect();
            let (name, count, vol): (&str, usize, f64) = (f[0], f[1].parse().unwrap(), f[2].parse().unwrap());
            if name == "ankle" {
                let ankle = node_set_coords(&m, name);
                assert_eq!(ankle.len(), count);
                assert!(ankle.iter().all(|p| p[2].abs() < 1e-9), "ankle nodes must lie on z = 0");
            } else {
                let set = m.element_sets.iter().position(|s| s == name).unwrap();
                assert_eq!(m.tet_set.iter().filter(|&&s| s == set).count(), count, "{name}");
                assert!((v[name] / vol - 1.0).abs() < 1e-12, "{name}: {} vs gmsh {vol}", v[name]);
            }
        }
        // faceted cylinder of radius 1, length 10: a few percent below π·10
        assert!((m.volume() / (std::f64::consts::PI * 10.0) - 1.0).abs() < 0.03);
        eprintln!("gmsh cylinder: {} nodes, {} tets, volumes {v:?}", m.nodes.len(), m.tets.len());
    }
}
