"""A screenshot of a QA recording in the rerun viewer, taken headless (no display, no window).

The viewer runs with ``--headless`` (an offscreen harness; it still needs a Vulkan driver, which
Mesa's software rasterizer lavapipe provides: ``apt-get install mesa-vulkan-drivers``) and is driven
through rerun's viewer-control API: open the file, wait until it has loaded, save a screenshot,
quit. The screenshot shows what ``rerun FILE`` shows first: the first item (the worst) in the
recording's blueprint.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import cv2
import rerun as rr

from egomine.errors import EgomineError


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_executable() -> Path:
    """The viewer that ships with rerun-sdk (the ``rerun_cli`` package)."""
    import rerun_cli

    exe = Path(rerun_cli.__file__).with_name("rerun")
    if not exe.exists():
        raise EgomineError(f"the rerun viewer is not installed at {exe}; reinstall rerun-sdk")
    return exe


def screenshot(rrd: Path, png: Path, *, size: tuple[int, int] = (1600, 1000), settle_s: float = 5.0,
               timeout_s: float = 60.0) -> Path:
    """Open ``rrd`` in a headless viewer of ``size`` (logical points) and save what it shows to ``png``."""
    rrd, png = Path(rrd).resolve(), Path(png).resolve()
    if not rrd.is_file():
        raise EgomineError(f"{rrd}: no such recording")
    png.parent.mkdir(parents=True, exist_ok=True)
    try:
        viewer = rr.Viewer.spawn(headless=True, port=_free_port(), executable_path=str(viewer_executable()),
                                 extra_args=["--window-size", f"{size[0]}x{size[1]}"], hide_welcome_screen=True)
    except Exception as e:
        raise EgomineError(f"cannot start a headless rerun viewer ({e}); it needs a Vulkan driver, "
                           "e.g. `apt-get install mesa-vulkan-drivers`") from e
    try:
        viewer.open(str(rrd))
        deadline = time.monotonic() + timeout_s
        while (viewer.get_state().loading or not viewer.get_state().views) and time.monotonic() < deadline:
            time.sleep(0.5)
        time.sleep(settle_s)  # images decoded, plots laid out, the start-up notification gone
        viewer.save_screenshot(str(png))
    finally:
        viewer.quit()
    img = cv2.imread(str(png), cv2.IMREAD_COLOR)  # the viewer's PNG, recompressed (lossless, about 2/3 the size)
    if img is None or not cv2.imwrite(str(png), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise EgomineError(f"{png}: the viewer wrote no readable screenshot")
    return png
