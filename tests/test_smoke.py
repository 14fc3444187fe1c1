import numpy as np

import masi_fast


def test_head_on_pair():
    tracks = np.array([[[0.0, 0.0], [5.0, 0.0]], [[1.0, 0.0], [4.5, 0.0]]])
    sym = masi_fast.encode_qtc(tracks, "c2")
    assert sym.shape == (2, 2, 2, 6)
    assert sym[1, 0, 1].tolist() == [-1, -1, 0, 0, 1, 0]
    assert (sym[0] == masi_fast.IMPOSSIBLE).all()
