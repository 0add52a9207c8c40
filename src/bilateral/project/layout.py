"""The paper's figure layout for a result of the project's SSP (``bilateral simulate --plot``)."""

from __future__ import annotations

PAPER_COLUMNS = ("reference.y", "scan_mirror.theta", "detector.theta", "controller.u_s", "controller.u_I")


def paper_layout(fig, result, units) -> None:
    """The paper's figure layout (Figs 9, 10): tracking, synchronisation error, control."""
    t = result["time"]
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(t, result["reference.y"], "k--", lw=0.8, label="yr")
    axes[0].plot(t, result["scan_mirror.theta"], lw=0.9, label="θ_s scan mirror")
    axes[0].plot(t, result["detector.theta"], lw=0.9, label="θ_I detector")
    axes[0].set_ylabel("angle (rad)")
    axes[1].plot(t, result["scan_mirror.theta"] - result["detector.theta"], lw=0.9, label="θ_s − θ_I")
    axes[1].set_ylabel("sync error (rad)")
    axes[2].plot(t, result["controller.u_s"], lw=0.8, label="u_s")
    axes[2].plot(t, result["controller.u_I"], lw=0.8, label="u_I")
    axes[2].set_ylabel("control u")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()


def default_layout(result):
    """The paper layout for a result of the project's SSP, else None (one panel per component)."""
    names = set(result.dtype.names or ())
    return paper_layout if all(c in names for c in PAPER_COLUMNS) else None
