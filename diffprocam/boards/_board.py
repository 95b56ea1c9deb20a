"""A calibration board as a value: its kind, size and square, parsed from the short text users type
(``9x6``, ``charuco:5x7``), and its detector."""

import dataclasses
import re

import cv2
import numpy as np

from ._chessboard import chessboard_object_points, detect_chessboard

_CHESSBOARD = re.compile(r"^\s*(\d{1,3})\s*[xX]\s*(\d{1,3})\s*$")
_CHARUCO = re.compile(r"^\s*charuco\s*:\s*(\d{1,3})\s*[xX]\s*(\d{1,3})\s*$", re.IGNORECASE)
_MIN_CHARUCO_CORNERS = 6
# The largest square side taken as metres: a bigger one is millimetres typed for metres (25 for 0.025).
MAX_SQUARE_M = 0.5


class BoardSpecError(ValueError):
    """A board description that does not describe a usable board (the message says which part)."""


@dataclasses.dataclass(frozen=True)
class Board:
    """A planar calibration target.

    **Fields:**
    - ``kind``: ``"chessboard"`` (``cols × rows`` *inner corners*, OpenCV's count: 9x6 for its sample
      board) or ``"charuco"`` (``cols × rows`` *squares*).
    - ``square_m``: the side of a square in metres, at most ``MAX_SQUARE_M`` (0.5 m: a larger number is
      taken for millimetres, a slip of units that would scale every pose and no residual would show).
    - ``marker_m``, ``dictionary``: a ChArUco board's marker side (metres, smaller than the square) and
      ArUco dictionary name (``DICT_5X5_100``).
    """

    kind: str
    cols: int
    rows: int
    square_m: float
    marker_m: float | None = None
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self):
        if self.kind not in ("chessboard", "charuco"):
            raise BoardSpecError(f"board kind: expected 'chessboard' or 'charuco', got {self.kind!r}")
        if min(self.cols, self.rows) < 2:
            raise BoardSpecError(f"board {self.cols}x{self.rows}: need at least 2 in each direction")
        if not self.square_m > 0:
            raise BoardSpecError(f"square: must be positive (metres), got {self.square_m}")
        if self.square_m > MAX_SQUARE_M:
            raise BoardSpecError(
                f"square is in metres: {self.square_m:g} m; did you mean {self.square_m / 1000:g}? "
                f"(squares over {MAX_SQUARE_M:g} m are refused)"
            )
        if self.kind == "charuco":
            if self.marker_m is None or not 0 < self.marker_m < self.square_m:
                raise BoardSpecError(
                    "a ChArUco board needs the marker side in metres (--marker), smaller than the square"
                )
            if not hasattr(cv2.aruco, self.dictionary.upper()):
                raise BoardSpecError(
                    f"dictionary: unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_5X5_100)"
                )

    @classmethod
    def parse(
        cls, text: str, square_m: float, marker_m: float | None = None, dictionary: str = "DICT_5X5_100"
    ):
        """``"9x6"`` → a chessboard of 9 × 6 inner corners; ``"charuco:5x7"`` → a ChArUco board of 5 × 7
        squares (:func:`parse_board_size`)."""
        kind, cols, rows = parse_board_size(text)
        return cls(kind, cols, rows, float(square_m), marker_m, dictionary)

    @property
    def inner_corners(self) -> tuple[int, int]:
        """Inner corners ``(nx, ny)`` per row and column."""
        if self.kind == "chessboard":
            return (self.cols, self.rows)
        return (self.cols - 1, self.rows - 1)

    def object_points(self) -> np.ndarray:
        """All inner corners ``(n, 3)`` in the board frame, metres (``Z = 0``)."""
        if self.kind == "chessboard":
            return np.asarray(chessboard_object_points(self.inner_corners, self.square_m), np.float64)
        return np.asarray(self._charuco().getChessboardCorners(), np.float64).reshape(-1, 3)

    def to_json(self) -> dict:
        """The board as the calibration file records it."""
        return {"kind": self.kind, "size": [self.cols, self.rows], "square_m": self.square_m}

    def _charuco(self):
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary.upper()))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, self.marker_m, dictionary)

    def detect(self, grey: np.ndarray, *, window: int | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """The corners found in ``grey``: ``(image_points (k, 2), object_points (k, 3))``, or ``None``.

        A chessboard must be seen whole (:func:`detect_chessboard`, whose sub-pixel ``window`` this
        passes on); a ChArUco board may be partly hidden and needs at least 6 corners identified by their
        markers.
        """
        if self.kind == "chessboard":
            corners = detect_chessboard(grey, self.inner_corners, window=window)
            return None if corners is None else (corners, self.object_points())
        corners, ids, _, _ = cv2.aruco.CharucoDetector(self._charuco()).detectBoard(grey)
        if ids is None or len(ids) < _MIN_CHARUCO_CORNERS:
            return None
        return np.asarray(corners, np.float64).reshape(-1, 2), self.object_points()[np.asarray(ids).ravel()]


def parse_board_size(text: str) -> tuple[str, int, int]:
    """``"9x6"`` → ``("chessboard", 9, 6)`` (inner corners); ``"charuco:5x7"`` → ``("charuco", 5, 7)``
    (squares). Raises :class:`BoardSpecError` for anything else or fewer than 2 in a direction."""
    for kind, pattern in (("chessboard", _CHESSBOARD), ("charuco", _CHARUCO)):
        match = pattern.match(text)
        if match:
            cols, rows = int(match.group(1)), int(match.group(2))
            if min(cols, rows) < 2:
                raise BoardSpecError(f"board {text!r}: need at least 2 in each direction")
            return kind, cols, rows
    raise BoardSpecError(
        f"expected COLSxROWS inner corners (e.g. 9x6) or charuco:XxY squares (e.g. charuco:5x7), got {text!r}"
    )
