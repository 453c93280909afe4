"""gmn — Graph-MambaNav object-goal navigation: train, evaluate, export."""

__version__ = "0.1.0"

# First, before anything imports torch: MKL's AVX-512 products on AMD CPUs (gmn/mkl_dispatch.py).
from gmn import mkl_dispatch as _mkl_dispatch  # noqa: E402

_mkl_dispatch.enable()


def _register_envs() -> None:
    # Registered on `import gmn`, so `gymnasium.make("gmn/ObjectNav-v0", ...)` needs no other setup.
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a hard dependency
        return
    if "gmn/ObjectNav-v0" not in registry:
        register(id="gmn/ObjectNav-v0", entry_point="gmn.envs.objectnav:ObjectNavEnv")


_register_envs()
