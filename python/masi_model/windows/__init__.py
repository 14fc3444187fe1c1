"""The windows a model reads, below both the batch pipeline and the online stream: the
``ClusterDataset`` over a scene's radial clusters, its concatenation over scenes, the
train/val/test rows, the one rule that builds them, and synthetic clusters for tests."""

from __future__ import annotations
