"""Reference for benches/sparse_eigen.rs: scipy's shift-invert eigsh on the same matrices.

usage: scipy_eigsh.py DIR K VARIANT   (DIR holds k_indptr.npy, k_indices.npy, k.npy and the
same for m: CSC, both triangles, each on its own pattern). VARIANT "default" is eigsh(K, k, M, sigma=0) as a user would call it (its
OPinv is SuperLU with COLAMD); "mmd" passes OPinv = splu(K, permc_spec="MMD_AT_PLUS_A"), a
symmetric fill-reducing ordering, which is the faster scipy set-up. Prints one JSON line.
The timing covers the factorisation and the Lanczos iteration, not the file reading.
"""
import json
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
import scipy.sparse.linalg as sla

d, k, variant = sys.argv[1], int(sys.argv[2]), sys.argv[3]


def load(name):
    indptr = np.load(f"{d}/{name}_indptr.npy")
    n = len(indptr) - 1
    return sp.csc_matrix((np.load(f"{d}/{name}.npy"), np.load(f"{d}/{name}_indices.npy"), indptr), shape=(n, n))


K, M = load("k"), load("m")
n = K.shape[0]
t0 = time.perf_counter()
if variant == "default":
    w, _ = sla.eigsh(K, k=k, M=M, sigma=0)
elif variant == "mmd":
    lu = sla.splu(K, permc_spec="MMD_AT_PLUS_A")
    op = sla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    w, _ = sla.eigsh(K, k=k, M=M, sigma=0, OPinv=op)
else:
    raise SystemExit(f"unknown variant {variant}")
t = time.perf_counter() - t0
print(json.dumps({"seconds": t, "omega2": sorted(float(x) for x in w), "n": n, "scipy": scipy.__version__}))
