"""Print every number of docs/paper-comparison.md: ``python docs/paper_comparison.py``."""

from __future__ import annotations

from typing import Literal

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.cascade import tune_cascade
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins
from dnnmrft_cli.tuning.optimal import Constraints, tune_loop
from dnnmrft_cli.tuning.robustness import robustness_curve

ROLL = InnerProcess.from_spec("K=68,T_prop=0.064,T1=0.2494,tau=0.0009")
Y = LateralProcess.from_spec("K=1.1516,T2=1.1629,tau=0.0005")
ROLL_PAYLOAD = InnerProcess.from_spec("K=37.46,T_prop=0.0498,T1=0.1938,tau=0.014")
Y_PAYLOAD = LateralProcess.from_spec("K=5.01,T2=6,tau=0.0005")
LEVELS = [1.1, 1.2, 1.3, 1.4, 1.5, 1.75, 2.0, 2.5, 3.0]
#: The QDrone's controllers as the simulator flies them: attitude 500 Hz, position 250 Hz,
#: both on measured rates (gyro, velocity estimate).
INNER_500 = DigitalController(500.0)
OUTER_250 = DigitalController(250.0)


def show(name: str, gm: float, pm: float, extra: str = "") -> None:
    print(f"{name:<44} GM {gm:6.3f}  PM {pm:6.2f} deg  {extra}")


def main() -> None:
    set_one = tune_cascade(ROLL, Y, "pd-pd")
    inner = set_one.inner
    print(
        f"inner PD: beta {inner.rule['beta']:.3f}, phi_m {inner.rule['phi_m_deg']:.2f} deg, {inner.gains}"
    )
    show(
        "PD_in/PD_out, no payload (Gains Set I)",
        set_one.outer.margins.gain_margin,
        set_one.outer.margins.phase_margin_deg,
    )
    on_payload = stability_margins(
        GriddedLoop(LateralCascade(ROLL_PAYLOAD, inner.gains, Y_PAYLOAD)), set_one.outer.gains
    )
    show("Gains Set I on the payload dynamics", on_payload.gain_margin, on_payload.phase_margin_deg)
    set_two = tune_cascade(ROLL_PAYLOAD, Y_PAYLOAD, "pd-pd")
    show(
        "Gains Set II (re-tuned, payload)",
        set_two.outer.margins.gain_margin,
        set_two.outer.margins.phase_margin_deg,
    )
    cascade = LateralCascade(ROLL, inner.gains, Y)
    free = tune_loop(cascade, "pid", "ramp")
    show(
        "PD_in/PID_out ramp, unconstrained", free.margins.gain_margin, free.margins.phase_margin_deg
    )
    robust = tune_loop(cascade, "pid", "ramp", Constraints(min_gain_margin=1.5))
    show("PD_in/PID_out ramp, GM >= 1.5", robust.margins.gain_margin, robust.margins.phase_margin_deg,
         f"ISE +{robust.ise_increase_pct:.2f} %")  # fmt: skip
    box = (-0.9, -0.1)
    free_box = tune_loop(cascade, "pid", "ramp", Constraints(beta_range=box))
    show(
        "  same, beta in the reference box [-0.9,-0.1]",
        free_box.margins.gain_margin,
        free_box.margins.phase_margin_deg,
    )
    robust_box = tune_loop(cascade, "pid", "ramp", Constraints(min_gain_margin=1.5, beta_range=box))
    show("  GM >= 1.5, beta in [-0.9,-0.1]", robust_box.margins.gain_margin, robust_box.margins.phase_margin_deg,
         f"ISE +{100 * (robust_box.ise / free_box.ise - 1):.2f} %")  # fmt: skip
    pairs: tuple[tuple[Literal["pd", "pid"], Literal["step", "ramp"]], ...]
    pairs = (("pd", "step"), ("pid", "ramp"))
    for structure, reference in pairs:
        curve = robustness_curve(cascade, structure, reference, LEVELS)
        cells = "  ".join(
            f"{g:g}:{c:+.1f}%" for g, c in zip(LEVELS, curve.ise_increase_pct, strict=True)
        )
        print(f"trade-off {structure}: {cells}")


def as_flown() -> None:
    """The same cases, the gains flown by digital controllers (docs/tuning.md)."""
    print("as flown: inner PD at 500 Hz, outer at 250 Hz, measured derivatives")
    set_one = tune_cascade(ROLL, Y, "pd-pd", inner_controller=INNER_500, outer_controller=OUTER_250)
    inner = set_one.inner
    print(
        f"inner PD: beta {inner.rule['beta']:.3f}, PM {inner.margins.phase_margin_deg:.2f} deg, "
        f"GM {inner.margins.gain_margin:.2f}, {inner.gains}"
    )
    show("PD_in/PD_out, no payload (Gains Set I)", set_one.outer.margins.gain_margin,
         set_one.outer.margins.phase_margin_deg)  # fmt: skip
    payload = LateralCascade(ROLL_PAYLOAD, inner.gains, Y_PAYLOAD, INNER_500)
    on_payload = stability_margins(GriddedLoop(payload, controller=OUTER_250), set_one.outer.gains)
    show("Gains Set I on the payload dynamics", on_payload.gain_margin, on_payload.phase_margin_deg)
    set_two = tune_cascade(
        ROLL_PAYLOAD, Y_PAYLOAD, "pd-pd", inner_controller=INNER_500, outer_controller=OUTER_250
    )
    show("Gains Set II (re-tuned, payload)", set_two.outer.margins.gain_margin,
         set_two.outer.margins.phase_margin_deg)  # fmt: skip
    cascade = LateralCascade(ROLL, inner.gains, Y, INNER_500)
    free = tune_loop(cascade, "pid", "ramp", controller=OUTER_250)
    show("PD_in/PID_out ramp, unconstrained", free.margins.gain_margin,
         free.margins.phase_margin_deg)  # fmt: skip
    robust = tune_loop(
        cascade, "pid", "ramp", Constraints(min_gain_margin=1.5), controller=OUTER_250
    )
    show("PD_in/PID_out ramp, GM >= 1.5", robust.margins.gain_margin,
         robust.margins.phase_margin_deg, f"ISE +{robust.ise_increase_pct:.2f} %")  # fmt: skip
    continuous = tune_cascade(ROLL, Y, "pd-pd")
    flown = stability_margins(
        GriddedLoop(
            LateralCascade(ROLL, continuous.inner.gains, Y, INNER_500), controller=OUTER_250
        ),
        continuous.outer.gains,
    )
    show("Gains Set I (continuous tuning) flown as is", flown.gain_margin, flown.phase_margin_deg)


if __name__ == "__main__":
    main()
    as_flown()
