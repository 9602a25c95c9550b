"""The ``tauhil`` console command (see tauhil.cli).

Importing this package, before NumPy loads, keeps each process to one BLAS thread (an
explicit OPENBLAS_NUM_THREADS, OMP_NUM_THREADS or MKL_NUM_THREADS wins).  tauhil runs
its parallel work in separate processes and threads: the emulator beside the flight,
study workers beside each other.  OpenBLAS's own threads spin while they wait, and for
the reference's 25,600-element dot products they took the core the emulator needed:
the host's estimate then did not overlap the device's at all (0.72 + 0.47 ms per frame
instead of max(0.72, 0.40), measured on a 2-core machine).
"""

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")
