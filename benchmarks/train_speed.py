"""Training speed (epochs per second) of the paper's networks on this machine, in one run.

    python benchmarks/train_speed.py [--data data/torque.h5] [--epochs 3] [--threads 0]
        [--device auto] [--cases c1:199,c1:40,c1:1,ffn3:199]

Trains each case ``ARCH:M`` (architecture, mini-batch size) for ``--epochs`` epochs on the
real data set (1000-step sequences, back-propagation through all of them, Adam) and prints
the median seconds per epoch, epochs per second and, for comparison, the ratio of each
case's speed to the first case's measured in the same run (the baseline, by default the
paper's selected setting c1, M = 199). Nothing is written (checkpoints go to a temporary
folder). Use it to size a training run: e.g. 4000 epochs / (epochs per second).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import tempfile
import time

import torch

from biped_mj.learning.dataset_files import read_dataset
from biped_mj.learning.nets import architecture, build, count_parameters
from biped_mj.learning.training import TrainConfig, resolve_device, train


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", default="data/torque.h5")
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    p.add_argument("--device", default="auto")
    p.add_argument("--cases", default="c1:199,c1:40,c1:1,ffn3:199")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    ds = read_dataset(args.data)
    x, y, _ = ds.split("train")
    device = resolve_device(args.device)
    print(f"{args.data}: {x.shape[0]} patterns x {x.shape[1]} steps, {x.shape[2]} -> {y.shape[2]}; "
          f"device {device}, torch threads {torch.get_num_threads()}, "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    print(f"{'case':<10} {'weights':>8} {'s/epoch':>9} {'epochs/s':>9} {'vs first':>9}")
    base = None
    for case in args.cases.split(","):
        arch, m = case.split(":")
        net_cfg = architecture(arch, x.shape[2], y.shape[2])
        cfg = TrainConfig(scenario="bench", batch_size=int(m), epochs=args.epochs,
                          save_every=10**6, device=args.device)  # fmt: skip
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            train(cfg, net_cfg, {"train": (x, y)}, {}, tmp, progress=False)
            wall = time.perf_counter() - t0
            with open(os.path.join(tmp, "log.csv")) as f:
                secs = [float(r["seconds"]) for r in csv.DictReader(f)]
        per = statistics.median(secs) if secs else wall / args.epochs
        rate = 1.0 / per
        base = rate if base is None else base
        print(f"{case:<10} {count_parameters(build(net_cfg)):>8d} {per:>9.2f} {rate:>9.2f} "
              f"{rate / base:>9.2f}", flush=True)  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
