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

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare
from bilateral.plants.motor import MODELS, MotorPlant
from bilateral.plants.noise import GaussianNoise

TORQUE = dict(unit="N.m", quantity="Torque")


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
        Var("K", "parameter", start=700.0, min=0.0, min_exclusive=True,
            description="gain of K/(s(tau s+1)) (rad/s per unit torque)"),
        Var("tau", "parameter", start=0.004, min=0.0, min_exclusive=True, unit="s",
            description="mechanical time constant"),
        Var("model", "parameter", "Enumeration", start=1, items=MODELS, enum_type="MotorModel",
            description="1 = continuous (exact ZOH / ETD-RK2 with nonlinear torques), "
                        "2 = printed-discrete (the paper's difference equation, step must equal dt)"),
        Var("a1", "parameter", start=-1.607, description="printed model: a1 of 1 + a1 z^-1 + a2 z^-2"),
        Var("a2", "parameter", start=0.6065, description="printed model: a2"),
        Var("b0", "parameter", start=0.2983, description="printed model: b0 of b0 + b1 z^-1 (times z^-1)"),
        Var("b1", "parameter", start=0.2526, description="printed model: b1"),
        Var("dt", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s",
            description="sample period of the printed model (the required step in printed-discrete mode)"),
        Var("coulomb", "parameter", start=0.0, min=0.0, description="Coulomb friction torque", **TORQUE),
        Var("imbalance", "parameter", start=0.0, min=0.0,
            description="mass-imbalance torque amplitude (times sin theta)", **TORQUE),
        Var("max_substep", "parameter", start=2.5e-4, min=0.0, min_exclusive=True, unit="s",
            description="largest internal sub-step of the nonlinear (ETD-RK2) integration"),
        Var("theta0", "parameter", start=0.0, unit="rad", description="initial angle"),
        Var("omega0", "parameter", start=0.0, unit="rad/s", description="initial speed"),
        Var("enc_noise_std", "parameter", start=0.0, min=0.0, unit="rad",
            description="standard deviation of the encoder noise"),
        Var("enc_noise_seed", "parameter", "Integer", start=1, min=0, description="seed of the encoder noise"),
        Var("meas_noise_std", "parameter", start=0.01, min=0.0, unit="rad",
            description="standard deviation of the position-measurement noise (paper: 0.01)"),
        Var("meas_noise_seed", "parameter", "Integer", start=2, min=0,
            description="seed of the position-measurement noise"),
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
