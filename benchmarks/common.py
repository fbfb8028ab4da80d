"""What every benchmark prints about where it ran: the CPU model, the instruction set torch
uses, the thread count and the library versions (float results and speed depend on each)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import torch


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what `platform` knows."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine_line() -> str:
    return (f"machine: {cpu_model()} ({platform.machine()}, torch ISA {torch.backends.cpu.get_cpu_capability()}), "
            f"{os.cpu_count()} cpus, python {platform.python_version()}, "
            f"torch {torch.__version__}, torch threads {torch.get_num_threads()}")
