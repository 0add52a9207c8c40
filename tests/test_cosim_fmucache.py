"""The cache of extracted FMUs and parsed model descriptions (bilateral.cosim.fmucache): a changed FMU
is a new entry, a broken entry is rebuilt, ``BILATERAL_FMU_CACHE=off`` turns it off, processes
building one entry at once all get it whole, and a cached run gives the uncached run's bits."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bilateral.cosim import load_system, simulate_system
from bilateral.cosim import fmucache
from cosim_fixtures import SSDBuilder, build_test_fmus

R = "Real"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("fmus"), ["Source", "Gain"])


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv(fmucache.ENV, str(folder))
    return folder


def _ssp(path: Path, source: Path, gain: Path, k: float = 2.0) -> Path:
    b = SSDBuilder("pair")
    b.component("src", "resources/Source.fmu", [("y", "output", None)])
    b.component("G", "resources/Gain.fmu", [("u", "input", None), ("y", "output", None)])
    b.connect("src", "y", "G", "u")
    b.binding("G", [("k", R, k)])
    b.experiment(start=0.0, stop=0.5, step=0.1)
    return b.write_ssp(path, {"resources/Source.fmu": source, "resources/Gain.fmu": gain})


def _rewritten(fmu: Path, out: Path, edit) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml is ``edit(text)``."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = edit(data.decode("utf-8")).encode("utf-8")
            zout.writestr(info, data)
    return out


def _entries(cache: Path) -> list:
    return sorted(p for p in cache.iterdir() if len(p.name) == 64)  # (not xml-valid/, not temporaries)


def _run(ssp: Path):
    with load_system(ssp) as s:
        return simulate_system(s), {c.name: c.unzipdir for c in s.components}, list(s.warnings)


def test_a_cached_load_gives_the_uncached_bits_and_keeps_the_files(tmp_path, fmus, cache, monkeypatch):
    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"])
    first, dirs, _ = _run(ssp)  # builds the entries
    assert len(_entries(cache)) == 2 and all(Path(d).parent == cache for d in dirs.values())
    assert all(Path(d).is_dir() for d in dirs.values())  # closing the system leaves the cache's files
    again, dirs2, _ = _run(ssp)  # from the cache
    assert dirs2 == dirs
    monkeypatch.setenv(fmucache.ENV, "off")
    plain, dirs3, _ = _run(ssp)
    assert all(Path(d).parent != cache and not Path(d).exists() for d in dirs3.values())  # extracted, removed
    for r in (again, plain):
        assert r.dtype == first.dtype and r.tobytes() == first.tobytes()
    np.testing.assert_array_equal(first["G.y"], 2 * first["src.y"])


def test_the_off_switch_writes_nothing(tmp_path, fmus, cache, monkeypatch):
    for word in ("off", "OFF", "0", "none"):
        monkeypatch.setenv(fmucache.ENV, word)
        assert fmucache.root() is None
    _run(_ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"]))
    assert not cache.exists()


def test_a_changed_fmu_is_a_new_entry(tmp_path, fmus, cache):
    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"])
    r1, dirs1, _ = _run(ssp)
    # the same FMU with another description and an attribute the schema refuses
    gain2 = _rewritten(fmus["Gain"], tmp_path / "Gain.fmu",
                       lambda x: x.replace('name="k"', 'name="k" description="changed"', 1)
                       .replace("<fmiModelDescription", '<fmiModelDescription bogus="1"', 1))
    ssp2 = _ssp(tmp_path / "b.ssp", fmus["Source"], gain2)
    for _ in range(2):  # built, then from the cache: the same warning both times
        with load_system(ssp2) as s:
            assert s.component("G").variables["k"].description == "changed"
            assert s.component("G").unzipdir != dirs1["G"]
            assert s.component("src").unzipdir == dirs1["src"]
            [w] = [w for w in s.warnings if "Gain.fmu" in w]
            assert "modelDescription.xml is not valid" in w and "bogus" in w and "used anyway" in w
            assert simulate_system(s).tobytes() == r1.tobytes()
    assert len(_entries(cache)) == 3
    with load_system(ssp) as s:  # the first FMU's entry is still its own
        assert s.component("G").variables["k"].description != "changed" and not s.warnings


@pytest.mark.parametrize("damage", ["truncated file", "missing file", "garbage pickle", "no pickle",
                                    "another format"])
def test_a_broken_entry_is_ignored_and_rebuilt(tmp_path, fmus, cache, damage):
    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"])
    ref, dirs, _ = _run(ssp)
    entry = Path(dirs["G"])
    meta = entry / fmucache.META
    # (not the library: this process loaded it, and may still have it mapped)
    xml, res = entry / "modelDescription.xml", entry / "resources" / "slavemodule.txt"
    size, res_size = xml.stat().st_size, res.stat().st_size
    if damage == "truncated file":
        xml.write_bytes(xml.read_bytes()[: size // 2])
    elif damage == "missing file":
        res.unlink()
    elif damage == "garbage pickle":
        meta.write_bytes(b"\x80\x05garbage")
    elif damage == "no pickle":
        meta.unlink()
    else:
        doc = pickle.loads(meta.read_bytes())
        doc["format"] = "something-else/0"
        meta.write_bytes(pickle.dumps(doc))
    again, dirs2, _ = _run(ssp)
    assert dirs2 == dirs and again.tobytes() == ref.tobytes()
    assert xml.stat().st_size == size and res.stat().st_size == res_size
    assert pickle.loads(meta.read_bytes())["format"] == fmucache.FORMAT
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == []  # nothing set aside is left


_WORKER = """
import sys
from bilateral.cosim import load_system, simulate_system
with load_system(sys.argv[1]) as s:
    r = simulate_system(s)
    print(s.component("G").unzipdir, r.tobytes().hex())
"""


def test_processes_building_an_entry_at_once_all_get_it_whole(tmp_path, fmus, cache):
    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"])
    env = {**os.environ, fmucache.ENV: str(cache),
           "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[1] / "src"),
                                          os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(ssp)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(6)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0] * 6, [e[-2000:] for _, e in outs]
    answers = {o.strip() for o, _ in outs}
    assert len(answers) == 1  # one entry, the same bits
    assert len(_entries(cache)) == 2
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == []  # no builder's folder left
    ref, dirs, _ = _run(ssp)
    assert answers == {f"{dirs['G']} {ref.tobytes().hex()}"}


def test_a_schema_validation_is_remembered_only_when_it_passed(tmp_path, cache, monkeypatch):
    calls = []

    def passes():
        calls.append("ok")

    def fails():
        calls.append("bad")
        raise ValueError("not valid")

    for _ in range(2):
        fmucache.validated(b"<a/>", "S.xsd", passes)
        with pytest.raises(ValueError):
            fmucache.validated(b"<b/>", "S.xsd", fails)
    fmucache.validated(b"<a/>", "T.xsd", passes)  # another schema: validated
    assert calls == ["ok", "bad", "bad", "ok"]
    monkeypatch.setenv(fmucache.ENV, "off")
    fmucache.validated(b"<a/>", "S.xsd", passes)
    assert calls[-1] == "ok" and len(calls) == 5


def _fields_tree(obj, seen: dict):
    """An attrs object graph as nested tuples (a shared object: its first path), for comparing."""
    import attr

    if attr.has(type(obj)):
        if id(obj) in seen:
            return ("same object as", seen[id(obj)])
        seen[id(obj)] = len(seen)
        return (type(obj).__name__, tuple((a.name, _fields_tree(getattr(obj, a.name), seen))
                                         for a in attr.fields(type(obj))))
    if isinstance(obj, (list, tuple)):
        return [_fields_tree(x, seen) for x in obj]
    if isinstance(obj, dict):
        return {k: _fields_tree(v, seen) for k, v in obj.items()}
    return repr(obj)


def test_the_cached_model_description_is_fmpys_field_for_field(tmp_path, fmus, cache):
    from fmpy import read_model_description

    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"])
    for _ in range(2):  # built, then read back from the cache
        with load_system(ssp) as s:
            for name, fmu in (("src", fmus["Source"]), ("G", fmus["Gain"])):
                fresh = read_model_description(str(fmu), validate=False)
                cached = s.component(name).model_description
                assert _fields_tree(cached, {}) == _fields_tree(fresh, {})
                assert cached.outputs and cached.outputs[0].variable is s.component(name).variables[
                    cached.outputs[0].variable.name]  # references kept


def test_a_cache_path_an_fmus_resource_uri_cannot_take_is_not_used(tmp_path, fmus, monkeypatch):
    """pythonfmu crashes on a resource URI with '%', '#' or non-ASCII: such a cache folder is left
    alone (not even made) and the FMUs are extracted per run as without the cache."""
    odd = tmp_path / "cache_%23#ü"
    monkeypatch.setenv(fmucache.ENV, str(odd))
    assert fmucache.root() is None
    r, dirs, _ = _run(_ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"]))
    np.testing.assert_array_equal(r["G.y"], 2 * r["src.y"])
    assert not odd.exists() and not any(Path(d).exists() for d in dirs.values())


def test_an_entry_that_cannot_be_written_leaves_the_run_uncached(tmp_path, fmus, cache, monkeypatch):
    """A full disk under the cache (here: writing the entry's pickle fails) costs the cache, not
    the run: the FMUs are extracted for the run as without it, and no entry or temporary is left."""
    import errno

    def full(self, obj):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fmucache._Pickler, "dump", full)
    r, dirs, _ = _run(_ssp(tmp_path / "a.ssp", fmus["Source"], fmus["Gain"]))
    np.testing.assert_array_equal(r["G.y"], 2 * r["src.y"])
    assert _entries(cache) == [] and [p.name for p in cache.iterdir() if p.name.startswith(".")] == []
    assert not any(Path(d).exists() for d in dirs.values())  # extracted for the run, removed at its close


def test_a_broken_fmu_gives_the_error_it_gave_without_the_cache(tmp_path, fmus, cache, monkeypatch):
    from bilateral.cosim import CosimError

    bad = tmp_path / "Gain.fmu"
    bad.write_bytes(b"not a zip file")
    ssp = _ssp(tmp_path / "a.ssp", fmus["Source"], bad)
    msgs = []
    for setting in (str(cache), "off"):
        monkeypatch.setenv(fmucache.ENV, setting)
        with pytest.raises(CosimError) as exc:
            load_system(ssp)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1] and "cannot extract FMU" in msgs[0]
    assert len(_entries(cache)) == 1  # the good FMU's
