"""``biped-mj train``: train a network on one of the data set files (torque, position, pid).

::

    biped-mj train --scenario torque --data data/torque.h5 --arch c1 --l2 0.5 --batch-size 199 \
        --epochs 500 --save-every 10 --seed 0 --lr 1e-3 --dropout 0 --out runs/torque_l2-0.5_m199/

The train split (scaled, as stored) is what the network learns; the val split, when the file
has one with patterns, gives ``val_loss`` every epoch. Every checkpoint carries the metadata a
controller needs (:class:`biped_mj.control.network.NetworkController` reads ``scaling_in`` and
``scaling_out``, :mod:`biped_mj.control.pipelines` the channel names and the data set's CPG
parameters and options), made by :func:`biped_mj.learning.training.dataset_metadata`::

    scenario, arch, input_names, output_names, input_units, output_units,
    scaling_in, scaling_out          MinMaxScaling.to_dict() of the data set (names, min, max, ...)
    dataset: {path, scenario, splits: {split: patterns}, attrs: {provenance + every meta key
              of the file, e.g. cpg_params, options, body, filter, pid}}

A run resumes automatically when ``--out`` already holds checkpoints (same data set and
hyper-parameters required, :func:`biped_mj.learning.training.check_resume_data`; ``--epochs``
may grow). ``--init-from CKPT`` warm-starts a new run
from a checkpoint's weights and Adam state (the same network options), at epoch 0.
The default ``--out`` is ``runs/<scenario>_l2-<l2>_m<batch>`` (``_<arch>`` appended unless c1,
``_d<dropout>`` unless 0, ``_s<seed>`` unless 0).

Aggregation (torque only; :mod:`biped_mj.experiments.aggregation`)::

    biped-mj train --scenario torque --aggregate 2 [--aggregate-from checkpoints/torque.pt] \
        --l2 0.5 --batch-size 199 --round-epochs 100 [--beta 0 --beta-decay 1] [--noise 0] \
        [--aggregate-configs patterns --aggregate-stride 4] [--aggregate-select sub4_val] \
        --out runs/torque_dagger/

Round 0 is the plain training of these options (or ``--aggregate-from``'s checkpoint); each
further round rolls the last network out with the CPG in shadow mode on the rollout
configurations, adds the CPG-labelled rollouts to the training data and retrains (warm start
unless ``--from-scratch``). ``--out`` (default ``<the default above>_agg``) holds
``aggregate.json`` and ``round_<r>/`` (``data.h5``, the checkpoints, ``selected.pt``); a rerun
resumes round by round, ``--aggregate`` may grow, the other settings may not change.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from biped_mj.cli.common import (
    add_out_arg,
    add_threads_arg,
    nonneg_float,
    number,
    positive_float,
    positive_int,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.files import check_writable_dir
from biped_mj.learning.names import ARCHITECTURE_NAMES, INITIAL_STATES, INITS, SCENARIOS

ARCH_NAMES = ARCHITECTURE_NAMES


def _dropout(text: str) -> float:
    return number(text, float, lo=0.0, hi=1.0, hi_open=True)


def _unit(text: str) -> float:
    return number(text, float, lo=0.0, hi=1.0)


def _decay(text: str) -> float:
    return number(text, float, lo=0.0, lo_open=True, hi=1.0)


#: the aggregation options and their defaults (given without --aggregate: a usage error)
_AGGREGATE_ONLY = {"aggregate_from": None, "aggregate_configs": "patterns",
                   "aggregate_stride": 1, "beta": 0.0, "beta_decay": 1.0, "noise": 0.0,
                   "rollout_seconds": None, "fall_margin": 0.2, "round_epochs": None,
                   "from_scratch": False, "aggregate_select": None,
                   "rollout_chunk": 32}  # fmt: skip


def _train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", choices=SCENARIOS, required=True,
                   help="which network: torque (32 -> 6), position (3 -> 4), pid (8 -> 6)")
    p.add_argument("--data", default=None, help="data set file (default data/<scenario>.h5)")
    p.add_argument("--arch", choices=ARCH_NAMES, default="c1", help="network (Tables 3 and 4)")
    p.add_argument("--l2", type=nonneg_float, default=0.0, help="L2 constant (paper: 0 .. 0.5)")
    p.add_argument("--batch-size", type=positive_int, default=1, help="patterns per update")
    p.add_argument("--epochs", type=positive_int, default=100,
                   help="total epochs (a resume continues)")
    p.add_argument("--save-every", type=positive_int, default=1, help="checkpoint period (epochs)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=positive_float, default=1e-3, help="Adam learning rate")
    p.add_argument("--dropout", type=_dropout, default=0.0, help="LSTM-output dropout, [0, 1)")
    p.add_argument("--init", choices=INITS, default="pytorch",
                   help="weight initialisation: PyTorch's defaults, or MATLAB's (Glorot inputs, "
                        "orthogonal recurrent weights, forget-gate bias 1), which the paper used")
    p.add_argument("--initial-state", choices=INITIAL_STATES, default="zero",
                   help="the LSTM state a sequence starts from: zero (the paper's) or learned "
                   "(one trainable h0, c0 per layer, also used at run time)")
    p.add_argument("--horizon", default=None, metavar="START:EPOCHS",
                   help="sequence-length curriculum: train the first EPOCHS epochs on the first "
                        "START..T steps (growing linearly), then on whole sequences; e.g. 100:200")
    p.add_argument("--init-from", default=None, metavar="CKPT",
                   help="warm start: a new run starts from this checkpoint's weights and Adam "
                        "state (same network options), at epoch 0")
    p.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    add_threads_arg(p, help="torch CPU threads (0 = torch's default)")
    p.add_argument("--no-val", action="store_true", help="do not evaluate the val split")
    add_out_arg(p, "run directory (checkpoints, log.csv)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    g = p.add_argument_group(
        "aggregation (torque only; DAgger and noise injection, biped_mj.experiments.aggregation)")
    g.add_argument("--aggregate", type=positive_int, default=None, metavar="N",
                   help="after round 0 (the plain training), N rounds of: closed-loop rollouts of "
                        "the last network with the CPG in shadow mode labelling the states, "
                        "added to the training data, retraining; resumable round by round")
    g.add_argument("--aggregate-from", default=None, metavar="CKPT",
                   help="round 0 is this torque checkpoint (no round-0 training)")
    g.add_argument("--aggregate-configs", default="patterns", metavar="SET",
                   help="where the rollouts run: patterns (the train split's configurations, "
                        "where the CPG walks; default), a grid name or a .csv")
    g.add_argument("--aggregate-stride", type=positive_int, default=1, metavar="K",
                   help="every K-th configuration of the set only")
    g.add_argument("--beta", type=_unit, default=0.0,
                   help="applied torque = beta CPG + (1 - beta) network in round 1 (0: the "
                        "network drives; 1: the CPG drives, for noise injection)")
    g.add_argument("--beta-decay", type=_decay, default=1.0,
                   help="beta of round r = beta * decay^(r-1) (DAgger's schedule; default 1)")
    g.add_argument("--noise", type=nonneg_float, default=0.0, metavar="NM",
                   help="std (N m) of seeded Gaussian noise added to the applied torques, one "
                        "draw per joint and 10 ms; the clean CPG torques are recorded")
    g.add_argument("--rollout-seconds", type=positive_float, default=None,
                   help="simulated time per rollout (default: the data set's pattern length)")
    g.add_argument("--fall-margin", type=nonneg_float, default=0.2, metavar="S",
                   help="a fallen rollout is kept up to this long before its fall (s)")
    g.add_argument("--round-epochs", type=positive_int, default=None,
                   help="epochs of each retraining (default --epochs)")
    g.add_argument("--from-scratch", action="store_true",
                   help="retrain every round from a fresh network (default: warm start from "
                        "the previous round's network and Adam state)")
    g.add_argument("--aggregate-select", default=None, metavar="SETS",
                   help="select each round's checkpoint by walking success on these sets "
                        "(grid names or CSVs, fast physics); default: its last checkpoint")
    g.add_argument("--rollout-chunk", type=positive_int, default=32,
                   help="rollouts simulated in lockstep (14.4 MB each for 10 s)")


def _horizon(text: str | None) -> tuple[int, int]:
    """``"START:EPOCHS"`` -> (start, epochs); None -> (0, 0) (no curriculum)."""
    if text is None:
        return 0, 0
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise UsageError(f"--horizon needs START:EPOCHS (two integers), got {text!r}") from None
    if a < 1 or b < 1:
        raise UsageError(f"--horizon START and EPOCHS must be >= 1, got {text!r}")
    return a, b


def default_out(args) -> Path:
    name = f"{args.scenario}_l2-{args.l2:g}_m{args.batch_size}"
    if args.arch != "c1":
        name += f"_{args.arch}"
    if args.dropout:
        name += f"_d{args.dropout:g}"
    if getattr(args, "init", "pytorch") != "pytorch":
        name += f"_{args.init}"
    if args.seed:
        name += f"_s{args.seed}"
    return Path("runs") / name


def cmd_train(args) -> int:
    """Train a network on a data set file (resumes when --out holds checkpoints)."""
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.learning.training import check_resume_data, dataset_metadata

    if args.aggregate is not None:
        if args.init_from is not None:
            raise UsageError("--init-from does not apply to --aggregate (round 0 is "
                             "--aggregate-from's checkpoint, later rounds warm-start)")
        return cmd_aggregate(args)
    given = [k for k, v in _AGGREGATE_ONLY.items() if getattr(args, k, v) != v]
    if given:
        raise UsageError(f"--{given[0].replace('_', '-')} needs --aggregate N")
    data_path = Path(args.data) if args.data else Path("data") / f"{args.scenario}.h5"
    if not data_path.exists():
        raise FileNotFoundError(f"{data_path}: no such data set file (build it with "
                                "`biped-mj datasets build`)")  # fmt: skip
    if not re_device(args.device):
        raise UsageError(f"--device must be auto, cpu, cuda or cuda:N, got {args.device!r}")
    out = check_writable_dir(args.out if args.out else default_out(args), "--out")
    if args.init_from is not None and not Path(args.init_from).is_file():
        raise FileNotFoundError(f"--init-from {args.init_from}: no such checkpoint file")
    ds = read_dataset(data_path)
    if ds.scenario != args.scenario:
        raise UsageError(f"{data_path} is the {ds.scenario!r} data set, not "
                         f"{args.scenario!r} (pass --scenario {ds.scenario} or the "
                         f"{args.scenario} file)")  # fmt: skip
    if ds.n_patterns("train") < 1:
        raise UsageError(f"{data_path}: the train split has no patterns")
    metadata = dataset_metadata(ds, args.arch)
    resumed = check_resume_data(out, metadata)

    import torch

    from biped_mj.learning.nets import architecture, build, count_parameters
    from biped_mj.learning.training import TrainConfig, load_checkpoint, train

    if args.threads:
        torch.set_num_threads(args.threads)
    x, y, _ = ds.split("train")
    data: dict[str, Any] = {"train": (x, y)}
    if not args.no_val and "val" in ds.splits and ds.n_patterns("val") > 0:
        xv, yv, _ = ds.split("val")
        data["val"] = (xv, yv)
    net_config = architecture(args.arch, len(ds.input_names), len(ds.output_names), args.dropout)
    net_config = dataclasses.replace(net_config, init=args.init, initial=args.initial_state)
    h_start, h_epochs = _horizon(args.horizon)
    config = TrainConfig(scenario=args.scenario, l2=args.l2, batch_size=args.batch_size,
                         epochs=args.epochs, lr=args.lr, save_every=args.save_every,
                         seed=args.seed, device=args.device, horizon_start=h_start,
                         horizon_epochs=h_epochs)  # fmt: skip
    n_weights = count_parameters(build(net_config))
    p_train = x.shape[0]
    print(f"train {args.scenario} {args.arch} ({n_weights} weights) on {data_path}: "
          f"{p_train} train patterns x {x.shape[1]} steps"
          + (f", {data['val'][0].shape[0]} val" if "val" in data else ", no val")
          + f"; l2 {args.l2:g}, batch {args.batch_size}, lr {args.lr:g}, seed {args.seed}; "
          + (f"resuming {out} at epoch {resumed}" if resumed else f"into {out}"),
          flush=True)  # fmt: skip
    t0 = time.time()
    if args.init_from is not None:
        metadata["init_from"] = str(args.init_from)
    path = train(config, net_config, data, metadata, out,
                 progress=not args.quiet and sys.stderr.isatty(),
                 init_from=args.init_from)  # fmt: skip
    wall = time.time() - t0
    ckpt = load_checkpoint(path)
    last = (ckpt.get("history") or [{}])[-1]
    val = last.get("val_loss")
    print(f"epoch {ckpt['epoch']}: loss {ckpt['loss']:.6g}"
          + (f", val loss {val:.6g}" if val is not None else "")
          + f"; {wall:.1f} s; wrote {out / 'log.csv'} and the checkpoints "
          f"{out / 'ckpt_epoch*.pt'} (every {args.save_every} epoch(s), the last {path})")

    return 0


def cmd_aggregate(args) -> int:
    """``train --scenario torque --aggregate N``: round 0, then N aggregation rounds."""
    import dataclasses as dc

    from biped_mj.experiments.aggregation import AggregationPlan, CollectSpec, run_rounds
    from biped_mj.learning.dataset_files import read_dataset

    if args.scenario != "torque":
        raise UsageError(f"--aggregate needs --scenario torque (the CPG labels torques), got "
                         f"{args.scenario!r}")  # fmt: skip
    if not re_device(args.device):
        raise UsageError(f"--device must be auto, cpu, cuda or cuda:N, got {args.device!r}")
    if args.beta == 1.0 and args.noise == 0.0:
        raise UsageError("--beta 1 without --noise only replays the CPG (the data set's own "
                         "patterns); give --noise or a beta < 1")  # fmt: skip
    data_path = Path(args.data) if args.data else Path("data") / "torque.h5"
    if not data_path.exists():
        raise FileNotFoundError(f"{data_path}: no such data set file (build it with "
                                "`biped-mj datasets build`)")  # fmt: skip
    round0 = None
    if args.aggregate_from is not None:
        round0 = Path(args.aggregate_from)
        if not round0.is_file():
            raise FileNotFoundError(f"--aggregate-from {round0}: no such checkpoint file")
    out = args.out if args.out else Path(str(default_out(args)) + "_agg")
    out = check_writable_dir(out, "--out")
    ds = read_dataset(data_path)
    if ds.scenario != "torque":
        raise UsageError(f"{data_path} is the {ds.scenario!r} data set, not the torque one")
    if ds.n_patterns("train") < 1:
        raise UsageError(f"{data_path}: the train split has no patterns")
    configs, label = _aggregate_configs(args.aggregate_configs, ds)
    configs = configs[:: args.aggregate_stride]
    if args.aggregate_stride > 1:
        label += f", stride {args.aggregate_stride}"
    seconds = float(args.rollout_seconds if args.rollout_seconds is not None
                    else ds.meta.get("seconds", ds.shapes["train"][0][1] * 0.01))  # fmt: skip
    collect = CollectSpec(beta=args.beta, noise=args.noise, seed=args.seed, seconds=seconds,
                          margin=args.fall_margin, chunk=args.rollout_chunk)  # fmt: skip
    select_sets = []
    if args.aggregate_select:
        from biped_mj.experiments.evaluation import config_sets

        select_sets = config_sets(args.aggregate_select, {})

    import torch

    from biped_mj.learning.nets import architecture
    from biped_mj.learning.training import TrainConfig, dataset_metadata

    if args.threads:
        torch.set_num_threads(args.threads)
    net_config = metadata = None
    if round0 is None:
        net_config = architecture(args.arch, len(ds.input_names), len(ds.output_names),
                                  args.dropout)  # fmt: skip
        net_config = dc.replace(net_config, init=args.init, initial=args.initial_state)
        metadata = dataset_metadata(ds, args.arch)
    h_start, h_epochs = _horizon(args.horizon)
    config = TrainConfig(scenario="torque", l2=args.l2, batch_size=args.batch_size,
                         epochs=args.epochs, lr=args.lr, save_every=args.save_every,
                         seed=args.seed, device=args.device, horizon_start=h_start,
                         horizon_epochs=h_epochs)  # fmt: skip
    plan = AggregationPlan(rounds=args.aggregate, out=out, data_path=data_path, configs=configs,
                           configs_label=label, collect=collect, train_config=config,
                           round_epochs=args.round_epochs or args.epochs,
                           beta_decay=args.beta_decay, net_config=net_config,
                           metadata=metadata, round0=round0, warm_start=not args.from_scratch,
                           select_sets=select_sets, use_val=not args.no_val)  # fmt: skip
    print(f"aggregate: round 0 = {round0 or 'training on ' + str(data_path)}, then "
          f"{args.aggregate} round(s) of rollouts on {len(configs)} configurations ({label}), "
          f"beta {args.beta:g} (decay {args.beta_decay:g}), noise {args.noise:g} N m, "
          f"{seconds:g} s, seed {args.seed}; into {out}", flush=True)  # fmt: skip
    t0 = time.time()
    doc = run_rounds(plan, progress=not args.quiet and sys.stderr.isatty(),
                     log=lambda m: print(m, flush=True))  # fmt: skip
    for r in doc["rounds"]:
        print(f"round {r['round']}: {out / r['checkpoint']} ({r['patterns']} training patterns, "
              f"{r['added']} added)")  # fmt: skip
    print(f"{time.time() - t0:.1f} s; wrote {out / 'aggregate.json'} and the rounds' folders "
          f"{out / 'round_*'}/ (checkpoints and selected.pt; from round 1 on, the rollouts' "
          "data.h5)")
    return 0


def _aggregate_configs(text: str, ds) -> tuple[list, str]:
    """The rollout configurations: the train split's patterns, a grid or a CSV."""
    from biped_mj.experiments.evaluation import config_set
    from biped_mj.physics.config import RunConfig

    if text == "patterns":
        cols = ds.patterns("train")
        return [RunConfig(u0=float(u), ramp_deg=float(r))
                for u, r in zip(cols["u0"], cols["ramp_deg"], strict=True)], "train patterns"
    return config_set(text, {})


def re_device(text: str) -> bool:
    import re

    return re.fullmatch(r"auto|cpu|cuda(:\d+)?", text) is not None


register("train", _train_args)(cmd_train)
