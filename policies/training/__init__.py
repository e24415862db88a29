"""Training: the one trainer (``trainer``, ``capturelab train``), its rollout workers in process
(``workers``) or as Ray actors (``ray_workers``, ``raycluster``), and sweeps of seeds and settings
(``sweep``, ``capturelab sweep``)."""
