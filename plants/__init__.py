"""Plant models, each citing its source and units.

``BUILTIN`` maps the names accepted by ``pstudio`` to functions returning a system;
keyword parameters of those functions are the ``--param``/``--grid`` names.
"""

from __future__ import annotations

from . import bo105, mathieu, meissner, rotor_blade

BUILTIN = {
    "rotor-blade": rotor_blade.system,
    "mathieu": mathieu.system,
    "meissner": meissner.system,
    "bo105": bo105.system,
}

__all__ = ["BUILTIN", "bo105", "mathieu", "meissner", "rotor_blade"]
