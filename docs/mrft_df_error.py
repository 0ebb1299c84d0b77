"""Print the describing-function error table of docs/mrft.md: ``python docs/mrft_df_error.py``."""

from __future__ import annotations

from dnnmrft_cli.mrft.describing_function import predict_limit_cycle
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess

CASES = [
    (-0.73, (68.0, 0.064, 0.2494, 0.0009)),
    (-0.73, (5.0, 0.1, 1.0, 0.01)),
    (-0.73, (10.0, 0.3, 2.0, 0.03)),
    (-0.73, (10.0, 0.015, 0.2, 0.0005)),
    (0.0, (68.0, 0.064, 0.2494, 0.0009)),
]


def main() -> None:
    print("beta   K      T_prop  T1      tau      period (sim / DF)        amplitude (sim / DF)")
    for beta, (k, t_prop, t1, tau) in CASES:
        process = InnerProcess(K=k, T_prop=t_prop, T1=t1, tau=tau)
        predicted = predict_limit_cycle(process, beta, 0.06)
        duration = max(10.0, 20 * float(predicted.period_s))
        measured = simulate_mrft(
            process, MrftParameters(beta=beta, h=0.06), 1e-3, duration
        ).limit_cycle()
        d_period = 100 * (float(measured.period_s) / float(predicted.period_s) - 1)
        d_amp = 100 * (float(measured.amplitude) / float(predicted.amplitude) - 1)
        print(
            f"{beta:5.2f}  {k:5g}  {t_prop:6g}  {t1:6g}  {tau:7g}  "
            f"{float(measured.period_s):.4f} / {float(predicted.period_s):.4f} s ({d_period:+.1f} %)  "
            f"{float(measured.amplitude):.5f} / {float(predicted.amplitude):.5f} ({d_amp:+.1f} %)"
        )


if __name__ == "__main__":
    main()
