"""Loaders: JRDB, ETH/UCY, TrajNet++ ndjson and plain CSV files to :class:`~masi_fast.Scene`.

Every loader returns tracks in one fixed world frame (metres) and checks its input: a bad value
raises ValueError naming the file, the line or frame and the field. What a loader deliberately
leaves out (e.g. labels of frames without odometry) is counted in ``scene.meta`` under
``skipped_*`` keys and reported with a warning; nothing is dropped unannounced.
"""

from __future__ import annotations

from .csvfile import load_csv
from .ethucy import load_ethucy
from .jrdb import load_jrdb
from .trajnet import load_trajnet

__all__ = ["load_csv", "load_ethucy", "load_jrdb", "load_trajnet"]
