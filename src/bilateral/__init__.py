"""bilateral: the bilateral sliding-mode predictive compound controller of
Ren & Wang (2023) as plain Python (``bilateral.control``), pure-Python plant
models (``bilateral.plants``), a closed-loop scenario simulator
(``bilateral.sim``) and co-simulation tooling (``bilateral.cosim``).

Only numpy is needed at run time by ``bilateral.control`` and
``bilateral.plants``; the H-infinity synthesis (``bilateral.control.hinf``)
needs python-control and slycot and runs at design/build time.
"""

__version__ = "0.1.0"
