"""Cost of one call between numba functions against its number of arguments.

The kernel passes its model and work arrays as explicit arguments (kernel.MODEL_ARRAYS).  This
measures why every hot call must stay at <= 30 arguments: above that, numba's reference-count
pruning no longer removes the incref/decref pairs around the call (about 0.3 us per call here).

    python benchmarks/numba_call_arguments.py
"""
import time

import numpy as np
from numba import njit


def ns_per_call(n_arrays: int, n_scalars: int = 0, calls: int = 200_000) -> float:
    arrays = [f"a{i}" for i in range(n_arrays)]
    scalars = [f"s{i}" for i in range(n_scalars)]
    body = "\n".join(f"    for k in range(a{i}.shape[0]):\n        acc += a{i}[k] * a{i}[k]" for i in range(n_arrays))
    src = f"""
@njit
def callee({', '.join(scalars + arrays)}):
    acc = 0.0
{body}
    a0[0] = acc * 1e-30{''.join(' + ' + s for s in scalars)}

@njit
def loop(m, {', '.join(arrays)}):
    for i in range(m):
        callee({', '.join(['0.0'] * n_scalars + arrays)})
"""
    ns = {"njit": njit}
    exec(src, ns)
    args = [np.zeros(3) for _ in arrays]
    ns["loop"](10, *args)
    best = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        ns["loop"](calls, *args)
        best = min(best, time.process_time() - t0)
    return best / calls * 1e9


if __name__ == "__main__":
    print("arrays scalars  total  ns/call")
    for na, nsc in ((20, 0), (28, 2), (30, 0), (29, 2), (31, 0), (35, 0)):
        print(f"{na:6d} {nsc:7d} {na + nsc:6d} {ns_per_call(na, nsc):8.0f}")
