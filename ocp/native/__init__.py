"""The toolkit's native side: the one cache, the C toolchain, BLAS threads, fingerprints.

``cache``: the one on-disk cache: where it lives, its kinds, the one key rule, its size
    ``CacheUsage``, ``cache_key``, ``cache_root``, ``cache_usage``, ``check_cache_kinds``,
    ``clear_cache`` (the kinds: ``ocp.native.cache.CACHE_KINDS``)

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
    CacheUsage,
    cache_key,
    cache_root,
    cache_usage,
    check_cache_kinds,
    clear_cache,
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
    "CacheUsage",
    "blas_threads",
    "build_library",
    "cache_key",
    "cache_root",
    "cache_usage",
    "check_cache_kinds",
    "clear_cache",
    "code_fingerprint",
    "cpu_signature",
    "direct_imports",
    "find_compiler",
    "imported_modules",
    "load_extension",
    "python_include",
]
