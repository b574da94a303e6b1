"""One module per ``pstudio`` sub-command: parse nothing, compute and return a JSON-ready dict."""
