"""Errors the CLI turns into one clear line and a non-zero exit."""

from __future__ import annotations


class PacerError(Exception):
    """A user-facing error: bad input, bad config, missing artefact.

    The message must name the file (and field) at fault and what was expected.
    """

    exit_code = 2


class ConfigError(PacerError):
    """The configuration file is invalid."""


class InputError(PacerError):
    """An input file (log component, image, model) is missing or malformed."""
