"""The shared platform's odometry, today's name of the one-base case of each robot's localisation: the piece is
:class:`sim.pieces.localisation.LocalisationPiece` (built from ``[imperfections.odometry]`` as from
``[imperfections.localisation]``); this module keeps the old import path working."""

from sim.pieces.localisation import LocalisationPiece as OdometryPiece

__all__ = ["OdometryPiece"]
