"""Builds pssim's one compiled part, pssim/fast/_cknn.c (the fast path's kNN, percept, draw, move, rewards and H
update); everything else is in pyproject.toml.

It needs a C compiler (gcc or clang) at install; without one the install stops with one line.
-ffp-contract=off keeps the arithmetic the same as pssim.model's (no fused multiply-adds).
"""
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildExt(build_ext):
    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # CompileError, a missing compiler, ...
            sys.exit(f"pssim: could not compile {ext.sources[0]} ({type(exc).__name__}): install a C compiler "
                     "(gcc or clang) and the Python headers, then install again")


setup(
    ext_modules=[Extension("pssim.fast._cknn", sources=["pssim/fast/_cknn.c"],
                           extra_compile_args=["-O3", "-ffp-contract=off", "-fno-math-errno", "-fno-strict-aliasing"])],
    cmdclass={"build_ext": BuildExt},
)
