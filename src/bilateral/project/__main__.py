"""``python -m bilateral.project``: regenerate ``ssp/parameters/*.ssv`` from the scenarios."""

from .ssp import write_parameter_sets

for path in write_parameter_sets():
    print(path)
