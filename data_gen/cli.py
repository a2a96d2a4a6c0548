"""``data-gen``: collect trajectory datasets, build the benchmark task sets, inspect both, and show every env."""
from __future__ import annotations

import argparse
import sys

import sim_envs  # noqa: F401  (GL backend before mujoco)
from sim_envs.cli import GalleryConfig, add_config_arguments, config_from_arguments, console_script, gallery

from data_gen.collect import CollectConfig, collect
from data_gen.inspection import InfoConfig, PreviewConfig, info, preview
from data_gen.task_sets import TasksConfig, build_tasks


def scripted_policy_or_none(env_id: str):
    """The env's noise-free script for the gallery, or None (random actions) where it has none."""
    from data_gen.policies import NoiseConfig, make_policy, scripted_env_ids

    return make_policy("scripted", env_id, NoiseConfig()) if env_id in scripted_env_ids() else None


@console_script
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="data-gen", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    collect_parser = commands.add_parser("collect", help="collect trajectories into an HDF5 dataset",
                                         description=CollectConfig.__doc__)
    add_config_arguments(collect_parser, CollectConfig)
    add_config_arguments(commands.add_parser("tasks", help="build the fixed benchmark task sets",
                                             description=TasksConfig.__doc__), TasksConfig)
    add_config_arguments(commands.add_parser("info", help="summarise a dataset file"), InfoConfig, positional=("file",))
    add_config_arguments(commands.add_parser("preview", help="GIF of a demo, or a grid of several"), PreviewConfig,
                         positional=("file",))
    add_config_arguments(commands.add_parser("gallery", help="a GIF of each registered env played by its noise-free "
                                             "script (random actions where it has none), and a contact sheet"),
                         GalleryConfig)
    args = parser.parse_args(argv)
    try:
        if args.command == "collect":
            command_line = "data-gen " + " ".join(sys.argv[1:] if argv is None else argv)
            path = collect(config_from_arguments(CollectConfig, args), command_line)
            print(f"wrote {path}")
        elif args.command == "tasks":
            build_tasks(config_from_arguments(TasksConfig, args))
        elif args.command == "info":
            info(config_from_arguments(InfoConfig, args))
        elif args.command == "preview":
            preview(config_from_arguments(PreviewConfig, args))
        elif args.command == "gallery":
            gallery(config_from_arguments(GalleryConfig, args), policy_for=scripted_policy_or_none)
    except KeyboardInterrupt:
        print("\ndata-gen: interrupted; finished episodes are kept, rerun the same command with --resume",
              file=sys.stderr)
        return 130
    except ValueError as error:  # bad input (DatasetError, TaskSetError, ...): named before the work starts
        print(f"data-gen: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a failure at run time (CollectError: episodes that failed)
        print(f"data-gen: error: {error}", file=sys.stderr)
        return 1
    return 0
