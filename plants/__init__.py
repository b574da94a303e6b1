"""Plant models, each citing its source and units.

``BUILTIN`` maps the names accepted by ``pstudio`` to functions returning a system;
keyword parameters of those functions are the ``--param``/``--grid`` names.
"""

from __future__ import annotations

from . import mathieu, rotor_blade

BUILTIN = {
    "rotor-blade": rotor_blade.system,
    "mathieu": mathieu.system,
}

__all__ = ["BUILTIN", "mathieu", "rotor_blade"]
