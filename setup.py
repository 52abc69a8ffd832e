"""Build hook for the compiled modules; all metadata lives in pyproject.toml.

hexbridge.model._speedups holds the model core's two hot kernels in C: the router's
Dijkstra (scipy's settle order, stopping once the needed nodes are settled) and
the cost array; hexbridge.model._entropy the entropy tracker's bookkeeping (numpy's
sums in numpy's order). Both are optional: without a C compiler the install still
succeeds and the model core uses scipy and numpy, which give the same results, slower.
-ffp-contract=off: no fused multiply-add, so the floats are numpy's.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "hexbridge.model._speedups",
            sources=["hexbridge/model/_speedups.c"],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            optional=True,
        ),
        Extension(
            "hexbridge.model._entropy",
            sources=["hexbridge/model/_entropy.c"],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            optional=True,
        ),
    ]
)
