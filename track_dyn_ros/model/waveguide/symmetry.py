"""Symmetry of waveguide matrices: invariant subspaces (the mirror y -> -y of a rail section gives
two halves; decoupled parts of the DOFs give separate blocks) that the solver treats separately.
Found from the matrices alone (colour refinement of their sparsity and values, then an
involution with signs), checked to round-off."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components

from track_dyn_ros.model.waveguide.waves import WaveguideMatrices

_QUANTUM = 1e-10         # entries closer than this fraction of the largest one count as equal
_NEGLIGIBLE = 1e-13      # entries below this fraction of the largest one are round-off
_SYMMETRY_RTOL = 1e-11   # a found symmetry must hold to this fraction of the largest entry
_MAX_INDIVIDUALISATIONS = 8


@dataclass(frozen=True, eq=False)
class SymmetryBlock:
    """One invariant subspace of a waveguide: ``basis`` (n, n_b) real orthonormal (sparse; None
    stands for the identity), ``matrices`` the waveguide restricted to it (Q^T K Q, again a
    :class:`WaveguideMatrices`),
    ``label`` how it was found: a path of 'c<k>' (k-th decoupled part) and '+'/'-' (symmetric /
    antisymmetric under a signed-permutation symmetry such as the mirror y -> -y of a section)."""

    basis: sp.csr_matrix | None
    matrices: WaveguideMatrices
    label: str


def symmetry_blocks(matrices: WaveguideMatrices, *, max_depth: int = 4) -> list[SymmetryBlock]:
    """Split a waveguide into invariant subspaces that the solver can treat separately.

    Two kinds of structure are found from the matrices alone (no geometry):

    * decoupled parts: connected components of the joint sparsity graph of K2, K1, K0, M;
    * a signed-permutation involution R (R e_i = s_i e_pi(i), pi o pi = id) with R^T A R = A for
      all four matrices, e.g. the mirror y -> -y of a symmetric section (u_x, u_z of node k go to
      those of the mirror node, u_y to minus it). Candidate pairings come from colour refinement
      (Weisfeiler-Lehman) of the graph with entry magnitudes as edge labels; the signs are then
      propagated along a spanning tree and the symmetry is verified on every entry, so a wrong
      guess is rejected, never used. The blocks are R's +1 and -1 eigenspaces (n/2 each, so the
      eigenproblem per frequency costs ~1/4).

    Both are applied recursively (up to ``max_depth`` symmetry levels, e.g. the two mirrors of a
    rectangle). A waveguide without such structure gives one block with the identity basis.
    """
    n = matrices.n_dofs
    out: list[SymmetryBlock] = []

    def recurse(mats: WaveguideMatrices, basis: sp.csr_matrix, label: str, depth: int) -> None:
        pattern = _union_pattern(mats)
        n_comp, comp = connected_components(pattern, directed=False)
        if n_comp > 1:
            for c in range(n_comp):
                idx = np.flatnonzero(comp == c)
                select = sp.csr_matrix((np.ones(len(idx)), (idx, np.arange(len(idx)))),
                                       shape=(mats.n_dofs, len(idx)))
                recurse(_transformed(mats, select), (basis @ select).tocsr(), f"{label}c{c}", depth)
            return
        found = _find_involution(mats, pattern) if depth < max_depth and mats.n_dofs >= 2 else None
        if found is None:
            out.append(SymmetryBlock(basis, mats, label))
            return
        for sign, q in zip("+-", _eigenspace_bases(*found)):
            if q.shape[1]:
                recurse(_transformed(mats, q), (basis @ q).tocsr(), label + sign, depth + 1)

    recurse(matrices, sp.identity(n, format="csr"), "", 0)
    return out


def _transformed(mats: WaveguideMatrices, q: sp.csr_matrix) -> WaveguideMatrices:
    qt = q.T.tocsr()
    qc = q.tocsc()
    parity = mats.parity[qc.indices[qc.indptr[:-1]]]   # every basis vector has one parity
    return WaveguideMatrices(K2=qt @ mats.K2 @ q, K1=qt @ mats.K1 @ q, K0=qt @ mats.K0 @ q,
                             M=qt @ mats.M @ q, parity=parity)


def _union_pattern(mats: WaveguideMatrices) -> sp.csr_matrix:
    """Joint sparsity pattern of the four matrices, without round-off residue: an entry counts
    if it exceeds _NEGLIGIBLE times the largest entry of its matrix (assembly leaves ~1e-18 of
    cancelled element contributions where the exact value is zero, not mirror-symmetrically)."""
    total = None
    for mat in (mats.K2, mats.K1, mats.K0, mats.M):
        scale = abs(mat).max() if mat.nnz else 0.0
        if scale == 0:
            continue
        part = abs(mat) / scale
        part.data[part.data <= _NEGLIGIBLE] = 0.0
        total = part if total is None else total + part
    pattern = sp.csr_matrix(total if total is not None else (mats.M.shape))
    pattern.eliminate_zeros()
    pattern.sort_indices()
    return pattern


def _magnitude_classes(values: np.ndarray) -> np.ndarray:
    """Integer class of each value: sorted values closer than _QUANTUM to their neighbour share a
    class (single linkage; rounding to a grid would split equal values lying on a grid midpoint,
    which structured meshes produce)."""
    order = np.argsort(values, kind="stable")
    breaks = np.r_[0, np.diff(values[order]) > _QUANTUM]
    classes = np.empty(len(values), np.int64)
    classes[order] = np.cumsum(breaks)
    return classes


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser (a good 64-bit hash), wrapping uint64 arithmetic."""
    x = np.asarray(x, np.uint64).copy()
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return x


def _colour_refinement(colours, rows, cols, labels, n):
    """Refine a DOF colouring until stable: colour <- (colour, multiset of (edge label, colour of
    neighbour)); the multiset is hashed as a wrapping sum of 64-bit hashes."""
    n_colours = colours.max() + 1
    while True:
        edge = _mix64(labels.astype(np.uint64) * np.uint64(n + 1) + colours[cols].astype(np.uint64))
        row_hash = np.zeros(n, np.uint64)
        np.add.at(row_hash, rows, edge)
        combined = _mix64(_mix64(colours.astype(np.uint64)) ^ row_hash)
        _, new = np.unique(combined, return_inverse=True)
        new = new.ravel()
        if new.max() + 1 == n_colours:
            return new
        colours, n_colours = new, new.max() + 1


def _find_involution(mats: WaveguideMatrices, pattern: sp.csr_matrix):
    """(perm, signs) of a non-trivial signed-permutation involution symmetry, or None."""
    n = mats.n_dofs
    coo = pattern.tocoo()
    rows, cols = coo.row.astype(np.int64), coo.col.astype(np.int64)
    mlist = (mats.K2, mats.K1, mats.K0, mats.M)
    values = [np.asarray(m[rows, cols]).ravel() for m in mlist]
    scales = [float(np.max(np.abs(v))) if np.any(v) else 1.0 for v in values]
    keys = np.stack([_magnitude_classes(np.abs(v) / s) for v, s in zip(values, scales)], axis=1)
    _, labels = np.unique(keys, axis=0, return_inverse=True)
    labels = labels.ravel()
    diag_label = np.full(n, -1, np.int64)
    on_diag = rows == cols
    diag_label[rows[on_diag]] = labels[on_diag]
    _, colours = np.unique(np.stack([diag_label, mats.parity]), axis=1, return_inverse=True)
    colours = _colour_refinement(colours.ravel(), rows, cols, labels, n)
    candidates = [colours]
    sizes = np.bincount(colours)
    if sizes.max() > 2:
        # ambiguous classes (e.g. a section with two mirrors): pair one DOF with each candidate
        ambiguous = np.flatnonzero(sizes > 2)
        members = np.flatnonzero(colours == ambiguous[np.argmin(sizes[ambiguous])])
        for b in members[1:1 + _MAX_INDIVIDUALISATIONS]:
            trial = colours.copy()
            trial[[members[0], b]] = colours.max() + 1
            candidates.append(_colour_refinement(trial, rows, cols, labels, n))
    for colouring in candidates:
        found = _involution_from_classes(colouring, mats, pattern, scales)
        if found is not None:
            return found
    return None


def _involution_from_classes(colours, mats, pattern, scales):
    n = mats.n_dofs
    sizes = np.bincount(colours)
    if sizes.max() != 2:
        return None
    order = np.argsort(colours, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(colours[order]) != 0])
    pair_starts = starts[sizes[colours[order[starts]]] == 2]
    perm = np.arange(n)
    first, second = order[pair_starts], order[pair_starts + 1]
    perm[first], perm[second] = second, first
    if np.any(mats.parity[perm] != mats.parity):
        return None
    signs = _propagate_signs(perm, mats, pattern, scales)
    if signs is None or np.any(signs[perm] != signs):
        return None
    s = sp.diags(signs.astype(float))
    for mat, scale in zip((mats.K2, mats.K1, mats.K0, mats.M), scales):
        mirrored = s @ mat[perm][:, perm] @ s
        if abs(mirrored - mat).max() > _SYMMETRY_RTOL * scale:
            return None
    return perm, signs


def _propagate_signs(perm, mats, pattern, scales):
    """Signs s with s_i s_j A[pi_i, pi_j] = A[i, j], propagated along a BFS spanning tree."""
    n = mats.n_dofs
    signs = np.zeros(n, np.int64)
    mlist = (mats.K2, mats.K1, mats.K0, mats.M)
    for root in range(n):
        if signs[root]:
            continue
        order, pred = breadth_first_order(pattern, root, directed=False, return_predecessors=True)
        signs[root] = 1
        child = order[1:]
        if not len(child):
            continue
        parent = pred[child]
        here = np.stack([np.asarray(m[parent, child]).ravel() for m in mlist])
        there = np.stack([np.asarray(m[perm[parent], perm[child]]).ravel() for m in mlist])
        best = np.argmax(np.abs(here) / np.asarray(scales)[:, None], axis=0)
        cols = np.arange(len(child))
        ratio = there[best, cols] / here[best, cols]
        edge_sign = np.where(ratio.real >= 0, 1, -1)
        if np.any(np.abs(ratio - edge_sign) > 1e-6):
            return None
        for p, c, e in zip(parent, child, edge_sign):
            signs[c] = signs[p] * e
    return signs


def _eigenspace_bases(perm, signs):
    """Orthonormal bases (n, n_+) and (n, n_-) of the +1 and -1 eigenspaces of R."""
    n = len(perm)
    idx = np.arange(n)
    fixed = perm == idx
    lower = idx < perm
    bases = []
    for sign in (1, -1):
        fixed_cols = idx[fixed & (signs == sign)]
        pi, pj = idx[lower], perm[lower]
        n_f, n_p = len(fixed_cols), len(pi)
        r = np.concatenate([fixed_cols, pi, pj])
        c = np.concatenate([np.arange(n_f), n_f + np.arange(n_p), n_f + np.arange(n_p)])
        v = np.concatenate([np.ones(n_f), np.full(n_p, np.sqrt(0.5)),
                            sign * signs[pi] * np.sqrt(0.5)])
        bases.append(sp.csr_matrix((v, (r, c)), shape=(n, n_f + n_p)))
    return bases
