"""Build of the optional compiled inner loops (everything else is in pyproject.toml).

``_rotequil_speedups`` (``csrc/``) holds the ULog fast path's header walk and
record gather in C. It is optional: without a C compiler the install goes on
and the same loops run in numpy (``rotequil_logs.ingest.fast.ulog``), with the
same results. It is a top-level module, so that it is found from the installed
package's site-packages also when the source tree is first on ``sys.path``
(tests run from a checkout).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "_rotequil_speedups",
            sources=["csrc/_rotequil_speedups.c"],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)
