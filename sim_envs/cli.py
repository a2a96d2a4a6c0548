"""``sim-envs``: list the registered envs and render a short GIF of each (the quick check that rendering works)."""
from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
import threading
import time
from dataclasses import MISSING, dataclass, field, fields

import numpy as np

from sim_envs.files import write_atomically

@dataclass
class GalleryConfig:
    out: str = field(default="out/gallery", metadata={"help": "folder for one GIF per env and a contact sheet PNG"})
    envs: tuple[str, ...] = field(default=(), metadata={"help": "env ids to render (default: every registered id)"})
    steps: int = field(default=15, metadata={"help": "actions per GIF (the protocol's episode length is 15)"})
    seed: int = field(default=0, metadata={"help": "reset seed (and seed of the random actions of envs without a "
                                                   "script)"})
    scale: int = field(default=3, metadata={"help": "upscale factor of the saved frames (64×64 is tiny on screen)"})


def _smooth_random_actions(rng: np.random.Generator, steps: int, dim: int) -> np.ndarray:
    """Time-correlated noise (β = 0.5, as the protocol's planner samples), so the arm visibly travels."""
    actions = np.zeros((steps, dim))
    for t in range(steps):
        previous = actions[t - 1] if t else 0.0
        actions[t] = np.clip(0.5 * previous + 0.5 * rng.normal(0.0, 1.5, size=dim), -1, 1)
    return actions


def gallery(config: GalleryConfig, policy_for=None) -> list[str]:
    """A GIF per env and a contact sheet of each env's first frame over its last. ``policy_for(env_id)`` gives the
    policy to play (``reset(env, rng, index)``, ``act(env, observation)``: data_gen's scripted ones, so each task's
    tile shows it solved), or None for smooth random actions."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    import sim_envs

    env_ids = config.envs or sim_envs.ENV_IDS
    for env_id in env_ids:
        sim_envs.registry.check_env_id(env_id)
    if config.steps <= 0:
        raise ValueError(f"steps must be > 0, got {config.steps}")
    os.makedirs(config.out, exist_ok=True)
    written, tiles = [], []
    for env_id in tqdm(env_ids, desc="rendering", unit="env"):
        env = sim_envs.make(env_id)
        observation, _ = env.reset(seed=config.seed)
        rng = np.random.default_rng(config.seed)
        policy = policy_for(env_id) if policy_for else None
        if policy is not None:
            policy.reset(env, rng, 0)
        random_actions = _smooth_random_actions(rng, config.steps, env.action_space.shape[0])
        frames = [observation["image"]]
        started = time.perf_counter()
        for step in range(config.steps):
            action = policy.act(env, observation) if policy is not None else random_actions[step]
            observation, *_ = env.step(np.asarray(action, np.float32))
            frames.append(observation["image"])
        seconds = time.perf_counter() - started
        env.close()
        big = [np.kron(f, np.ones((config.scale, config.scale, 1), dtype=np.uint8)) for f in frames]
        path = os.path.join(config.out, env_id.replace("/", "_") + ".gif")
        write_atomically(path, lambda tmp: imageio.mimsave(tmp, big, duration=0.25, loop=0))
        played = "scripted" if policy is not None else "random actions"
        tqdm.write(f"{env_id:40s} {config.steps / seconds:6.1f} steps/s, {played}  -> {path}")
        written.append(path)
        tiles.append(np.concatenate([frames[0], frames[-1]], axis=0))
    columns = 8
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * 128, columns * 64, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * 128:(r + 1) * 128, c * 64:(c + 1) * 64] = tile
    sheet_path = os.path.join(config.out, "contact_sheet.png")
    write_atomically(sheet_path, lambda tmp: imageio.imwrite(tmp, np.kron(sheet, np.ones((2, 2, 1), np.uint8))))
    print(f"contact sheet, each env's first frame over its last: {sheet_path}")
    return written


def add_config_arguments(parser: argparse.ArgumentParser, config_type, positional: tuple[str, ...] = ()) -> None:
    """One option per dataclass field, its help text from the field's metadata (shared by the data-gen and vp2-eval
    CLIs)."""
    for f in fields(config_type):
        default = f.default if f.default_factory is MISSING else f.default_factory()
        name = f.name if f.name in positional else f.metadata.get("flag", "--" + f.name.replace("_", "-"))
        destination = {} if f.name in positional else {"dest": f.name}
        help_text = f.metadata.get("help", "")
        if isinstance(default, bool):
            parser.add_argument(name, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif isinstance(default, tuple):
            shown = f" (default: {' '.join(map(str, default))})" if default else ""
            element = _tuple_element_type(f.type)
            if element is int:
                element, help_text = int_or_range, help_text + "; A-B for A to B inclusive"
            if f.metadata.get("repeat"):  # --env A --env B
                parser.add_argument(name, action="append", type=element, default=None, help=help_text + shown,
                                    **destination)
            else:
                parser.add_argument(name, nargs="*" if f.name in positional else "+", type=element,
                                    default=list(default), help=help_text + shown, **destination)
        else:
            # an empty default means "none" or the help's own "(default: ...)"; printing it says nothing
            shown = "" if default == "" or "(default" in help_text else f" (default: {default})"
            parser.add_argument(name, type=type(default), default=default, help=help_text + shown)


def _tuple_element_type(annotation) -> type:
    """int / float / str from an annotation such as ``tuple[int, ...]`` (a string under postponed evaluation)."""
    text = str(annotation)
    for name, kind in (("int", int), ("float", float)):
        if f"[{name}" in text:
            return kind
    return str


def int_or_range(text: str) -> int | range:
    """``7`` or ``0-29`` (inclusive): a range keeps a command over 30 instances readable."""
    low, dash, high = text.partition("-")
    try:
        if not dash or not low:  # a plain (or negative) integer
            return int(text)
        low_value, high_value = int(low), int(high)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither an integer nor a range A-B") from None
    if high_value < low_value:
        raise argparse.ArgumentTypeError(f"range {text} is empty: write the low end first ({high}-{low})")
    return range(low_value, high_value + 1)


def expand_ranges(values: list) -> tuple:
    """``[0, range(3, 6)]`` -> ``(0, 3, 4, 5)``: what ``int_or_range`` options mean, in the order given."""
    return tuple(item for entry in values for item in (entry if isinstance(entry, range) else (entry,)))


def config_from_arguments(config_type, args: argparse.Namespace):
    values = {}
    for f in fields(config_type):
        value = getattr(args, f.name)
        if value is None and f.metadata.get("repeat"):
            continue  # the option was not given: the field's default
        if isinstance(value, list):
            value = expand_ranges(value)
        values[f.name] = value
    return config_type(**values)


def console_script(main):
    """A console script's ``main`` that stops quietly when its reader goes away (``data-gen info FILE | head``), where
    Python would end in a BrokenPipeError traceback (exit status 141, the shell's for SIGPIPE), and that takes SIGTERM
    (``kill``, a cluster job's time limit) as Ctrl-C: its KeyboardInterrupt handler keeps what is finished and
    temporary files are removed, where the default would die mid-write. A stop that handler does not catch (one landing
    while the command still imports torch, say) ends as quietly: one line, status 130, where Python would print a
    traceback and die of SIGINT."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    @functools.wraps(main)
    def wrapped(argv: list[str] | None = None) -> int:
        in_main_thread = threading.current_thread() is threading.main_thread()  # signal handlers live there only
        previous = signal.signal(signal.SIGTERM, interrupt) if in_main_thread else None
        try:
            return main(argv)
        except KeyboardInterrupt:
            print(f"\n{main.__module__.split('.')[0].replace('_', '-')}: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the exit's own flush must not fail too
            return 141
        finally:
            if in_main_thread:
                signal.signal(signal.SIGTERM, previous)

    return wrapped


@console_script
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sim-envs", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    list_parser = commands.add_parser("list", help="print the registered benchmark env ids")
    list_parser.add_argument("--all", action="store_true", help="also the parity candidates under construction "
                             "(vp2/RoboDesk-*-v2) and the pretraining-corpus envs (dmc/, rs/, mw/)")
    args = parser.parse_args(argv)
    try:
        if args.command == "list":
            import sim_envs

            extra = sim_envs.CANDIDATE_ENV_IDS + sim_envs.CORPUS_ENV_IDS if args.all else ()
            print("\n".join(sim_envs.ENV_IDS + extra))
    except ValueError as error:  # bad input
        print(f"sim-envs: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a failure at run time (the GL backend, a blank frame)
        print(f"sim-envs: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
