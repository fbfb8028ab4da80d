"""What every benchmark prints about where it ran: the CPU model, the instruction set torch
uses, the thread count and the library versions (float results and speed depend on each)."""

from __future__ import annotations

import os
import platform

import torch

from hypcli.provenance import cpu_model


def machine_line() -> str:
    isa = os.environ.get("ONEDNN_MAX_CPU_ISA")
    return (f"machine: {cpu_model()} ({platform.machine()}, torch ISA {torch.backends.cpu.get_cpu_capability()}"
            f"{f', oneDNN limited to {isa}' if isa else ''}), {os.cpu_count()} cpus, "
            f"python {platform.python_version()}, torch {torch.__version__}, torch threads {torch.get_num_threads()}")
