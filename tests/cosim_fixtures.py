"""Tiny pythonfmu FMUs and an SSD writer, for the master's tests and benchmarks (test code: not in
the product package; benchmarks put ``tests/`` on ``sys.path``).

``build_test_fmus(dest)`` builds (in ~0.1 s each) FMI 2.0 co-simulation FMUs
whose behaviour is easy to compute by hand; their scripts are ordinary,
lintable files in ``tests/fmus/`` (:data:`SOURCES`):

========== ===================================================================
Source     no inputs; ``y = offset + slope * t`` at every communication point
           (and in initialization mode)
Gain       ``y = k * u``, *direct feedthrough* (y follows u without a step)
Filter     ``y <- a * y + b * u`` in each doStep (no feedthrough); y = y0 from
           initialization mode on
Types      Integer/Boolean/String: ``count`` (steps done), ``flag`` (count odd),
           ``text`` ("n<count>"), and ``oi = ni + inc``, ``ob = not nb``,
           ``os = ns + "!"`` from the inputs held in the step
Guard      ``y = u`` after each step; ``status`` (Integer) becomes 1 at the end
           of the step that reaches ``diverge_at``; doStep returns fmi2Discard
           (after logging an error) when ``t >= fail_at``, and also sets
           ``status = 2`` when ``t >= refuse_at`` (a controller that refuses a
           diverged step)
========== ===================================================================

Each script has a unique module name (``cosimtest_*``): pythonfmu runs the
first-loaded module of a given name for every FMU in a process.  After the
build, the modelDescription is completed with output dependencies and units
(pythonfmu writes neither).
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable, Optional
from xml.sax.saxutils import quoteattr

from lxml import etree

SOURCES = Path(__file__).resolve().parent / "fmus"
"""The test FMUs' scripts (``tests/fmus/``)."""

TEST_FMUS = {
    # name: (script module, output dependencies, units)
    "Source": ("cosimtest_source", {"y": ""}, {"y": "rad"}),
    "Gain": ("cosimtest_gain", {"y": "u"}, {"u": "rad", "y": "V"}),
    "Filter": ("cosimtest_filter", {"y": ""}, {"u": "rad", "y": "rad"}),
    "Types": ("cosimtest_types", {"count": "", "flag": "", "text": "", "oi": "", "ob": "", "os": ""}, {}),
    "Guard": ("cosimtest_guard", {"y": "", "status": ""}, {"u": "rad", "y": "rad"}),
}


def _complete(xml: bytes, deps: dict, units: dict) -> bytes:
    """Add output dependencies and units to pythonfmu's modelDescription.xml."""
    root = etree.fromstring(xml)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    for u in root.findall("ModelStructure/Outputs/Unknown"):
        name = variables[int(u.get("index")) - 1].get("name")
        if name in deps:
            names = [n for n in deps[name].split() if n]
            u.set("dependencies", " ".join(str(index[n]) for n in names))
            u.set("dependenciesKind", " ".join("dependent" for _ in names))
    if units:
        ud = etree.Element("UnitDefinitions")
        for name in sorted(set(units.values())):
            etree.SubElement(ud, "Unit", name=name)
        anchor = root.find("LogCategories")
        if anchor is None:
            anchor = root.find("CoSimulation")
        anchor.addprevious(ud) if anchor.tag == "LogCategories" else anchor.addnext(ud)
        for v in variables:
            if v.get("name") in units:
                v.find("Real").set("unit", units[v.get("name")])
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _rewrite_fmu(path: Path, deps: dict, units: dict) -> None:
    tmp = path.with_suffix(".tmp")
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = _complete(data, deps, units)
            zout.writestr(item, data)
    tmp.replace(path)


def build_test_fmus(dest, which: Optional[Iterable[str]] = None) -> dict:
    """Build the test FMUs into ``dest``; returns {name: path to NAME.fmu}."""
    from pythonfmu.builder import FmuBuilder

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in which or TEST_FMUS:
            module, deps, units = TEST_FMUS[name]
            script = SOURCES / f"{module}.py"
            if not script.is_file():
                raise FileNotFoundError(f"{script}: the test FMUs are built from a source checkout's tests/fmus/")
            built = Path(FmuBuilder.build_FMU(script, dest=tmp))
            _rewrite_fmu(built, deps, units)
            target = dest / f"{name}.fmu"
            shutil.move(str(built), target)
            out[name] = target
    return out


# --------------------------------------------------------------------- SSD
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def _param_xml(params, indent: str) -> str:
    lines = []
    for p in params:
        name, typ, value = p[0], p[1], p[2]
        unit = p[3] if len(p) > 3 else None
        if typ == "Boolean":
            value = "true" if value in (True, "true", 1, "1") else "false"
        attrs = f"value={quoteattr(str(value))}" + (f" unit={quoteattr(unit)}" if unit else "")
        lines.append(f"{indent}<ssv:Parameter name={quoteattr(name)}><ssv:{typ} {attrs}/></ssv:Parameter>")
    return "\n".join(lines)


def ssv_xml(params, name: str = "parameters") -> str:
    """An .ssv file: params = [(name, type, value[, unit]), ...]."""
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        f'version="1.0" name={quoteattr(name)}>\n  <ssv:Parameters>\n'
        + _param_xml(params, "    ") + "\n  </ssv:Parameters>\n</ssv:ParameterSet>\n"
    )


class SSDBuilder:
    """Write a flat SSP 1.0 SystemStructure.ssd (components, connections, bindings).

    ``component(name, source, connectors)`` with connectors a list of
    ``(name, kind, type)`` (type None: no type element);
    ``connect(a, ya, b, ub, factor=None, offset=None)``;
    ``binding(owner, params=None, source=None, prefix=None)`` with owner a
    component name or None for the system; ``experiment(...)``.
    """

    def __init__(self, name: str = "test", system: str = "root"):
        self.name = name
        self.system = system
        self.components: list = []
        self.connections: list = []
        self.bindings: dict = {}
        self.exp: dict = {}

    def component(self, name, source, connectors=()):
        self.components.append((name, source, list(connectors)))
        return self

    def connect(self, a, ya, b, ub, factor=None, offset=None):
        self.connections.append((a, ya, b, ub, factor, offset))
        return self

    def binding(self, owner=None, params=None, source=None, prefix=None):
        self.bindings.setdefault(owner, []).append((params, source, prefix))
        return self

    def experiment(self, start=None, stop=None, step=None, coupling=None, osp_step=None, order=None):
        self.exp = dict(start=start, stop=stop, step=step, coupling=coupling, osp_step=osp_step,
                        order=" ".join(order) if order else None)
        return self

    def _bindings_xml(self, owner, indent):
        items = self.bindings.get(owner)
        if not items:
            return ""
        out = [f"{indent}<ssd:ParameterBindings>"]
        for params, source, prefix in items:
            attrs = (f" source={quoteattr(source)}" if source else "") + (
                f" prefix={quoteattr(prefix)}" if prefix is not None else "")
            if params is None:
                out.append(f"{indent}  <ssd:ParameterBinding{attrs}/>")
            else:
                out.append(f"{indent}  <ssd:ParameterBinding{attrs}>")
                out.append(f"{indent}    <ssd:ParameterValues>")
                out.append(f'{indent}      <ssv:ParameterSet version="1.0" name="inline">')
                out.append(f"{indent}        <ssv:Parameters>")
                out.append(_param_xml(params, indent + "          "))
                out.append(f"{indent}        </ssv:Parameters>")
                out.append(f"{indent}      </ssv:ParameterSet>")
                out.append(f"{indent}    </ssd:ParameterValues>")
                out.append(f"{indent}  </ssd:ParameterBinding>")
        out.append(f"{indent}</ssd:ParameterBindings>")
        return "\n".join(out) + "\n"

    def xml(self) -> str:
        L = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssd:SystemStructureDescription version="1.0" name=%s' % quoteattr(self.name),
             '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
             '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             '    xmlns:bc="urn:bilateral:cosim"',
             '    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">',
             f"  <ssd:System name={quoteattr(self.system)}>"]
        b = self._bindings_xml(None, "    ")  # TElement: Connectors, ParameterBindings, then Elements
        if b:
            L.append(b.rstrip("\n"))
        L.append("    <ssd:Elements>")
        for name, source, connectors in self.components:
            L.append(f"      <ssd:Component name={quoteattr(name)} source={quoteattr(source)}>")
            if connectors:
                L.append("        <ssd:Connectors>")
                for cname, kind, typ in connectors:
                    inner = f"<ssc:{typ}/>" if typ else ""
                    L.append(f"          <ssd:Connector name={quoteattr(cname)} kind={quoteattr(kind)}>"
                             f"{inner}</ssd:Connector>")
                L.append("        </ssd:Connectors>")
            b = self._bindings_xml(name, "        ")
            if b:
                L.append(b.rstrip("\n"))
            L.append("      </ssd:Component>")
        L.append("    </ssd:Elements>")
        if self.connections:
            L.append("    <ssd:Connections>")
            for a, ya, b, ub, factor, offset in self.connections:
                attrs = (f"startElement={quoteattr(a)} startConnector={quoteattr(ya)} "
                         f"endElement={quoteattr(b)} endConnector={quoteattr(ub)}")
                if factor is None and offset is None:
                    L.append(f"      <ssd:Connection {attrs}/>")
                else:
                    lt = "<ssc:LinearTransformation" + (f' factor="{factor!r}"' if factor is not None else "") + (
                        f' offset="{offset!r}"' if offset is not None else "") + "/>"
                    L.append(f"      <ssd:Connection {attrs}>{lt}</ssd:Connection>")
            L.append("    </ssd:Connections>")
        L.append("  </ssd:System>")
        e = self.exp
        if e:
            attrs = "".join(f' {k}="{e[v]!r}"' for k, v in (("startTime", "start"), ("stopTime", "stop"))
                            if e.get(v) is not None)
            anns = []
            if e.get("step") is not None or e.get("coupling") or e.get("order"):
                a = "".join(f' {k}="{e[v]}"' for k, v in (("stepSize", "step"), ("coupling", "coupling"),
                                                          ("order", "order"))
                            if e.get(v) is not None)
                anns.append(f'      <ssc:Annotation type="org.bilateral.cosim"><bc:CoSimulation{a}/>'
                            "</ssc:Annotation>")
            if e.get("osp_step") is not None:
                anns.append('      <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
                            f'<osp:FixedStepAlgorithm baseStepSize="{e["osp_step"]!r}"/></osp:Algorithm>'
                            "</ssc:Annotation>")
            if anns:
                L.append(f"  <ssd:DefaultExperiment{attrs}>")
                L.append("    <ssd:Annotations>")
                L.extend(anns)
                L.append("    </ssd:Annotations>")
                L.append("  </ssd:DefaultExperiment>")
            else:
                L.append(f"  <ssd:DefaultExperiment{attrs}/>")
        L.append("</ssd:SystemStructureDescription>")
        return "\n".join(L) + "\n"

    def write_dir(self, directory, fmus: dict, files: Optional[dict] = None) -> Path:
        """An SSP directory: SystemStructure.ssd, FMUs copied to their members, extra files."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        (d / "SystemStructure.ssd").write_text(self.xml(), encoding="utf-8")
        for member, src in fmus.items():
            (d / member).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, d / member)
        for member, text in (files or {}).items():
            (d / member).parent.mkdir(parents=True, exist_ok=True)
            (d / member).write_text(text, encoding="utf-8")
        return d

    def write_ssp(self, path, fmus: dict, files: Optional[dict] = None) -> Path:
        """An .ssp archive with the same content."""
        p = Path(path)
        with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", self.xml())
            for member, src in fmus.items():
                zf.write(src, member)
            for member, text in (files or {}).items():
                zf.writestr(member, text)
        return p


# ------------------------------------------------------------------ the CLI on test archives
def run_simulate(capsys, *argv):
    """``bilateral simulate ARGV`` in this process: (exit code, stdout, stderr)."""
    from bilateral.cli import main

    code = main(["simulate", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def _mask(pid: int, field: str) -> int:
    """A signal mask of /proc/PID/status (Linux): SigCgt (caught), SigPnd/ShdPnd (pending); 0 when gone."""
    from pathlib import Path

    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


def catches(pid: int, signum: int) -> bool:
    """The process has a handler for ``signum``."""
    return bool(_mask(pid, "SigCgt") >> (signum - 1) & 1)


def _wait(condition, what: str, timeout: float = 30.0) -> None:
    """Poll ``condition()`` until it holds (a handshake through /proc or a file, not a fixed sleep)."""
    import time

    t_end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > t_end:
            raise AssertionError(f"{what}: not after {timeout} s")
        time.sleep(0.001)


def default_stop_signals() -> None:
    """A ``Popen`` ``preexec_fn``: the child starts with the stop signals' default dispositions, whatever this
    process inherited.  A suite run under ``nohup`` ignores SIGHUP, one started in the background of a
    non-interactive shell ignores SIGINT; an ignored signal stays ignored across exec, and the CLI rightly
    keeps it ignored (docs/cosim.md, and Python installs no KeyboardInterrupt for an ignored SIGINT): a test
    that sends it must not inherit that."""
    import signal

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def wait_until_it_catches(p, signum: int, timeout: float = 30.0) -> None:
    """Until process ``p`` has installed its handler for ``signum`` (or has ended)."""
    _wait(lambda: p.poll() is not None or catches(p.pid, signum), f"a handler for signal {signum}", timeout)


def wait_until_delivered(p, signum: int, timeout: float = 30.0) -> None:
    """Until signal ``signum`` sent to ``p`` is no longer pending: the process has taken it."""
    _wait(lambda: p.poll() is not None or not (_mask(p.pid, "SigPnd") | _mask(p.pid, "ShdPnd")) >> (signum - 1) & 1,
          f"signal {signum} delivered", timeout)


def wait_until_it_maps(p, fragment: str, timeout: float = 60.0) -> None:
    """Until process ``p`` has a file whose path contains ``fragment`` mapped (/proc/PID/maps), e.g. an
    FMU's shared library: it is past start-up and running the FMU."""
    from pathlib import Path

    def mapped() -> bool:
        try:
            return fragment in Path(f"/proc/{p.pid}/maps").read_text()
        except OSError:
            return False

    _wait(lambda: p.poll() is not None or mapped(), f"{fragment} mapped", timeout)


def send_stop_signals(p, sig: str, count: int) -> int:
    """Send stop signal ``sig`` (a name) to process ``p``; with ``count`` 2 a second one (SIGTERM
    after a SIGINT, else SIGINT) as soon as the process has taken the first, while the stop is under
    way.  Returns the first signal's number."""
    import signal

    signum = getattr(signal, sig)
    p.send_signal(signum)
    if count == 2:
        wait_until_delivered(p, signum)
        p.send_signal(signal.SIGINT if sig != "SIGINT" else signal.SIGTERM)
    return signum


def one_line_error(err: str) -> str:
    """The one ``bilateral: ...`` line a refused run prints (asserted to be the only line)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("bilateral: "), err
    return lines[0]
