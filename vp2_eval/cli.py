"""``vp2-eval``: plan with a model on the benchmark's task instances, and print success tables from the results."""
from __future__ import annotations

import argparse
import sys

import sim_envs  # noqa: F401  (GL backend before mujoco)
from sim_envs.cli import add_config_arguments, config_from_arguments, console_script

from vp2_eval.suites import DEFAULT_TASKS_DIR
from vp2_eval.runner import RunConfig, run
from vp2_eval.tables import TableConfig, write_table


@console_script
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="vp2-eval", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    add_config_arguments(commands.add_parser("run", help="plan in every episode of a suite, append results",
                                             description=RunConfig.__doc__), RunConfig)
    add_config_arguments(commands.add_parser("table", help="success tables from results files",
                                             description=TableConfig.__doc__), TableConfig, positional=("results",))
    from vp2_eval.classifier import TrainClassifierConfig
    from vp2_eval.report import ReportConfig, build_report

    add_config_arguments(commands.add_parser("report", help="one self-contained HTML page: tables, chart, best and "
                                             "worst episodes", description=ReportConfig.__doc__), ReportConfig,
                         positional=("results",))

    add_config_arguments(commands.add_parser("train-classifier", help="train a RoboDesk task's success classifier",
                                             description=TrainClassifierConfig.__doc__), TrainClassifierConfig)
    from vp2_eval.diagnose import DiagnoseConfig
    from vp2_eval.publish import PublishConfig

    add_config_arguments(commands.add_parser("publish", help="regenerate every published table and the README and "
                                             "docs regions that show them (results/manifest.toml)",
                                             description=PublishConfig.__doc__), PublishConfig)

    add_config_arguments(commands.add_parser("diagnose", help="where planning with a model falls short: its "
                                             "planning calls against the simulator's", description=DiagnoseConfig.__doc__),
                         DiagnoseConfig)
    commands.add_parser("models", help="the models --model accepts: built-in, and those installed packages register "
                        "(entry points of the group vp2_eval.models)")
    args = parser.parse_args(argv)
    try:
        if args.command == "models":
            from vp2_eval.models import ENTRY_POINT_GROUP, installed_models
            from vp2_eval.run_config import BUILTIN_MODELS

            print("built in: " + ", ".join(BUILTIN_MODELS))
            installed = installed_models()
            print(f"installed (entry points of the group {ENTRY_POINT_GROUP}):" + ("" if installed else " none"))
            for name, spec in sorted(installed.items()):
                print(f"  {name:<20} {spec}")
            print("or any package.module:Class, or vp2:package.module:Class with --model-config (VP²'s interface)")
        elif args.command == "run":
            config = config_from_arguments(RunConfig, args)
            written = run(config)
            print(f"{len(written)} episode{'' if len(written) == 1 else 's'} appended to {config.out}")
        elif args.command == "table":
            text, paths = write_table(config_from_arguments(TableConfig, args))
            print(text)
            print("wrote " + ", ".join(paths))
        elif args.command == "report":
            print(f"wrote {build_report(config_from_arguments(ReportConfig, args))}")
        elif args.command == "diagnose":
            from vp2_eval.diagnose import diagnose, format_summary

            config = config_from_arguments(DiagnoseConfig, args)
            report = diagnose(config)
            print(format_summary(report["summary"]))
            print(f"wrote {config.out} and a picture per call in {config.out}.frames/")
        elif args.command == "publish":
            from vp2_eval import publish

            return publish.main(config_from_arguments(PublishConfig, args))
        elif args.command == "train-classifier":
            from vp2_eval.classifier import train_classifier

            report = train_classifier(config_from_arguments(TrainClassifierConfig, args), DEFAULT_TASKS_DIR)
            held_out = report["held_out"]
            print(f"{report['task']}: held-out accuracy {100 * held_out['accuracy']:.1f} % (balanced "
                  f"{100 * held_out['balanced_accuracy']:.1f} %, {held_out['solved_frames']} of {held_out['frames']} "
                  f"frames solved); wrote {report['path']}")
    except KeyboardInterrupt:
        print("\nvp2-eval: interrupted; finished episodes are kept, rerun the same command to go on", file=sys.stderr)
        return 130
    except ValueError as error:  # bad input (ResultsError, TaskSetError, ...): named before the work starts
        print(f"vp2-eval: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a failure at run time (ModelError: a model that broke the contract; a worker)
        print(f"vp2-eval: error: {error}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # its reader went away (vp2-eval models | head): console_script ends quietly
        raise
    except OSError as error:  # a full disk, a folder gone: finished episodes are kept, the same command resumes
        print(f"vp2-eval: error: {error.filename or 'writing'}: {error.strerror}; finished episodes are kept, "
              "rerun the same command to go on", file=sys.stderr)
        return 1
    return 0
