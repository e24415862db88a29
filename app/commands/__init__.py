"""The command lines behind ``capturelab serve`` (``serve``) and ``capturelab render`` (``render``)."""
