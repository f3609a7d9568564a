"""Compiled loops over particles and pairs (numba), the only module that uses numba.

The MPS operators themselves stay array expressions over the pair list
(:mod:`mps_petsc.operators`); what is here are the few passes whose numpy form makes
several temporaries of the pair list's length or sorts it: building the candidate
pairs with a cell list, cutting them to r < r_e with the weight, compressing a pair
list by a mask, summing pair terms per particle, and writing the PPE's CSR rows.
Each kernel works on rows grouped by i (CSR order), which is what keeps them single
passes without scatter.

``cache=True`` keeps the machine code under ``mps_petsc/__pycache__`` so only the
first run on a machine pays the compilation (a few seconds).
"""

from __future__ import annotations

import numpy as np
from numba import njit

INDEX = np.int32  # particle indices in pair lists: half the memory of int64


@njit(cache=True)
def _cells(position, cutoff):
    """Counting sort of the particles into square cells of side >= ``cutoff``.

    Returns (order, start, x0, y0, h, nx, ny): particles of cell c are
    order[start[c]:start[c+1]], cell c = cx*ny + cy. The cell side grows where the
    bounding box would need more than 4 cells per particle, so a few far-flung
    particles cannot make the grid huge (a wider cell only adds candidates)."""
    n = position.shape[0]
    x0, y0 = position[0, 0], position[0, 1]
    x1, y1 = x0, y0
    for k in range(n):
        x, y = position[k, 0], position[k, 1]
        x0, x1 = min(x0, x), max(x1, x)
        y0, y1 = min(y0, y), max(y1, y)
    h = cutoff
    while ((x1 - x0) / h + 1.0) * ((y1 - y0) / h + 1.0) > 4.0 * n + 64.0:
        h *= 2.0
    nx = int((x1 - x0) / h) + 1
    ny = int((y1 - y0) / h) + 1
    cell = np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for k in range(n):
        c = int((position[k, 0] - x0) / h) * ny + int((position[k, 1] - y0) / h)
        cell[k] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for k in range(n):  # stable: particles of a cell in index order
        order[fill[cell[k]]] = k
        fill[cell[k]] += 1
    return order, start, x0, y0, h, nx, ny


@njit(cache=True)
def candidate_pairs(position, n_own, cutoff):
    """Candidate pairs within ``cutoff``: CSR rows (indptr, j) for each owned i
    (0 <= i < n_own) over all local particles j != i (owned or ghost), j ascending
    in each row. Both directions of an owned-owned pair are present; ghost rows are
    not built. Linked cells as in the thesis (§3.1 step 3), O(N), one pass: the
    buffer is sized by the particles of the cells scanned around each row, a bound.

    The cells are half the cut-off wide and a row scans the 5 × 5 around its own:
    an area of 6.25 cut-off² instead of the 9 of cells as wide as the cut-off, so
    about 30 % fewer distance tests (measured: the 1e5 lattice 23.4 -> 18.5 ms).
    Where _cells widens the cells (few particles in a large box) the scan reaches
    ceil(cutoff / h) cells each way."""
    indptr = np.zeros(n_own + 1, np.int64)
    if n_own == 0 or position.shape[0] < 2:
        return indptr, np.zeros(0, INDEX)
    order, start, x0, y0, h, nx, ny = _cells(position, 0.5 * cutoff)
    reach = int(np.ceil(cutoff / h))  # |x_j - x_i| < cutoff <= reach h: within reach cells
    bound = 0
    for i in range(n_own):
        cx = int((position[i, 0] - x0) / h)
        cy = int((position[i, 1] - y0) / h)
        for ax in range(max(cx - reach, 0), min(cx + reach + 1, nx)):
            c0 = ax * ny
            bound += start[c0 + min(cy + reach + 1, ny)] - start[c0 + max(cy - reach, 0)]
    cols = np.empty(bound, INDEX)  # the write below lands at q <= (tests so far) < bound
    # Positions in cell order: the inner loop below then reads memory in sequence.
    sx = np.empty(order.shape[0])
    sy = np.empty(order.shape[0])
    for s in range(order.shape[0]):
        sx[s] = position[order[s], 0]
        sy[s] = position[order[s], 1]
    c2 = cutoff * cutoff
    q = 0
    for i in range(n_own):
        xi, yi = position[i, 0], position[i, 1]
        cx = int((xi - x0) / h)
        cy = int((yi - y0) / h)
        row0 = q
        for ax in range(max(cx - reach, 0), min(cx + reach + 1, nx)):
            c0 = ax * ny
            # the cells (ax, cy-reach..cy+reach) are contiguous in ``order``
            for s in range(start[c0 + max(cy - reach, 0)], start[c0 + min(cy + reach + 1, ny)]):
                dx = sx[s] - xi
                dy = sy[s] - yi
                k = order[s]
                # Branch-free: write always, advance when kept. In a disordered flow
                # the test is a coin toss that the branch predictor loses (measured on
                # the 8.3 mm deep channel's t = 8 s snapshot, 12 897 particles: this
                # pass 6.2 -> 4.3 ms; on the initial lattice, where the branch is
                # predictable, 2.1 -> 2.7 ms).
                cols[q] = k
                q += (dx * dx + dy * dy < c2) & (k != i)
        # canonical order, j ascending within a row (insertion sort: ~20 per row,
        # mostly in order already since cells are visited by increasing x)
        for p in range(row0 + 1, q):
            v = cols[p]
            t = p - 1
            while t >= row0 and cols[t] > v:
                cols[t + 1] = cols[t]
                t -= 1
            cols[t + 1] = v
        indptr[i + 1] = q
    return indptr, cols[:q].copy()


@njit(cache=True)
def pair_geometry(i, j, position, re):
    """(dx, r, w) of the given pairs at ``position``: dx = r_j − r_i, r = |dx| and the
    weight w = r_e/r − 1 (thesis eq. 2.18). :func:`pairs_within` computes each pair by
    the same :func:`_pair`, so a recomputation gives the same bits."""
    m = i.shape[0]
    pdx = np.empty((m, 2))
    pr = np.empty(m)
    pw = np.empty(m)
    for q in range(m):
        pdx[q, 0], pdx[q, 1], pr[q], pw[q] = _pair(position, i[q], j[q], re)
    return pdx, pr, pw


@njit(cache=True, inline="always")
def _pair(position, a, k, re):
    """dx, dy, r and w = r_e/r − 1 of the pair (a, k): the one place they are computed."""
    dx = position[k, 0] - position[a, 0]
    dy = position[k, 1] - position[a, 1]
    r = np.sqrt(dx * dx + dy * dy)
    return dx, dy, r, re / r - 1.0


@njit(cache=True)
def pairs_within(position, indptr, cand, re):
    """The candidate pairs with 0 < r_ij < r_e at ``position``, in candidate order:
    (i, j, dx, r, w) with dx = r_j − r_i, r = |dx| and the weight w = r_e/r − 1
    (thesis eq. 2.18)."""
    n_own = indptr.shape[0] - 1
    re2 = re * re
    keep = np.empty(cand.shape[0], np.bool_)
    m = 0
    for i in range(n_own):
        xi, yi = position[i, 0], position[i, 1]
        for s in range(indptr[i], indptr[i + 1]):
            k = cand[s]
            dx = position[k, 0] - xi
            dy = position[k, 1] - yi
            d2 = dx * dx + dy * dy
            kept = (d2 < re2) & (d2 > 0.0)  # branch-free, as in candidate_pairs
            keep[s] = kept
            m += kept
    # The kept pairs' rows and geometry in one more pass (a separate pair_geometry pass
    # read i, j and gathered both positions again: 23-41 -> 19-24 ms at 1e5 particles and
    # 3.1 l0, measured), each pair by _pair as pair_geometry does.
    pi = np.empty(m, INDEX)
    pj = np.empty(m, INDEX)
    pdx = np.empty((m, 2))
    pr = np.empty(m)
    pw = np.empty(m)
    q = 0
    for i in range(n_own):
        for s in range(indptr[i], indptr[i + 1]):
            if keep[s]:
                k = cand[s]
                pi[q], pj[q] = i, k
                pdx[q, 0], pdx[q, 1], pr[q], pw[q] = _pair(position, i, k, re)
                q += 1
    return pi, pj, pdx, pr, pw


@njit(cache=True)
def compress(mask, flag_i, flag_j, i, j, dx, r, w):
    """The pairs where ``mask`` holds (``mask`` empty: where flag_i[i] and flag_j[j]
    hold), all five arrays in one pass."""
    n = i.shape[0]
    by_flags = mask.shape[0] == 0
    keep = np.empty(n, np.bool_)
    m = 0
    for s in range(n):
        k = (flag_i[i[s]] and flag_j[j[s]]) if by_flags else mask[s]
        keep[s] = k
        if k:
            m += 1
    oi = np.empty(m, i.dtype)
    oj = np.empty(m, j.dtype)
    odx = np.empty((m, 2))
    o_r = np.empty(m)
    ow = np.empty(m)
    q = 0
    for s in range(n):
        if keep[s]:
            oi[q], oj[q] = i[s], j[s]
            odx[q, 0], odx[q, 1] = dx[s, 0], dx[s, 1]
            o_r[q], ow[q] = r[s], w[s]
            q += 1
    return oi, oj, odx, o_r, ow


@njit(cache=True)
def compress_in_place(flag_i, flag_j, i, j, dx, r, w):
    """Move the pairs with flag_i[i] and flag_j[j] to the front of the same arrays
    (order kept) and return how many there are: a subset without a second copy."""
    q = 0
    for s in range(i.shape[0]):
        if flag_i[i[s]] and flag_j[j[s]]:
            if q != s:
                i[q], j[q] = i[s], j[s]
                dx[q, 0], dx[q, 1] = dx[s, 0], dx[s, 1]
                r[q], w[q] = r[s], w[s]
            q += 1
    return q


# ROW_RUNS. The per-row sums over a pair list keep each row's running sum in a register
# while its pairs go by and add it to the output when the row changes: summing into
# out[i[s]] made every pair wait for the previous pair's store (a dependency through
# memory). For pairs grouped by i (every pair list of the step: module neighbours) a
# row's sum is formed from +0 in pair order as before and added once to +0, so the
# results are the same bit for bit; a list that is not grouped still sums right (each
# run of a row added in turn). Measured on the 1e5 lattice jittered ±0.25 l0 (in one
# process, old and new alternated, best of 10), ms at 3.1 l0 (2.9e6 pairs): pair_rate
# 8.3 -> 5.7, pair_divergence 8.8 -> 6.4, sum_gradient 9.7 -> 6.2, laplacian_vector
# 7.6 -> 4.4, sum_rows 4.4 -> 1.9, sum_rows_2 7.0 -> 2.5, count_rows 16.9 -> 3.1; about
# 20 % less at 2.1 l0. In the original scheme's step the gain is under its rounds' spread
# (docs/results/performance.md, fourth sitting of 25 December).
@njit(cache=True)
def pair_rate(i, j, dx, r, u, n_own):
    """Σ_j (r_ij⃗·u_ij) / r_ij³ per owned i, u_ij = u_j − u_i (the pair sum of Dn/Dt).
    Each row's run summed in a register (ROW_RUNS)."""
    out = np.zeros(n_own)
    cur, acc = -1, 0.0
    for s in range(i.shape[0]):
        a, b = i[s], j[s]
        if a != cur:
            if cur >= 0:
                out[cur] += acc
            cur, acc = a, 0.0
        dot = dx[s, 0] * (u[b, 0] - u[a, 0]) + dx[s, 1] * (u[b, 1] - u[a, 1])
        acc += dot / (r[s] * r[s] * r[s])
    if cur >= 0:
        out[cur] += acc
    return out


@njit(cache=True)
def pair_divergence(i, j, dx, r, w, u, n_own):
    """Σ_j (u_ij · r_ij⃗) w_ij / r_ij² per owned i (each row's run in a register: ROW_RUNS)."""
    out = np.zeros(n_own)
    cur, acc = -1, 0.0
    for s in range(i.shape[0]):
        a, b = i[s], j[s]
        if a != cur:
            if cur >= 0:
                out[cur] += acc
            cur, acc = a, 0.0
        dot = dx[s, 0] * (u[b, 0] - u[a, 0]) + dx[s, 1] * (u[b, 1] - u[a, 1])
        acc += dot * w[s] / (r[s] * r[s])
    if cur >= 0:
        out[cur] += acc
    return out


@njit(cache=True)
def sum_gradient(i, j, a, b, select, w, r, dx, n_own):
    """Σ_j (a_j − b_i) w_ij r_ij⃗ / r_ij² per owned i, the form of every MPS gradient
    (each variant picks its per-particle a and b), with the pair term kept only where
    ``select`` holds (``select`` empty: every pair). One pass, no temporaries; each
    row's run summed in registers (ROW_RUNS)."""
    out = np.zeros((n_own, 2))
    every = select.shape[0] == 0
    cur, acc0, acc1 = -1, 0.0, 0.0
    for s in range(i.shape[0]):
        ii = i[s]
        if ii != cur:
            if cur >= 0:
                out[cur, 0] += acc0
                out[cur, 1] += acc1
            cur, acc0, acc1 = ii, 0.0, 0.0
        if every or select[s]:
            c = (a[j[s]] - b[ii]) * w[s] / (r[s] * r[s])
            acc0 += c * dx[s, 0]
            acc1 += c * dx[s, 1]
    if cur >= 0:
        out[cur, 0] += acc0
        out[cur, 1] += acc1
    return out


@njit(cache=True)
def laplacian_vector(i, j, coef, phi, n_own):
    """Σ_j a_ij (φ_j − φ_i) per owned i for a 2-component field φ (each row's run in
    registers: ROW_RUNS)."""
    out = np.zeros((n_own, 2))
    cur, acc0, acc1 = -1, 0.0, 0.0
    for s in range(i.shape[0]):
        a, b = i[s], j[s]
        if a != cur:
            if cur >= 0:
                out[cur, 0] += acc0
                out[cur, 1] += acc1
            cur, acc0, acc1 = a, 0.0, 0.0
        acc0 += coef[s] * (phi[b, 0] - phi[a, 0])
        acc1 += coef[s] * (phi[b, 1] - phi[a, 1])
    if cur >= 0:
        out[cur, 0] += acc0
        out[cur, 1] += acc1
    return out


@njit(cache=True)
def ppe_rows(i, j, coef, n_own, own_rows, row, column, dirichlet, diagonal):
    """CSR rows of −L (module :mod:`mps_petsc.ppe`): for each owned unknown a (global
    row row[a]), the diagonal Σ_j a_ij (``diagonal`` on a Dirichlet row) and −a_ij at
    column[j] for each j with column[j] >= 0 (column = row for non-Dirichlet
    unknowns, −1 otherwise) of a non-Dirichlet row; columns ascending. Pairs must be
    grouped by i (CSR order)."""
    nrows = own_rows.shape[0]
    first = np.full(n_own, -1, np.int64)  # pair range [first, last) of each owned i
    last = np.zeros(n_own, np.int64)
    cur = -1
    for s in range(i.shape[0]):  # the runs of each row (grouped: one run a row)
        a = i[s]
        if a != cur:
            if first[a] < 0:
                first[a] = s
            cur = a
        last[a] = s + 1
    indptr = np.zeros(nrows + 1, np.int32)
    for q in range(nrows):
        a = own_rows[q]
        count = 1
        if not dirichlet[a] and first[a] >= 0:
            for s in range(first[a], last[a]):
                if column[j[s]] >= 0:
                    count += 1
        indptr[q + 1] = indptr[q] + count
    cols = np.empty(indptr[nrows], np.int32)  # PETSc's IntType here (checked by the caller)
    vals = np.empty(indptr[nrows])
    for q in range(nrows):
        a = own_rows[q]
        at = indptr[q]
        diag = 0.0
        if first[a] >= 0:
            for s in range(first[a], last[a]):
                diag += coef[s]
        # The diagonal goes in where its column falls among the off-diagonal ones (in j
        # order: ascending where the rows of j ascend, as on one rank), so that the sort
        # below mostly finds the row in order; it moved the diagonal, written first,
        # across half the row. The same rows bit for bit; measured on the 1e5 lattice jittered
        # ±0.25 l0, rows numbered in order (one rank), old and new alternated with the order
        # flipped, best of 16: 29.7 -> 25.5 ms at 3.1 l0 (2.9e6 pairs), 15.1 -> 13.3 at 2.1 l0,
        # with the row runs found as ROW_RUNS does.
        rd, dv = row[a], (diagonal if dirichlet[a] else diag)
        k = at
        placed = False
        if not dirichlet[a] and first[a] >= 0:
            for s in range(first[a], last[a]):
                c = column[j[s]]
                if c >= 0:
                    if not placed and c > rd:
                        cols[k], vals[k] = rd, dv
                        k += 1
                        placed = True
                    cols[k] = c
                    vals[k] = -coef[s]
                    k += 1
        if not placed:
            cols[k], vals[k] = rd, dv
        # insertion sort of the row by column (columns are distinct; nearly sorted)
        for p in range(at + 1, indptr[q + 1]):
            c, v = cols[p], vals[p]
            t = p - 1
            while t >= at and cols[t] > c:
                cols[t + 1], vals[t + 1] = cols[t], vals[t]
                t -= 1
            cols[t + 1], vals[t + 1] = c, v
    return indptr, cols, vals


@njit(cache=True)
def split_rows(indptr, cols, vals, first_row):
    """CSR rows with global columns, split into PETSc's two blocks of a distributed
    matrix: the diagonal block (columns of this rank's own rows, [first_row,
    first_row + rows), renumbered from 0) and the off-diagonal block (the other
    columns, global). Order within a row is kept, so sorted rows stay sorted.
    Returns (di, dj, dv, oi, oj, ov), or a first entry of length 0 when some row
    lacks its own diagonal (the numbering is then not this rank's contiguous range)."""
    nrows = indptr.shape[0] - 1
    hi = first_row + nrows
    di = np.zeros(nrows + 1, indptr.dtype)
    oi = np.zeros(nrows + 1, indptr.dtype)
    for q in range(nrows):
        mine = 0
        has_diagonal = False
        for s in range(indptr[q], indptr[q + 1]):
            c = cols[s]
            inside = (c >= first_row) & (c < hi)
            mine += inside
            has_diagonal |= c == first_row + q
        if not has_diagonal:
            return np.zeros(0, indptr.dtype), cols, vals, oi, cols, vals
        di[q + 1] = di[q] + mine
        oi[q + 1] = oi[q] + (indptr[q + 1] - indptr[q] - mine)
    dj = np.empty(di[nrows], cols.dtype)
    dv = np.empty(di[nrows])
    oj = np.empty(oi[nrows], cols.dtype)
    ov = np.empty(oi[nrows])
    for q in range(nrows):
        a, b = di[q], oi[q]
        for s in range(indptr[q], indptr[q + 1]):
            c = cols[s]
            if c >= first_row and c < hi:
                dj[a], dv[a] = c - first_row, vals[s]
                a += 1
            else:
                oj[b], ov[b] = c, vals[s]
                b += 1
    return di, dj, dv, oi, oj, ov


@njit(cache=True)
def lumped_rows(indptr, cols, vals, first_row, threshold):
    """CSR rows with the small off-diagonal entries lumped onto the diagonal: every
    off-diagonal v with |v| < ``threshold`` is dropped and added to its row's
    diagonal (the entry at column first_row + q of row q), so each row keeps its sum.
    Order within a row is kept. Returns (indptr, cols, vals), or an indptr of length 0
    when some row lacks its own diagonal (the numbering is then not this rank's
    contiguous range).

    Why the sum: the PPE's interior rows sum to zero (A·1 = 0 away from the Dirichlet
    rows), and that smooth mode is what an AMG preconditioner must capture; dropping
    entries without lumping them breaks it (measured on the 1e5 dam break's first
    least-squares PPE: GMRES with BoomerAMG on the dropped matrix did not converge in
    500 iterations, with the lumped one in 10; docs/results/performance.md). With
    the original Laplacian's symmetric rows and a threshold that depends on neither
    row, the lumped matrix is symmetric, its off-diagonals are ≤ 0 and its row sums
    unchanged (≥ 0): weakly diagonally dominant, so positive (semi-)definite as A."""
    nrows = indptr.shape[0] - 1
    out_ptr = np.zeros(nrows + 1, indptr.dtype)
    for q in range(nrows):
        kept = 0
        has_diagonal = False
        for s in range(indptr[q], indptr[q + 1]):
            diagonal = cols[s] == first_row + q
            has_diagonal |= diagonal
            kept += diagonal | (abs(vals[s]) >= threshold)
        if not has_diagonal:
            return np.zeros(0, indptr.dtype), cols, vals
        out_ptr[q + 1] = out_ptr[q] + kept
    out_cols = np.empty(out_ptr[nrows], cols.dtype)
    out_vals = np.empty(out_ptr[nrows])
    for q in range(nrows):
        at = out_ptr[q]
        lumped = 0.0
        where = at
        for s in range(indptr[q], indptr[q + 1]):
            c, v = cols[s], vals[s]
            if c == first_row + q:
                where = at
            elif abs(v) < threshold:
                lumped += v
                continue
            out_cols[at], out_vals[at] = c, v
            at += 1
        out_vals[where] += lumped
    return out_ptr, out_cols, out_vals


@njit(cache=True)
def close_mask(i, j, r, kind, fluid, limit_fluid, limit_solid):
    """Per pair: kind[i] is ``fluid`` and r < the limit for j's kind (``limit_fluid``
    for a fluid j, ``limit_solid`` for any other)."""
    out = np.empty(i.shape[0], np.bool_)
    for s in range(i.shape[0]):
        limit = limit_fluid if kind[j[s]] == fluid else limit_solid
        out[s] = (kind[i[s]] == fluid) & (r[s] < limit)
    return out


@njit(cache=True)
def inside_boxes(position, flag, lo, hi):
    """Per particle: ``flag`` and strictly inside one of the boxes (lo[b], hi[b])."""
    n = position.shape[0]
    out = np.zeros(n, np.bool_)
    for k in range(n):
        if flag[k]:
            x, y = position[k, 0], position[k, 1]
            for b in range(lo.shape[0]):
                if x > lo[b, 0] and x < hi[b, 0] and y > lo[b, 1] and y < hi[b, 1]:
                    out[k] = True
                    break
    return out


@njit(cache=True)
def sum_rows(i, values, n_own):
    """Σ_j values_ij per owned i (np.bincount with weights, without its int64 copy
    of the int32 indices); each row's run summed in a register (ROW_RUNS)."""
    out = np.zeros(n_own)
    cur, acc = -1, 0.0
    for s in range(i.shape[0]):
        a = i[s]
        if a != cur:
            if cur >= 0:
                out[cur] += acc
            cur, acc = a, 0.0
        acc += values[s]
    if cur >= 0:
        out[cur] += acc
    return out


@njit(cache=True)
def pnd_rows(i, r, radius, n_own):
    """Σ_j w(r_ij) per owned i with the weight of eq. 2.18 at its own radius,
    w = radius/r − 1 for r < radius: the pnd at a radius shorter than the pair list's,
    without the weights' array (bit for bit :func:`sum_rows` of those weights: pairs
    beyond the radius add +0). Summed into memory, not by ROW_RUNS: here the skipped
    pairs skip a division, and the register form measured slower (7.1 -> 8.4 ms at 3.1 l0)."""
    out = np.zeros(n_own)
    for s in range(i.shape[0]):
        if r[s] < radius:
            out[i[s]] += radius / r[s] - 1.0
    return out


@njit(cache=True)
def sum_rows_2(i, values, n_own):
    """Σ_j values_ij per owned i for (pairs, 2) values (each row's run in registers:
    ROW_RUNS)."""
    out = np.zeros((n_own, 2))
    cur, acc0, acc1 = -1, 0.0, 0.0
    for s in range(i.shape[0]):
        a = i[s]
        if a != cur:
            if cur >= 0:
                out[cur, 0] += acc0
                out[cur, 1] += acc1
            cur, acc0, acc1 = a, 0.0, 0.0
        acc0 += values[s, 0]
        acc1 += values[s, 1]
    if cur >= 0:
        out[cur, 0] += acc0
        out[cur, 1] += acc1
    return out


@njit(cache=True)
def count_rows(i, j, flag, n_own):
    """Number of pairs per owned i whose j has ``flag[j]`` (all pairs if ``flag`` is
    empty); each row's run counted in a register (ROW_RUNS)."""
    out = np.zeros(n_own, np.int64)
    every = flag.shape[0] == 0
    cur, acc = -1, 0
    for s in range(i.shape[0]):
        a = i[s]
        if a != cur:
            if cur >= 0:
                out[cur] += acc
            cur, acc = a, 0
        if every or flag[j[s]]:
            acc += 1
    if cur >= 0:
        out[cur] += acc
    return out


@njit(cache=True)
def min_rows(i, values, start):
    """min(start_i, min_j values_ij) per owned i (len(start) >= n_own rows)."""
    out = start.copy()
    for s in range(i.shape[0]):
        if values[s] < out[i[s]]:
            out[i[s]] = values[s]
    return out


@njit(cache=True)
def _root(parent, v):
    """Root of v in the union-find forest, halving the path on the way."""
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit(cache=True)
def components(i, j, node, n):
    """Connected components of the undirected graph on the ``n`` nodes where ``node``
    holds, with an edge for every pair (i[s], j[s]) whose two ends are nodes.

    Union-find with path halving, the smaller root kept (one pass over the pairs, no
    matrix; scipy's csgraph needs the graph as a sparse matrix first). Returns
    (comp, n_comp): comp[v] in 0..n_comp−1 for a node, −1 otherwise."""
    parent = np.arange(n)
    for s in range(i.shape[0]):
        a, b = i[s], j[s]
        if node[a] and node[b]:
            ra, rb = _root(parent, a), _root(parent, b)
            if ra != rb:
                if ra < rb:
                    parent[rb] = ra
                else:
                    parent[ra] = rb
    comp = np.full(n, -1, np.int64)
    number = np.full(n, -1, np.int64)
    n_comp = 0
    for v in range(n):
        if node[v]:
            r = _root(parent, v)
            if number[r] < 0:
                number[r] = n_comp
                n_comp += 1
            comp[v] = number[r]
    return comp, n_comp


@njit(cache=True)
def spread_min_max(comp, n_comp, low, high, low_empty):
    """Per node v of a component: (min of ``low``, max of ``high``) over its
    component's members; (``low_empty``, 0) where comp[v] < 0."""
    lo = np.full(n_comp, low_empty, low.dtype)
    hi = np.zeros(n_comp, high.dtype)
    for v in range(comp.shape[0]):
        c = comp[v]
        if c >= 0:
            if low[v] < lo[c]:
                lo[c] = low[v]
            if high[v] > hi[c]:
                hi[c] = high[v]
    out_lo = np.full(comp.shape[0], low_empty, low.dtype)
    out_hi = np.zeros(comp.shape[0], high.dtype)
    for v in range(comp.shape[0]):
        c = comp[v]
        if c >= 0:
            out_lo[v], out_hi[v] = lo[c], hi[c]
    return out_lo, out_hi
