"""The 3D view's hair: shading on and off, its frame time, the turntable."""

import os
import time
from dataclasses import dataclass

import numpy as np
import pytest

from guitools import needs_display, report, wait_until
from hairstudio.core.strands import Strands
from hairstudio.gui import layers
from hairstudio.io.strand_formats import read_data
from hairstudio.resources import sample_dir

pytestmark = needs_display
#: Frames rendered while the camera turns.
FRAMES = 12


@dataclass
class Coloured:
    """A result like the ``color`` stage's: strands and their vertex colours."""

    strands: Strands
    colors: np.ndarray


def sample_hair(count: int, seed: int = 0) -> Coloured:
    """``count`` strands of the sample's true hair (6,000 strands; more are copies of them
    moved by up to 3 mm), coloured like the sample's hair with a darker crown."""
    truth = read_data(sample_dir() / "truth.data")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(truth), count, replace=count > len(truth))
    strands = truth.subset(chosen)
    moved = rng.uniform(-0.003, 0.003, (count, 3)).astype(np.float32)
    if count > len(truth):
        strands = Strands(strands.points + np.repeat(moved, strands.counts, axis=0), strands.offsets)
    height = strands.points[:, 1]
    lift = ((height - height.min()) / max(np.ptp(height), 1e-6))[:, None]
    colors = np.clip((92, 58, 34) * (1.1 - 0.3 * lift), 0, 255).astype(np.uint8)
    return Coloured(strands, colors)


def show(viewport, result) -> None:
    viewport._draw(layers.layers_for("color", result, viewport.context()))
    viewport.plotter.reset_camera(render=False)


def save_shot(viewport, name: str) -> None:
    """Keep a picture of the 3D view in $HAIRSTUDIO_GUI_SHOTS (a folder), if set."""
    folder = os.environ.get("HAIRSTUDIO_GUI_SHOTS")
    if folder:
        from hairstudio.io.images import write_png

        write_png(os.path.join(folder, name), viewport.screenshot())


def timed_frames(viewport, frames: int, turn: float) -> tuple[list, list]:
    """Seconds of wall and CPU time of each of ``frames`` frames, turning ``turn`` degrees."""
    camera = viewport.plotter.renderer.GetActiveCamera()
    wall, cpu = [], []
    for _ in range(frames):
        camera.Azimuth(turn)
        start, start_cpu = time.perf_counter(), time.process_time()
        viewport.plotter.render()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return wall, cpu


def frame_times(viewport, frames: int = FRAMES) -> dict:
    """Milliseconds per frame (median wall, worst wall, median CPU of this process, which
    holds llvmpipe's threads) while the camera turns by 360 / frames degrees as a mouse
    drag turns it (the render window's desired update rate raised), and of a still frame
    after."""
    window = viewport.plotter.render_window
    viewport.plotter.render()  # shaders compiled, buffers uploaded
    window.SetDesiredUpdateRate(15.0)  # what VTK's interactor sets while a drag lasts
    try:
        viewport.plotter.render()
        wall, cpu = timed_frames(viewport, frames, 360 / frames)
    finally:
        window.SetDesiredUpdateRate(0.0001)
    viewport.plotter.render()
    still_wall, still_cpu = timed_frames(viewport, 3, 0.0)
    ms = lambda values, f=np.median: round(1000 * float(f(values)), 1)  # noqa: E731
    return {"wall_ms": ms(wall), "wall_max_ms": ms(wall, np.max), "cpu_ms": ms(cpu),
            "still_wall_ms": ms(still_wall), "still_cpu_ms": ms(still_cpu)}


@pytest.mark.parametrize("count", [3000, 30000])
def test_frame_time_of_shaded_hair(window, count):
    """Frames while the camera turns and still: flat, hair-shaded (FXAA on the still
    frames), and hair-shaded with FXAA on every frame."""
    viewport = window.viewport
    hair = sample_hair(count)
    numbers = {}
    for mode in ("flat", "hair_fxaa", "hair"):
        viewport.set_hair_shading(mode != "flat")
        started = time.perf_counter()
        show(viewport, hair)
        numbers[f"{mode}_draw_s"] = round(time.perf_counter() - started, 2)
        if mode == "hair_fxaa":  # FXAA on moving frames too (the view smooths still ones)
            viewport.camera_moving_fxaa = True
        times = frame_times(viewport)
        viewport.camera_moving_fxaa = False
        save_shot(viewport, f"hair-{count}-{mode}.png")
        numbers.update({f"{mode}_{k}": v for k, v in times.items()})
    drawn = viewport._drawn
    numbers.update(strands=count, drawn_strands=[d.n_lines for d in drawn],
                   drawn_points=[d.n_points for d in drawn],
                   load=round(os.getloadavg()[0], 2), size=list(viewport.plotter.window_size))
    report(f"hair_frame_time_{count}", **numbers)
    # Goal: 100 ms a frame at 3,000 strands on an idle machine; a shared one is slower.
    assert numbers["hair_wall_ms"] < 1000
    if count > layers.MAX_STRANDS:  # all the strands when still, a subset while moving
        assert drawn[0].n_lines == layers.MAX_STRANDS and drawn[1].n_lines == count


def test_the_toggle_switches_to_flat_shades_and_is_remembered(window):
    viewport = window.viewport
    hair = sample_hair(300)
    window.hair_shading_action.setChecked(True)
    show(viewport, hair)
    assert viewport._hair_actors and "hair_tangent" in viewport._drawn[0].point_data
    shaded = viewport.screenshot()
    window.hair_shading_action.trigger()  # off
    assert not viewport.hair_shading and window.state.hair_shading() is False
    show(viewport, hair)
    assert not viewport._hair_actors and "hair_tangent" not in viewport._drawn[0].point_data
    flat = viewport.screenshot()
    assert np.abs(shaded.astype(int) - flat.astype(int)).sum(axis=2).mean() > 1
    window.hair_shading_action.trigger()  # on again, and so for the next window
    assert viewport.hair_shading and window.state.hair_shading() is True


def test_the_turntable_turns_once_around_the_head_and_stops(window):
    viewport = window.viewport
    show(viewport, sample_hair(300))
    path = viewport.turntable_path()
    window.turntable_action.trigger()
    assert viewport.turntable_running
    assert wait_until(lambda: not viewport.turntable_running, 30)
    assert viewport.turntable_steps_shown == len(path) == 36
    assert not window.turntable_action.isChecked()
    # The view looks along the last camera of `hairstudio render --turntable`'s path.
    camera = viewport.plotter.camera
    looking = np.subtract(camera.focal_point, camera.position)
    assert np.allclose(looking / np.linalg.norm(looking), path[-1].direction, atol=1e-6)
    # Stoppable half way.
    window.turntable_action.trigger()
    assert wait_until(lambda: viewport.turntable_steps_shown >= 3, 10)
    window.turntable_action.trigger()
    assert not viewport.turntable_running and viewport.turntable_steps_shown < 36
