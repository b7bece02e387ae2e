"""Errors the CLI turns into one clear line and a non-zero exit.

Exit codes of every `pacerplus` command (docs/CLI.md):

| code | meaning |
|---|---|
| 0 | done |
| 1 | `run` finished, but some segments, pedestrians or jobs failed (the rest is written) |
| 2 | usage: unknown option or command, a bad option value (argparse) |
| 3 | bad input: a log, config, model or artefact that is missing or malformed |
| 4 | the environment: the run folder is locked, read-only or full, or a limit exceeds the machine |
| 130 / 143 | interrupted by SIGINT / SIGTERM (a rerun resumes) |
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_PARTIAL = 1
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_ENVIRONMENT = 4
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class PacerError(Exception):
    """A user-facing error: bad input, bad config, missing artefact.

    The message must name the file (and field) at fault and what was expected.
    """

    exit_code = EXIT_INPUT


class UsageError(PacerError):
    """A command-line value that is not allowed (what argparse cannot check itself)."""

    exit_code = EXIT_USAGE


class ConfigError(PacerError):
    """The configuration file is invalid."""


class InputError(PacerError):
    """An input file (log component, image, model) is missing or malformed."""


class EnvironmentProblem(PacerError):
    """The machine or the run folder cannot take the job: locked, read-only, full, over a limit."""

    exit_code = EXIT_ENVIRONMENT
