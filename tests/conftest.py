"""Suite-wide set-up: MuJoCo's GL platform must be chosen before anything imports ``mujoco``
(the render tests draw offscreen; see ``gompst.gl``)."""

from gompst.gl import prefer_headless_gl

prefer_headless_gl()
