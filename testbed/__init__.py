"""Roboat formation-control testbed: the MuJoCo plant, scenarios, runner, logs and tools."""

import os as _os

# Headless by default: MuJoCo's offscreen renderer through EGL (Mesa llvmpipe on CPU
# machines). Must be set before mujoco/dm_control pick a GL backend.
_os.environ.setdefault("MUJOCO_GL", "egl")
_os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
