"""bilateral.cosim master: Gauss-Seidel / Jacobi sample semantics, ordering, loop delays,
types, transformations, subsystems, agreement with fmpy's simulate_ssp."""

from __future__ import annotations

import numpy as np
import pytest

from bilateral.cosim import (AlgebraicLoopError, CosimError, Diverged, load_system, loop_delay_samples,
                             simulate_system)
from cosim_fixtures import SSDBuilder, build_test_fmus, ssv_xml

R = "Real"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def _fmu_files(fmus, *names):
    return {f"resources/{n}.fmu": fmus[n] for n in names}


def io(*pairs):
    """connectors: io('u', 'y') -> [('u','input',Real), ('y','output',Real)]"""
    out = []
    for p in pairs:
        kind = "input" if p in ("u", "ni", "nb", "ns") else "output"
        out.append((p, kind, None))
    return out


def chain(tmp_path, fmus, h=1.0, stop=6.0):
    """src -> G (gain 2, feedthrough) -> H (hold: y <- u, no feedthrough)."""
    b = SSDBuilder("chain")
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("G", "resources/Gain.fmu", io("u", "y"))
    b.component("H", "resources/Filter.fmu", io("u", "y"))
    b.connect("src", "y", "G", "u").connect("G", "y", "H", "u")
    b.binding("G", [("k", R, 2.0)]).binding("H", [("a", R, 0.0), ("b", R, 1.0)])
    b.experiment(start=0.0, stop=stop, step=h)
    return b.write_dir(tmp_path / "chain", _fmu_files(fmus, "Source", "Gain", "Filter"))


def test_chain_gauss_seidel_vs_jacobi_hand_computed(tmp_path, fmus):
    with load_system(chain(tmp_path, fmus)) as s:
        gs = simulate_system(s, coupling="gauss-seidel")
        ja = simulate_system(s, coupling="jacobi")  # a System runs more than once
    j = np.arange(7)
    np.testing.assert_array_equal(gs["time"], j * 1.0)
    np.testing.assert_array_equal(gs["src.y"], j)
    # Gauss-Seidel, order src, G, H: doStep(t_k) sees the sources' y(t_{k+1})
    np.testing.assert_array_equal(gs["G.y"], 2 * j)
    np.testing.assert_array_equal(gs["H.y"], 2 * j)
    # Jacobi: every input holds y(t_k) -> one sample per connection
    np.testing.assert_array_equal(ja["G.y"], 2 * np.maximum(j - 1, 0))
    np.testing.assert_array_equal(ja["H.y"], 2 * np.maximum(j - 2, 0))


def loop2(tmp_path, fmus):
    """A (accumulator y <- y + u, y0 = 1, no feedthrough) <-> G (gain -0.5, feedthrough)."""
    b = SSDBuilder("loop2")
    b.component("G", "resources/Gain.fmu", io("u", "y"))  # SSD order: G first
    b.component("A", "resources/Filter.fmu", io("u", "y"))
    b.connect("A", "y", "G", "u").connect("G", "y", "A", "u")
    b.binding("G", [("k", R, -0.5)]).binding("A", [("y0", R, 1.0)])
    b.experiment(start=0.0, stop=8.0, step=1.0)
    return b.write_dir(tmp_path / "loop2", _fmu_files(fmus, "Gain", "Filter"))


def test_feedback_loop_semantics_and_order(tmp_path, fmus):
    with load_system(loop2(tmp_path, fmus)) as s:
        # G has direct feedthrough: A must step first although the SSD lists G first
        assert [c.name for c in s.order("gauss-seidel")] == ["A", "G"]
        gs = simulate_system(s, coupling="gauss-seidel")
        ja = simulate_system(s, coupling="jacobi")
        assert loop_delay_samples(s, "gauss-seidel", ["A", "G", "A"]) == 1
        assert loop_delay_samples(s, "jacobi", ["A", "G", "A"]) == 2
    j = np.arange(9)
    # GS: A_{k+1} = A_k + G_k, G_{k+1} = -0.5 A_{k+1}; initialization gives G_0 = -0.5 A_0
    np.testing.assert_allclose(gs["A.y"], 0.5 ** j)
    np.testing.assert_allclose(gs["G.y"], -0.5 ** (j + 1))
    # Jacobi: A_{k+1} = A_k + G_k, G_{k+1} = -0.5 A_k
    A, G = [1.0], [-0.5]
    for _ in range(8):
        A, G = A + [A[-1] + G[-1]], G + [-0.5 * A[-1]]
    np.testing.assert_allclose(ja["A.y"], A)
    np.testing.assert_allclose(ja["G.y"], G)
    assert not np.allclose(gs["A.y"], ja["A.y"])


def test_algebraic_loop_refused_for_gauss_seidel_only(tmp_path, fmus):
    b = SSDBuilder("alg")
    b.component("g1", "resources/Gain.fmu", io("u", "y"))
    b.component("g2", "resources/Gain.fmu", io("u", "y"))
    b.connect("g1", "y", "g2", "u").connect("g2", "y", "g1", "u")
    b.experiment(stop=2.0, step=1.0)
    d = b.write_dir(tmp_path / "alg", _fmu_files(fmus, "Gain"))
    with load_system(d) as s:
        with pytest.raises(AlgebraicLoopError) as ei:
            simulate_system(s, coupling="gauss-seidel")
        assert set(ei.value.components) == {"g1", "g2"}
        assert "g1.y -> g2.u" in str(ei.value) and "jacobi" in str(ei.value)
        assert "\n" not in str(ei.value)
        r = simulate_system(s, coupling="jacobi")
        assert len(r) == 3


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_measured_loop_period_matches_loop_delay_samples(tmp_path, fmus, coupling):
    """Three holds in a loop (y <- b u), b = 0.5 in H1: the loop's period in samples is
    exactly loop_delay_samples (holds add no delay of their own): x(t_{k+L}) = 0.5 x(t_k)."""
    b = SSDBuilder("ring")
    for n in ("H1", "H2", "H3"):
        b.component(n, "resources/Filter.fmu", io("u", "y"))
        b.binding(n, [("a", R, 0.0)])
    b.binding("H1", [("b", R, 0.5)]).binding("H3", [("y0", R, 1.0)])
    b.connect("H1", "y", "H2", "u").connect("H2", "y", "H3", "u").connect("H3", "y", "H1", "u")
    b.experiment(stop=12.0, step=1.0)
    d = b.write_dir(tmp_path / "ring", _fmu_files(fmus, "Filter"))
    with load_system(d) as s:
        L = loop_delay_samples(s, coupling, ["H1", "H2", "H3", "H1"])
        r = simulate_system(s, coupling=coupling)
    assert L == (1 if coupling == "gauss-seidel" else 3)
    x = r["H1.y"]
    k = np.arange(1, len(x) - L)
    np.testing.assert_allclose(x[k + L], 0.5 * x[k])
    assert np.count_nonzero(x[1:]) >= (len(x) - 1) // L  # the impulse really circulates


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_path_lag_equals_loop_delay_samples(tmp_path, fmus, coupling):
    """src (ramp) -> H1 -> H2 -> H3 (holds): H3.y(t) = src.y(t - L h) with L = loop_delay_samples."""
    b = SSDBuilder("path")
    b.component("src", "resources/Source.fmu", io("y"))
    prev = "src"
    for n in ("H1", "H2", "H3"):
        b.component(n, "resources/Filter.fmu", io("u", "y"))
        b.binding(n, [("a", R, 0.0)])
        b.connect(prev, "y", n, "u")
        prev = n
    b.experiment(stop=0.5, step=0.05)
    d = b.write_dir(tmp_path / "path", _fmu_files(fmus, "Source", "Filter"))
    with load_system(d) as s:
        L = loop_delay_samples(s, coupling, ["src", "H1", "H2", "H3"])
        r = simulate_system(s, coupling=coupling)
    assert L == (0 if coupling == "gauss-seidel" else 3)
    np.testing.assert_allclose(r["H3.y"][L + 1:], r["src.y"][1:len(r) - L], atol=1e-12)


def test_order_prefers_fewest_backward_connections_then_ssd_order(tmp_path, fmus):
    b = SSDBuilder("ord")
    b.component("sink", "resources/Filter.fmu", io("u", "y"))
    b.component("mid", "resources/Filter.fmu", io("u", "y"))
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("other", "resources/Filter.fmu", io("u", "y"))
    b.connect("src", "y", "mid", "u").connect("mid", "y", "sink", "u").connect("sink", "y", "other", "u")
    b.experiment(stop=1.0, step=0.5)
    d = b.write_dir(tmp_path / "ord", _fmu_files(fmus, "Source", "Filter"))
    with load_system(d) as s:
        assert [c.name for c in s.order("gauss-seidel")] == ["src", "mid", "sink", "other"]
        assert [c.name for c in s.order("jacobi")] == ["sink", "mid", "src", "other"]
        assert all(s.connection_delay(c, "gauss-seidel") == 0 for c in s.connections)
        with pytest.raises(CosimError, match="no connection from 'sink' to 'src'"):
            loop_delay_samples(s, "jacobi", ["sink", "src"])


def _types_pair(b) -> None:
    """Two Types FMUs, t1's Integer, Boolean and String outputs into t2's inputs."""
    b.component("t1", "resources/Types.fmu", [("count", "output", "Integer"), ("flag", "output", "Boolean"),
                                              ("text", "output", "String")])
    b.component("t2", "resources/Types.fmu", [("ni", "input", "Integer"), ("nb", "input", "Boolean"),
                                              ("ns", "input", "String")])
    b.connect("t1", "count", "t2", "ni").connect("t1", "flag", "t2", "nb").connect("t1", "text", "t2", "ns")


def test_types_integer_boolean_string_and_fmu_extracted_once(tmp_path, fmus):
    b = SSDBuilder("types")
    _types_pair(b)
    b.binding("t2", [("inc", "Integer", 10)])
    b.experiment(stop=4.0, step=1.0)
    d = b.write_dir(tmp_path / "types", _fmu_files(fmus, "Types"))
    with load_system(d) as s:
        assert s.component("t1").unzipdir == s.component("t2").unzipdir  # extracted once
        gs = simulate_system(s, coupling="gauss-seidel", record=["t2.oi", "t2.ob", "t2.os"])
        ja = simulate_system(s, coupling="jacobi", record=["t2.oi", "t2.ob", "t2.os"])
    assert gs.dtype["t1.count"] == np.int32 and gs.dtype["t1.flag"] == np.bool_
    j = np.arange(5)
    np.testing.assert_array_equal(gs["t1.count"], j)
    np.testing.assert_array_equal(gs["t1.flag"], j % 2 == 1)
    assert list(gs["t1.text"]) == [f"n{i}" for i in j]
    # GS: t2's step k sees count(t_{k+1}) = k+1; Jacobi: count(t_k) = k
    np.testing.assert_array_equal(gs["t2.oi"][1:], j[1:] + 10)
    np.testing.assert_array_equal(ja["t2.oi"][1:], j[:-1] + 10)
    np.testing.assert_array_equal(gs["t2.ob"][1:], ~(j[1:] % 2 == 1))
    assert list(ja["t2.os"][1:]) == [f"n{i}!" for i in j[:-1]]


def test_reference_loop_equals_the_generated_one(tmp_path, fmus):
    """Every type, a LinearTransformation, both couplings; and a run stopped by a status output."""
    b = SSDBuilder("both")
    _types_pair(b)
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("G", "resources/Gain.fmu", io("u", "y"))
    b.component("g", "resources/Guard.fmu", io("u", "y"))
    b.connect("src", "y", "G", "u", factor=2.0, offset=0.1).connect("G", "y", "g", "u")
    b.binding("g", [("diverge_at", R, 2.5)])
    b.experiment(stop=4.0, step=0.5)
    d = b.write_dir(tmp_path / "both", _fmu_files(fmus, "Types", "Source", "Gain", "Guard"))
    with load_system(d) as s:
        for coupling in ("gauss-seidel", "jacobi"):
            runs = []
            for loop in ("generated", "reference"):
                with pytest.raises(Diverged) as exc:
                    simulate_system(s, coupling=coupling, record=["t2.*", "G.u"], loop=loop)
                runs.append((exc.value.result, str(exc.value), exc.value.time))
            assert runs[0][0].dtype == runs[1][0].dtype
            assert repr(runs[0][0].tolist()) == repr(runs[1][0].tolist())  # bit for bit (repr round-trips)
            assert runs[0][1:] == runs[1][1:]
            assert len(runs[0][0]) > 3
        with pytest.raises(CosimError, match="loop 'fast'"):
            simulate_system(s, loop="fast")
        # Strings: the compiled loop refuses when asked for, and the default takes the generated one
        with pytest.raises(CosimError, match="--loop compiled cannot run this system: String"):
            simulate_system(s, loop="compiled")
        prof = {"blocks": False}
        with pytest.raises(Diverged):
            simulate_system(s, profile=prof)
        assert prof["loop"] == "generated"


@pytest.mark.parametrize("guard", [{}, {"diverge_at": 2.5}, {"fail_at": 1.5}, {"refuse_at": 2.0}],
                         ids=["complete", "status", "discard", "refused-diverged"])
def test_the_three_loops_give_the_same_bits_and_the_same_stops(tmp_path, fmus, guard):
    """The compiled loop (C engine), the generated and the reference loop: the same rows bit for
    bit, the same exception, message and time; a LinearTransformation, an Integer output, both
    couplings; a run to the end, a status output, an fmi2Discard, a refused step with status set."""
    from bilateral.cosim import FMUError

    b = SSDBuilder("three")
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("G", "resources/Gain.fmu", io("u", "y"))
    b.component("H", "resources/Filter.fmu", io("u", "y"))
    b.component("g", "resources/Guard.fmu", io("u", "y"))
    b.connect("src", "y", "G", "u", factor=0.3, offset=0.1).connect("G", "y", "H", "u").connect("H", "y", "g", "u")
    b.binding("H", [("a", R, 0.7), ("b", R, 0.3)])
    if guard:
        b.binding("g", [(k, R, v) for k, v in guard.items()])
    b.experiment(stop=4.0, step=0.25)
    d = b.write_dir(tmp_path / "three", _fmu_files(fmus, "Source", "Gain", "Filter", "Guard"))
    with load_system(d) as s:
        for coupling in ("gauss-seidel", "jacobi"):
            runs = {}
            for loop in ("compiled", "generated", "reference"):
                prof = {"blocks": loop == "compiled"}  # the compiled loop's timing changes nothing
                try:
                    r, stop = simulate_system(s, coupling=coupling, record=["G.u"], loop=loop, profile=prof), None
                except (Diverged, FMUError) as exc:
                    r, stop = exc.result, (type(exc), str(exc), exc.time)
                assert prof["loop"] == loop
                runs[loop] = (r.dtype, r.tobytes(), stop)
            assert runs["compiled"] == runs["generated"] == runs["reference"], coupling
            rows = len(np.frombuffer(runs["compiled"][1], dtype=runs["compiled"][0]))
            assert rows == {(): 17, ("diverge_at",): 11, ("fail_at",): 7, ("refuse_at",): 9}[tuple(guard)]
            assert (runs["compiled"][2] is None) == (not guard)
            if guard.get("fail_at"):
                assert runs["compiled"][2][0] is FMUError and "refusing the step" in runs["compiled"][2][1]
        prof = {"blocks": True}
        try:
            simulate_system(s, profile=prof)
        except (Diverged, FMUError):
            pass
        assert prof["loop"] == "compiled"  # the default: every FMU FMI 2.0, no String
        assert prof["components"]["G"]["doStep"] > 0 and prof["record_s"] > 0


def test_linear_transformation_and_record_patterns(tmp_path, fmus):
    b = SSDBuilder("lt")
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("G", "resources/Gain.fmu", io("u", "y"))
    b.connect("src", "y", "G", "u", factor=2.0, offset=1.0)
    b.experiment(stop=1.0, step=0.25)
    d = b.write_dir(tmp_path / "lt", _fmu_files(fmus, "Source", "Gain"))
    with load_system(d) as s:
        r = simulate_system(s, coupling="gauss-seidel", record=["G.*"])
    assert {"G.u", "G.k", "G.y"} <= set(r.dtype.names)
    np.testing.assert_allclose(r["G.u"], 2 * r["src.y"] + 1)
    np.testing.assert_allclose(r["G.y"], r["G.u"])  # k = 1, feedthrough


SUB_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="nested"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="root">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="r">
        <ssv:Parameters><ssv:Parameter name="sub.gain.k"><ssv:Real value="5"/></ssv:Parameter></ssv:Parameters>
      </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="src" source="resources/Source.fmu">
        <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:System name="sub">
        <ssd:Connectors>
          <ssd:Connector name="in" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="s">
            <ssv:Parameters><ssv:Parameter name="gain.k"><ssv:Real value="4"/></ssv:Parameter></ssv:Parameters>
          </ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Elements>
          <ssd:Component name="gain" source="resources/Gain.fmu">
            <ssd:Connectors>
              <ssd:Connector name="u" kind="input"/>
              <ssd:Connector name="y" kind="output"/>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>
          <ssd:Connection startElement="gain" startConnector="y" endConnector="out"/>
        </ssd:Connections>
      </ssd:System>
      <ssd:Component name="filt" source="resources/Filter.fmu">
        <ssd:Connectors><ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="sub" startConnector="out" endElement="filt" endConnector="u"/>
      <ssd:Connection startElement="src" startConnector="y" endElement="sub" endConnector="in"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""


def test_nested_subsystem_connections_and_binding_precedence(tmp_path, fmus):
    d = tmp_path / "nested"
    (d / "resources").mkdir(parents=True)
    (d / "SystemStructure.ssd").write_text(SUB_SSD)
    for n in ("Source", "Gain", "Filter"):
        (d / "resources" / f"{n}.fmu").write_bytes(fmus[n].read_bytes())
    with load_system(d) as s:
        assert [c.name for c in s.components] == ["src", "sub.gain", "filt"]
        assert sorted(c.name for c in s.connections) == ["src.y -> sub.gain.u", "sub.gain.y -> filt.u"]
        # the root system's binding wins over the subsystem's (SSP: higher level first)
        assert s.component("sub.gain").start["k"][0] == 5.0
        with pytest.raises(CosimError, match="no step size"):
            simulate_system(s)
        r = simulate_system(s, step=0.5, coupling="gauss-seidel", record=["sub.gain.u"])
    np.testing.assert_allclose(r["sub.gain.u"], r["src.y"])
    np.testing.assert_allclose(r["sub.gain.y"], 5 * r["src.y"])


def test_jacobi_agrees_with_fmpy_simulate_ssp(tmp_path, fmus):
    """fmpy.ssp.simulate_ssp is Jacobi too; its rows are stamped with the step's start time
    (our row j+1 is its row j) and it ignores SSD bindings (given to it as parameter_set)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    b = SSDBuilder("cmp")
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("lp", "resources/Filter.fmu", io("u", "y"))
    b.component("G", "resources/Gain.fmu", io("u", "y"))
    b.component("out", "resources/Filter.fmu", io("u", "y"))
    b.connect("src", "y", "lp", "u").connect("lp", "y", "G", "u").connect("G", "y", "out", "u")
    params = [("lp.a", R, 0.75), ("lp.b", R, 0.25), ("G.k", R, 3.0), ("out.a", R, 0.5)]
    b.experiment(start=0.0, stop=2.0, step=0.125)
    ssv = ssv_xml(params)
    ssp = b.write_ssp(tmp_path / "cmp.ssp", _fmu_files(fmus, "Source", "Filter", "Gain"),
                      {"resources/p.ssv": ssv})
    (tmp_path / "p.ssv").write_text(ssv)
    with load_system(ssp, parameter_set="p") as s:
        ours = simulate_system(s, coupling="jacobi")
    theirs = simulate_ssp(str(ssp), stop_time=2.0, step_size=0.125,
                          parameter_set=read_ssv(str(tmp_path / "p.ssv")))
    assert len(theirs) == len(ours) - 1
    np.testing.assert_allclose(theirs["time"], ours["time"][:-1])
    for col in ("src.y", "lp.y", "G.y", "out.y"):
        np.testing.assert_allclose(theirs[col], ours[col][1:], rtol=0, atol=1e-12, err_msg=col)
    assert np.ptp(ours["out.y"]) > 1.0  # not a trivial comparison


def test_order_from_annotation_and_feedthrough_check(tmp_path, fmus):
    b = SSDBuilder("annot")
    b.component("src", "resources/Source.fmu", io("y"))
    b.component("H", "resources/Filter.fmu", io("u", "y"))
    b.connect("src", "y", "H", "u")
    b.binding("H", [("a", R, 0.0)])
    b.experiment(stop=3.0, step=1.0, order=["H", "src"])  # hold first: a backward connection
    d = b.write_dir(tmp_path / "annot", _fmu_files(fmus, "Source", "Filter"))
    with load_system(d) as s:
        assert [c.name for c in s.order("gauss-seidel")] == ["H", "src"]
        assert "annotation org.bilateral.cosim order" in s.describe()
        assert loop_delay_samples(s, "gauss-seidel", ["src", "H"]) == 1
        r = simulate_system(s, coupling="gauss-seidel")
    np.testing.assert_array_equal(r["H.y"], [0, 0, 1, 2])  # like Jacobi on this path
    with load_system(loop2(tmp_path, fmus)) as s:
        with pytest.raises(CosimError, match="A.y -> G.u enters a direct-feedthrough input"):
            s.set_order(["G", "A"])


def test_the_engine_imports_nothing_of_the_application():
    """bilateral.cosim is a generic SSP engine: no module of it imports bilateral.* outside cosim
    (at the top or inside a function), nor reaches out with a relative import."""
    import ast
    from pathlib import Path

    import bilateral.cosim

    outside = []
    for path in sorted(Path(bilateral.cosim.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = ["bilateral.?" if node.level > 1 else "bilateral.cosim" if node.level else node.module]
            else:
                continue
            outside += [f"{path.name}:{node.lineno} {n}" for n in names
                        if (n == "bilateral" or n.startswith("bilateral.")) and not n.startswith("bilateral.cosim")]
    assert outside == []


def test_the_compiled_loops_engine_in_a_plain_c_host_under_asan_and_ubsan(tmp_path):
    """The C engine alone (tests/native/engine_host.c: two fake slaves, no Python), built with
    -Wall -Wextra -Werror -fsanitize=address,undefined: Jacobi values with a LinearTransformation,
    two chunks into one row buffer, an fmi2Discard and a status stop as the master reads them."""
    import subprocess
    from pathlib import Path

    from bilateral.cosim.engine import build
    from native_host import SANITIZE, SANITIZER_ENV

    host = Path(__file__).parent / "native" / "engine_host.c"
    exe = tmp_path / "engine_host"
    subprocess.run(["cc", "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", *SANITIZE,
                    f"-I{build.HERE}", str(host), *[str(build.HERE / s) for s in build.SOURCES], "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    import os

    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60, env={**os.environ, **SANITIZER_ENV})
    assert (r.returncode, r.stdout.strip()) == (0, "ok"), r.stdout + r.stderr[-2000:]


def test_the_engine_library_is_compiled_on_first_use_and_its_absence_falls_back(tmp_path, monkeypatch, fmus):
    """No library of the current sources: compiled into the cache folder on first use (a library
    is loaded only if it carries the sources' digest); no compiler either: the default takes the
    generated loop, ``loop="compiled"`` is refused naming why."""
    from bilateral.cosim import compiled

    monkeypatch.setenv("BILATERAL_ENGINE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "_LIBRARY", {})
    monkeypatch.setattr(compiled.build, "library_name", lambda: "libblcosim-test.so")  # none installed
    path = compiled.library_path()
    assert path == tmp_path / "cache" / "libblcosim-test.so" and path.is_file()
    assert compiled._matches(path, compiled.build.source_digest()) and not compiled._matches(path, "another")

    monkeypatch.setattr(compiled, "_LIBRARY", {})
    monkeypatch.setattr(compiled.build, "library_name", lambda: "libblcosim-none.so")
    monkeypatch.setattr(compiled.build, "compilers", lambda: [])
    monkeypatch.setattr(compiled.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    assert "cannot compile" in compiled.available()
    d = chain(tmp_path, fmus)
    with load_system(d) as s:
        prof = {"blocks": False}
        simulate_system(s, profile=prof)
        assert prof["loop"] == "generated"
        with pytest.raises(CosimError, match="--loop compiled cannot run this system: cannot compile"):
            simulate_system(s, loop="compiled")
