"""GL backend selection (run in subprocesses: the backend is fixed per process)."""

import ctypes.util
import os
import subprocess
import sys

import pytest

from mjsocial.sensors import gl


def _run(code, **env_changes):
    env = dict(os.environ)
    for key, value in env_changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)


def test_bad_mujoco_gl_is_a_clear_error():
    proc = _run("import mjsocial.sensors", MUJOCO_GL="glfw-or-whatever")
    assert proc.returncode != 0
    assert "GLBackendError" in proc.stderr
    assert "egl, osmesa" in proc.stderr and "glfw-or-whatever" in proc.stderr


def test_unset_mujoco_gl_resolves_to_egl_and_exports_it():
    code = ("import os; from mjsocial.sensors import gl; c = gl.create_context(8, 8); c.free(); "
            "print(gl.backend(), os.environ['MUJOCO_GL'])")
    proc = _run(code, MUJOCO_GL=None, PYOPENGL_PLATFORM=None)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["egl", "egl"]


#: Prints LP_NUM_THREADS, whether the current context is llvmpipe, and how many threads Mesa named llvmpipe-N.
_REPORT_THREADS = ("import os; threads = [open(f'/proc/self/task/{t}/comm').read().strip() "
                   "for t in os.listdir('/proc/self/task')]; "
                   "print(os.environ.get('LP_NUM_THREADS', 'unset'), 'llvmpipe' in gl.renderer_name(), "
                   "sum(t.startswith('llvmpipe') for t in threads))")


def test_llvmpipe_draws_on_the_calling_thread_unless_lp_num_threads_is_set():
    """`backend` sets LP_NUM_THREADS=0 when unset, so llvmpipe starts no rasteriser threads (Mesa names them
    llvmpipe-N); a value the user set is kept and obeyed."""
    code = "from mjsocial.sensors import gl; c = gl.create_context(8, 8); " + _REPORT_THREADS + "; c.free()"
    default = _run(code, LP_NUM_THREADS=None).stdout.split()
    chosen = _run(code, LP_NUM_THREADS="2").stdout.split()
    assert default[0] == "0" and chosen[0] == "2", (default, chosen)
    if default[1] != "True":
        pytest.skip(f"the renderer is not llvmpipe: {default}")
    assert default[2] == "0" and chosen[2] == "2", (default, chosen)


def test_llvmpipe_draws_on_the_calling_thread_in_a_depth_env_with_mujoco_gl_set():
    """With MUJOCO_GL=egl, importing dm_control (as the suite does) initialises the EGL display, and with it
    llvmpipe's thread count: LP_NUM_THREADS must be set before that, when the suite is imported. It was set
    only when the first mjsocial context was made, too late: the depth env drew on 2 helper threads."""
    code = ("from mjsocial import suite; env = suite.load('socialnav', 'small', task_kwargs={'seed': 0}); "
            "env.reset(); env.step(1); from mjsocial.sensors import gl; " + _REPORT_THREADS)
    proc = _run(code, MUJOCO_GL="egl", LP_NUM_THREADS=None)
    assert proc.returncode == 0, proc.stderr
    lp, llvmpipe, threads = proc.stdout.split()[-3:]
    assert lp == "0"
    if llvmpipe != "True":
        pytest.skip("the renderer is not llvmpipe")
    assert threads == "0"


def test_suite_with_mujoco_gl_unset_gives_dm_control_the_same_backend_and_no_glfw_warning():
    code = ("import os; from mjsocial import suite; from dm_control import _render; "
            "print(_render.BACKEND, os.environ['MUJOCO_GL'])")
    proc = _run(code, MUJOCO_GL=None, PYOPENGL_PLATFORM=None, DISPLAY=None)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["egl", "egl"]
    assert "GLFW" not in proc.stderr, proc.stderr
    # With a display (a desktop) or MUJOCO_GL set, the import resolves nothing: dm_control keeps its choice.
    code = "import os; from mjsocial import suite; print(os.environ.get('MUJOCO_GL'))"
    assert _run(code, MUJOCO_GL=None, PYOPENGL_PLATFORM=None, DISPLAY=":0").stdout.split() == ["None"]
    assert _run(code, MUJOCO_GL="glfw").stdout.split() == ["glfw"]


def test_requested_backend_parsing(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", " EGL ")
    assert gl.requested_backend() == "egl"
    monkeypatch.setenv("MUJOCO_GL", "")
    assert gl.requested_backend() is None
    monkeypatch.setenv("MUJOCO_GL", "wgl")
    with pytest.raises(gl.GLBackendError, match="valid values: egl, osmesa"):
        gl.requested_backend()


def test_importing_the_suite_with_a_missing_named_library_says_how_to_install():
    """`import mujoco` itself fails without libOSMesa under MUJOCO_GL=osmesa (an AttributeError from
    PyOpenGL): the suite checks MUJOCO_GL before importing it."""
    proc = _run("from mjsocial import suite; print('ok')", MUJOCO_GL="osmesa", PYOPENGL_PLATFORM=None)
    if ctypes.util.find_library("OSMesa") is not None:   # libosmesa6 is installed here
        assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
    else:
        assert proc.returncode != 0
        assert "GLBackendError: MUJOCO_GL=osmesa but libOSMesa is not installed" in proc.stderr
        assert "apt-get install libosmesa6" in proc.stderr and "AttributeError" not in proc.stderr
    # mujoco takes "EGL" as egl, dm_control only "egl": the suite hands dm_control that spelling, and renders.
    code = ("import os; from mjsocial import suite; env = suite.load('socialnav', 'small'); env.reset(); "
            "print(os.environ['MUJOCO_GL'], env.physics.render(8, 8).shape)")
    proc = _run(code, MUJOCO_GL=" EGL", PYOPENGL_PLATFORM=None)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["egl", "(8,", "8,", "3)"]


def test_importing_the_suite_with_a_named_egl_that_has_no_driver_says_how_to_install():
    """libEGL without Mesa's driver (libegl1, no libegl-mesa0): dm_control's import said only "Cannot initialize
    a headless EGL display". Hiding the EGL vendor files makes this machine look like that."""
    no_driver = dict(__EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json", __EGL_VENDOR_LIBRARY_DIRS="/nonexistent",
                     PYOPENGL_PLATFORM=None)
    proc = _run("from mjsocial import suite", MUJOCO_GL="egl", **no_driver)
    assert proc.returncode != 0
    assert "GLBackendError: MUJOCO_GL=egl: dm_control could not initialise it" in proc.stderr, proc.stderr[-2000:]
    assert "apt-get install libegl1 libegl-mesa0" in proc.stderr and "leave it unset" in proc.stderr
    # as the message says: unset, the state tasks run
    code = ("from mjsocial import suite; env = suite.load('socialnav', 'medium_state', task_kwargs={'seed': 0}); "
            "env.reset(); print(env.step(1).observation['humans'].shape)")
    proc = _run(code, MUJOCO_GL=None, **no_driver)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "(6, 5)"


def test_named_backend_that_fails_says_how_to_install():
    code = ("import mjsocial.sensors; from mjsocial.sensors import gl; c = gl.create_context(8, 8); c.free(); "
            "print('ok')")
    proc = _run(code, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM=None)
    if proc.returncode == 0:   # libosmesa6 is installed here
        assert proc.stdout.strip() == "ok"
    else:
        assert "GLBackendError" in proc.stderr and "libosmesa6" in proc.stderr


def test_depth_camera_in_spawned_worker():
    """Workers start with `spawn` and make their renderer inside; the parent has already used GL."""
    script = os.path.join(os.path.dirname(__file__), "spawn_worker.py")
    proc = subprocess.run([sys.executable, script], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ, MUJOCO_GL="egl"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "True"


def test_fallback_order_and_error_when_none_works(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(gl, "_resolved", None)
    monkeypatch.setattr(gl, "probe", lambda name: None if name == "osmesa" else "no EGL device")
    assert gl.backend() == "osmesa" and os.environ["MUJOCO_GL"] == "osmesa"
    monkeypatch.setattr(gl, "_resolved", None)
    monkeypatch.setenv("MUJOCO_GL", "")
    monkeypatch.setattr(gl, "probe", lambda name: f"{name} is broken")
    with pytest.raises(gl.GLBackendError, match="tried egl: egl is broken; osmesa: osmesa is broken.*libosmesa6"):
        gl.backend()
