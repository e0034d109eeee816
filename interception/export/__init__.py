"""The controller and the estimator for other languages and stacks.

:mod:`interception.export.c` writes them as a C99 library (``interception
export c DIR``): the same casadi Functions the runtime uses, generated to C,
behind a small hand-written API (``interception.h``).
"""
