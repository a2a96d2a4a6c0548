"""The packages import in one direction (pyproject's [tool.importlinter]): sim_envs <- data_gen <- vp2_eval, with
adaworld_robot beside them, reaching vp2-eval only through its entry points."""
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINT = os.path.join(os.path.dirname(sys.executable), "lint-imports")


def lint(folder: str) -> subprocess.CompletedProcess:
    # grimp finds the packages on sys.path: the folder first, so a copy is linted, not the installed tree
    return subprocess.run([LINT, "--config", os.path.join(folder, "pyproject.toml"), "--no-cache"], cwd=folder,
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": folder}, timeout=300)


def test_the_packages_keep_their_import_layers():
    result = lint(ROOT)
    assert result.returncode == 0, result.stdout[-3000:]
    assert "3 kept, 0 broken" in result.stdout


def test_an_import_of_adaworld_robot_from_vp2_eval_breaks_the_contract(tmp_path):
    """Even a lazy import inside a function counts."""
    for package in ("sim_envs", "data_gen", "vp2_eval", "adaworld_robot"):
        shutil.copytree(os.path.join(ROOT, package), tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(ROOT, "pyproject.toml"), tmp_path)
    with open(tmp_path / "vp2_eval" / "costs.py", "a") as f:
        f.write("\n\ndef _peek():\n    from adaworld_robot import metrics\n    return metrics\n")
    result = lint(str(tmp_path))
    assert result.returncode == 1
    assert "no simulator or evaluation package imports adaworld_robot BROKEN" in result.stdout
    assert "vp2_eval.costs -> adaworld_robot.metrics" in result.stdout
