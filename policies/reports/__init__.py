"""Reports of training runs: ``capturelab report`` (``report``, Fig. 3-style figures), the aggregate
of a sweep or of several seeds (``aggregate``) and the run-log helpers they share (``runlog``)."""
