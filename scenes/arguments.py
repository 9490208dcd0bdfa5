"""Argument types every command shares, so that a bad value is refused naming what it takes."""

from __future__ import annotations

import argparse


def seed(text: str) -> int:
    """A seed: a whole number from 0 (argparse names the flag in front of the message)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is no seed: give a whole number from 0 up")
    return value
