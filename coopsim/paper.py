"""The paper's numbers, stated once (Section IV): its two robots' start and goal positions and the five initial
conditions coopsim takes "around x0". The design presets (``controller.config``) and the paper's scenes
(``models.layout``) both read them from here, so that the design's start and the scene's home grip points are one
source."""

from __future__ import annotations

START_POSITIONS = ((1.769, 2.08, 1.0), (1.769, 1.52, 1.0))
"""x0's end-effector positions [m], robot 1 then robot 2 (0.56 m apart along y)."""
GOAL_POSITIONS = ((-1.08, -0.95, 1.0), (-0.52, -0.95, 1.0))
"""x_e's end-effector positions [m] (0.56 m apart along x: the formation turns 90° on its way)."""
IC_SHIFTS = ((0.0, 0.0, 0.0), (0.05, 0.0, 0.0), (-0.05, 0.0, 0.0), (0.0, 0.05, 0.0), (0.0, -0.05, 0.0))
"""The five initial conditions: the whole formation shifted by these offsets [m], in this order (the paper gives
none; ``docs/presets.md``)."""
