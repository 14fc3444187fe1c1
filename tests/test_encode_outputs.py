"""``masi encode`` never harms what the user has: not the scene itself, not a file's mode or a
symbolic link it replaces, never a new table beside old chains; errors name the target."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from masi_fast.atomic import atomic_write
from masi_model.cli import main

SCENE = Path(__file__).parent / "data" / "ethucy" / "biwi_eth_excerpt.txt"


def _scene_copy(tmp_path: Path, suffix: str = ".txt") -> Path:
    p = tmp_path / f"scene{suffix}"
    p.write_bytes(SCENE.read_bytes())
    return p


def test_the_scene_file_is_never_the_output(tmp_path, capsys):
    scene = tmp_path / "s.csv"  # a CSV scene: frame,agent_id,x,y
    rows = [line.split() for line in SCENE.read_text().splitlines()]
    scene.write_text("frame,agent_id,x,y\n" + "".join(f"{','.join(r)}\n" for r in rows))
    before = scene.read_bytes()
    assert main(["encode", str(scene), str(scene)]) == 1
    assert "is the scene file itself" in capsys.readouterr().err
    assert scene.read_bytes() == before


def test_overwriting_keeps_the_mode_and_the_link(tmp_path):
    scene = _scene_copy(tmp_path)
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    os.chmod(real, 0o600)
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    assert main(["encode", str(scene), str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text().startswith("frame,time_s,k,l,")
    assert stat.S_IMODE(real.stat().st_mode) == 0o600


def test_table_and_chains_are_written_together(tmp_path, monkeypatch):
    import masi_fast

    scene = _scene_copy(tmp_path)
    out = tmp_path / "q.csv"
    assert main(["encode", str(scene), str(out), "--chains"]) == 0
    table, chains = out.read_text(), (tmp_path / "q.chains.csv").read_text()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(masi_fast.chains, "chains_text", interrupted)
    assert main(["encode", str(scene), str(out), "--variant", "c2", "--chains"]) == 130
    # neither file changed, no temporary left behind
    assert out.read_text() == table and (tmp_path / "q.chains.csv").read_text() == chains
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "q.chains.csv",
        "q.csv",
        "scene.txt",
    ]


def test_an_unwritable_target_is_named_not_its_temporary(tmp_path, capsys):
    scene = _scene_copy(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    target = blocker / "q.csv"  # its folder is a file
    assert main(["encode", str(scene), str(target)]) == 1
    err = capsys.readouterr().err
    assert f"cannot write {target}" in err and ".tmp" not in err
    with pytest.raises(OSError, match=f"cannot write {target}"):
        atomic_write(target, lambda f: f.write("x"))


def test_an_oversized_chain_request_is_a_memory_error_not_an_abort():
    """3 x 2^40 pairs (a broadcast view: no memory of its own) under a 6 GiB address-space
    limit: the kernel's allocation fails as MemoryError instead of killing the interpreter."""
    import subprocess
    import sys

    code = (
        "import resource, numpy as np\n"
        "resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))\n"
        "import masi_fast\n"
        "try:\n"
        "    masi_fast.qtc_chains(np.broadcast_to(np.uint16(1), (3, 1 << 40)), 'c1')\n"
        "except MemoryError as exc:\n"
        "    print('MemoryError', exc)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-500:]
    assert "MemoryError chain lengths: cannot allocate" in done.stdout


def test_the_csv_quotes_ids_with_commas_and_quotes(tmp_path):
    import csv

    import numpy as np

    import masi_fast

    tracks = np.zeros((3, 2, 2))
    tracks[:, 1, 0] = [1.0, 1.5, 2.0]
    scene = masi_fast.Scene(tracks, ["Smith, J", 'ped "2"'], ["person"] * 2, 2.5)
    scene.save(tmp_path / "s.npz")
    assert main(["encode", str(tmp_path / "s.npz"), str(tmp_path / "out.csv")]) == 0
    rows = list(csv.reader((tmp_path / "out.csv").open()))
    assert all(len(r) == len(rows[0]) == 8 for r in rows)  # an id split the row before
    assert {r[2] for r in rows[1:]} | {r[3] for r in rows[1:]} == {"Smith, J", 'ped "2"'}


def test_scene_save_and_named_temporaries_keep_what_atomic_write_keeps(tmp_path):
    import numpy as np

    import masi_fast
    from masi_fast.atomic import atomic_path

    scene = masi_fast.Scene(np.zeros((2, 1, 2)), ["a"], ["person"], 2.5)
    new = scene.save(tmp_path / "new" / "folder" / "s.npz")  # folders made (it raised)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(new.stat().st_mode) == 0o666 & ~umask  # was 0600
    real = tmp_path / "real.npz"
    scene.save(real)
    os.chmod(real, 0o640)
    link = tmp_path / "link.npz"
    link.symlink_to(real)
    scene.save(link)  # through the link: it stays a link (it was replaced by a file)
    assert link.is_symlink() and stat.S_IMODE(real.stat().st_mode) == 0o640
    assert masi_fast.Scene.load(link).ids.tolist() == ["a"]
    out = tmp_path / "sub" / "movie.mp4"
    with atomic_path(out, suffix=".mp4") as tmp:  # what ffmpeg writes to, for .mp4 replays
        assert tmp.endswith(".mp4") and Path(tmp).parent == out.parent
        Path(tmp).write_bytes(b"x")
    assert out.read_bytes() == b"x" and len(list(out.parent.iterdir())) == 1
    with pytest.raises(RuntimeError), atomic_path(out, suffix=".mp4") as tmp:
        Path(tmp).write_bytes(b"half")
        raise RuntimeError("ffmpeg died")
    assert out.read_bytes() == b"x" and len(list(out.parent.iterdir())) == 1  # old one kept


def test_a_folder_in_the_way_of_the_chains_leaves_the_old_table(tmp_path, capsys):
    """The table was renamed into place before the chains' rename failed (a folder of that
    name): the user's old table was gone and the new one had no chains. Now refused first."""
    out = tmp_path / "f.npz"
    out.write_text("my own file")
    (tmp_path / "f.chains.json").mkdir()
    assert main(["encode", str(_scene_copy(tmp_path)), str(out), "--chains"]) == 1
    assert "f.chains.json" in capsys.readouterr().err
    assert out.read_text() == "my own file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.chains.json", "f.npz", "scene.txt"]


@pytest.mark.parametrize("flag,value", [("--threshold", "-1"), ("--distance-threshold", "nan")])
def test_bad_thresholds_are_named_by_their_flags(tmp_path, capsys, flag, value):
    """Refused when the command line is read, naming the flag (was the function's argument,
    threshold / distance_threshold, after the scene was loaded)."""
    with pytest.raises(SystemExit) as exc:
        main(["encode", str(_scene_copy(tmp_path)), str(tmp_path / "o.npz"), flag, value])
    assert exc.value.code == 2
    assert f"argument {flag}: must be a finite number of metres >= 0" in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize("flag", ["--no-collapse", "--no-validate"])
def test_chain_options_without_chains_are_refused(tmp_path, capsys, flag):
    """They did nothing without --chains, silently."""
    out = tmp_path / "o.npz"
    assert main(["encode", str(_scene_copy(tmp_path)), str(out), flag]) == 1
    assert "add --chains" in capsys.readouterr().err and not out.exists()


def test_distance_threshold_without_bc_is_refused_and_bc_defaults_to_qsrlibs(tmp_path, capsys):
    """--distance-threshold did nothing for another variant, silently; bc without it uses
    QSRlib's 1.22."""
    import numpy as np

    import masi_fast

    scene, out = _scene_copy(tmp_path), tmp_path / "o.npz"
    assert main(["encode", str(scene), str(out), "--distance-threshold", "3"]) == 1
    assert "--distance-threshold is for --variant bc" in capsys.readouterr().err
    assert not out.exists()
    assert main(["encode", str(scene), str(out), "--variant", "bc"]) == 0
    tracks = masi_fast.load_ethucy(scene).tracks
    with np.load(out) as saved:
        index, recorded = saved["indices"], float(saved["distance_threshold"])
    want = masi_fast.encode_qtc_indices(tracks, "bc", distance_threshold=1.22)
    far = masi_fast.encode_qtc_indices(tracks, "bc", distance_threshold=100.0)
    assert recorded == 1.22
    assert np.array_equal(index, want) and not np.array_equal(want, far)
