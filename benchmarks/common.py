"""What every benchmark prints about where it ran."""

from __future__ import annotations

import os
import platform

import torch


def machine_line() -> str:
    return (f"machine: {platform.machine()} {platform.processor() or platform.system()}, "
            f"{os.cpu_count()} cpus, python {platform.python_version()}, "
            f"torch {torch.__version__}, torch threads {torch.get_num_threads()}")
