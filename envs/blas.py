"""One BLAS thread for the law's small matrices.

The law solves 6x6 and 7x7 systems at 500 Hz. Threaded OpenBLAS spends more
time synchronising its threads than computing on matrices that size: one
``np.linalg.solve`` took 15.6 µs with two threads and 4.5 µs with one here.
Environments therefore step under :func:`single_threaded_blas`, which limits
BLAS only for the duration of the block, so a trainer in the same process
keeps its threads for the network.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController


@functools.cache
def _blas_libraries() -> tuple:
    """threadpoolctl's controllers of the BLAS libraries loaded at the first call (inspecting is slow: once)."""
    return tuple(lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas")


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit every loaded BLAS library to one thread inside the ``with`` block.

    It sets the libraries' thread counts directly, about 2 µs, rather than through
    ``ThreadpoolController.limit``, which re-inspects them and took 15 to 100 µs, once per env step.
    """
    libraries = _blas_libraries()
    previous = [lib.get_num_threads() for lib in libraries]
    for lib, threads in zip(libraries, previous, strict=True):
        if threads != 1:
            lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, threads in zip(libraries, previous, strict=True):
            if threads != 1:
                lib.set_num_threads(threads)
