"""Small dense linear algebra for per-thread fits: 2×2 inverse, 5×5 Cholesky factor and solve (float64).

Warp's ``wp.inverse`` stops at 4×4; the aware classifier's quadratic position fit needs a 5×5 ridge system.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

#: The quadratic fit's regressors (u, v, u², u·v, v²) and their normal matrix.
vec5d = wp.types.vector(length=5, dtype=wp.float64)
mat55d = wp.types.matrix(shape=(5, 5), dtype=wp.float64)


@wp.func
def inverse22(a: wp.mat22d) -> wp.mat22d:
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    inv = wp.float64(1.0) / det
    return wp.mat22d(a[1, 1] * inv, -a[0, 1] * inv, -a[1, 0] * inv, a[0, 0] * inv)


@wp.func
def cholesky5(a: mat55d) -> mat55d:
    """Lower Cholesky factor of a symmetric positive definite 5×5 matrix."""
    lo = mat55d()
    for j in range(5):
        d = a[j, j]
        for k in range(j):
            d -= lo[j, k] * lo[j, k]
        d = wp.sqrt(d)
        lo[j, j] = d
        for i in range(j + 1, 5):
            t = a[i, j]
            for k in range(j):
                t -= lo[i, k] * lo[j, k]
            lo[i, j] = t / d
    return lo


@wp.func
def cholesky5_solve(lo: mat55d, b: vec5d) -> vec5d:
    """x with (lo loᵀ) x = b."""
    y = vec5d()
    for i in range(5):
        t = b[i]
        for k in range(i):
            t -= lo[i, k] * y[k]
        y[i] = t / lo[i, i]
    x = vec5d()
    for r in range(5):
        i = 4 - r
        t = y[i]
        for k in range(i + 1, 5):
            t -= lo[k, i] * x[k]
        x[i] = t / lo[i, i]
    return x
