//! A bandwidth-reducing numbering of a symmetric pencil's unknowns: reverse Cuthill–McKee
//! (Cuthill & McKee 1969; George & Liu, *Computer Solution of Large Sparse Positive Definite
//! Systems*, 1981, §4.3) on the union of the nonzero patterns of K and M.
//!
//! A beam numbered node by node is already banded; an assembly that appends a second beam
//! (coupled to the first along its length) or a point mass after it is not, and RCM
//! interleaves them by where they couple.

use nalgebra::DMatrix;

use super::SymBand;

/// A numbering and the half bandwidth it gives.
#[derive(Clone, Debug, PartialEq)]
pub struct BandOrdering {
    /// `order[new] = old`.
    pub order: Vec<usize>,
    /// `position[old] = new`.
    pub position: Vec<usize>,
    /// Half bandwidth of both matrices in the new numbering.
    pub half_bandwidth: usize,
    /// The uncoupled parts (connected components), as ranges of the new numbering.
    pub components: Vec<std::ops::Range<usize>>,
}

impl BandOrdering {
    /// Reverse Cuthill–McKee of the pattern of `a` ∪ `b` (square, same size, symmetric
    /// patterns). Each connected component is started from a pseudo-peripheral unknown
    /// (the far end of repeated breadth-first searches), its unknowns numbered level by
    /// level, neighbours by increasing degree; the whole order is then reversed.
    pub fn reverse_cuthill_mckee(a: &DMatrix<f64>, b: &DMatrix<f64>) -> BandOrdering {
        let n = a.nrows();
        let adj: Vec<Vec<usize>> = (0..n).map(|i| (0..n).filter(|&j| j != i && (a[(i, j)] != 0.0 || b[(i, j)] != 0.0)).collect()).collect();
        let mut order = Vec::with_capacity(n);
        let mut seen = vec![false; n];
        let mut sizes = Vec::new();
        // Cuthill–McKee numbering of `start`'s component, appended to `out`
        let bfs = |start: usize, seen: &mut [bool], out: &mut Vec<usize>| {
            let first = out.len();
            seen[start] = true;
            out.push(start);
            let mut head = first;
            while head < out.len() {
                let v = out[head];
                head += 1;
                let mut next: Vec<usize> = adj[v].iter().copied().filter(|&u| !seen[u]).collect();
                next.sort_by_key(|&u| (adj[u].len(), u));
                for u in next {
                    seen[u] = true;
                    out.push(u);
                }
            }
        };
        for s in 0..n {
            if seen[s] {
                continue;
            }
            // pseudo-peripheral start (George & Liu §4.3.2): from the component's
            // minimum-degree unknown, move to a least-degree unknown of the deepest level
            // while that makes the level structure deeper
            let (comp, _, _) = levels(&adj, s, &seen);
            let mut start = *comp.iter().min_by_key(|&&u| (adj[u].len(), u)).expect("a component has an unknown");
            let (_, mut depth, mut far) = levels(&adj, start, &seen);
            loop {
                let (_, d, f) = levels(&adj, far, &seen);
                if d <= depth {
                    break;
                }
                (start, depth, far) = (far, d, f);
            }
            let before = order.len();
            bfs(start, &mut seen, &mut order);
            sizes.push(order.len() - before);
        }
        order.reverse();
        let mut components = Vec::new();
        let mut at = 0;
        for size in sizes.into_iter().rev() {
            components.push(at..at + size);
            at += size;
        }
        let mut position = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            position[old] = new;
        }
        let half_bandwidth =
            (0..n).flat_map(|i| adj[i].iter().map(move |&j| (i, j))).map(|(i, j)| position[i].abs_diff(position[j])).max().unwrap_or(0);
        BandOrdering { order, position, half_bandwidth, components }
    }

    /// The lower band of `a` in the new numbering.
    pub fn band(&self, a: &DMatrix<f64>) -> SymBand<f64> {
        let (n, b) = (self.order.len(), self.half_bandwidth);
        let mut out = SymBand::zeros(n, b);
        for i in 0..n {
            for j in i.saturating_sub(b)..=i {
                out.data[i * (b + 1) + i - j] = a[(self.order[i], self.order[j])];
            }
        }
        out
    }
}

/// The component of `start` (unknowns marked in `blocked` excluded), its breadth-first depth
/// from `start`, and a least-degree unknown of the deepest level.
fn levels(adj: &[Vec<usize>], start: usize, blocked: &[bool]) -> (Vec<usize>, usize, usize) {
    let mut level = vec![usize::MAX; adj.len()];
    level[start] = 0;
    let mut comp = vec![start];
    let mut head = 0;
    while head < comp.len() {
        let v = comp[head];
        head += 1;
        for &u in &adj[v] {
            if level[u] == usize::MAX && !blocked[u] {
                level[u] = level[v] + 1;
                comp.push(u);
            }
        }
    }
    let depth = level[comp[comp.len() - 1]];
    let far = comp.iter().copied().filter(|&u| level[u] == depth).min_by_key(|&u| (adj[u].len(), u)).unwrap_or(start);
    (comp, depth, far)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shuffled_chain_gets_its_bandwidth_back() {
        // A tridiagonal chain numbered by a fixed shuffle has a wide band; RCM finds 1 again,
        // and the band it extracts holds every entry of the matrix.
        let n = 30;
        let perm: Vec<usize> = (0..n).map(|i| (i * 7) % n).collect();
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n {
            a[(perm[i], perm[i])] = 2.0 + i as f64;
            if i + 1 < n {
                a[(perm[i], perm[i + 1])] = -1.0;
                a[(perm[i + 1], perm[i])] = -1.0;
            }
        }
        let o = BandOrdering::reverse_cuthill_mckee(&a, &DMatrix::zeros(n, n));
        assert_eq!(o.half_bandwidth, 1);
        assert_eq!(o.components, vec![0..n]);
        let band = o.band(&a);
        for i in 0..n {
            for j in 0..n {
                assert_eq!(band.get(o.position[i], o.position[j]), a[(i, j)]);
            }
        }
    }
}
