"""Which precision training runs in: bf16 autocast only where the hardware computes bf16
natively (a GPU that supports it, or a CPU with AMX or AVX512-BF16); elsewhere fp32, because
emulated bf16 is many times slower (docs/benchmarks.md: 0.9 against 16.2 samples/s for
W-PoseNet on an AVX2-only AMD EPYC)."""

from __future__ import annotations

from pathlib import Path

NATIVE_BF16_FLAGS = ("amx_bf16", "avx512_bf16")


def cpu_flags(cpuinfo: Path = Path("/proc/cpuinfo")) -> set[str]:
    """The CPU's feature flags (empty where /proc/cpuinfo is not there)."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def native_bf16(flags: set[str] | None = None) -> bool:
    """True where bf16 autocast pays: a CUDA GPU with bf16, else a CPU with one of
    NATIVE_BF16_FLAGS."""
    import torch

    if torch.cuda.is_available():
        return torch.cuda.is_bf16_supported()
    flags = cpu_flags() if flags is None else flags
    return any(f in flags for f in NATIVE_BF16_FLAGS)


def precision_of(argv: tuple[str, ...]) -> str:
    """'bf16' or 'fp32': what a training command line runs in."""
    return "bf16" if "--bf16" in argv else "fp32"
