"""Make ``docs/viewer.png``: the viewer on the demo-size classroom in headless Chromium (Playwright).

    python docs/viewer_screenshot.py [--out docs/viewer.png] [--chromium /usr/bin/chromium]

The browser camera is moved (through viser's server API) behind and beside the array so that the capture
cameras' frustums (with their images) and froxwarp's render of that novel view (the adaptive reduction's field,
refined in rays mode) are both in the picture; the panel shows the paper rule's classes and the rays kept.
Run from the repository root with froxwarp importable (``pip install -e ".[test]"`` or ``PYTHONPATH=.``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

wp.config.log_level = 30


def main(argv=None) -> None:
    from playwright.sync_api import sync_playwright

    from froxwarp.scenes import render_classroom
    from froxwarp.viewer import ViewerOptions, view

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="docs/viewer.png")
    p.add_argument("--chromium", default="/usr/bin/chromium")
    args = p.parse_args(argv)
    lf = render_classroom(rows=4, cols=4, width=320, height=200, progress=False).lightfield
    viewer = view(lf, port=0, device="cpu", field="adaptive", options=ViewerOptions(settle_seconds=0.3))
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=args.chromium,
                                         args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-gl=swiftshader"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(viewer.url)
            viewer.frame(refined=True, timeout=120)
            time.sleep(2.0)  # the browser applies the initial camera in steps
            client = viewer.server.get_clients()[viewer.clients()[0]]
            eye = np.array([0.16, -0.10, -0.42])
            client.camera.position = eye
            client.camera.look_at = np.array([0.0, 0.0, 2.5])
            client.camera.up_direction = (0.0, -1.0, 0.0)
            frame = viewer.frame(refined=True, after=viewer.frame().sequence, timeout=120)
            while not np.allclose(frame.camera.position, eye, atol=1e-6):
                frame = viewer.frame(refined=True, after=frame.sequence, timeout=120)
            for close in page.locator("button.mantine-Notification-closeButton").all():
                close.click()
            page.wait_for_timeout(2500)
            page.screenshot(path=args.out)
            browser.close()
        print(f"wrote {args.out}: {frame.image.shape[1]}x{frame.image.shape[0]} {frame.mode} view, "
              f"{frame.seconds * 1e3:.0f} ms; {viewer.stats()}")
    finally:
        viewer.stop()


if __name__ == "__main__":
    main()
