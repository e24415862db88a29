"""The viser viewer: the app bound to a session (``playground``), presentation mode, notices, the replay scrubber, the scene (``scene/``) and the panel (``panel/``)."""
