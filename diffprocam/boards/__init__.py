"""Calibration boards: what a board is (chessboard or ChArUco), its object points, and finding its
corners in a camera image (OpenCV's detectors, sub-pixel refinement, and the orientation the board frame
assumes). Every calibration pipeline uses this one module."""

from ._board import Board as Board
from ._board import BoardSpecError as BoardSpecError
from ._board import parse_board_size as parse_board_size
from ._chessboard import chessboard_object_points as chessboard_object_points
from ._chessboard import detect_chessboard as detect_chessboard
from ._chessboard import orient_chessboard as orient_chessboard
