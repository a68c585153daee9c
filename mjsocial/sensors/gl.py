"""Choice of the offscreen OpenGL backend for every mjsocial renderer.

mjsocial renders headless, through one of two backends:

- ``egl``: EGL on the default device. On a GPU machine that is the GPU; on a CPU-only machine Mesa's
  llvmpipe software rasteriser serves it (Debian packages ``libegl1`` and ``libegl-mesa0``).
- ``osmesa``: Mesa's off-screen software renderer (Debian package ``libosmesa6``).

Rules (:func:`backend`):

1. If ``MUJOCO_GL`` is set it is obeyed: ``egl`` or ``osmesa`` (in any case, as ``mujoco`` reads it; it is
   written back in lower case for dm_control); any other value is an error that lists the valid ones. A
   named backend that cannot create a context is an error too (no silent fallback).
2. If it is unset, ``egl`` is tried and ``osmesa`` is the fallback. The probe creates a 1×1 context in a
   short-lived subprocess (~0.5 s, once per process), because PyOpenGL binds its platform at first import
   and cannot switch from EGL to OSMesa inside one process afterwards.

The result is written back to ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` so that child processes inherit it
without probing again, and so that dm_control and ``mujoco.Renderer`` pick the same backend.

Rasteriser threads. Mesa's llvmpipe (what both backends use without a GPU) rasterises on
``LP_NUM_THREADS`` helper threads, one per core by default. For the small frames a policy sees that
costs more than it gives: handing each 128² frame to the helpers and back is slower than drawing it on
the calling thread, and with one worker process per core the helpers of every process fight over the
same cores. :func:`backend` therefore sets ``LP_NUM_THREADS=0`` (draw on the calling thread) unless the
variable is already set, and so does :func:`check_environment` when ``MUJOCO_GL`` names a backend (it
runs when ``mjsocial.sensors`` or ``mjsocial.suite`` is imported); set it yourself (e.g.
``LP_NUM_THREADS=2``) for large video frames on a machine with cores to spare. Mesa reads it when a process
first initialises its EGL display (or OSMesa), and ``import dm_control.mujoco`` with ``MUJOCO_GL=egl``
already does that: import mjsocial's suite or sensors first (or set the variable yourself). Child processes
inherit it. GPU drivers ignore it. Measured on a
2-core CPU machine (`python -m eval.benchmarks.render` and `mjsocial bench`, 2026-12-13): a 128² depth
frame of the medium apartment 0.28 ms instead of 0.38-0.50 ms, 256² 0.75 instead of 0.80-1.04 ms; the
depth env 627-789 steps/s instead of 609-661, and 1363-1510 instead of 1241-1387 with 2 workers.

Ordering. ``MUJOCO_GL`` is read when a GL library is first imported: ``import mujoco`` reads it (and
*raises* on an unknown value; with it unset, ``mujoco.Renderer`` would use GLFW, which needs a display),
dm_control reads it when ``dm_control.mujoco`` is first imported, and PyOpenGL binds its platform on its
first import. mjsocial's own sensors create their contexts through :func:`create_context`, which imports
the chosen backend directly, so they work whatever the import order. Code that also uses dm_control's or
``mujoco``'s renderers should call :func:`setup` (or set ``MUJOCO_GL``) before importing ``mujoco`` or
``dm_control``; this module imports neither at import time.

Processes. Forking a process after GL use in the parent can hang the child: with llvmpipe's helper threads
(``LP_NUM_THREADS`` > 0) a forked child's first frame never came (2026-12-14, this machine); with the
default of none set here it rendered, but a GPU driver's threads, or an ``LP_NUM_THREADS`` set for videos,
bring the hang back. Worker pools must use the ``spawn`` or ``forkserver`` start method
(``multiprocessing.get_context("spawn")``) and create their renderers inside the worker.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys

VALID_BACKENDS = ("egl", "osmesa")
DEFAULT_ORDER = ("egl", "osmesa")

INSTALL_HINT = {
    "egl": "EGL needs libEGL with Mesa (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0) "
           "or an NVIDIA driver",
    "osmesa": "OSMesa needs Mesa's off-screen library (Debian/Ubuntu: apt-get install libosmesa6)",
}

_LIBRARY = {"egl": "EGL", "osmesa": "OSMesa"}   # ctypes.util.find_library names, as PyOpenGL loads them

#: llvmpipe's rasteriser threads (see the module docstring): set to RASTERISER_THREADS unless already set.
RASTERISER_THREADS_VARIABLE = "LP_NUM_THREADS"
RASTERISER_THREADS = "0"

_PROBE = (
    "import sys\n"
    "name = sys.argv[1]\n"
    "if name == 'egl':\n"
    "    from mujoco.egl import GLContext\n"
    "else:\n"
    "    from mujoco.osmesa import GLContext\n"
    "c = GLContext(1, 1)\n"
    "c.make_current()\n"
    "c.free()\n"
)

_resolved: str | None = None


class GLBackendError(RuntimeError):
    """No usable offscreen OpenGL backend, or an invalid ``MUJOCO_GL``."""


def requested_backend() -> str | None:
    """The backend named by ``MUJOCO_GL`` (read as ``mujoco`` reads it: lower-cased, stripped), or None if
    unset or empty.

    Raises:
        GLBackendError: if ``MUJOCO_GL`` names anything but ``egl`` or ``osmesa``.
    """
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not value:
        return None
    if value not in VALID_BACKENDS:
        raise GLBackendError(
            f"environment variable MUJOCO_GL={os.environ['MUJOCO_GL']!r} is not a valid offscreen backend "
            f"for mjsocial; valid values: {', '.join(VALID_BACKENDS)} (or leave it unset to try "
            f"{' then '.join(DEFAULT_ORDER)})")
    return value


def check_environment() -> str | None:
    """Validate ``MUJOCO_GL`` without importing any GL library; return the requested backend or None.

    Cheap (no context is made). Run before ``import mujoco``: with ``MUJOCO_GL=osmesa`` and no
    ``libosmesa6``, ``import mujoco`` itself dies with an AttributeError from deep inside PyOpenGL. A valid
    backend in another spelling (``EGL``) is written back as dm_control needs it (``egl``). With a backend
    named, also sets llvmpipe's ``LP_NUM_THREADS`` to 0 unless it is set (module doc, "Rasteriser threads").

    Raises:
        GLBackendError: on an invalid value, or when the named backend's library is not installed.
    """
    name = requested_backend()
    if name is not None and ctypes.util.find_library(_LIBRARY[name]) is None:
        raise GLBackendError(f"MUJOCO_GL={name} but lib{_LIBRARY[name]} is not installed. {INSTALL_HINT[name]}; "
                             f"or set MUJOCO_GL to another of {', '.join(VALID_BACKENDS)}")
    if name is not None:
        # mujoco reads "EGL" or " egl" as egl; dm_control takes only the exact value and would raise later,
        # in its renderer: hand it the one spelling (the same backend, nothing guessed).
        os.environ["MUJOCO_GL"] = name
        # Now, before dm_control is imported: with MUJOCO_GL=egl its import initialises the EGL display.
        os.environ.setdefault(RASTERISER_THREADS_VARIABLE, RASTERISER_THREADS)
    return name


def probe(name: str, timeout: float = 30.0) -> str | None:
    """Try to create a 1×1 ``name`` context in a subprocess; None on success, else the error text."""
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, name], env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout:.0f} s"
    if proc.returncode == 0:
        return None
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def backend() -> str:
    """The offscreen backend of this process (``"egl"`` or ``"osmesa"``), resolved once; see the module doc.
    Also sets llvmpipe's ``LP_NUM_THREADS`` to 0 unless it is set (module doc, "Rasteriser threads").

    Raises:
        GLBackendError: on an invalid ``MUJOCO_GL``, or when no backend can create a context.
    """
    global _resolved
    if _resolved is not None:
        return _resolved
    name = requested_backend()
    if name is None:
        failures = {}
        for candidate in DEFAULT_ORDER:
            err = probe(candidate)
            if err is None:
                name = candidate
                break
            failures[candidate] = err
        if name is None:
            tried = "; ".join(f"{k}: {v}" for k, v in failures.items())
            hints = "; ".join(INSTALL_HINT[k] for k in DEFAULT_ORDER)
            raise GLBackendError(f"no offscreen OpenGL backend works (MUJOCO_GL unset, tried {tried}). "
                                 f"{hints}.")
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if platform and platform != name:
        raise GLBackendError(f"PYOPENGL_PLATFORM={platform!r} conflicts with the GL backend {name!r}; "
                             f"unset PYOPENGL_PLATFORM or set MUJOCO_GL={platform}")
    os.environ["MUJOCO_GL"] = name
    os.environ["PYOPENGL_PLATFORM"] = name
    os.environ.setdefault(RASTERISER_THREADS_VARIABLE, RASTERISER_THREADS)
    _resolved = name
    return name


def setup() -> str:
    """Resolve the backend now and export it to ``MUJOCO_GL``; call before importing mujoco/dm_control."""
    return backend()


def create_context(width: int, height: int):
    """A new offscreen GL context of at least ``width`` × ``height`` pixels, made current.

    Returns the backend's ``GLContext`` (methods ``make_current()``, ``free()``). The caller owns it and
    must ``free()`` it (after freeing any ``MjrContext`` made in it).

    Raises:
        GLBackendError: when the backend cannot be loaded or cannot create a context, saying how to
            install it.
    """
    name = backend()
    try:
        if name == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
    except Exception as exc:  # noqa: BLE001 -- backends raise ImportError, AttributeError, RuntimeError
        raise GLBackendError(f"could not create an offscreen {name} GL context "
                             f"(MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {type(exc).__name__}: {exc}. "
                             f"{INSTALL_HINT[name]}; or set MUJOCO_GL to one of {', '.join(VALID_BACKENDS)}"
                             ) from exc
    return ctx


#: Words in ``GL_RENDERER`` that name Mesa's and Google's CPU rasterisers.
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "swiftshader")


def renderer_name() -> str:
    """``GL_RENDERER`` of the current context (e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"``, or a GPU's name)."""
    from OpenGL import GL   # bound to the backend's platform (`backend` exports PYOPENGL_PLATFORM)

    name = GL.glGetString(GL.GL_RENDERER)
    return name.decode("utf-8", "replace") if isinstance(name, bytes) else str(name)


def max_image_size() -> int:
    """``GL_MAX_RENDERBUFFER_SIZE`` of the current context: the widest or tallest offscreen buffer, pixels."""
    from OpenGL import GL

    return int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))


def is_software(renderer: str) -> bool:
    """Whether ``renderer`` (a ``GL_RENDERER`` string) is a CPU rasteriser rather than a GPU."""
    return any(word in renderer.lower() for word in SOFTWARE_RENDERERS)


#: Shadow map size (texels a side) of a context that draws shadows; MuJoCo's default.
SHADOW_SIZE = 4096


class OffscreenContext:
    """A GL context (:func:`create_context`) plus a ``mujoco.MjrContext`` bound to its offscreen buffer.

    The buffer is at least ``width × height`` pixels with ``offsamples`` MSAA samples (None: the model's
    ``vis.quality.offsamples``). ``shadows``: make a shadow map of `SHADOW_SIZE` (the scene models have
    none: on a CPU its texture costs memory and every frame time); None makes one where a GPU draws
    (`is_software`). The model's ``vis`` fields are changed only while the ``MjrContext`` is made and
    restored right after, so other users of the model see no change.
    """

    def __init__(self, model, width: int, height: int, offsamples: int | None = None, shadows: bool | None = False):
        import mujoco

        self.gl = create_context(width, height)
        #: ``GL_RENDERER``: what draws in this context (`is_software` tells a CPU rasteriser).
        self.renderer = renderer_name()
        #: Whether the MjrContext has a shadow map (the scene's shadow flag and its lights do the rest).
        self.shadows = not is_software(self.renderer) if shadows is None else bool(shadows)
        q, g = model.vis.quality, model.vis.global_
        saved = (q.offsamples, q.shadowsize, g.offwidth, g.offheight)
        try:
            if offsamples is not None:
                q.offsamples = offsamples
            if self.shadows:
                q.shadowsize = max(q.shadowsize, SHADOW_SIZE)
            g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
            self.mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        except mujoco.FatalError as err:   # "Offscreen framebuffer is not complete": past the backend's limit
            self.gl.free()
            raise ValueError(f"cannot render {width}×{height} pixels: MuJoCo could not make an offscreen buffer "
                             f"of {g.offwidth}×{g.offheight} with {q.offsamples} MSAA samples on this GL "
                             f"backend ({err}); a smaller image may fit") from None
        except Exception:
            self.gl.free()
            raise
        finally:
            q.offsamples, q.shadowsize, g.offwidth, g.offheight = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.mjr)

    def make_current(self) -> None:
        self.gl.make_current()

    def close(self) -> None:
        """Free the MjrContext, then the GL context (idempotent)."""
        if getattr(self, "mjr", None) is not None:
            self.gl.make_current()
            self.mjr.free()
            self.mjr = None
        if getattr(self, "gl", None) is not None:
            self.gl.free()
            self.gl = None


class ContextOwner:
    """`close` (idempotent), context-manager use and a finaliser for a renderer whose `OffscreenContext`
    is ``self._ctx``."""

    _ctx: OffscreenContext | None = None

    def close(self) -> None:
        """Free the GL resources; the renderer cannot render afterwards."""
        if self._ctx is not None:
            self._ctx.close()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 -- interpreter shutdown may have torn GL down already
            pass
