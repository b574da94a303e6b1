"""The ``pstudio`` sub-commands, one module each (DESIGN.md): ``analyze``, ``design``,
``identify``, ``sweep``, ``bound``, ``bo105``, ``demo``.

Each module has ``run(...)``, which computes and returns the JSON-ready document of its
sub-command, and ``print_result(doc)``, the human summary; :mod:`studio.cli` parses the
command line, calls them, and turns errors into the ``error:`` line.
"""
