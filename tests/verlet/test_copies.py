"""The numba kernels copy arrays with `verlet.copies` loops, never by an array-to-slice
assignment (``x[:] = y``, ``out[k] = x``), whose shape-mismatch message costs 3.5 to 4.5 s
of cold compile per process. Checked on the compiled code: that message is a string
constant of every kernel that holds such an assignment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit

from verlet.copies import copy_rows

MESSAGE = b"cannot assign slice"


def object_code(dispatcher) -> bytes:
    """The machine code of every compiled signature of ``dispatcher``, callees linked in:
    kept by the library of one compiled in this process, else the cache files that numba's
    index names for today's source (where one loaded from the cache came from)."""
    blobs = []
    for cres in dispatcher.overloads.values():
        try:
            _, _, (code, _) = cres.library.serialize_using_object_code()
            blobs.append(code)
        except RuntimeError:  # loaded from the cache: the library keeps no object code
            pass
    if len(blobs) < len(dispatcher.overloads):
        files = dispatcher._cache._cache_file
        folder = Path(files._cache_path)
        blobs.extend((folder / name).read_bytes() for name in files._load_index().values())
    assert blobs, "the kernel was neither compiled nor loaded"
    return b"".join(blobs)


def _trajectory():
    import verlet
    from verlet import kernels

    verlet.simulate(verlet.chain([0.5], 1.0, 1.0), 0.01, 2)
    return kernels.run_trajectory


def _area_trajectory():
    from experiments.scenarios import make_scenario
    from reference import get_engine
    from verlet import area_kernel

    get_engine("verlet").simulate(make_scenario("soft-body", {}).model, 0.01, 1, method="xpbd")
    return area_kernel.run_area_trajectory


def _pendulum_rhs():
    from reference import npendulum

    npendulum.warm_up()
    return npendulum.rhs


def _dae():
    from reference import dae_kernel

    dae_kernel.warm_up()
    return dae_kernel.rigid_accelerations


def _bench():
    from experiments import bench, bench_floor

    bench.warm_up()
    return bench._project_repeatedly, bench_floor.floor_repeatedly


KERNELS = {
    "trajectory": _trajectory,
    "area-trajectory": _area_trajectory,
    "pendulum-rhs": _pendulum_rhs,
    "dae-multipliers": _dae,
    "bench-projections": _bench,
}


@pytest.mark.parametrize("load", KERNELS.values(), ids=KERNELS.keys())
def test_no_kernel_compiles_a_slice_assignment(load):
    found = load()
    for dispatcher in found if isinstance(found, tuple) else (found,):
        assert MESSAGE not in object_code(dispatcher), dispatcher.py_func.__qualname__


def test_a_slice_assignment_leaves_its_message_in_the_code():
    @njit
    def assign(x, y, k):
        x[k] = y

    assign(np.zeros((2, 3)), np.ones(3), 1)
    assert MESSAGE in object_code(assign)


def test_the_loop_copies_every_element():
    src = np.arange(12.0).reshape(6, 2)[::2]  # a strided view
    dst = np.zeros((3, 2))
    copy_rows(dst, src)
    assert np.array_equal(dst, src)
