"""The ``pstudio`` command line and the end-to-end workflows (demo report)."""
