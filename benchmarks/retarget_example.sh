#!/bin/sh
# The end-to-end example of docs/retarget.md: a MotorPlant FMU half as strong and 2.5 times slower than the
# paper's scan mirror, treated as a black box -> identify -> design -> the shipped and the retargeted robust set
# side by side on the simulated bench.  Writes docs/retarget/ (plant file, set, report and its figures).
#   sh benchmarks/retarget_example.sh            (from the repository root; PYTHON overrides the interpreter)
set -e
PY=${PYTHON:-python}
OUT=docs/retarget
mkdir -p "$OUT" build/retarget
$PY build_fmu.py --only MotorPlant --out build/retarget > /dev/null
# the "integrator's motor": K = 350, tau = 0.010 s, the paper's position noise 0.01 rad
$PY -m bilateral identify --fmu build/retarget/fmi3/MotorPlant.fmu --input u --output theta_meas \
    --start K=350 --start tau=0.010 --start meas_noise_std=0.01 --excitation prbs --amplitude 0.05 --duration 5 \
    --out "$OUT/plant.toml" --plot "$OUT/fit.png"
# its loop has the paper's 20 ms measurement delay
$PY -m bilateral design "$OUT/plant.toml" --preset robust --delay 0.02 --out "$OUT/retargeted-robust.ssv" \
    --report "$OUT/report"
