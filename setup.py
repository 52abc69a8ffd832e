"""Build hook for the one compiled module; all metadata lives in pyproject.toml.

hexbridge._dijkstra is the router's Dijkstra search in C (scipy's settle order,
stopping once the needed nodes are settled). It is optional: without a C
compiler the install still succeeds and the router uses
scipy.sparse.csgraph.dijkstra, which returns the same paths, only slower.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "hexbridge._dijkstra",
            sources=["hexbridge/_dijkstra.c"],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)
