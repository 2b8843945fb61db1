"""Frames of an environment for ``render_mode="rgb_array"``: the MJCF's top-down camera (twin.mjcf's ``top``), held
above the swimmer, through MuJoCo's offscreen renderer, which needs an OpenGL context (MUJOCO_GL)."""

from __future__ import annotations

import mujoco
import numpy as np

CAMERA = "top"  # twin.mjcf.scene_spec's camera, looking straight down


class NoOpenGL(RuntimeError):
    """No OpenGL context could be made in this process, so nothing can be rendered."""


class TopView:
    """RGB frames (height, width, 3) uint8 from the top camera, held over the central link at every frame (the
    pool is larger than the camera's view): its place in ``data`` (``cam_xpos``, which only rendering reads)
    moves, the model and the physics do not."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        self.model, self.camera = model, model.camera(CAMERA).id
        self.height_m = float(model.cam_pos[self.camera, 2])
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # mujoco.FatalError, PyOpenGL's and GLFW's errors: whichever backend failed
            raise NoOpenGL(
                f"render_mode='rgb_array' needs an OpenGL context and none could be made here "
                f"({type(exc).__name__}: {exc}); set MUJOCO_GL=egl (EGL, headless with a GPU or Mesa's EGL) or "
                "MUJOCO_GL=osmesa (software) before mujoco is imported"
            ) from exc

    def frame(self, data: mujoco.MjData, centre_xy: np.ndarray) -> np.ndarray:
        data.cam_xpos[self.camera] = (centre_xy[0], centre_xy[1], self.height_m)
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
