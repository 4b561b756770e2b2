"""Three-panel figures like the paper's Fig. 4: original, colour-segmented and thresholded,
vertical lines detected (stalk pixels red, the stand region outlined green)."""

from __future__ import annotations

import cv2
import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision.observe import CropObservation, observe
from wheatnav.vision.profile import Profile


def three_panel(image_bgr: np.ndarray, camera: CameraModel, profile: Profile | None = None,
                ) -> tuple[np.ndarray, CropObservation]:
    """Run the pipeline and draw its figure.

    Returns
    -------
    figure : ndarray, (rows + 28, 3 * cols + 8, 3) uint8 BGR
    observation : CropObservation
    """
    got: dict[str, np.ndarray] = {}
    obs = observe(image_bgr, camera, profile, debug=lambda n, im: got.__setitem__(n, im))
    rows, cols = image_bgr.shape[:2]

    def up(m):
        return cv2.resize(m, (cols, rows), interpolation=cv2.INTER_NEAREST)

    colour = up(got["colour_mask"])
    p2 = image_bgr.copy()
    p2[colour == 0] = (p2[colour == 0] * 0.15).astype(np.uint8)
    p3 = (image_bgr * 0.35).astype(np.uint8)
    stalks = up(got["stalks"])
    p3[stalks > 0] = (40, 40, 255)
    contours, _ = cv2.findContours(obs.mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(p3, contours, -1, (60, 255, 60), max(1, cols // 320))
    if obs.centroid_x is not None:
        cx = int(round((obs.centroid_x + 1) * (cols - 1) / 2))
        cv2.line(p3, (cx, 0), (cx, rows - 1), (255, 200, 0), 1)
    cv2.line(p3, ((cols - 1) // 2, 0), ((cols - 1) // 2, rows - 1), (200, 200, 200), 1)
    gap = 4
    fig = np.full((rows + 28, 3 * cols + 2 * gap, 3), 255, np.uint8)
    titles = ("(a) original", "(b) colour segmented + thresholded", "(c) vertical lines, stand region")
    for k, (panel, title) in enumerate(zip((image_bgr, p2, p3), titles, strict=True)):
        x0 = k * (cols + gap)
        fig[28:, x0 : x0 + cols] = panel
        cv2.putText(fig, title, (x0 + 4, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return fig, obs
