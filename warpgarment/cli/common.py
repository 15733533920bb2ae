"""What the subcommands share: the parser that reports usage errors in one line, the shared
flags (one parent parser each), and small argument helpers."""

from __future__ import annotations

import argparse


class Parser(argparse.ArgumentParser):
    """argparse with its usage errors in one line (exit status 2), like the commands' own."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parents() -> dict:
    """The shared flags, one parent parser each: ``quiet`` (no progress bars), ``workers``
    (local processes or a Ray cluster) and ``errors`` (the estimated normals' errors)."""
    from ..parallel import EXECUTORS

    quiet = argparse.ArgumentParser(add_help=False)
    quiet.add_argument("--quiet", action="store_true", help="no progress bars")
    workers = argparse.ArgumentParser(add_help=False)
    workers.add_argument("--workers", type=int, default=1,
                         help="local worker processes (default 1)")
    workers.add_argument("--executor", default="local", choices=EXECUTORS,
                         help="where the tasks run: local processes or a Ray cluster")
    workers.add_argument("--ray-address", default=None,
                         help="Ray cluster address (default $RAY_ADDRESS, else a local Ray)")
    from ..synth.corrupt import ERRORS

    errors = argparse.ArgumentParser(add_help=False)
    errors.add_argument("--errors", default="estimator", choices=ERRORS,
                        help="the family of the estimated normals' errors: estimator (the "
                             "default, what the shipped D learnt), wide (wider, with a "
                             "segmenter's boundary errors) or other (held out, for measuring)")
    return {"quiet": quiet, "workers": workers, "errors": errors}


def key_values(items, name) -> dict:
    """``["NAME=VALUE", ...]`` (option ``name``) -> {NAME: float}."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{name}: expected NAME=VALUE, got {item!r}")
        try:
            out[key] = float(value)
        except ValueError:
            raise ValueError(f"{name}: {key} needs a number, got {value!r}") from None
    return out


def command_line(args) -> str:
    """The command that is running, as a user would type it."""
    import shlex

    return "warpgarment " + " ".join(shlex.quote(a) for a in args.argv)


def prior(category: str, path):
    """The ISP prior of ``category`` (``path``: its weights; None: the shipped ones)."""
    from ..isp import ShapePrior

    return ShapePrior.load(category, path)
