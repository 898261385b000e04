"""The package as a user meets it: versions, imports, the compile notice, the warm-up,
the command lines and the sampler's files."""

import io
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import geom
import sim
from geom import _notice

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures"


def _python(code, env=None, timeout=600):
    """Run ``code`` in a fresh interpreter that imports this checkout's packages."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = str(ROOT) + os.pathsep + environment.get("PYTHONPATH", "")
    environment.update(env or {})
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environment,
        timeout=timeout, cwd=str(ROOT),
    )


def test_versions_come_from_the_package_metadata():
    from importlib.metadata import PackageNotFoundError, version

    try:
        expected = version("geomsim")
    except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
        expected = "0+unknown"
    assert geom.__version__ == expected
    assert sim.__version__ == expected
    assert expected[0].isdigit()


def test_import_geom_is_light_and_star_import_needs_no_dask():
    # dask made unimportable: ``from geom import *`` must still work, and ``import geom``
    # must not pull in numba (compiling starts at first use), sim, dask or the references.
    code = (
        "import sys\n"
        "sys.modules['dask'] = None\n"
        "import geom\n"
        "heavy = [m for m in ('numba', 'sim', 'dask', 'geom._reference', 'hypothesis')"
        " if m in sys.modules and sys.modules[m] is not None]\n"
        "assert not heavy, heavy\n"
        "from geom import *\n"
        "assert 'dask' not in geom.__all__\n"
        "assert 'dask' in dir(geom)\n"
        "print(len(geom.__all__))\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
    assert int(result.stdout) > 10


def test_compile_notice_is_said_once_per_query_and_can_be_silenced(caplog):
    label = "TestShape.contains"
    _notice._announced.discard(label)
    with caplog.at_level(logging.WARNING, logger="geom"):
        with _notice.compile_notice(label):
            # An inner label does not replace the outer one.
            with _notice.compile_notice("TestShape.signed_distance"):
                _notice.compiling("geom._kernels.primitives")
            _notice.compiling("geom._kernels.bvh")
        with _notice.compile_notice(label):
            _notice.compiling("geom._kernels.primitives")
    messages = [r.getMessage() for r in caplog.records if r.name == "geom"]
    assert messages == [
        "geom: compiling TestShape.contains kernels (first use; cached afterwards)"
    ]
    # Compiles of other packages' functions outside any query are not ours to announce.
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="geom"):
        _notice.compiling("someone_else.module")
    assert not caplog.records

    _notice._announced.discard(label)
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    logger = logging.getLogger("geom")
    logger.addHandler(handler)
    old_level = logger.level
    try:
        logger.setLevel(logging.ERROR)
        with _notice.compile_notice(label):
            _notice.compiling("geom._kernels.primitives")
    finally:
        logger.setLevel(old_level)
        logger.removeHandler(handler)
    assert stream.getvalue() == ""


def test_a_real_first_compile_prints_the_notice_on_stderr(tmp_path):
    # An empty numba cache: the plane's kernels compile, and the notice says so once.
    code = (
        "import numpy as np, geom\n"
        "plane = geom.Plane([0, 0, 0], [0, 0, 1])\n"
        "points = np.zeros((4, 3))\n"
        "plane.contains(points)\n"
        "plane.contains(points + 1)\n"
    )
    result = _python(code, env={"NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("geom: compiling Plane.contains kernels") == 1, result.stderr
    # Silenced through logging, as the notice's documentation says.
    silenced = _python(
        "import logging; logging.getLogger('geom').setLevel(logging.ERROR)\n" + code,
        env={"NUMBA_CACHE_DIR": str(tmp_path / "cache2")},
    )
    assert silenced.returncode == 0, silenced.stderr
    assert "geom: compiling" not in silenced.stderr


def test_warmup_leaves_nothing_to_compile_for_first_queries():
    # After ``python -m geom warmup`` a fresh process compiles nothing for any query kind
    # on any shape kind (numba's compile event is the witness, not a timing).
    warm = subprocess.run(
        [sys.executable, "-m", "geom", "warmup", "--quiet"], capture_output=True, text=True,
        cwd=str(ROOT), timeout=3000,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert warm.returncode == 0, warm.stderr
    assert "cases compiled and cached" in warm.stdout
    code = (
        "from numba.core.event import install_listener, Listener\n"
        "class Count(Listener):\n"
        "    n = 0\n"
        "    def on_start(self, event): Count.n += 1\n"
        "    def on_end(self, event): pass\n"
        "from geom._warmup import warmup_cases\n"
        "with install_listener('numba:compile', Count()):\n"
        "    cases = list(warmup_cases(False))\n"
        "    for name, run in cases:\n"
        "        run()\n"
        "print(len(cases), Count.n)\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
    cases, compiles = map(int, result.stdout.split())
    assert cases >= 70
    assert compiles == 0
    assert "geom: compiling" not in result.stderr


def test_python_m_sim_without_arguments_prints_help(capsys):
    from sim.__main__ import demo_main, main

    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m sim")
    assert "demo" in out
    with pytest.raises(SystemExit) as stop:
        demo_main(["--help"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith("usage: geomsim-demo")


def test_help_texts_have_no_restructuredtext_markup():
    for module in ("geom", "sim"):
        result = subprocess.run(
            [sys.executable, "-m", module, *(["warmup"] if module == "geom" else ["demo"]),
             "--help"],
            capture_output=True, text=True, cwd=str(ROOT),
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        assert result.returncode == 0, result.stderr
        for markup in ("``", ":func:", ":class:", ".. "):
            assert markup not in result.stdout


def test_demo_data_is_package_data():
    from sim import demo

    assert demo.DATA == Path(sim.__file__).parent / "data"
    for name in ("terrain.png", "fandisk.obj"):
        assert (demo.DATA / name).read_bytes() == (FIXTURES / name).read_bytes()


# ---- the sampler --------------------------------------------------------------------

def test_sampler_names_clashing_stems_uniquely(tmp_path):
    pytest.importorskip("dask")
    from geom.dask import _output_names

    (tmp_path / "b").mkdir()
    paths = [str(tmp_path / "a.stl"), str(tmp_path / "b" / "a.ply"), str(tmp_path / "c.obj")]
    names = _output_names(paths)
    assert len(set(names)) == 3
    assert names[2] == "c.npz"
    assert names[0].startswith("a-") and names[1].startswith("a-")
    assert _output_names(paths) == names  # a rerun finds the same files


def test_sampler_cli_files_permissions_and_exit_status(tmp_path):
    pytest.importorskip("distributed")
    source = FIXTURES / "featuretype.STL"
    (tmp_path / "b").mkdir()
    first = tmp_path / "a.stl"
    second = tmp_path / "b" / "a.stl"
    first.write_bytes(source.read_bytes())
    second.write_bytes(source.read_bytes())
    broken = tmp_path / "broken.stl"
    broken.write_text("solid nothing\nthis is not an stl\n")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "geom", "sample", str(first), str(second),
               "--points", "200", "--out", str(out)]
    old_umask = os.umask(0o022)
    os.umask(old_umask)
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    written = sorted(out.glob("*.npz"))
    assert len(written) == 2
    for path in written:
        assert path.stat().st_mode & 0o777 == 0o666 & ~old_umask
        with np.load(path) as data:
            assert data["points"].shape == (200, 3)
    failing = subprocess.run(command[:4] + [str(broken)] + command[4:], capture_output=True,
                             text=True,
                             env=env, timeout=600)
    assert failing.returncode == 1
    as_file = subprocess.run(
        [sys.executable, "-m", "geom", "sample", str(first), "--out", str(first)],
        capture_output=True, text=True, env=env,
    )
    assert as_file.returncode == 2
    assert "is a file" in as_file.stderr


def test_dask_query_of_a_single_point_matches_the_shape():
    pytest.importorskip("dask")
    from geom.dask import query

    sphere = geom.Sphere([0, 0, 0], 1.0)
    point = np.array([0.0, 0.0, 2.0])
    assert query(sphere, "signed_distance", point).compute() == sphere.signed_distance(point)
    assert bool(query(sphere, "contains", point).compute()) == bool(sphere.contains(point))
    closest = query(sphere, "closest_point", point)
    expected = sphere.closest_point(point)
    np.testing.assert_array_equal(closest.point.compute(), expected.point)
    hits = query(sphere, "intersect_segments", point, ends=-point)
    assert bool(hits.hit.compute())
    assert hits.t.compute() == sphere.intersect_segments(point, -point).t
