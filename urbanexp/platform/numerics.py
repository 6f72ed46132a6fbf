"""The arithmetic urbanexp trains with, made the same on the x86 CPUs it meets.

torch's convolutions run on oneDNN, which picks its kernels by the CPU's vector instructions: on a CPU with
AVX-512 they round differently from the AVX2 kernels, and a seeded ppo-gnn training run (every agent that
reads the camera or the LiDAR) follows another trajectory. quick's ppo-gnn reached 0.975 on an AVX2 machine and
0.20 on an AVX-512 one with the same code and packages; with oneDNN at most AVX2 the AVX-512 machine gave 0.975
again, episode for episode, and its learner update took 3% longer (docs/learning.md, "What moved quick's
headline"; bench/onednn_isa.py). So every urbanexp process caps oneDNN at ONEDNN_ISA unless the user has set
ONEDNN_MAX_CPU_ISA (``ALL`` lifts the cap); Ray's workers get the same setting (platform/execution.py).

The cap has to be in the environment before torch first runs a convolution in the process (oneDNN reads it
once): importing urbanexp sets it, which is early enough for the command, its Ray workers and a script that
imports urbanexp first.
"""

from __future__ import annotations

import os

ONEDNN_ISA_VARIABLE = "ONEDNN_MAX_CPU_ISA"
ONEDNN_ISA = "AVX2"


def pin_onednn_isa() -> str:
    """Set ONEDNN_MAX_CPU_ISA to ONEDNN_ISA where the user has not set it; returns the value in force."""
    return os.environ.setdefault(ONEDNN_ISA_VARIABLE, ONEDNN_ISA)
