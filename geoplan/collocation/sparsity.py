"""Sparsity bookkeeping of the NLP: maps from stacked per-interval and per-check blocks into the
nonzeros of its Hessian and constraint Jacobian, and the clearance check points.

Variables are vec(control): variable j is joint j mod k at column j // k. Each map is a constant
sparse matrix built once per mesh (numpy index arithmetic, no symbolic sparsity products).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..path import bezier_basis, gauss_legendre


def sparse_constant(matrix: np.ndarray) -> ca.DM:
    """A constant matrix with its zeros left out of the sparsity pattern (ca.DM(array) keeps
    them, which makes every product with it look dense to CasADi's derivatives)."""
    return ca.sparsify(ca.DM(matrix))


@cache
def check_points(intervals: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Value basis (columns, checks) and s of the clearance checks: every mesh node and Gauss
    point (the path there is linear in the control points)."""
    tau, h, columns = gauss_legendre(d)[0], 1.0 / intervals, intervals * d + 1
    value = np.zeros((columns, intervals * d))  # at every Gauss point
    for i in range(intervals):
        value[i * d: i * d + d + 1, i * d: i * d + d] = bezier_basis(d, tau, 0).T
    basis, s_check = [], []
    for i in range(intervals + 1):
        node = np.zeros(columns)
        node[min(i * d, columns - 1)] = 1.0
        basis.append(node)
        s_check.append(i * h)
        if i < intervals:
            basis.extend(value[:, i * d: i * d + d].T)
            s_check.extend((i + tau) * h)
    return np.array(basis).T, np.array(s_check)


@cache
def clearance_maps(k: int, d: int, intervals: int, n_conditions: int,
                    entries: tuple) -> tuple[ca.DM, ca.Sparsity, ca.DM]:
    """:func:`_jacobian_scatter` and :func:`_value_scatter` of a mesh's clearance checks: the
    same for every active set of rows, so built once."""
    return clearance_maps_at(check_points(intervals, d)[0], k, n_conditions, entries,
                             hessian_scatter(k, d, intervals)[1])


def clearance_maps_at(check_value: np.ndarray, k: int, n_conditions: int, entries: tuple,
                      hessian_pattern: ca.Sparsity) -> tuple[ca.DM, ca.Sparsity, ca.DM]:
    """:func:`clearance_maps` of the checks whose value basis is ``check_value`` (columns,
    checks): some of a mesh's, for an active set of rows."""
    spread, pattern = _jacobian_scatter(check_value, k, n_conditions, entries)
    return spread, pattern, _value_scatter(check_value, k, hessian_pattern)


def _jacobian_scatter(check_value: np.ndarray, k: int, n_conditions: int,
                      entries: tuple) -> tuple[ca.DM, ca.Sparsity]:
    """The map from the stacked per-check Jacobian nonzeros (at (rows, columns) ``entries`` of
    the n_conditions x k Jacobian in q_a), check after check, to the nonzeros of the clearance
    constraints' Jacobian in vec(control), and its sparsity.

    Constraint (condition i, check c) is row i + n_conditions c; variable (joint a, column m) is
    a + k m; q_a at check c is sum_m control[:, m] check_value[m, c], so that entry is
    check_value[m, c] times the check's d clearance_i / d q_a."""
    columns, checks = check_value.shape
    m, c = np.nonzero(check_value)
    i, a = (np.asarray(e)[None, :] for e in entries)
    per_check = i.shape[1]
    rows, cols, sources, coefs = np.broadcast_arrays(
        i + n_conditions * c[:, None], a + k * m[:, None],
        np.arange(per_check)[None, :] + per_check * c[:, None], check_value[m, c][:, None])
    rows, cols = rows.ravel(), cols.ravel()
    pattern = ca.Sparsity.triplet(n_conditions * checks, k * columns, rows.tolist(), cols.tolist())
    targets = np.searchsorted(_pattern_keys(pattern), cols * pattern.size1() + rows)
    return sparse_map(targets, sources.ravel(), coefs.ravel(), (pattern.nnz(), per_check * checks)), pattern


def _value_scatter(check_value: np.ndarray, k: int, pattern: ca.Sparsity) -> ca.DM:
    """Map from stacked k x k Hessians in q_a at the checks into the pattern's nonzeros: the
    Hessian at check c adds into the entries of the control columns m its path point weights,
    times check_value[m, c] check_value[m', c] (checks grouped by their number of columns)."""
    size, keys_p = pattern.size1(), _pattern_keys(pattern)
    check_of, column_of = np.nonzero(check_value.T)  # each weight's check and column, by check
    counts = np.bincount(check_of, minlength=check_value.shape[1])
    a = np.arange(k)
    targets, sources, coefs = [], [], []
    for count in np.unique(counts[counts > 0]):
        group = np.flatnonzero(counts == count)                      # (g,) checks
        m = column_of[np.isin(check_of, group)].reshape(len(group), count)  # their columns
        coef = check_value[m, group[:, None]]                        # (g, count)
        rows, cols, source, value = np.broadcast_arrays(
            a[None, :, None, None, None] + k * m[:, None, None, :, None],   # (g, a, b, r, t)
            a[None, None, :, None, None] + k * m[:, None, None, None, :],
            (a[:, None] + k * a[None, :])[None, :, :, None, None] + (k * k * group)[:, None, None, None, None],
            (coef[:, :, None] * coef[:, None, :])[:, None, None])
        keep = rows <= cols
        targets.append(np.searchsorted(keys_p, cols[keep] * size + rows[keep]))
        sources.append(source[keep])
        coefs.append(value[keep])
    return sparse_map(np.concatenate(targets), np.concatenate(sources), np.concatenate(coefs),
                       (pattern.nnz(), k * k * check_value.shape[1]))


def block_scatter(pattern: ca.Sparsity, offset: int, k: int) -> ca.DM:
    """Map from a dense k x k block at rows and columns offset..offset+k (column-major) into the
    nonzeros of the upper-triangular ``pattern`` (its lower half dropped)."""
    size, keys_p = pattern.size1(), _pattern_keys(pattern)
    rows, cols = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    rows, cols = rows.ravel(order="F"), cols.ravel(order="F")
    keep = rows <= cols
    targets = np.searchsorted(keys_p, (cols[keep] + offset) * size + rows[keep] + offset)
    return sparse_map(targets, np.flatnonzero(keep), np.ones(keep.sum()), (pattern.nnz(), k * k))


def sparse_map(targets: np.ndarray, sources: np.ndarray, coefs: np.ndarray,
                shape: tuple[int, int]) -> ca.DM:
    """The sparse matrix with entries coefs at (targets, sources), duplicates summed."""
    keys, inverse = np.unique(sources * shape[0] + targets, return_inverse=True)  # column-major
    data = np.bincount(inverse.ravel(), weights=coefs)
    rows, cols = keys % shape[0], keys // shape[0]
    colind = np.searchsorted(cols, np.arange(shape[1] + 1))
    return ca.DM(ca.Sparsity(shape[0], shape[1], colind.tolist(), rows.tolist()), data)


def _pattern_keys(pattern: ca.Sparsity) -> np.ndarray:
    """col * size + row of each nonzero, in nonzero order (sorted): searchsorted finds a pair."""
    rows, cols = pattern.get_triplet()
    return np.array(cols) * pattern.size1() + np.array(rows)


@cache
def hessian_scatter(k: int, d: int, intervals: int) -> tuple[ca.DM, ca.Sparsity]:
    """The map from the stacked interval Hessian blocks (m x m, m = k (d + 1), column-major,
    interval after interval) to the nonzeros of the NLP Hessian's upper triangle, and that
    triangle's sparsity pattern.

    Variables are vec(control): variable j is joint j mod k at column j // k, and interval I
    owns the m consecutive variables from k d I. So column j of the pattern holds exactly the
    rows lo_j..j, lo_j the first variable of the earliest interval using j's column: the
    pattern and every entry's place in it follow without sorting."""
    m, size = k * (d + 1), k * (intervals * d + 1)
    column = np.arange(size) // k
    lo = k * d * np.maximum((column - 1) // d, 0)
    counts = np.arange(size) - lo + 1
    colptr = np.concatenate([[0], np.cumsum(counts)])
    rows = np.arange(colptr[-1]) - np.repeat(colptr[:-1] - lo, counts)
    pattern = ca.Sparsity(size, size, colptr.tolist(), rows.tolist())
    l1, l2 = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    upper = (l1 <= l2).ravel(order="F")                      # sources in column-major order
    offset = (k * d * np.arange(intervals))[:, None]
    row, col = offset + l1.ravel(order="F")[upper], offset + l2.ravel(order="F")[upper]
    targets = (colptr[col] + row - lo[col]).ravel()
    sources = (np.arange(intervals)[:, None] * m * m + np.flatnonzero(upper)[None, :]).ravel()
    colind = np.searchsorted(sources, np.arange(intervals * m * m + 1))  # one entry a source at most
    shape = (pattern.nnz(), intervals * m * m)
    return ca.DM(ca.Sparsity(*shape, colind.tolist(), targets.tolist()), ca.DM(np.ones(len(targets)))), pattern


