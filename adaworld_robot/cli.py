"""``adaworld-robot``: train the latent action autoencoder and the world models, adapt them, roll them out."""
from __future__ import annotations

import argparse
import sys
from dataclasses import MISSING, fields

from adaworld_robot import applications, curves, evaluation
from adaworld_robot.distributed import Distributed
from adaworld_robot.recipes import AdaptRun, LAMRun, RolloutRun, WorldModelRun
from adaworld_robot.train import TrainConfig


def add_config_arguments(parser: argparse.ArgumentParser, config_type, overrides: dict | None = None,
                         exclude: tuple[str, ...] = ()) -> None:
    """One option per dataclass field (but ``exclude``), help from the field's metadata. (sim_envs.cli has the
    simulator-side twin; this package imports no simulator package.)"""
    overrides = overrides or {}
    for f in fields(config_type):
        if f.name in exclude:
            continue
        default = overrides.get(f.name, f.default if f.default_factory is MISSING else f.default_factory())
        flag = "--" + f.name.replace("_", "-")
        help_text = f.metadata.get("help", "")
        if isinstance(default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif isinstance(default, tuple):
            parser.add_argument(flag, nargs="+", default=list(default), help=help_text, required=not default,
                                type=type(default[0]) if default else str)
        else:
            # an empty default means "none" or the help's own "(default: ...)"; printing it says nothing
            shown = "" if default == "" or "(default" in help_text else f" (default: {default})"
            parser.add_argument(flag, type=type(default), default=default, help=help_text + shown)


def config_from_arguments(config_type, args: argparse.Namespace):
    """The config of the parsed options; fields without an option keep their defaults."""
    return config_type(**{f.name: tuple(v) if isinstance(v := getattr(args, f.name), list) else v
                          for f in fields(config_type) if hasattr(args, f.name)})


COMMANDS = {
    "train-lam": (LAMRun, "train the latent action autoencoder on video", {"steps": 3000}),
    "train-wm": (WorldModelRun, "pretrain a world model on LAM-labelled video (or --action-agnostic)", {"steps": 4000}),
    "adapt": (AdaptRun, "adapt a world model to raw robot actions (MLP fit, then brief finetuning)",
              {"steps": 1000, "batch_size": 32, "learning_rate": 5e-4, "warmup_steps": 50}),
    "adaptation-curve": (curves.CurveRun, "held-out PSNR after 0-800 finetuning steps per pretrained world model "
                         "(curve.json, curve.png)", {"batch_size": 32, "learning_rate": 5e-4, "warmup_steps": 50}),
}
# set by the command itself: the largest of --at-steps, a checkpoint at each, resumed when its runs exist
CURVE_TRAIN_FIELDS = ("steps", "checkpoint_every", "resume")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="adaworld-robot", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    for name, (run_type, help_text, train_defaults) in COMMANDS.items():
        sub = commands.add_parser(name, help=help_text, description=help_text)
        add_config_arguments(sub, run_type)
        add_config_arguments(sub.add_argument_group("training"), TrainConfig, train_defaults,
                             exclude=CURVE_TRAIN_FIELDS if name == "adaptation-curve" else ())
    rollout = commands.add_parser("rollout", help="GIF of real vs predicted frames for a dataset clip")
    add_config_arguments(rollout, RolloutRun)
    evaluate = commands.add_parser("evaluate", help="per-step PSNR/SSIM of open-loop rollouts on held-out demos "
                                                    "(and the LAMs' ΔPSNR)", description=evaluation.__doc__)
    add_config_arguments(evaluate, evaluation.EvaluateRun)
    transfer = commands.add_parser("transfer", help="replay a demo's latent actions from another trajectory's first "
                                                    "frame (GIF)", description=applications.__doc__)
    add_config_arguments(transfer, applications.TransferRun)
    options = commands.add_parser("action-options", help="control options by k-means over latent actions, and their "
                                                         "ΔPSNR", description=applications.__doc__)
    add_config_arguments(options, applications.ActionOptionsRun)
    args = parser.parse_args(argv)
    try:
        from adaworld_robot import recipes

        if args.command == "evaluate":
            print(evaluation.format_results(evaluation.evaluate(config_from_arguments(evaluation.EvaluateRun, args))))
            return 0
        if args.command == "transfer":
            run = config_from_arguments(applications.TransferRun, args)
            result = applications.transfer(run)
            print(f"{result['steps']} latent actions transferred; wrote {run.out} (demonstration | target | "
                  f"transferred). Re-read latents vs the demonstration's: cosine "
                  f"{result['latent_cosine_transferred']:.3f} (the target's own actions: "
                  f"{result['latent_cosine_target_own']:.3f})")
            return 0
        if args.command == "action-options":
            run = config_from_arguments(applications.ActionOptionsRun, args)
            print(applications.format_options(applications.action_options(run)))
            return 0
        if args.command == "rollout":
            for name, value in recipes.rollout_gif(config_from_arguments(RolloutRun, args)).items():
                print(f"{name:18s} {value:.2f}")
            return 0
        run_type = COMMANDS[args.command][0]
        run, train = config_from_arguments(run_type, args), config_from_arguments(TrainConfig, args)
        if train.threads:  # now, not in the trainer: reading the data's latent actions or flow comes first
            import torch

            torch.set_num_threads(train.threads)
        if args.command == "adaptation-curve":
            print(curves.format_curve(curves.adaptation_curve(run, train)))
            print(f"wrote {run.out}/curve.json and curve.png")
            return 0
        recipe = {"train-lam": recipes.train_lam, "train-wm": recipes.train_world_model,
                  "adapt": recipes.adapt}[args.command]
        history = recipe(run, train)
        if history and Distributed.from_environment().is_main:
            print(f"finished at step {history[-1]['step']}: loss {history[-1]['loss']:.5f}; checkpoints in {run.out}")
    except KeyboardInterrupt:
        print("\nadaworld-robot: interrupted; continue with the same command and --resume", file=sys.stderr)
        return 130
    except ValueError as error:  # bad input (DataError, CheckpointError, ...): named before the work starts
        print(f"adaworld-robot: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a failure at run time (TrainingError)
        print(f"adaworld-robot: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
