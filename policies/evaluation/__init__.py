"""Evaluation: greedy episodes in the batched analytic model (``rollout``), ``capturelab evaluate``
(``evaluate``), the paper's laboratory experiments in either simulator (``experiments``), learned
against classical guidance (``comparison``) and the averaged actor's ablation (``ablation``)."""
