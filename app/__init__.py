"""capturelab's application layer: the command line, the live playground and the web API."""
