"""Poisson meshing of fused clouds (the mesh extra, pycolmap), the PLY mesh reader, and `mvs --mesh`."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from stereodepth.cli.app import app
from stereodepth.errors import FileFormatError, InvalidInputError, MissingExtraError
from stereodepth.io import read_ply_mesh, write_ply

CENTRE, RADIUS = np.array([0.3, -0.2, 2.0]), 0.7


def _sphere_cloud(path, n=20000, normals=True):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    write_ply(path, (CENTRE + RADIUS * d).astype(np.float32), normals=d.astype(np.float32) if normals else None)
    return path


def test_poisson_mesh_of_a_sphere_lies_on_it(tmp_path):
    pytest.importorskip("pycolmap")
    from stereodepth.mvs.mesh import poisson_mesh

    out = poisson_mesh(_sphere_cloud(tmp_path / "c.ply"), tmp_path / "m.ply", depth=7, trim=0)
    v, tri = read_ply_mesh(out)
    assert len(v) > 1000 and len(tri) > 2000
    r = np.linalg.norm(v - CENTRE, axis=1)
    assert np.median(np.abs(r - RADIUS)) < 0.005 * RADIUS and np.abs(r - RADIUS).max() < 0.03 * RADIUS
    # the surface is closed and covers the sphere: vertices in every octant around the centre
    assert len({tuple(s) for s in np.sign(v - CENTRE).astype(int)}) == 8
    assert not list(tmp_path.glob(".m.ply*"))
    with pytest.raises(InvalidInputError, match="left no triangles"):  # this sparse a cloud at a high trim
        poisson_mesh(tmp_path / "c.ply", tmp_path / "m2.ply", depth=7, trim=30)
    assert not (tmp_path / "m2.ply").exists()


def test_poisson_mesh_refuses_bad_input(tmp_path, monkeypatch):
    from stereodepth.mvs.mesh import poisson_mesh

    bare = _sphere_cloud(tmp_path / "bare.ply", normals=False)
    with pytest.raises(InvalidInputError, match="no normals"):
        poisson_mesh(bare, tmp_path / "m.ply")
    with pytest.raises(InvalidInputError, match="depth must be in 1..16"):
        poisson_mesh(bare, tmp_path / "m.ply", depth=0)
    few = tmp_path / "few.ply"
    write_ply(few, np.zeros((3, 3), np.float32), normals=np.ones((3, 3), np.float32))
    with pytest.raises(InvalidInputError, match="at least 10"):
        poisson_mesh(few, tmp_path / "m.ply")
    monkeypatch.setitem(sys.modules, "pycolmap", None)  # the extra missing
    with pytest.raises(MissingExtraError, match=r"stereodepth\[mesh\]"):
        poisson_mesh(_sphere_cloud(tmp_path / "c.ply"), tmp_path / "m.ply")
    assert not (tmp_path / "m.ply").exists()


def _binary_mesh(counts=(3, 3), indices=((0, 1, 2), (0, 2, 3))) -> bytes:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], "<f4")
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n")
    faces = b"".join(np.uint8(c).tobytes() + np.array(i, "<i4").tobytes() for c, i in zip(counts, indices))
    return head + vertices.tobytes() + faces


def test_read_ply_mesh_binary_and_ascii(tmp_path):
    (tmp_path / "b.ply").write_bytes(_binary_mesh())
    v, tri = read_ply_mesh(tmp_path / "b.ply")
    np.testing.assert_array_equal(v[2], [1, 1, 0])
    np.testing.assert_array_equal(tri, [[0, 1, 2], [0, 2, 3]])
    (tmp_path / "a.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                    "property float z\nproperty float value\nelement face 1\n"
                                    "property list uchar int vertex_indices\nend_header\n"
                                    "0 0 0 5\n2 0 0 5\n0 3 0 5\n3 0 2 1\n")
    v, tri = read_ply_mesh(tmp_path / "a.ply")
    np.testing.assert_array_equal(v, [[0, 0, 0], [2, 0, 0], [0, 3, 0]])
    np.testing.assert_array_equal(tri, [[0, 2, 1]])


@pytest.mark.parametrize("data,message", [
    (_binary_mesh(counts=(3, 4)), "only triangle faces"),
    (_binary_mesh(indices=((0, 1, 2), (0, 2, 9))), "does not exist"),
    (_binary_mesh()[:-5], "truncated"),
    (_binary_mesh().replace(b"element face 2\nproperty list uchar int vertex_indices\n", b""), "'face' element"),
    (_binary_mesh().replace(b"list uchar int", b"list float int"), "integer types"),
])
def test_read_ply_mesh_errors(tmp_path, data, message):
    (tmp_path / "bad.ply").write_bytes(data)
    with pytest.raises(FileFormatError, match=message):
        read_ply_mesh(tmp_path / "bad.ply")


def test_mvs_mesh_writes_a_mesh_on_the_scene(scene_dir, tmp_path, monkeypatch):
    pytest.importorskip("pycolmap")
    from stereodepth.cli import common

    shown = []

    class Spy(common.progress_bar):  # the meshing phase is announced (a spinner on a terminal)
        def __enter__(self):
            shown.append(self.description)
            return super().__enter__()

    monkeypatch.setattr("stereodepth.cli.mvs.progress_bar", Spy)
    folder, r = scene_dir
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), "--views", "3", "--mesh", "--mesh-depth", "7",
                                   "--mesh-trim", "0"])
    assert res.exit_code == 0, res.output
    assert shown == ["Poisson meshing (octree depth 7)"]
    v, tri = read_ply_mesh(out / "mesh.ply")
    assert len(tri) > 100
    # the mesh lies on the rendered planes: its vertices seen from view 1 sit at the rendered depth (median)
    R, t, K = r.Rs[1], r.ts[1], r.K
    cam = v @ R.T + t
    uv = cam @ K.T
    u, w = np.round(uv[:, 0] / uv[:, 2]).astype(int), np.round(uv[:, 1] / uv[:, 2]).astype(int)
    h, wd = r.depths[1].shape
    ok = (cam[:, 2] > 0) & (u >= 0) & (u < wd) & (w >= 0) & (w < h)
    gt = r.depths[1][w[ok], u[ok]]
    fin = np.isfinite(gt)
    assert ok.mean() > 0.5 and np.median(np.abs(cam[ok, 2][fin] - gt[fin]) / gt[fin]) < 0.02


def test_mvs_mesh_refusals_write_nothing(scene_dir, tmp_path, monkeypatch):
    folder, _ = scene_dir
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), "--mesh", "--method", "planesweep"])
    assert res.exit_code == 2 and "--mesh needs normals" in res.output
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), "--mesh", "--mesh-trim", "-1"])
    assert res.exit_code == 2 and "--mesh-trim must be >= 0" in res.output
    monkeypatch.setitem(sys.modules, "pycolmap", None)
    res = CliRunner().invoke(app, ["mvs", str(folder), "-o", str(out), "--mesh"])
    assert res.exit_code == 2 and "stereodepth[mesh]" in res.output
    assert not out.exists() and not list(tmp_path.iterdir())
