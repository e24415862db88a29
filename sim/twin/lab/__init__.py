"""The laboratory's physics acting on the twin's scene (docs/realism.md): the platforms' on/off
thrusters and their allocation (``thrusters``), plumes meeting the target (``plume``), and a
condition's forces applied before every physics sub-step (``physics``)."""
