"""The viewer's panel: its tabs, their readouts, controls and plots."""
