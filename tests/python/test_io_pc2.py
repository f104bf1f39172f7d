"""PC2 point caches: header layout, round trip, streamed writer interrupted midway."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from redress.errors import MeshFormatError, MeshMismatchError
from redress.io import Pc2Writer, read_pc2, read_pc2_header, write_pc2


def test_header_layout_and_round_trip(tmp_path: Path) -> None:
    frames = np.random.default_rng(0).normal(size=(5, 7, 3))
    p = tmp_path / "a.pc2"
    write_pc2(p, frames, start=3.0, sample_rate=0.5)
    raw = p.read_bytes()
    assert raw[:12] == b"POINTCACHE2\0"
    assert struct.unpack("<iiffi", raw[12:32]) == (1, 7, 3.0, 0.5, 5)
    assert len(raw) == 32 + 5 * 7 * 12
    back = read_pc2(p)
    assert back.dtype == np.float32 and back.shape == (5, 7, 3)
    np.testing.assert_array_equal(back, frames.astype(np.float32))
    np.testing.assert_array_equal(read_pc2(p, mmap=True), back)
    assert read_pc2_header(p).num_samples == 5


def test_bad_files(tmp_path: Path) -> None:
    p = tmp_path / "b.pc2"
    with pytest.raises(MeshFormatError, match="not found"):
        read_pc2(p)
    p.write_bytes(b"NOTACACHE\0\0\0" + bytes(20))
    with pytest.raises(MeshFormatError, match="not a PC2"):
        read_pc2(p)
    write_pc2(p, np.zeros((2, 3, 3)))
    p.write_bytes(p.read_bytes()[:-4])  # truncated
    with pytest.raises(MeshFormatError, match="file has"):
        read_pc2(p)
    with pytest.raises(MeshMismatchError):
        write_pc2(tmp_path / "c.pc2", np.zeros((2, 3, 2)))
    assert not (tmp_path / "c.pc2").exists()


def test_writer_interrupted_keeps_frames_done(tmp_path: Path) -> None:
    frames = np.random.default_rng(1).normal(size=(10, 4, 3))
    p = tmp_path / "run.pc2"
    with pytest.raises(KeyboardInterrupt), Pc2Writer(p, 4, start=1.0) as w:
        for i, fr in enumerate(frames):
            if i == 6:
                raise KeyboardInterrupt
            w.append(fr)
            assert not p.exists()  # nothing visible until closed
    h = read_pc2_header(p)
    assert (h.num_points, h.num_samples, h.start) == (4, 6, 1.0)
    np.testing.assert_array_equal(read_pc2(p), frames[:6].astype(np.float32))
    assert [q.name for q in tmp_path.iterdir()] == ["run.pc2"]
    # a wrong frame shape raises and, with nothing appended, writes nothing
    q = tmp_path / "none.pc2"
    with pytest.raises(MeshMismatchError, match="frame 0"), Pc2Writer(q) as w:
        w.append(np.zeros((4, 2)))
    assert not q.exists() and len(list(tmp_path.iterdir())) == 1
    with Pc2Writer(q) as w:  # point count taken from the first frame
        w.append(frames[0])
        with pytest.raises(MeshMismatchError, match="frame 1"):
            w.append(frames[0, :3])
    assert read_pc2(q).shape == (1, 4, 3)
