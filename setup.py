"""Builds the optional C kernel (hil/native/sums.c) next to hil/; everything else is in pyproject.toml.

It is a plain shared library loaded with ctypes (hil/native_kernel.py), not a Python
extension: it needs a C compiler, no Python headers.  If it cannot be built the install
goes on and the emulator uses the NumPy kernel, with the same results.
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("hil._sums", ["hil/native/sums.c"], optional=True,
                             extra_compile_args=["-O3", "-std=c99", "-fassociative-math", "-fno-signed-zeros",
                                                 "-fno-trapping-math"])])
