"""py_trees behaviours: thin nodes with typed ports that call into ``autonomy/``.

Importing this package registers every node class with py_trees' XML parser registry, so the
tags in ``trees/*.xml`` resolve to them. :data:`NODES` lists them for ``nestsearch tree nodes``.
"""

from behaviours import link, robust, safety, search, state  # noqa: F401  (registration)
from behaviours.base import NODES

__all__ = ["NODES"]
