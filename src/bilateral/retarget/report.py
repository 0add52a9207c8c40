"""The design report of ``bilateral design``: ``report.md`` and its figures, as ``{relative path: bytes}``.

Per axis: the Bode magnitudes of S = 1 - Q, KS and Q of the realised RDOB filters, gamma, the stability margins
of the observer loop L = Q/(1 - Q) (= G K, eq. 12), the plant mismatch it tolerates (small-gain bound on that
loop: a gain error |dK/K| < 1/||Q||_inf, a time constant tau' with ||(G'/G - 1) Q||_inf < 1), and the sync and
tracking errors the bench predicts with the identified plant, for the retargeted and the shipped preset.
"""

from __future__ import annotations

import io
import math

import numpy as np

from bilateral.parameters.axes import NAMES

N_FREQ = 600


def _zinv(p, z):
    from bilateral.control.robust import _zinv_exact  # extended precision: the poles cluster near z = 1

    return _zinv_exact(p, z)


def responses(rdob, dt: float, f=None):
    """``(f, S, KS, Q)`` complex responses of an RDOB's realised filters."""
    f = np.geomspace(0.1, 0.499 / dt, N_FREQ) if f is None else f
    z = np.exp(2j * np.pi * f * dt)
    Q = _zinv(rdob.q_num, z) / _zinv(rdob.q_den, z)
    KS = _zinv(rdob.ks_num, z) / _zinv(rdob.ks_den, z)
    return f, 1.0 - Q, KS, Q


def margins(rdob, dt: float) -> dict:
    """Gain and phase margins of the observer loop L = Q / (1 - Q), its disk margin 1/||S||_inf and the
    tolerated mismatch (small-gain bounds on the loop, see the module doc)."""
    f = np.geomspace(0.01, 0.4999 / dt, 20000)
    _, S, KS, Q = responses(rdob, dt, f)
    L = Q / S
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    out = {"S_peak": float(np.max(np.abs(S))), "KS_peak": float(np.max(np.abs(KS))),
           "Q_peak": float(np.max(np.abs(Q)))}
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    wrapped = (np.degrees(ph[cross]) + 180.0) % 360.0 - 180.0  # phase in (-180, 180]
    out["phase_margin_deg"] = float(np.min(180.0 + wrapped)) if cross.size else math.inf
    pc = np.nonzero(np.diff(np.sign(np.sin(ph))) != 0)[0]
    pc = [i for i in pc if np.cos(ph[i]) < 0]
    out["gain_margin_db"] = float(min((-20 * math.log10(mag[i]) for i in pc), default=math.inf, key=abs))
    out["crossover_hz"] = float(f[cross[0]]) if cross.size else math.nan
    out["K_mismatch"] = 1.0 / out["Q_peak"]
    return out


def tau_tolerance(rdob, K: float, tau: float, dt: float) -> tuple:
    """``(low, high)``: the range of tau'/tau over which ||(G'/G - 1) Q||_inf < 1 (G, G' the ZOH motors)."""
    from bilateral.control.smith import NominalModel

    f = np.geomspace(0.05, 0.4999 / dt, 4000)
    z = np.exp(2j * np.pi * f * dt)
    _, _, _, Q = responses(rdob, dt, f)

    def G(t):
        a, b = NominalModel(K, t, dt).ab
        return _zinv(np.concatenate([[0.0], b]), z) / _zinv(a, z)

    G0 = G(tau)

    def ok(r):
        return float(np.max(np.abs((G(tau * r) / G0 - 1.0) * Q))) < 1.0

    out = []
    for direction in (-1, 1):
        lo, hi = 1.0, None
        r = 1.0
        for _ in range(40):  # grow until it fails, then bisect
            r = r * (2.0 ** direction)
            if not ok(r):
                hi = r
                break
            lo = r
        if hi is None:
            out.append(lo)
            continue
        for _ in range(30):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        out.append(lo)
    return tuple(out)


def _fig_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def bode_figure(res) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(12, 3.6))
    for name, d, ls in zip(NAMES, res.rdobs, ("-", "--")):
        f, S, KS, Q = responses(d, res.dt)
        for ax, H, label in zip(axs, (S, KS, Q), ("|S| = |1 - Q|", "|KS|", "|Q|")):
            ax.loglog(f, np.abs(H), ls, label=name)
            ax.set_title(label, fontsize=9)
            ax.set_xlabel("f (Hz)")
            ax.grid(True, which="both", lw=0.3)
    if res.band:
        for ax in axs:
            ax.axvspan(*res.band, color="C2", alpha=0.15, lw=0)
    axs[0].legend(fontsize=8)
    fig.suptitle(f"{res.preset} RDOB retargeted (realised filters)", fontsize=10)
    fig.tight_layout()
    data = _fig_bytes(fig)
    plt.close(fig)
    return data


def bench_figure(res) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for label, color in (("shipped", "C3"), ("retargeted", "C0")):
        tr = res.trajectories.get(label)
        if tr is None:
            continue
        e = tr.theta[:, 0] - tr.theta[:, 1]
        ok = np.isfinite(e) & (np.abs(e) < 10)
        axs[0].plot(tr.t[ok], e[ok], lw=0.7, color=color, label=label)
        axs[1].plot(tr.t[ok], (tr.yr - tr.theta[:, 0])[ok], lw=0.7, color=color, label=label)
    axs[0].set_ylabel("sync error (rad)")
    axs[1].set_ylabel("scan-mirror tracking error (rad)")
    axs[1].set_xlabel("t (s)")
    for ax in axs:
        ax.set_ylim(-0.2, 0.2)
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(True, lw=0.3)
    fig.suptitle("predicting bench with the identified plant: shipped vs retargeted set", fontsize=10)
    fig.tight_layout()
    data = _fig_bytes(fig)
    plt.close(fig)
    return data


def _fmt(rec) -> str:
    if not rec:
        return "-"
    if rec["diverged"]:
        return f"diverges at {rec['t_diverged']:.3g} s"
    return f"{rec['sync_rms']:.4g} | {rec['track_s_rms']:.4g} | {rec['track_i_rms']:.4g}"


def markdown(res, plant, set_name: str) -> str:
    lines = [f"# Design report: {set_name}", "",
             f"`bilateral design` of the **{res.preset}** preset for the plant of "
             f"`{plant.source or 'the plant file'}`.",
             "", "| axis | K | tau (s) | delay (samples) | noise (rad) |", "|---|---|---|---|---|"]
    for n, (K, t) in zip(NAMES, res.motors):
        lines.append(f"| {n} | {K:.6g} | {t:.6g} | {res.delay} | {res.noise:g} |")
    if res.band:
        lines.append(f"\nDisturbance band {res.band[0]:g}-{res.band[1]:g} Hz.")
    lines += ["", "## Observer (RDOB) per axis", "",
              "| axis | gamma | gamma_opt | GM (dB, - = a gain reduction) | PM (deg) | crossover (Hz) | max abs S | "
              "max abs KS | "
              "abs S at 2.5 / 7.5 Hz | K mismatch tolerated | tau'/tau tolerated |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, d, (K, t) in zip(NAMES, res.rdobs, res.motors):
        m = margins(d, res.dt)
        lo, hi = tau_tolerance(d, K, t, res.dt)
        _, S, _, _ = responses(d, res.dt, np.array([2.5, 7.5]))
        lines.append(f"| {n} | {getattr(d, 'gamma', math.nan):.4g} | {getattr(d, 'gamma_opt', math.nan):.4g} | "
                     f"{m['gain_margin_db']:.3g} | {m['phase_margin_deg']:.3g} | {m['crossover_hz']:.3g} | "
                     f"{m['S_peak']:.3g} | {m['KS_peak']:.3g} | {abs(S[0]):.2g} / {abs(S[1]):.2g} | "
                     f"+-{100 * m['K_mismatch']:.3g} % | {lo:.3g}-{hi:.3g} |")
    lines += ["", "The margins are the observer loop's, L = Q/(1 - Q) (= G K of eq. 12); the tolerated mismatch is "
              "the small-gain bound on that loop (sufficient, not necessary).", "",
              "![Bode](bode.png)", "", "## Predicted on the simulated bench", "",
              f"bench-B's signals ({'sine disturbances at the band end' if res.band else 'paper disturbances'}) on "
              f"the identified plant (continuous), {res.bench.duration:g} s, metrics over "
              f"[{res.bench.t_ss:g}, {res.bench.duration:g}] s:" if res.bench else "", "",
              "| set | sync rms | scan-mirror tracking rms | detector tracking rms |", "|---|---|---|---|",
              f"| retargeted | {_fmt(res.predicted)} |", f"| shipped {res.preset} | {_fmt(res.shipped)} |", "",
              "![bench](bench.png)", ""]
    if res.mismatch:
        lines += ["## Mismatch in closed loop", "",
                  "The retargeted set on motors off the identified ones (both axes; 3 s runs, metrics over "
                  "[1.5, 3] s; the delay and noise as above):", "",
                  "| true K / identified | true tau / identified | sync rms | scan-mirror tracking rms | "
                  "detector tracking rms |", "|---|---|---|---|---|"]
        lines += [f"| {kf:g} | {tf:g} | {_fmt(rec)} |" for (kf, tf), rec in res.mismatch.items()]
        lines.append("")
    if res.warnings:
        lines += ["## Warnings", ""] + [f"- {w}" for w in res.warnings] + [""]
    if res.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in res.notes] + [""]
    return "\n".join(lines)


def report_files(res, plant, set_name: str) -> dict:
    return {"report.md": markdown(res, plant, set_name), "bode.png": bode_figure(res),
            "bench.png": bench_figure(res)}
