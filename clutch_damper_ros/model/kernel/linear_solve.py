"""The step's linear algebra: a small dense inverse and the bordered tridiagonal solve."""

from __future__ import annotations

from numba import njit

from .workspace import SY_BCOL, SY_BROW, SY_CP, SY_DI, SY_LO, SY_UP, SY_W, SY_Y

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False: no allocation, no reference counting (kernel/step.py)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def invert_small(a, n, out):
    """out = inverse of the n x n matrix a (Gauss-Jordan with partial pivoting); a is destroyed."""
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for col in range(n):
        piv = col
        for row in range(col + 1, n):
            if abs(a[row, col]) > abs(a[piv, col]):
                piv = row
        if piv != col:
            for j in range(n):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
                out[col, j], out[piv, j] = out[piv, j], out[col, j]
        inv = 1.0 / a[col, col]
        for j in range(n):
            a[col, j] *= inv
            out[col, j] *= inv
        for row in range(n):
            if row != col:
                factor = a[row, col]
                if factor != 0.0:
                    for j in range(n):
                        a[row, j] -= factor * a[col, j]
                        out[row, j] -= factor * out[col, j]


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def solve_bordered(sy, dinv, delta, rhs, nc, shape, out):
    """Solve [[T, b e1^T], [e1 c^T, D0 + delta e1 e1^T]] x = rhs.

    T (nc x nc) is tridiagonal: pump + elements (rows SY_LO, SY_DI, SY_UP of ``sy``).  The border
    (SY_BCOL, SY_BROW) couples them to the turbine, the first unknown of the nb x nb driveline
    block (kernel/driveline.py), whose constant part D0 is given as its inverse ``dinv``; the
    turbine's diagonal change ``delta`` (and the Schur complement of T) enters by
    Sherman-Morrison, so a step costs O(nc) + nb^2 multiplications.  ``shape``: the
    workspace's, nb its bodies (driveline.block_shape).
    """
    nb = len(shape[0])
    inv = 1.0 / sy[SY_DI, 0]
    sy[SY_CP, 0] = sy[SY_UP, 0] * inv
    sy[SY_Y, 0] = rhs[0] * inv
    sy[SY_W, 0] = sy[SY_BCOL, 0] * inv
    for i in range(1, nc):
        lo = sy[SY_LO, i]
        den = 1.0 / (sy[SY_DI, i] - lo * sy[SY_CP, i - 1])
        sy[SY_CP, i] = sy[SY_UP, i] * den
        sy[SY_Y, i] = (rhs[i] - lo * sy[SY_Y, i - 1]) * den
        sy[SY_W, i] = (sy[SY_BCOL, i] - lo * sy[SY_W, i - 1]) * den
    for i in range(nc - 2, -1, -1):
        sy[SY_Y, i] -= sy[SY_CP, i] * sy[SY_Y, i + 1]
        sy[SY_W, i] -= sy[SY_CP, i] * sy[SY_W, i + 1]
    corr_d = 0.0
    corr_r = 0.0
    for i in range(nc):
        corr_d += sy[SY_BROW, i] * sy[SY_W, i]
        corr_r += sy[SY_BROW, i] * sy[SY_Y, i]
    delta -= corr_d
    r0 = rhs[nc] - corr_r
    # x = D^-1 r with D = D0 + delta e1 e1^T
    u0 = dinv[0, 0] * r0
    for b in range(1, nb):
        u0 += dinv[0, b] * rhs[nc + b]
    scale = delta * u0 / (1.0 + delta * dinv[0, 0])
    for a in range(nb):
        acc = dinv[a, 0] * r0
        for b in range(1, nb):
            acc += dinv[a, b] * rhs[nc + b]
        out[nc + a] = acc - scale * dinv[a, 0]
    xt = out[nc]
    for i in range(nc):
        out[i] = sy[SY_Y, i] - sy[SY_W, i] * xt
