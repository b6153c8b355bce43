"""Numpy references of the methods' kernels (tests only)."""
