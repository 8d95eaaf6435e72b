"""Choosing MuJoCo's OpenGL platform for headless offscreen rendering.

MuJoCo fixes its GL platform once, when ``mujoco`` is first imported, from the environment
variable ``MUJOCO_GL``; left unset on Linux it picks GLFW, which needs a display. Entry points
that may render (the ``gompst`` command, ``stages/media.py``, the test suite) call
:func:`prefer_headless_gl` before anything imports ``mujoco``. This module must not import
``mujoco`` itself.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from collections.abc import Callable, MutableMapping

GL_ENV = "MUJOCO_GL"
# Tried in this order: EGL (Mesa's software rasteriser where there is no GPU), then OSMesa.
HEADLESS_BACKENDS = (("egl", "EGL"), ("osmesa", "OSMesa"))
INSTALL_HINT = (
    "set MUJOCO_GL=egl (Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1, which "
    "`make install` installs) or MUJOCO_GL=osmesa (package libosmesa6) before starting"
)


def choose_backend(
    environ: MutableMapping[str, str] | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> str | None:
    """The ``MUJOCO_GL`` value to use: the one set in ``environ``, else the first headless
    backend whose shared library is found, else None (rendering will then fail with a message
    naming ``MUJOCO_GL``)."""
    env = os.environ if environ is None else environ
    current = env.get(GL_ENV, "").strip()
    if current:
        return current
    for backend, library in HEADLESS_BACKENDS:
        if find_library(library):
            return backend
    return None


def prefer_headless_gl(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``MUJOCO_GL`` in ``environ`` (default ``os.environ``) to a headless backend when it is
    unset and ``mujoco`` is not yet imported; returns the value in effect (None if none)."""
    env = os.environ if environ is None else environ
    if env.get(GL_ENV, "").strip() or "mujoco" in sys.modules:
        return env.get(GL_ENV) or None
    backend = choose_backend(env)
    if backend is not None:
        env[GL_ENV] = backend
    return backend
