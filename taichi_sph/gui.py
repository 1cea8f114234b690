"""The interactive window: `python -m taichi_sph SCENE.xml --gui`.

A live GGUI window shows the particles while the run goes on, coloured by a field chosen at run
time, drawn on the device as frames are (frames.ParticleRenderer):

    left mouse drag   orbit the camera around the point looked at
    right mouse drag  zoom (also the up / down arrow keys); r resets the camera
    space             pause / resume          n or right arrow   one step (while paused)
    f / b             next / previous field   s                  section on / off
    a                 automatic / fixed range (fixed: the first <frames>' range, for its field)
    m                 images through the symmetry planes on / off (a quarter model drawn whole)
    g                 failed particles grey / coloured by the field (starts as <frames failed>)
    escape            close (as the window's close button)

and a panel (ImGui) with the time, step, field, range and the same controls as buttons. The
view starts as the scene's first <frames> (camera, section, field, range) or the frames
defaults. Closing the window stops the run at the next step boundary through the runner's stop
request: the outputs so far, a checkpoint and summary.json (exit "interrupted", message
"window closed") are written, and the process exits 0. When the run ends first, the window
stays open on the final state until it is closed.

The window is drawn after a step at most every max(1/30 s, the time the last drawing took), so
the display costs the run at most about half its time; while paused the run waits in the
window's event loop.

GGUI allows one window per process (two crash it at exit), so <frames> images are not written
while the window is open. Without a display (no DISPLAY / WAYLAND_DISPLAY, or a window cannot
be opened: checked in a child process, since GLFW ends the process that fails) the command
says so and exits 2 before doing anything else.

TAICHI_SPH_GUI_CLOSE_AFTER=N (tests) closes the window by itself after N steps.
"""
import math
import os
import subprocess
import sys
import time as clock

import numpy as np
import taichi as ti

from taichi_sph.scene import defaults, description
from taichi_sph.output import fields, frames, render
from taichi_sph.runs import runner

CLOSE_AFTER_ENV = "TAICHI_SPH_GUI_CLOSE_AFTER"
CLOSED = "window closed"
MAX_SIZE = (1600, 900)
_PROBE = ("import taichi as ti; ti.init(arch=ti.cpu, log_level=ti.ERROR); "
          "w = ti.ui.Window('taichi_sph probe', (64, 64), show_window=True); w.show()")


def display_problem():
    """None when a GGUI window can be opened here, else why not (one sentence)."""
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not display:
        return ("--gui needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set (run it "
                "in a desktop session, with ssh -X, or under xvfb-run; without --gui the run "
                "writes its frames offscreen)")
    try:
        probe = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                               timeout=120)
    except subprocess.TimeoutExpired:
        return f"--gui: opening a window on display '{display}' did not finish in 120 s"
    if probe.returncode != 0:
        said = [line for line in (probe.stdout + probe.stderr).splitlines()
                if line.strip() and not line.startswith("[Taichi]")]
        reason = said[-1].strip() if said else f"exit status {probe.returncode}"
        return f"--gui: cannot open a window on display '{display}' ({reason})"
    return None


class Controls:
    """The state the keys and the panel change (no window involved: testable on its own)."""

    def __init__(self, field, has_section, fixed_range=None, fixed_field=None, grey_failed=True):
        self.fields = list(fields.FIELDS)
        self.field_index = self.fields.index(field)
        self.paused = False
        self.step_requested = False
        self.section = has_section
        self.has_section = has_section
        self.fixed_range, self.fixed_field = fixed_range, fixed_field
        self.automatic = fixed_range is None
        self.mirror = True        # draw the images through the symmetry planes
        self.grey_failed = grey_failed   # failed particles grey (else coloured by the field)
        self.zoom_steps = 0       # +1 zoom in, -1 zoom out (consumed by the camera)
        self.reset_camera = False
        self.close = False

    @property
    def field(self):
        return self.fields[self.field_index]

    def value_range(self):
        """The fixed range when chosen and it belongs to the current field; else None (automatic)."""
        if not self.automatic and self.fixed_range is not None and self.field == self.fixed_field:
            return self.fixed_range
        return None

    def key(self, key):
        """Act on one key press (GGUI key names: ' ', 'Right', 'Up', letters...)."""
        if key == " ":
            self.paused = not self.paused
        elif key in ("n", "Right"):
            self.paused, self.step_requested = True, True
        elif key == "f":
            self.field_index = (self.field_index + 1) % len(self.fields)
        elif key == "b":
            self.field_index = (self.field_index - 1) % len(self.fields)
        elif key == "s" and self.has_section:
            self.section = not self.section
        elif key == "a":
            self.automatic = not self.automatic
        elif key == "m":
            self.mirror = not self.mirror
        elif key == "g":
            self.grey_failed = not self.grey_failed
        elif key == "Up":
            self.zoom_steps += 1
        elif key == "Down":
            self.zoom_steps -= 1
        elif key == "r":
            self.reset_camera = True
        elif key == "Escape":
            self.close = True


class OrbitCamera:
    """Camera on a sphere around `look_at`: yaw about `up`, pitch above the plane normal to it."""

    def __init__(self, view: frames.View):
        self.home = view
        self.reset()

    def reset(self):
        view = self.home
        self.look_at, self.up = np.array(view.look_at), np.array(view.up)
        helper = np.array([1.0, 0.0, 0.0]) if abs(self.up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        self.e1 = helper - np.dot(helper, self.up) * self.up
        self.e1 /= np.linalg.norm(self.e1)
        self.e2 = np.cross(self.up, self.e1)
        offset = np.asarray(view.camera) - self.look_at
        self.distance = float(np.linalg.norm(offset)) or 1.0
        d = offset / self.distance
        self.pitch = math.asin(max(-1.0, min(1.0, float(np.dot(d, self.up)))))
        self.yaw = math.atan2(float(np.dot(d, self.e2)), float(np.dot(d, self.e1)))

    def position(self):
        c = math.cos(self.pitch)
        return self.look_at + self.distance * (c * math.cos(self.yaw) * self.e1
                                               + c * math.sin(self.yaw) * self.e2
                                               + math.sin(self.pitch) * self.up)

    def orbit(self, dx, dy):
        self.yaw -= 4.0 * dx
        self.pitch = max(-1.55, min(1.55, self.pitch - 3.0 * dy))

    def zoom(self, factor):
        self.distance *= factor

    def view(self) -> frames.View:
        v = self.home
        return frames.View(self.position(), self.look_at, self.up, v.fov_degrees,
                           v.section_normal, v.section_point)


class LiveWindow:
    """The window and the runner's per-step hook (`on_step(sim, stop)`)."""

    def __init__(self, scene, width=1280, height=720, close_after=None, quiet=False):
        spec = scene.output.frames[0] if scene.output is not None and scene.output.frames else \
            description.FrameSpec(name="gui", every=0.0)
        width, height = min(max(width, 1280), MAX_SIZE[0]), min(max(height, 720), MAX_SIZE[1])
        self.scene_name = scene.name
        view = frames.resolve_view(spec, scene)
        if view.section_normal is None:  # for the s key: a cut through look_at facing the camera
            direction = view.look_at - view.camera
            flat = direction - np.dot(direction, view.up) * view.up
            view.section_normal = frames._unit(flat if np.linalg.norm(flat) > 1e-9 * np.linalg.norm(
                direction) else direction)
            view.section_point = view.look_at
        self.camera = OrbitCamera(view)
        self.controls = Controls(spec.field, True, spec.range, spec.field,
                                 grey_failed=spec.failed == "grey")
        self.controls.section = spec.section is not None
        self.window = render.open_window(width, height, f"taichi_sph: {scene.name}", visible=True)
        self.close_after, self.quiet = close_after, quiet
        self.steps = 0
        self.sim = None
        self.renderer = None
        self.last_draw, self.draw_seconds = -1e30, 0.0
        self.mouse = None  # (button, x, y) of a drag in progress
        self.closed = False

    # the runner's hook: after every step
    def on_step(self, sim, stop):
        self.sim = sim
        self.steps += 1
        if self.close_after is not None and self.steps >= self.close_after:
            self.draw(sim)
            self.closed = True
        now = clock.perf_counter()
        if not self.closed and now - self.last_draw >= max(1.0 / 30.0, self.draw_seconds):
            self.draw(sim)
        self.controls.step_requested = False
        if self.controls.paused and not self.closed and not stop.reason:
            if not self.quiet:
                print(f"\npaused at step {sim.step_count}, t = {sim.time:.4e} s", file=sys.stderr,
                      flush=True)
            while (self.controls.paused and not self.controls.step_requested and not self.closed
                   and not stop.reason):
                self.draw(sim)
                clock.sleep(0.03)
            if not self.controls.paused and not self.quiet:
                print("resumed", file=sys.stderr, flush=True)
        if self.closed:
            stop.request(CLOSED)

    def linger(self):
        """After the run: keep showing the final state until the window is closed."""
        if self.sim is None or self.closed or self.close_after is not None:
            return
        if not self.quiet:
            print("the run has ended; close the window to exit", file=sys.stderr)
        while not self.closed:
            self.draw(self.sim, ended=True)
            clock.sleep(0.03)

    # drawing and input
    def draw(self, sim, ended=False):
        started = clock.perf_counter()
        if self.renderer is None or self.renderer.sim is not sim:
            self.renderer = frames.ParticleRenderer(sim)
        c = self.controls
        if c.reset_camera:
            self.camera.reset()
            c.reset_camera = False
        if c.zoom_steps:
            self.camera.zoom(0.85 ** c.zoom_steps)
            c.zoom_steps = 0
        drawn = self.renderer.prepare(c.field, self.camera.view(), c.value_range(), c.section,
                                      c.mirror, grey_failed=c.grey_failed)
        render.compose(self.window, drawn.camera, (0.0, 0.0, 0.0), drawn.up, drawn.fov_degrees,
                       drawn.add, frames.LIGHTS)
        self._panel(sim, drawn, ended)
        self.window.show()
        self._input()
        if not self.window.running or c.close:
            self.closed = True
        self.last_draw = clock.perf_counter()
        self.draw_seconds = self.last_draw - started

    def _panel(self, sim, drawn, ended):
        c = self.controls
        gui = self.window.get_gui()
        unit, divisor = frames.display_unit(c.field, drawn.low, drawn.high)
        with gui.sub_window("taichi_sph", 0.01, 0.01, 0.3, 0.55) as w:
            w.text(f"{self.scene_name}: t = {sim.time * 1e6:.3f} us, step {sim.step_count}"
                   + ("  (ended)" if ended else ""))
            w.text(f"{c.field}" + (f" [{unit}]" if unit else ""))
            w.text(f"range {frames._number(drawn.low / divisor)} .. "
                   f"{frames._number(drawn.high / divisor)} "
                   + ("(automatic)" if drawn.automatic else "(fixed)"))
            w.text(f"{drawn.count} particles" + ("; grey: failed" if c.grey_failed else ""))
            if w.button("previous field (b)"):
                c.key("b")
            if w.button("next field (f)"):
                c.key("f")
            c.paused = w.checkbox("paused (space)", c.paused)
            if w.button("one step (n)"):
                c.key("n")
            c.section = w.checkbox("section (s)", c.section)
            c.automatic = not w.checkbox("fixed range (a)", not c.automatic)
            c.mirror = w.checkbox("mirror symmetry planes (m)", c.mirror)
            c.grey_failed = w.checkbox("failed particles grey (g)", c.grey_failed)
            w.text("drag: orbit (left), zoom (right); r: reset")

    def _input(self):
        window, c = self.window, self.controls
        for event in window.get_events(ti.ui.PRESS):
            if event.key not in (ti.ui.LMB, ti.ui.RMB, ti.ui.MMB):
                c.key(event.key)
        x, y = window.get_cursor_pos()
        button = ti.ui.LMB if window.is_pressed(ti.ui.LMB) else (
            ti.ui.RMB if window.is_pressed(ti.ui.RMB) else None)
        if button is None:
            self.mouse = None
            return
        if self.mouse is None or self.mouse[0] != button:
            in_panel = x < 0.31 and y > 0.44  # the panel's corner (cursor y is 0 at the bottom)
            self.mouse = (button, x, y, in_panel)
            return
        _, x0, y0, in_panel = self.mouse
        self.mouse = (button, x, y, in_panel)
        if in_panel:
            return
        if button == ti.ui.LMB:
            self.camera.orbit(x - x0, y0 - y)
        else:
            self.camera.zoom(math.exp(2.0 * (y0 - y)))


def run(scene, out_dir, arch="cpu", precision=None, quiet=False, max_steps=None,
        checkpoint_wall=defaults.RUNTIME["checkpoint_wall"]) -> int:
    """runner.run with the live window (the caller checked `display_problem()` first)."""
    from taichi_sph.solver import runtime
    close_after = os.environ.get(CLOSE_AFTER_ENV)
    # the window belongs to the Taichi program the run uses: initialise it as the run will
    runtime.init(arch, precision or scene.solver.precision)
    spec = scene.output.frames[0] if scene.output is not None and scene.output.frames else None
    live = LiveWindow(scene, spec.width if spec else 1280, spec.height if spec else 720,
                      int(close_after) if close_after else None, quiet)
    code = runner.run(scene, out_dir, arch=arch, precision=precision, quiet=quiet,
                      max_steps=max_steps, on_step=live.on_step, checkpoint_wall=checkpoint_wall)
    live.linger()
    if code == runner.EXIT_INTERRUPTED and live.closed:
        return 0  # the user closed the window: a requested stop, outputs written
    return code
