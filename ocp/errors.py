"""The one base class of the toolkit's own input errors.

Every error that means "the user's input is wrong" (a config field, a model, a DOF or
muscle name, an input file, a joint-angle file) derives from ``InputError``; the command
line maps exactly these (and OSErrors on the user's files and folders) to exit status 2,
"bad input". Any other exception is a bug of the toolkit (exit 1), even a ``ValueError``:
a numpy broadcasting error mid-run is not the user's mistake.

``InputError`` derives from ``ValueError``, so code that catches ``ValueError`` still
catches every input error.

Every layer uses it (``ocp``, ``problems``, ``solvers``), except one module:
``experiments.core.config.ConfigError`` is the experiments layer's input error, and it cannot
derive from this class, because ``experiments.core.config`` must import no solver stack
(``experiments list`` answers in 0.6 s; importing the ``ocp`` package takes 4 s).
``experiments.core.config.is_input_error`` recognises both.
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input: the message is one line naming the field or file and what is allowed."""
