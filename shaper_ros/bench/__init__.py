"""Benchmarks: each prints figures and ratios against a baseline run in the same process."""

import os

# The benchmarks do many small matrix operations; on a busy 2-core machine
# OpenBLAS's thread pool makes a 5x5 expm ~100x slower.  Only set when the
# user has not chosen, and only before numpy loads.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
