"""The toolkit's native side: the one cache root, the C toolchain, BLAS threads, fingerprints.

``cache``: where every cache lives
    ``cache_root``

``toolchain``: find a C compiler, build and load a shared library once per source
    ``find_compiler``, ``cpu_signature``, ``python_include``, ``build_library``,
    ``load_extension``

``blas``: BLAS thread limits
    ``blas_threads``

``fingerprint``: fingerprints of the code a cached result depends on
    ``code_fingerprint``, ``direct_imports``, ``imported_modules``
"""

from ocp.native.blas import (
    blas_threads,
)
from ocp.native.cache import (
    cache_root,
)
from ocp.native.fingerprint import (
    code_fingerprint,
    direct_imports,
    imported_modules,
)
from ocp.native.toolchain import (
    build_library,
    cpu_signature,
    find_compiler,
    load_extension,
    python_include,
)

__all__ = [
    "blas_threads",
    "build_library",
    "cache_root",
    "code_fingerprint",
    "cpu_signature",
    "direct_imports",
    "find_compiler",
    "imported_modules",
    "load_extension",
    "python_include",
]
