"""Model backends behind one registry per capability.

A capability is one of ``segment``, ``correspond``, ``detect``, ``depth``, ``text``. A backend
is a thin adapter registered by name; the manifest picks one per capability (with a local
weights path for learned ones). Its :func:`identity` enters the stage keys, so switching models
recomputes exactly what depends on them.
"""

from egomine.backends.registry import (
    BackendError,
    BackendSpec,
    available,
    create,
    identity,
    register,
)

__all__ = ["BackendError", "BackendSpec", "available", "create", "identity", "register"]
