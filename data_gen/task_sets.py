"""Benchmark task sets (filled in by ``data-gen tasks``)."""


def is_task_file(path: str) -> bool:
    return False


def preview_sheet(path: str):
    raise NotImplementedError
