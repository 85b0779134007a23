"""Monitor throughput: how many buses' full sensor streams one core processes in real time.

The streams are every channel of ``default_layout()`` at its rate (about 38 k samples/s per
bus), fed to :class:`articulation.signal.monitor.VehicleMonitor` in 1 s batches as the service
receives them. The baseline, run in the same process, is a naive per-sample implementation of
the same hot path: every accelerometer pair differenced and band-pass filtered sample by sample
in Python (a biquad cascade per axis), and the angle fusion with filterpy's ``KalmanFilter``
predict/update per sample.

Run: ``.venv/bin/python bench/bench_monitor.py``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np
from scipy import signal as sps

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from articulation.layout import default_layout  # noqa: E402
from articulation.signal.monitor import VehicleMonitor  # noqa: E402
from tests.signal.synthetic_streams import synthetic_batches  # noqa: E402


def bench_monitor(duration_s: float = 120.0, batch_s: float = 1.0) -> dict:
    batches = synthetic_batches(duration_s, list(np.arange(batch_s, duration_s, batch_s)))
    warm = VehicleMonitor("bus-1")
    for b in batches[:3]:
        warm.process(b)
    best = np.inf
    for _ in range(3):
        m = VehicleMonitor("bus-1")
        t0 = time.process_time()
        for b in batches:
            m.process(b)
        best = min(best, time.process_time() - t0)
    samples = sum(b.n_samples for b in batches)
    return {
        "cpu_s": best,
        "bus_s": duration_s,
        "buses_per_core": duration_s / best,
        "samples_per_s": samples / best,
        "samples_per_bus_s": samples / duration_s,
    }


def naive_per_sample(duration_s: float = 3.0) -> dict:
    """Per-sample Python: pair differencing + 4-pole band-pass per axis, and filterpy fusion."""
    from filterpy.kalman import KalmanFilter

    layout = default_layout()
    batch = synthetic_batches(duration_s, [])[0]
    pairs = list(layout.pairs())
    t0 = time.process_time()
    for p in pairs:
        a = batch.blocks[p.channel_a.id].values
        b = batch.blocks[p.channel_b.id].values
        f = layout.component(p.member).frequency_hz(p.axis)
        fs = p.channel_a.rate_hz
        sos = sps.butter(2, [0.65 * f, 1.35 * f], btype="bandpass", fs=fs, output="sos")
        z = np.zeros((sos.shape[0], 2))
        acc = 0.0
        for i in range(a.size):
            x = b[i] - a[i]
            for s in range(sos.shape[0]):
                b0, b1, b2, _, a1, a2 = sos[s]
                y = b0 * x + z[s, 0]
                z[s, 0] = b1 * x - a1 * y + z[s, 1]
                z[s, 1] = b2 * x - a2 * y
                x = y
            acc += x * x
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.x = np.zeros(3)
    kf.F = np.array([[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0, 0.0]])
    kf.Q = np.eye(3) * 1e-6
    kf.R = np.array([[1e-6]])
    angle = batch.blocks["angle.primary"].values
    gyro = batch.blocks["imu.front.gyro_z"].values - batch.blocks["imu.rear.gyro_z"].values
    h_rate = np.array([[0.0, 1.0, 1.0]])
    for i in range(gyro.size):
        kf.predict()
        kf.update(np.array([[gyro[i]]]), H=h_rate, R=np.array([[1e-4]]))
        if i % 2 == 0 and i // 2 < angle.size:
            kf.update(np.array([[angle[i // 2]]]))
    cpu = time.process_time() - t0
    return {"cpu_s": cpu, "bus_s": duration_s, "buses_per_core": duration_s / cpu}


def main() -> None:
    fast = bench_monitor()
    naive = naive_per_sample()
    print(f"monitor, {fast['samples_per_bus_s']:.0f} samples per bus-second, 1 s batches:")
    print(
        f"  VehicleMonitor : {1e3 * fast['cpu_s'] / fast['bus_s']:.2f} ms CPU per bus-second "
        f"-> {fast['buses_per_core']:.0f} buses per core in real time "
        f"({fast['samples_per_s'] / 1e6:.1f} M samples/s)"
    )
    print(
        f"  naive per-sample (pairs + filterpy fusion only): "
        f"{1e3 * naive['cpu_s'] / naive['bus_s']:.0f} ms CPU per bus-second "
        f"-> {naive['buses_per_core']:.2f} buses per core"
    )
    print(f"  ratio: {fast['buses_per_core'] / naive['buses_per_core']:.0f}x")


if __name__ == "__main__":
    main()
