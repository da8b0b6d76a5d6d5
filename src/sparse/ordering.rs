//! Fill-reducing orderings for the sparse Cholesky of a solid bone.
//!
//! The default is METIS's multilevel nested dissection; faer's own approximate minimum degree
//! (AMD) is kept as an option. For a long slender body a geometric
//! nested dissection is natural: cut the mesh across its longest extent (for a tibia, across
//! the shaft, where a cut costs one cross-section of DOFs), order both halves first and the
//! separator last, and recurse — the halves become stubby and are then cut along their own
//! longest extent. The separator is a graph separator (the DOFs on one side of the cutting
//! plane that couple to the other side), so the ordering is valid for any mesh; coordinates
//! only guide where to cut.

use crate::sparse::PencilPattern;

/// How to order the unknowns before the Cholesky.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Ordering {
    /// faer's approximate minimum degree.
    Amd,
    /// Geometric nested dissection from the position of each unknown (its node's coordinates;
    /// one entry per matrix row, in row order).
    Coordinates(Vec<[f64; 3]>),
    /// A given elimination order: `order[k]` is the row eliminated k-th.
    Custom(Vec<usize>),
    /// METIS multilevel nested dissection (`METIS_NodeND`) of the matrix graph: vertex
    /// separators found by graph coarsening, which follow the mesh's narrow places without
    /// coordinates (for the tibia, fewer factor entries than AMD — see the README). AMD above
    /// [`METIS_LIMIT`] unknowns.
    #[default]
    Metis,
}

/// Above this many unknowns [`Ordering::Metis`] means AMD: on the 1M-DOF tube METIS spent
/// over ten minutes in its minimum-degree leaves (AMD and the geometric dissection take
/// seconds there and fill alike, 975M / 972M entries).
pub const METIS_LIMIT: usize = 500_000;

/// Sets at or below this size are not dissected further but ordered by AMD.
const LEAF: usize = 20000;

impl Ordering {
    /// The restriction of this ordering to the rows `keep` (in that order), e.g. the interior
    /// unknowns of a Craig–Bampton reduction. `None` if the ordering does not cover them.
    pub fn restricted(&self, keep: &[usize], n_full: usize) -> Option<Ordering> {
        match self {
            Ordering::Amd => Some(Ordering::Amd),
            Ordering::Metis => Some(Ordering::Metis),
            Ordering::Coordinates(c) => {
                if c.len() != n_full {
                    return None;
                }
                Some(Ordering::Coordinates(keep.iter().map(|&i| c[i]).collect()))
            }
            Ordering::Custom(order) => {
                if order.len() != n_full {
                    return None;
                }
                let mut new_index = vec![usize::MAX; n_full];
                for (k, &i) in keep.iter().enumerate() {
                    new_index[i] = k;
                }
                Some(Ordering::Custom(order.iter().filter_map(|&i| new_index.get(i).copied().filter(|&k| k != usize::MAX)).collect()))
            }
        }
    }

    /// `(forward, inverse)` permutation arrays for faer, or `None` for AMD or a bad input.
    pub fn permutation(&self, pattern: &PencilPattern) -> Option<(Vec<usize>, Vec<usize>)> {
        match self {
            Ordering::Amd => None,
            Ordering::Metis if pattern.n > METIS_LIMIT => None,
            Ordering::Metis => permutation(&metis_nested_dissection(pattern)?, pattern.n),
            Ordering::Custom(order) => permutation(order, pattern.n),
            Ordering::Coordinates(c) => {
                if c.len() != pattern.n || c.iter().flatten().any(|v| !v.is_finite()) {
                    return None;
                }
                permutation(&nested_dissection(pattern, c), pattern.n)
            }
        }
    }
}

/// Checks that `order` is a permutation of 0..n and returns `(order, inverse)`.
pub fn permutation(order: &[usize], n: usize) -> Option<(Vec<usize>, Vec<usize>)> {
    if order.len() != n {
        return None;
    }
    let mut inv = vec![usize::MAX; n];
    for (k, &i) in order.iter().enumerate() {
        if i >= n || inv[i] != usize::MAX {
            return None;
        }
        inv[i] = k;
    }
    Some((order.to_vec(), inv))
}

/// METIS nested dissection of the pattern's graph (diagonal dropped): the elimination order,
/// or `None` if the graph is too large for METIS's 32-bit indices or METIS fails.
pub fn metis_nested_dissection(p: &PencilPattern) -> Option<Vec<usize>> {
    let n = p.n;
    let mut xadj: Vec<metis_sys::idx_t> = Vec::with_capacity(n + 1);
    let mut adjncy: Vec<metis_sys::idx_t> = Vec::with_capacity(p.nnz().saturating_sub(n));
    xadj.push(0);
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            if i != j {
                adjncy.push(metis_sys::idx_t::try_from(i).ok()?);
            }
        }
        xadj.push(metis_sys::idx_t::try_from(adjncy.len()).ok()?);
    }
    let mut nvtxs = metis_sys::idx_t::try_from(n).ok()?;
    if n == 0 {
        return Some(Vec::new());
    }
    let (mut perm, mut iperm) = (vec![0 as metis_sys::idx_t; n], vec![0 as metis_sys::idx_t; n]);
    // METIS keeps its random-number state in globals: one call at a time in the process
    static METIS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = METIS.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: xadj/adjncy form a valid CSR graph of nvtxs vertices without self loops (the
    // pattern stores both triangles, so it is symmetric); perm and iperm hold nvtxs entries;
    // null vertex weights and options select METIS's defaults.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    (status == metis_sys::rstatus_et_METIS_OK).then(|| perm.iter().map(|&i| i as usize).collect())
}

/// Geometric nested dissection of the pattern's graph: elimination order (row eliminated k-th).
pub fn nested_dissection(pattern: &PencilPattern, coords: &[[f64; 3]]) -> Vec<usize> {
    let n = pattern.n;
    let mut out = Vec::with_capacity(n);
    // side[i]: scratch label used while splitting one set
    let mut side = vec![0u8; n];
    let all: Vec<usize> = (0..n).collect();
    dissect(pattern, coords, all, &mut side, &mut out);
    out
}

fn dissect(p: &PencilPattern, coords: &[[f64; 3]], mut set: Vec<usize>, side: &mut [u8], out: &mut Vec<usize>) {
    if set.len() <= LEAF {
        leaf_amd(p, set, side, out);
        return;
    }
    // cut across the longest extent of the set's bounding box, at the median
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in &set {
        for d in 0..3 {
            lo[d] = lo[d].min(coords[i][d]);
            hi[d] = hi[d].max(coords[i][d]);
        }
    }
    let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap();
    let mid = set.len() / 2;
    set.select_nth_unstable_by(mid, |&a, &b| coords[a][axis].total_cmp(&coords[b][axis]).then(a.cmp(&b)));
    // unknowns at one point (a node's x, y, z) must not straddle the cut: move the cut to
    // the end of the run of equal coordinates
    let cut_value = coords[set[mid]][axis];
    let (mut left, mut right): (Vec<usize>, Vec<usize>) = set.iter().partition(|&&i| coords[i][axis] < cut_value);
    if left.is_empty() {
        // more than half the set sits on one plane: split it by index instead
        right.sort_unstable();
        left = right.split_off(right.len() / 2);
        std::mem::swap(&mut left, &mut right);
    }
    drop(set);
    for &i in &right {
        side[i] = 2;
    }
    for &i in &left {
        side[i] = 1;
    }
    // separator: left unknowns coupled to the right
    let mut separator = Vec::new();
    let mut interior = Vec::with_capacity(left.len());
    for &i in &left {
        let touches = p.row_idx[p.col_ptr[i]..p.col_ptr[i + 1]].iter().any(|&j| side[j] == 2);
        if touches {
            separator.push(i);
        } else {
            interior.push(i);
        }
    }
    for &i in left.iter().chain(&right) {
        side[i] = 0;
    }
    drop(left);
    if interior.is_empty() && right.len() <= separator.len() {
        // no progress possible (dense coupling): order the whole set by AMD
        let mut all = separator;
        all.extend(right);
        leaf_amd(p, all, side, out);
        return;
    }
    dissect(p, coords, interior, side, out);
    dissect(p, coords, right, side, out);
    out.extend(separator);
}

/// Appends `set` in the AMD order of its induced subgraph. `mark` is scratch (all zero).
fn leaf_amd(p: &PencilPattern, set: Vec<usize>, mark: &mut [u8], out: &mut Vec<usize>) {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::amd;
    use faer::sparse::SymbolicSparseColMat;
    let n = set.len();
    if n <= 2 {
        out.extend(set);
        return;
    }
    // local numbering through a map stored in a temporary vector (sets are small)
    let mut local = std::collections::HashMap::with_capacity(n);
    for (k, &i) in set.iter().enumerate() {
        local.insert(i, k);
        mark[i] = 3;
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0usize);
    for &j in &set {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            if mark[i] == 3 {
                row_idx.push(local[&i]);
            }
        }
        col_ptr.push(row_idx.len());
    }
    for &i in &set {
        mark[i] = 0;
    }
    let nnz = row_idx.len();
    let a = SymbolicSparseColMat::new_unsorted_checked(n, n, col_ptr, None, row_idx);
    let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
    let mut mem = MemBuffer::new(amd::order_maybe_unsorted_scratch::<usize>(n, nnz));
    match amd::order_maybe_unsorted(&mut fwd, &mut inv, a.as_ref(), amd::Control::default(), MemStack::new(&mut mem)) {
        Ok(_) => out.extend(fwd.iter().map(|&k| set[k])),
        Err(_) => out.extend(set),
    }
}
