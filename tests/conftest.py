"""Session-wide test setup.

MuJoCo picks its OpenGL platform when it is first imported, and the first test module to
import it (tests/robots) comes before the ones that render: so the choice of offscreen
EGL rendering (headless machines, CI) is made here, before any test module is imported.
A MUJOCO_GL already set is kept.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
