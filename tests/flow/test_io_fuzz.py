"""Property: any bytes, and any corruption of a valid file, read as an array or a DataError.

Never another exception type, a MemoryError or a hang (hypothesis' deadline catches slow
paths such as allocating from a corrupt header).
"""

from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from miburi.errors import DataError
from miburi.flow import io

FUZZ = settings(max_examples=200, deadline=timedelta(milliseconds=1000),
                suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def valid_files(workdir):
    """One small valid file per format (two for PFM: 3-channel and grey)."""
    rng = np.random.default_rng(1)
    flow = (rng.standard_normal((5, 6, 2)) * 4).astype(np.float32)
    io.write_flo(workdir / "v.flo", flow)
    io.write_kitti_flow(workdir / "v.png", flow, rng.random((5, 6)) > 0.2)
    io.write_pfm(workdir / "v.pfm", flow)
    io.write_pfm(workdir / "g.pfm", flow[..., 0])
    return {ext: (workdir / name).read_bytes()
            for ext, name in [(".flo", "v.flo"), (".png", "v.png"), (".pfm", "v.pfm"), (".gpfm", "g.pfm")]}


def _check_all_readers(path):
    """Each reader that applies to `path` returns a well-formed result or raises DataError."""
    ext = path.suffix
    readers = {".flo": [io.read_flo], ".png": [io.read_kitti_flow, io.read_image],
               ".pfm": [io.read_pfm]}[ext] + [io.read_flow]
    for reader in readers:
        try:
            out = reader(path)
        except DataError as e:
            assert str(path) in str(e) and "\n" not in str(e)
            continue
        if reader in (io.read_flow, io.read_kitti_flow):
            flow, valid = out
            assert flow.dtype == np.float32 and flow.ndim == 3 and flow.shape[2] == 2
            assert valid.dtype == bool and valid.shape == flow.shape[:2]
            assert np.isfinite(flow).all()
        elif reader is io.read_image:
            assert out.dtype == np.uint8 and out.ndim == 3 and out.shape[2] == 3
        else:
            assert out.dtype == np.float32 and out.ndim in (2, 3)


@FUZZ
@given(data=st.binary(max_size=600), ext=st.sampled_from([".flo", ".png", ".pfm"]),
       prefix=st.sampled_from([b"", b"PIEH", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", b"PF\n", b"Pf\n3 2\n"]))
def test_arbitrary_bytes(workdir, data, ext, prefix):
    path = workdir / f"arb{ext}"
    path.write_bytes(prefix + data)
    _check_all_readers(path)


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10_000), st.integers(0, 7)),
    st.tuples(st.just("truncate"), st.integers(0, 10_000), st.just(0)),
    st.tuples(st.just("header"), st.integers(0, 40), st.integers(0, 255)),
    st.tuples(st.just("insert"), st.integers(0, 10_000), st.integers(0, 255)),
    st.tuples(st.just("delete"), st.integers(0, 10_000), st.just(0)),
    st.tuples(st.just("append"), st.integers(1, 64), st.integers(0, 255)),
)


def _mutate(data: bytes, ops) -> bytes:
    buf = bytearray(data)
    for op, pos, val in ops:
        if not buf:
            break
        i = pos % len(buf)
        if op == "flip":
            buf[i] ^= 1 << val
        elif op == "truncate":
            del buf[i:]
        elif op == "header":
            buf[min(pos, len(buf) - 1)] = val
        elif op == "insert":
            buf.insert(i, val)
        elif op == "delete":
            del buf[i]
        else:
            buf.extend([val] * pos)
    return bytes(buf)


@FUZZ
@given(kind=st.sampled_from([".flo", ".png", ".pfm", ".gpfm"]), ops=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_valid_files(workdir, valid_files, kind, ops):
    path = workdir / f"mut{'.pfm' if kind == '.gpfm' else kind}"
    path.write_bytes(_mutate(valid_files[kind], ops))
    _check_all_readers(path)


def test_unmutated_files_read(workdir, valid_files):
    """Guard for the properties above: the seeds themselves must read without error."""
    for kind, data in valid_files.items():
        path = workdir / f"seed{'.pfm' if kind == '.gpfm' else kind}"
        path.write_bytes(data)
        if kind == ".gpfm":
            assert io.read_pfm(path).shape == (5, 6)
        else:
            flow, valid = io.read_flow(path)
            assert flow.shape == (5, 6, 2) and valid.any()
