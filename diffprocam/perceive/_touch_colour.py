"""The paper's colour route to touch: background subtraction and a skin-colour filter per section.

For cameras without depth, the paper (Claassen et al. 2014, §2.5, Fig. 3) restricts the camera image to
the projection area, divides it into the interface's sections, and detects a selection with Zivkovic's
adaptive Gaussian-mixture background subtraction (MOG2, ``cv2.createBackgroundSubtractorMOG2``); "an
additional color filter" restricts the input devices (here: skin, an HSV range) and reduces noise. A
section is pressed when the foreground skin pixels cover more than ``cover`` of it for ``onset_frames``
frames in a row. It sees where a hand *is in the image*, not whether it touches: a hand hovering or
passing over a section presses it, more so the more obliquely the camera sees the surface (the
paper's Fig. 6) — the depth detector (:class:`~diffprocam.perceive.TouchDetector`) does not.
"""

import cv2
import numpy as np


class ColourTouchDetector:
    """MOG2 + colour filter section detector.

    **Arguments:** ``outlines``: ``{section name: (4, 2) image corners}``
    (:meth:`UiLayout.outlines_image`); ``shape``: ``(H, W)`` of the colour images; ``cover``: the
    section's share that must be foreground skin; ``onset_frames``; ``learn_frames``: frames that only
    train the background; ``skin_hsv``: ``((h, s, v) low, (h, s, v) high)`` in OpenCV's 8-bit HSV;
    ``learning_rate``: MOG2's rate once learnt (small, so that a resting hand is not learnt away).
    """

    def __init__(self, outlines: dict, shape, cover: float = 0.05, onset_frames: int = 2, learn_frames: int = 30,
                 skin_hsv=((0, 60, 60), (25, 200, 255)), learning_rate: float = 0.002):  # fmt: skip
        self.cover, self.onset_frames, self.learn_frames = cover, onset_frames, learn_frames
        self.skin_low, self.skin_high = (np.array(v, np.uint8) for v in skin_hsv)
        self.learning_rate = learning_rate
        self.masks = {}
        for name, corners in outlines.items():
            mask = np.zeros(shape, np.uint8)
            cv2.fillConvexPoly(mask, np.round(np.asarray(corners)).astype(np.int32), 1)
            self.masks[name] = mask.astype(bool)
        self._mog = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=False)
        self._frames = 0
        self._above: dict[str, int] = dict.fromkeys(self.masks, 0)

    def update(self, colour: np.ndarray) -> set[str]:
        """One RGB uint8 frame → the names of the pressed sections."""
        self._frames += 1
        learning = self._frames <= self.learn_frames
        foreground = self._mog.apply(colour, learningRate=-1 if learning else self.learning_rate) > 0
        if learning:
            return set()
        skin = cv2.inRange(cv2.cvtColor(colour, cv2.COLOR_RGB2HSV), self.skin_low, self.skin_high) > 0
        hand = foreground & skin
        pressed = set()
        for name, mask in self.masks.items():
            share = np.count_nonzero(hand & mask) / max(np.count_nonzero(mask), 1)
            self._above[name] = self._above[name] + 1 if share >= self.cover else 0
            if self._above[name] >= self.onset_frames:
                pressed.add(name)
        return pressed
