"""The design methods of ``pstudio design``: option parsing and dispatch to the libraries."""
