"""Scene replays: a recorded scene fed frame by frame to the online predictors, drawn over time.

Every picture shows the agents and key objects, short trails, the radial cluster (radius R) of
one ego, its members numbered with their true and predicted QTC_C1 relation a little ahead
(``lookahead_s``, coloured by their conceptual distance: green equal, orange close, red far),
the predicted paths of F^ts and constant velocity beside the true future path, and the
predictor's summary. The predictions are those of :class:`masi_model.stream.Predictor`, so
the replay shows what a robot running the model would have seen.

Formats, chosen by the output's suffix: ``.gif`` (matplotlib + Pillow, always there), ``.mp4``
(matplotlib's ffmpeg writer: needs ``ffmpeg`` on the PATH) and ``.html`` (a self-contained
player, one file with the data and a canvas drawing of each frame, a time slider and play
button; no server, no download).
"""

from __future__ import annotations

from .. import require_torch

require_torch()

from .animation import FORMATS, replay, write_replay  # noqa: E402
from .animation import PICTURES_PER_S as PICTURES_PER_S  # noqa: E402
from .records import Link, Picture, Replay  # noqa: E402
from .style import DPI as DPI  # noqa: E402
from .style import TRAIL_S as TRAIL_S  # noqa: E402

__all__ = ["FORMATS", "Link", "Picture", "Replay", "replay", "write_replay"]
