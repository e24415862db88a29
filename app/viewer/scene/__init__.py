"""The viewer's 3-D scene: the bodies drawn from a ``SceneFrame`` and the lab's jets and plume cones."""
