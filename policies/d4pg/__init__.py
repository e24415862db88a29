"""D4PG itself (paper Eqs. 2-3): the actor, the distributional critic and the learner (``networks``),
uniform replay (``replay``), N-step returns over a batch of environments (``nstep``) and the
training presets (``presets``)."""
