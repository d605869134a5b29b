"""Kernel throughput benchmark: ``python benchmarks/bench_kernel.py [--quick]`` (same as ``pssim bench``)."""

import sys

from pssim.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
