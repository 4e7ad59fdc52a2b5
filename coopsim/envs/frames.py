"""Frames of a running episode through MuJoCo's offscreen renderer (an env's ``render()``, ``rgb_array``).

Headless, MuJoCo needs an offscreen OpenGL backend chosen before it is imported: ``MUJOCO_GL=egl`` (or ``osmesa``),
as for ``coopsim render`` (:mod:`experiments.render`, whose message names what to install when none works).
"""

from __future__ import annotations

import copy
import os

import mujoco
import numpy as np

from experiments.render import GL_HELP, NoGLError


class FrameRenderer:
    """Draws the scene of ``model`` (a private copy: its offscreen buffer is enlarged to ``size``) at the state of
    a run's MjData, with a free camera looking at the grip points' centroid from 3× the team's span (≥ 1.5 m),
    40° from above."""

    def __init__(self, model: mujoco.MjModel, size: tuple[int, int]) -> None:
        self.model = copy.copy(model)
        width, height = size
        self.model.vis.global_.offwidth = max(int(self.model.vis.global_.offwidth), width)
        self.model.vis.global_.offheight = max(int(self.model.vis.global_.offheight), height)
        self.data = mujoco.MjData(self.model)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as exc:  # noqa: BLE001  MuJoCo raises its FatalError or a GL library's own error here
            raise NoGLError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), error=exc)) from exc
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.elevation = -40.0

    def draw(self, data: mujoco.MjData, grips: np.ndarray) -> np.ndarray:
        """An RGB frame (height, width, 3) uint8 of ``data``'s configuration; ``grips`` (N, 3) [m] the grip points."""
        self.data.qpos[:] = data.qpos
        mujoco.mj_kinematics(self.model, self.data)  # the run's own data is left alone (its record reads it)
        self.camera.lookat[:] = grips.mean(axis=0)
        self.camera.distance = max(1.5, 3.0 * float(np.ptp(grips, axis=0).max()))
        self.camera.azimuth = 135.0
        self.renderer.update_scene(self.data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()
