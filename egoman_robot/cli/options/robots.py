"""`egoman-robot robots` takes no options."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def check(args: argparse.Namespace) -> None:
    pass
