"""MotorPlant FMU: a thin FMI face over bilateral.plants.motor.MotorPlant.

Inputs u (control torque) and d (disturbance torque) are held over a
communication step; the outputs at a communication point t are the state at
t (no direct feedthrough from u or d).  theta_enc = theta + encoder noise and
theta_meas = theta + measurement noise (the position measurement that a
master routes through the TransportDelay FMU) are drawn once per
communication point from two independent seeded generators.

The file name is unique on purpose: pythonfmu imports the script by its
module name, and two FMUs with the same script name in one process would run
the first one's code.
"""

try:  # must come first: see bilateral/fmi/boot.py (a dead cached 'bilateral' package)
    import bilateral_fmu_boot
except ImportError:  # running outside an FMU
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()

import math

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare, from_param
from bilateral.parameters.motor import MOTOR, NOISE, TORQUES
from bilateral.plants.motor import MODELS, MotorPlant
from bilateral.plants.noise import GaussianNoise

TORQUE = dict(unit="1", quantity="Torque")  # normalised torque: K is in rad/s per unit torque


class BilateralMotorPlant(FmuFace):
    model_name = "MotorPlant"
    description = "Servo motor K/(s(tau s+1)) of Ren & Wang (2023), exact ZOH or the printed difference equation"
    fixed_step_parameter = "dt"  # only in printed-discrete mode, see fixed_step()

    variables = declare(
        Var("u", "input", start=0.0, description="control torque (normalised units)", **TORQUE),
        Var("d", "input", start=0.0, description="disturbance torque (normalised units), added to u", **TORQUE),
        Var("theta", "output", unit="rad", description="motor angle"),
        Var("omega", "output", unit="rad/s", description="motor speed"),
        Var("theta_enc", "output", unit="rad", description="encoder reading: theta + encoder noise"),
        Var("theta_meas", "output", unit="rad",
            description="position measurement: theta + measurement noise (route it through the delay)"),
        *(from_param(p, quantity="Torque" if p.name in TORQUES else None, enum_type="MotorModel" if p.items else None)
          for p in MOTOR + NOISE),
    )

    def setup(self):
        p = self.values
        self.motor = MotorPlant(
            K=p["K"], tau=p["tau"], model=MODELS[p["model"] - 1],
            a=(1.0, p["a1"], p["a2"]), b=(p["b0"], p["b1"]), dt=p["dt"],
            coulomb=p["coulomb"], imbalance=p["imbalance"],
            theta0=p["theta0"], omega0=p["omega0"], max_substep=p["max_substep"],
        )
        self.enc = GaussianNoise(p["enc_noise_std"], p["enc_noise_seed"])
        self.meas = GaussianNoise(p["meas_noise_std"], p["meas_noise_seed"])

    def _outputs(self):
        v, m, enc, meas = self.values, self.motor, self.enc, self.meas
        th = m.theta
        v["theta"] = th
        v["omega"] = m.omega
        # sample() is 0.0 without a draw when std == 0: the same, without the call
        v["theta_enc"] = th + (enc.sample() if enc.std else 0.0)
        v["theta_meas"] = th + (meas.sample() if meas.std else 0.0)

    def start(self):
        self._outputs()

    def step(self, t, h):
        v = self.values
        self.motor.step_checked(v["u"], v["d"], h)  # a non-finite result is refused, the state kept
        self._outputs()

    def fixed_step(self):
        return self.values["dt"] if self.values["model"] == 2 else None

    def get_state(self):
        return {"motor": self.motor.get_state(), "enc": self.enc.get_state(), "meas": self.meas.get_state()}

    def set_state(self, s):
        self.motor.set_state(s["motor"])
        self.enc.set_state(s["enc"])
        self.meas.set_state(s["meas"])
