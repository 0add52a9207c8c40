"""The compiled step loop's C engine is built at install (pip install, also -e): a plain shared
library loaded with ctypes (bilateral.cosim.compiled), not a Python extension module.  The
metadata is in pyproject.toml.

build_ext compiles it with the machine's C compiler through bilateral/cosim/engine/build.py (the
same code that compiles it on first use when no library of the current sources is found); without
a compiler the install goes on and the first run compiles it (cc, gcc, clang or ziglang), or runs
the generated Python loop.
"""

import importlib.util
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ENGINE = Path(__file__).resolve().parent / "src" / "bilateral" / "cosim" / "engine"


def _engine_build():
    spec = importlib.util.spec_from_file_location("_bilateral_engine_build", ENGINE / "build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class BuildEngine(build_ext):
    """Builds each extension as a plain shared library (no PyInit_ symbol, no ABI suffix)."""

    def get_ext_filename(self, fullname):
        parts = fullname.split(".")
        return str(Path(*parts[:-1], _engine_build().library_name()))

    def build_extension(self, ext):
        out = Path(self.get_ext_fullpath(ext.name))
        try:
            _engine_build().compile_library(out)
        except RuntimeError as exc:  # no compiler: the first run compiles it, or takes the Python loop
            print(f"warning: {exc}; bilateral compiles it on first use")


setup(
    ext_modules=[Extension("bilateral.cosim.engine.libblcosim",
                           sources=["src/bilateral/cosim/engine/cosim_engine.c"])],
    cmdclass={"build_ext": BuildEngine},
)
