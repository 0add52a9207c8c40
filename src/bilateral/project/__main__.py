"""``python -m bilateral.project``: regenerate ``ssp/parameters/*.ssv`` from the scenarios and the committed
designs (docs/designs.md: a design that is not committed stops it; ``python -m bilateral.designs write`` first)."""

from bilateral import designs

from .parameter_sets import write_parameter_sets

with designs.committed_only():
    for path in write_parameter_sets():
        print(path)
