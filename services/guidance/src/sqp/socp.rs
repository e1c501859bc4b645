//! The data of the SQP's subproblem, apart from how it is assembled: the persistent Clarabel
//! solver with A's fixed pattern, the emitter that fills A in one order, a linearisation's
//! blocks, and the CSC pattern of a list of entries.

use crate::model::State;
use clarabel::solver::DefaultSolver;
use nalgebra::SMatrix;

pub(super) struct Subproblem {
    /// Clarabel's solver, when it is the QP solver.
    pub(super) solver: Option<DefaultSolver<f64>>,
    /// (row, column) of each emitted A entry, in emission order.
    pub(super) entries: Vec<(usize, usize)>,

    /// Position of each emitted A entry in the CSC value array.
    pub(super) perm: Vec<usize>,
    pub(super) nzval: Vec<f64>,
    pub(super) rows: usize,
    pub(super) eq_rows: usize,
}

/// Emits A's entries in one fixed order: first to record the pattern, then every iteration
/// to fill the values, so the two can never disagree.
pub(super) struct Emitter<'a> {
    pub(super) entries: Option<&'a mut Vec<(usize, usize)>>,
    pub(super) values: &'a mut Vec<f64>,
}

impl Emitter<'_> {
    pub(super) fn put(&mut self, row: usize, col: usize, v: f64) {
        if let Some(e) = self.entries.as_deref_mut() {
            e.push((row, col));
        }
        self.values.push(v);
    }
}

/// Linearisation of the constraints at one iterate: per stage x_{j+1} predicted from
/// (x_j, z_j), d/dx_j and d/dz_j; and |c|_1, |c|_inf of (25) there.
pub(super) struct Linearisation {
    pub(super) dyn_: Vec<(State, SMatrix<f64, 12, 12>, SMatrix<f64, 12, 12>)>,
    pub(super) violation: (f64, f64),
}

/// The CSC pattern of entries given in emission order: for each entry its position in the
/// value array, and the column pointers and row indices.
pub(super) fn csc_pattern(
    entries: &[(usize, usize)],
    ncols: usize,
) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by_key(|&k| (entries[k].1, entries[k].0));
    let mut perm = vec![0; entries.len()];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut colptr = vec![0; ncols + 1];
    for (pos, &k) in order.iter().enumerate() {
        perm[k] = pos;
        rowval.push(entries[k].0);
        colptr[entries[k].1 + 1] += 1;
    }
    for c in 0..ncols {
        colptr[c + 1] += colptr[c];
    }
    (perm, colptr, rowval)
}
